"""Fitting stacks back from the data they generate, and the fitter at its edges.

Sources are small half/difference grids (about 20k valid samples) so the suite stays fast;
every fit starts from the model string's automatic start unless a test says otherwise.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.optimize import nnls

from fitting import albedo, evaluate, stackfile
from fitting.fit import FitError, append_history, fit, metrics, model_string, parse_model
from fitting.fit.model import StackModel
from fitting.fit.problem import Problem
from fitting.sources.base import SampleSet, Source
from fitting.sources.sampling import half_diff_samples
from fitting.sources.stack_source import StackSource
from fitting.stack import Lobe, Stack

L = Lobe.make
DIFFUSE = (0.05, 0.1, 0.3)
#: Isotropic (theta_h, theta_d, phi_d) grid: 27648 cells, about 20k valid samples.
GRID = (24, 24, 48)
#: Anisotropic grid with phi_h: about 60k valid samples.
GRID_4D = (12, 12, 24, 24)

#: model-string part -> a lobe of that kind away from its default parameters.
SPECULAR = {
    "blinn_phong": L("blinn_phong", (0.3, 0.4, 0.5), n=120.0),
    "ward": L("ward", (0.3, 0.4, 0.5), alpha_x=0.12, alpha_y=0.12),
    "lafortune": L("lafortune", (0.4, 0.4, 0.4), cx=-0.9, cy=-0.9, cz=0.95, n=40.0),
    "ashikhmin_shirley": L("ashikhmin_shirley", (0.5, 0.4, 0.3), nu=300.0, nv=300.0, rs=0.2),
    "ashikhmin_shirley_diffuse": L("ashikhmin_shirley_diffuse", (0.5, 0.4, 0.3), rs=0.2),
    "cook_torrance": L("cook_torrance", (0.6, 0.5, 0.4), alpha_x=0.15, alpha_y=0.15, f0=0.7),
    "cook_torrance:beckmann": L("cook_torrance", (0.6, 0.5, 0.4), {"distribution": "beckmann"},
                                alpha_x=0.25, alpha_y=0.25, f0=0.5),
}


# -- helpers ----------------------------------------------------------------------------------


def canonical(lobe: Lobe) -> dict[str, float]:
    """The identifiable quantities of a lobe, written out from the lobe formulas:

    - Lafortune: max(c . (wi * wo), 0)^n = k^n max((c / k) . (wi * wo), 0)^n for k > 0, so
      with k = max |c| the coefficients are c / k and the scale carries k^n;
    - Ashikhmin-Shirley diffuse: f is proportional to (1 - rs), so only scale (1 - rs) is
      determined by data;
    - every other lobe: its parameters and scales as they are.
    """
    params, scale = dict(lobe.params), np.array(lobe.scale, float)
    if lobe.type == "lafortune":
        k = max(abs(params["cx"]), abs(params["cy"]), abs(params["cz"]))
        params = {**{c: params[c] / k for c in ("cx", "cy", "cz")}, "n": params["n"]}
        scale = scale * k ** params["n"]
    if lobe.type == "ashikhmin_shirley_diffuse":
        scale = scale * (1.0 - params.pop("rs"))
    return {**params, **{f"scale[{c}]": s for c, s in enumerate(scale)}}


def assert_recovered(stack: Stack, truth: Stack, rel: float = 5e-3) -> None:
    got = [canonical(lobe) for _, lobe in stack.all_lobes()]
    want = [canonical(lobe) for _, lobe in truth.all_lobes()]
    assert len(got) == len(want)
    for k, (g, w) in enumerate(zip(got, want)):
        for name, value in w.items():
            assert g[name] == pytest.approx(value, rel=rel, abs=1e-7), f"lobe {k} {name}: {g[name]} != {value}"


def assert_valid(result) -> None:
    """No NaN, nothing out of bounds, energy conserved, errors finite."""
    for path, lobe in result.stack.all_lobes():
        for p in lobe.lobe_type.params:
            value = lobe.params[p.name]
            assert math.isfinite(value) and p.lo <= value <= p.hi, f"{path}.{p.name} = {value}"
        assert all(math.isfinite(s) and s >= 0.0 for s in lobe.scale), f"{path}.scale = {lobe.scale}"
    assert set(result.errors) == set(metrics.METRICS)
    assert all(math.isfinite(v) and v >= 0.0 for v in result.errors.values())
    assert albedo.conserves_energy(result.stack)


def with_diffuse(lobe: Lobe) -> Stack:
    return Stack.linear([L("lambert", DIFFUSE), lobe])


class ArraySource(Source):
    """Fixed samples as a source (for data no stack could produce)."""

    def __init__(self, samples: SampleSet, name: str = "array"):
        self._samples, self.name = samples, name
        self.channel_names = tuple(f"c{c}" for c in range(samples.channels))

    @property
    def isotropic(self) -> bool:
        return True

    def eval(self, wi, wo):
        raise NotImplementedError

    def samples(self, count=None, seed=0) -> SampleSet:
        if count is None or count >= len(self._samples):
            return self._samples
        return self._samples.subset(np.linspace(0, len(self._samples) - 1, count).astype(int))

    def reference(self) -> dict:
        return {"kind": "array", "name": self.name}


class NoisySource(Source):
    """A source times (1 + sigma eps) with eps of zero mean and unit variance, uniform on
    [-sqrt 3, sqrt 3]: a hash of the directions (so every sample set sees the same noise at the
    same directions), independent per channel."""

    def __init__(self, inner: StackSource, sigma: float):
        self.inner, self.sigma = inner, sigma
        self.name, self.channel_names = f"noisy {inner.name}", inner.channel_names

    @property
    def isotropic(self) -> bool:
        return self.inner.isotropic

    def noise(self, wi, wo, channels: int) -> np.ndarray:
        t = (wi[..., :1] * 12.9898 + wi[..., 1:2] * 78.233 + wi[..., 2:3] * 37.719
             + wo[..., :1] * 93.989 + wo[..., 1:2] * 27.17 + wo[..., 2:3] * 51.53) * (1.0 + 0.7 * np.arange(channels))
        u = np.modf(np.abs(np.sin(t) * 43758.5453))[0]
        return math.sqrt(3.0) * (2.0 * u - 1.0)

    def eval(self, wi, wo):
        f = self.inner.eval(wi, wo)
        return f * (1.0 + self.sigma * self.noise(wi, wo, f.shape[-1]))

    def samples(self, count=None, seed=0) -> SampleSet:
        return half_diff_samples(self, self.inner.sampling, count, seed)

    def reference(self) -> dict:
        return {"kind": "noisy", "sigma": self.sigma}


# -- recovery ---------------------------------------------------------------------------------


@pytest.mark.parametrize("name", list(SPECULAR))
def test_every_lobe_is_recovered_with_lambert_from_the_default_start(name):
    truth = with_diffuse(SPECULAR[name])
    result = fit(StackSource(truth, sampling=GRID), "lambert+" + name)
    assert_valid(result)
    assert_recovered(result.stack, truth)
    assert result.errors["ngan"] < 1e-9
    assert result.success


def test_lambert_alone_is_solved_directly():
    truth = Stack.linear([L("lambert", (0.2, 0.4, 0.6))])
    result = fit(StackSource(truth, sampling=GRID), "lambert")
    assert_recovered(result.stack, truth, rel=1e-9)
    assert result.iterations == 0


def test_three_lobes_of_the_paper_linear():
    truth = Stack.linear([L("lambert", DIFFUSE), L("lafortune", (0.2,) * 3, cx=-0.8, cy=-0.8, cz=0.9, n=8.0),
                          L("ashikhmin_shirley", (0.5, 0.4, 0.3), nu=400.0, nv=400.0, rs=0.1)])
    result = fit(StackSource(truth, sampling=GRID), "lambert+lafortune+ashikhmin_shirley")
    assert_valid(result)
    assert_recovered(result.stack, truth)


def test_repeated_lobes_start_distinct_and_are_both_recovered():
    broad = L("lafortune", (0.3,) * 3, cx=-1.0, cy=-1.0, cz=1.0, n=6.0)
    sharp = L("lafortune", (0.5,) * 3, cx=-1.0, cy=-1.0, cz=1.0, n=300.0)
    truth = Stack.linear([L("lambert", DIFFUSE), broad, sharp])
    template = parse_model("lambert+2*lafortune", 3)
    assert template.lobes[1].params != template.lobes[2].params
    result = fit(StackSource(truth, sampling=GRID), "lambert+2*lafortune")
    assert_valid(result)
    got = sorted(result.stack.lobes[1:], key=lambda lobe: lobe.params["n"])
    assert_recovered(Stack.linear([result.stack.lobes[0], *got]), truth)


def _fixed_truth() -> Stack:
    """Every channel its own diffuse level, roughness and Fresnel."""
    return Stack.fixed([[L("lambert", (d,)), L("cook_torrance", (s,), alpha_x=a, alpha_y=a, f0=f)]
                        for d, s, a, f in zip(DIFFUSE, (0.6, 0.5, 0.4), (0.08, 0.15, 0.3), (0.9, 0.7, 0.5))])


def test_fixed_stack_recovers_each_channel_on_its_own():
    truth = _fixed_truth()
    result = fit(StackSource(truth, sampling=GRID), "lambert+cook_torrance", representation="fixed")
    assert result.stack.representation == "fixed"
    assert_valid(result)
    assert_recovered(result.stack, truth)


def test_fixed_three_lobes():
    truth = Stack.fixed([[L("lambert", (d,)), L("blinn_phong", (0.3,), n=n), L("ward", (0.2,), alpha_x=a, alpha_y=a)]
                         for d, n, a in zip(DIFFUSE, (500.0, 300.0, 800.0), (0.2, 0.3, 0.25))])
    result = fit(StackSource(truth, sampling=GRID), "lambert+blinn_phong+ward", representation="fixed")
    assert_valid(result)
    assert_recovered(result.stack, truth)


@pytest.mark.parametrize(("model", "per_channel"), [
    pytest.param("ashikhmin_shirley_diffuse+ashikhmin_shirley",
                 lambda d, n: [L("ashikhmin_shirley_diffuse", (d,), rs=0.05),
                               L("ashikhmin_shirley", (0.4,), nu=n, nv=n, rs=0.1)], id="ashikhmin_shirley"),
    pytest.param("lambert+cook_torrance:beckmann",
                 lambda d, n: [L("lambert", (d,)), L("cook_torrance", (0.5,), {"distribution": "beckmann"},
                                                     alpha_x=30.0 / n, alpha_y=30.0 / n, f0=0.6)], id="beckmann"),
])
def test_fixed_stacks_of_the_other_lobes(model, per_channel):
    truth = Stack.fixed([per_channel(d, n) for d, n in zip(DIFFUSE, (100.0, 300.0, 600.0))])
    result = fit(StackSource(truth, sampling=GRID), model, representation="fixed", samples=8000)
    assert_valid(result)
    assert_recovered(result.stack, truth)


def test_linear_model_on_fixed_data_beats_a_linear_stack_built_by_hand():
    # Fixed data a Linear stack cannot reproduce: the fit must at least match the Linear stack
    # of the middle channel's lobes with each channel's own non-negative least-squares scales.
    source = StackSource(_fixed_truth(), sampling=GRID)
    result = fit(source, "lambert+cook_torrance")
    assert_valid(result)
    data = source.samples()
    w = metrics.weighting("ngan", data)
    lobes_ = [L("lambert", (1.0,)), L("cook_torrance", (1.0,), alpha_x=0.15, alpha_y=0.15, f0=0.7)]
    columns = np.stack([Stack.linear([lobe]).eval(data.wi, data.wo)[:, 0] for lobe in lobes_], axis=1)
    root = np.sqrt(w.weights)[:, None]
    scales = np.stack([nnls(root * columns, root[:, 0] * data.values[:, c])[0] for c in range(3)], axis=1)
    by_hand = metrics.error("ngan", data, columns @ scales)
    assert result.errors["ngan"] <= by_hand * (1 + 1e-9)


def test_anisotropic_source_is_fitted_in_four_dimensions():
    truth = with_diffuse(L("ward", (0.3, 0.4, 0.5), alpha_x=0.1, alpha_y=0.3))
    source = StackSource(truth, sampling=GRID_4D)
    assert not source.isotropic
    result = fit(source, "lambert+ward", samples=20000)
    assert_valid(result)
    assert_recovered(result.stack, truth)


def test_isotropic_source_keeps_anisotropic_lobes_isotropic():
    result = fit(StackSource(with_diffuse(SPECULAR["lafortune"]), sampling=GRID), "lambert+lafortune",
                 samples=5000)
    lafortune = result.stack.lobes[1]
    assert lafortune.params["cx"] == lafortune.params["cy"]
    assert result.stack.isotropic


@pytest.mark.parametrize("optimizer", ["lm-joint", "baseline"])
def test_joint_and_baseline_optimizers_recover_too(optimizer):
    truth = with_diffuse(SPECULAR["cook_torrance"])
    result = fit(StackSource(truth, sampling=GRID), "lambert+cook_torrance", optimizer=optimizer, samples=5000)
    assert_valid(result)
    assert_recovered(result.stack, truth)


def test_log_metric_recovers():
    truth = with_diffuse(SPECULAR["cook_torrance"])
    result = fit(StackSource(truth, sampling=GRID), "lambert+cook_torrance", metric="log", samples=5000)
    assert_valid(result)
    assert_recovered(result.stack, truth)
    assert result.errors["log"] < 1e-12


def test_subset_fit_reports_errors_on_all_samples():
    truth = with_diffuse(SPECULAR["lafortune"])
    source = StackSource(truth, sampling=GRID)
    result = fit(source, "lambert+lafortune", samples=3000, metric="l2")
    everything = source.samples()
    assert result.samples_total == len(everything)
    assert result.samples_used < 3000 < result.samples_total
    expected = metrics.all_errors(everything, result.stack.eval(everything.wi, everything.wo))
    assert result.errors == pytest.approx(expected)


def test_a_problem_keeps_what_its_lobes_take_of_its_directions_alone():
    """Every step of a fit evaluates its lobes at the same directions: their direction-only
    part is stored there once (fitting.evaluate.keep_invariants), for values and derivatives."""
    model = StackModel(parse_model("lambert+cook_torrance+ashikhmin_shirley", 3), isotropic=True)
    problem = Problem(model, StackSource(with_diffuse(SPECULAR["ward"]), sampling=GRID).samples(2000), "ngan")
    for lobe in model.lobes:
        for derivatives in (False, True):
            names = evaluate.split_program(lobe.type, lobe.options_key, derivatives).names
            assert names <= problem.dirs.env.keys() and names


# -- noise ------------------------------------------------------------------------------------


@pytest.mark.parametrize("representation", ["linear", "fixed"])
def test_noisy_data_is_fitted_down_to_the_noise_floor(representation):
    """With y = f (1 + sigma eps), E[eps] = 0, E[eps^2] = 1, the truth's Ngan error on the data
    is sqrt(mean_w (f cos sigma eps)^2) ~ sigma * (Ngan error of the zero model), the floor;
    a fit with a handful of parameters on 20k samples cannot go measurably below it, and
    must not stay above it."""
    sigma = 0.01
    truth = with_diffuse(SPECULAR["lafortune"])
    source = NoisySource(StackSource(truth, sampling=GRID), sigma)
    data = source.samples()
    eps = source.noise(data.wi, data.wo, 3)
    assert abs(float(np.mean(eps))) < 0.02 and float(np.mean(eps * eps)) == pytest.approx(1.0, abs=0.02)
    floor = sigma * metrics.error("ngan", data, np.zeros_like(data.values))
    result = fit(source, "lambert+lafortune", representation=representation)
    assert_valid(result)
    assert result.errors["ngan"] == pytest.approx(floor, rel=0.01)
    assert result.errors["ngan"] <= metrics.error("ngan", data, truth.eval(data.wi, data.wo)) * (1 + 1e-9)
    assert_recovered(result.stack, truth if representation == "linear" else _as_fixed(truth), rel=0.01)


def _as_fixed(stack: Stack) -> Stack:
    return Stack.fixed([[lobe.with_scale([lobe.scale[c]]) for lobe in stack.lobes] for c in range(stack.channels)])


def test_noisy_subset_fit_stays_at_the_floor_on_all_samples():
    truth = with_diffuse(SPECULAR["cook_torrance"])
    source = NoisySource(StackSource(truth, sampling=GRID), 0.01)
    data = source.samples()
    truth_error = metrics.error("ngan", data, truth.eval(data.wi, data.wo))
    result = fit(source, "lambert+cook_torrance", samples=5000)
    assert truth_error * 0.99 < result.errors["ngan"] < truth_error * 1.01


# -- energy -----------------------------------------------------------------------------------


def test_energy_violating_data_gives_a_conserving_stack_at_least_error():
    # Albedo 1.3 diffuse plus a lobe: no conserving stack fits; the scales are solved again
    # under the constraint, which must beat scaling the unconstrained fit down.
    truth = Stack.linear([L("lambert", (1.3,)), L("cook_torrance", (0.5,), alpha_x=0.2, alpha_y=0.2, f0=1.0)])
    source = StackSource(truth, sampling=GRID)
    result = fit(source, "lambert+cook_torrance", metric="l2", samples=5000)
    assert_valid(result)
    assert result.energy_rescaled and "albedo" in result.message
    assert albedo.max_albedo(result.stack).overall == pytest.approx(1.0, abs=2e-3)
    scaled_truth = albedo.normalized(truth)
    data = source.samples()
    assert result.errors["l2"] <= metrics.error("l2", data, scaled_truth.eval(data.wi, data.wo))


@pytest.mark.parametrize(("lafortune_scale", "n", "conserving"), [(0.6, 40.0, True), (0.45, 0.01, False)])
def test_energy_screen_uses_the_quadrature_where_a_proven_bound_is_loose(lafortune_scale, n, conserving):
    # Lambert 0.5 + Lafortune: the proven bound 0.5 + pi * scale exceeds 1 in both cases. At
    # n = 40 the lobe's albedo is about 2 pi / (n + 2) x scale (Lafortune et al. 1997), far
    # below the rest; at n = 0.01 (its least) f is about 1 and its albedo near pi x scale = 1.41.
    from fitting.fit.energy import passes_screen
    from fitting.fit.model import StackModel

    stack = Stack.linear([L("lambert", (0.5,)), L("lafortune", (lafortune_scale,), cx=-1.0, cy=-1.0, cz=1.0, n=n)])
    model = StackModel(stack, isotropic=True)
    assert 0.5 + math.pi * lafortune_scale > 1.0
    assert passes_screen(model, model.encode(stack), model.scales_matrix(stack), True) is conserving
    assert (albedo.max_albedo(stack).overall <= 1.0) is conserving


def test_energy_screen_integrates_each_lobe_once(monkeypatch):
    """A lobe without a proven bound (Ashikhmin-Shirley) is integrated in the screen's first
    pass; the second, which integrates the others (Lafortune's bound is too loose), reuses it:
    one quadrature per lobe."""
    from fitting.fit import energy
    from fitting.fit.model import StackModel

    stack = Stack.linear([L("lambert", (0.3,)), L("lafortune", (0.3,), cx=-1.0, cy=-1.0, cz=1.0, n=40.0),
                          L("ashikhmin_shirley", (0.2,), nu=300.0, nv=300.0, rs=0.2)])
    model = StackModel(stack, isotropic=True)
    calls = []
    real = albedo.lobe_albedo
    monkeypatch.setattr(albedo, "lobe_albedo", lambda type_id, *a, **k: calls.append(type_id) or real(type_id, *a, **k))
    assert energy.passes_screen(model, model.encode(stack), model.scales_matrix(stack), True)
    assert sorted(calls) == ["ashikhmin_shirley", "lafortune", "lambert"]


# -- control ----------------------------------------------------------------------------------


def test_progress_is_reported_and_the_cost_never_rises():
    costs = []
    fit(StackSource(with_diffuse(SPECULAR["ward"]), sampling=GRID), "lambert+ward", samples=5000,
        progress=lambda i, c: costs.append((i, c)), starts=1)
    assert [i for i, _ in costs] == list(range(1, len(costs) + 1))
    assert all(b <= a for (_, a), (_, b) in itertools.pairwise(costs))


@pytest.mark.parametrize("k", [0, 2])
def test_cancel_returns_a_valid_stack(k):
    calls = []

    def should_stop():
        calls.append(1)
        return len(calls) > k

    # From a poor user start, so the fit needs many iterations.
    start = parse_model("lambert+cook_torrance", 3).lobes
    start = Stack.linear([start[0], start[1].with_params(alpha_x=0.9, alpha_y=0.9)])
    result = fit(StackSource(with_diffuse(SPECULAR["cook_torrance"]), sampling=GRID), start, samples=5000,
                 should_stop=should_stop)
    assert result.stop_reason == "cancelled"
    assert result.iterations <= k + 1
    assert_valid(result)


def test_cancel_while_choosing_the_start_returns_a_valid_stack():
    result = fit(StackSource(with_diffuse(SPECULAR["lafortune"]), sampling=GRID), "lambert+lafortune",
                 should_stop=lambda: True)
    assert result.stop_reason == "cancelled"
    assert_valid(result)


def test_refit_starts_from_the_last_result():
    source = StackSource(with_diffuse(SPECULAR["blinn_phong"]), sampling=GRID)
    first = fit(source, "lambert+blinn_phong", samples=3000, max_iterations=3)
    again = fit(source, first.stack, samples=3000)
    assert again.settings["initial"] == "stack"
    assert again.errors["ngan"] <= first.errors["ngan"] * (1 + 1e-9)
    assert again.iterations < 100


def test_user_start_is_used_as_given():
    truth = with_diffuse(SPECULAR["cook_torrance"])
    result = fit(StackSource(truth, sampling=GRID), truth, samples=3000)
    assert result.iterations <= 2
    assert_recovered(result.stack, truth, rel=1e-6)


def test_history_is_appended_with_the_settings_and_survives_a_file(tmp_path):
    source = StackSource(with_diffuse(SPECULAR["lafortune"]), sampling=GRID)
    first = fit(source, "lambert+lafortune", samples=3000, seed=5)
    stack = append_history(first.stack, first)
    second = fit(source, stack, samples=3000, metric="l2")
    stack = append_history(second.stack, second)
    assert len(stack.fits) == 2
    entry = stack.fits[0]
    assert entry["settings"]["model"] == "lambert+lafortune"
    assert entry["settings"]["seed"] == 5 and entry["settings"]["metric"] == "ngan"
    assert stack.fits[1]["settings"]["metric"] == "l2"
    assert entry["errors"] == pytest.approx(first.errors)
    assert stack.source == source.reference()
    stackfile.save(stack, tmp_path / "fit.json")
    loaded = stackfile.load(tmp_path / "fit.json")
    assert [f["errors"] for f in loaded.fits] == [f["errors"] for f in stack.fits]
    assert loaded.fits[1]["stack"]["lobes"][1]["type"] == "lafortune"


# -- pathological inputs ----------------------------------------------------------------------


def _array_source(values: np.ndarray) -> ArraySource:
    base = StackSource(Stack.linear([L("lambert", (0.5,))]), sampling=(16, 16, 32)).samples()
    return ArraySource(SampleSet(base.wi, base.wo, values.reshape(-1, 1), base.weights))


N_ARRAY = len(StackSource(Stack.linear([L("lambert", (0.5,))]), sampling=(16, 16, 32)).samples())


@pytest.mark.parametrize("metric", ["ngan", "log"])
def test_all_zero_data_fit_the_zero_brdf(metric):
    result = fit(_array_source(np.zeros(N_ARRAY)), "lambert+lafortune", metric=metric)
    assert_valid(result)
    assert all(s == 0.0 for _, lobe in result.stack.all_lobes() for s in lobe.scale)
    assert all(v == 0.0 for v in result.errors.values())


def test_constant_data_is_lambert():
    result = fit(_array_source(np.full(N_ARRAY, 0.2)), "lambert+lafortune")
    assert_valid(result)
    assert result.stack.lobes[0].scale[0] == pytest.approx(0.2 * math.pi, rel=1e-9)  # f = s / pi
    assert result.errors["l2"] < 1e-20


@pytest.mark.parametrize("metric", ["l2", "ngan", "log"])
def test_huge_dynamic_range_gives_a_sensible_fit(metric):
    values = np.exp(np.random.default_rng(1).uniform(math.log(1e-6), math.log(1e6), N_ARRAY))
    result = fit(_array_source(values), "lambert+lafortune", metric=metric)
    assert_valid(result)


def test_a_single_sample_is_refused_clearly():
    one = _array_source(np.full(N_ARRAY, 0.2)).samples().subset(np.array([0]))
    with pytest.raises(FitError, match="1 usable sample.*fewer than the 5 unknowns"):
        fit(ArraySource(one), "lambert+lafortune")
    lambert = fit(ArraySource(one), "lambert")  # one unknown: fine
    assert lambert.stack.lobes[0].scale[0] == pytest.approx(0.2 * math.pi)


def test_no_valid_samples_is_refused_clearly():
    empty = SampleSet(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 1)), np.zeros(0))
    with pytest.raises(FitError, match="no valid samples"):
        fit(ArraySource(empty), "lambert")


def test_only_grazing_samples_are_refused_under_ngan():
    s = _array_source(np.full(N_ARRAY, 0.2)).samples()
    grazing = s.subset(np.flatnonzero(s.wi[:, 2] < math.cos(math.radians(85.0))))
    with pytest.raises(FitError, match="ngan"):
        fit(ArraySource(grazing), "lambert")


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"metric": "l3"}, "unknown metric 'l3'; metrics: l2, cosine_l2, ngan, log"),
    ({"optimizer": "newton"}, "unknown optimizer 'newton'"),
    ({"optimizer": "nlopt:LN_NOPE"}, "unknown nlopt algorithm 'LN_NOPE'; valid: .*LN_BOBYQA"),
    ({"representation": "mixed"}, "representation must be 'linear' or 'fixed'"),
    ({"max_iterations": -1}, "max_iterations"),
    ({"samples": 0}, "samples"),
])
def test_bad_settings_are_refused_clearly(kwargs, match):
    with pytest.raises(FitError, match=match):
        fit(StackSource(with_diffuse(SPECULAR["lafortune"]), sampling=(8, 8, 16)), "lambert+lafortune", **kwargs)


@pytest.mark.parametrize(("model", "match"), [
    ("", "model is empty"),
    ("lambert+phong", "unknown lobe type 'phong'"),
    ("x*lambert", "is not 'N\\*lobe'"),
    ("0*lambert", "repeats a lobe 0 times"),
    ("lambert:ggx", "has no options"),
    ("cook_torrance:gauss", "distribution must be one of ggx, beckmann, got 'gauss'"),
])
def test_bad_model_strings_are_refused_clearly(model, match):
    with pytest.raises(FitError, match=match):
        parse_model(model, 3)


def test_model_strings_round_trip():
    for model in ("lambert+lafortune+ashikhmin_shirley", "lambert+cook_torrance:beckmann"):
        assert model_string(parse_model(model, 3)) == model
    assert model_string(parse_model("lambert+2*lafortune", 1, "fixed")) == "lambert+lafortune+lafortune"


def test_an_option_may_be_named_and_defaults_are_left_out():
    (lobe,) = parse_model("cook_torrance:distribution=beckmann", 1).lobes
    assert lobe.options == {"distribution": "beckmann"}
    assert model_string(parse_model("cook_torrance:distribution=beckmann", 1)) == "cook_torrance:beckmann"
    assert model_string(parse_model("cook_torrance:ggx", 1)) == "cook_torrance"


#: Options of a lobe that has two (none of the registered lobes has more than one): "beckmann"
#: is a value of both, so it must be named; "conductor" only of ``fresnel``.
TWIN_OPTIONS = {"distribution": ("ggx", "beckmann"), "fresnel": ("schlick", "conductor", "beckmann")}


@pytest.fixture
def twin(monkeypatch):
    """A lobe type "twin" with :data:`TWIN_OPTIONS` in the registry (cook_torrance otherwise)."""
    from dataclasses import replace

    from fitting import lobes

    monkeypatch.setitem(lobes.LOBES, "twin", replace(lobes.LOBES["cook_torrance"], id="twin", options=TWIN_OPTIONS))


def test_every_option_of_a_lobe_can_be_set(twin):
    assert parse_model("twin:conductor", 1).lobes[0].options == {"fresnel": "conductor"}
    (lobe,) = parse_model("twin:fresnel=beckmann:distribution=beckmann", 1).lobes
    assert lobe.options == {"fresnel": "beckmann", "distribution": "beckmann"}
    for distribution, fresnel in itertools.product(*TWIN_OPTIONS.values()):
        stack = Stack.linear([L("twin", 1.0, {"distribution": distribution, "fresnel": fresnel})])
        text = model_string(stack)
        assert parse_model(text, 1).lobes[0].options_key == stack.lobes[0].options_key, text
    assert model_string(Stack.linear([L("twin", 1.0, {"distribution": "beckmann", "fresnel": "beckmann"})])) == \
        "twin:distribution=beckmann:fresnel=beckmann"
    assert model_string(Stack.linear([L("twin", 1.0, {"fresnel": "conductor"})])) == "twin:conductor"


@pytest.mark.parametrize(("model", "match"), [
    ("twin:beckmann", "'beckmann' is a value of options distribution, fresnel; write option=value"),
    ("twin:gauss", ("'gauss' is no option's value; distribution must be one of ggx, beckmann; "
                   "fresnel must be one of schlick, conductor, beckmann")),
    ("twin:colour=red", "lobe 'twin' has no option 'colour'; its options: distribution, fresnel"),
    ("twin:fresnel=ggx", "fresnel must be one of schlick, conductor, beckmann, got 'ggx'"),
    ("twin:conductor:fresnel=schlick", "option fresnel is set twice"),
    ("twin:", "empty option after ':'"),
])
def test_bad_options_name_the_option_and_its_values(twin, model, match):
    with pytest.raises(FitError, match=match):
        parse_model(model, 3)


def test_initial_stack_must_match_the_channels():
    with pytest.raises(FitError, match="initial stack has 1 channels, the source 3"):
        fit(StackSource(with_diffuse(SPECULAR["lafortune"]), sampling=(8, 8, 16)), parse_model("lambert", 1))


def test_anisotropic_stack_sources_sample_about_a_million_pairs_by_default():
    # The isotropic grid with phi_h added made 24.7 M samples (a 98 s fit); the default grid
    # of an anisotropic stack is (24, 24, 48, 48), and its weights still cover both
    # hemispheres: the measure of (wi, wo) pairs above the horizon, (2 pi)^2.
    stack = Stack.linear([L("ward", (0.5,), alpha_x=0.1, alpha_y=0.3)])
    source = StackSource(stack)
    samples = source.samples()
    assert source.sampling == StackSource.ANISOTROPIC_SAMPLING
    assert 0.9e6 < len(samples) < 1.1e6
    assert samples.weights.sum() == pytest.approx(4 * math.pi**2, rel=0.02)
    assert StackSource(Stack.linear([L("lambert", (0.5,))])).sampling == StackSource.ISOTROPIC_SAMPLING
