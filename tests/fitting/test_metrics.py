"""The error metrics against their definitions, evaluated by hand on a few samples."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fitting import evaluate
from fitting.fit import fit, metrics
from fitting.sources import merl
from fitting.sources.base import SampleSet
from fitting.stack import Lobe, Stack
from tests.helpers import sph


def _samples() -> SampleSet:
    wi = sph(np.array([0.0, 30.0, 60.0, 85.0]), np.array([0.0, 10.0, 20.0, 30.0]))
    wo = sph(np.array([10.0, 40.0, 70.0, 20.0]), np.array([180.0, 190.0, 200.0, 0.0]))
    values = np.array([[1.0, 2.0], [0.5, 0.25], [3.0, 0.0], [2.0, 1.0]])
    weights = np.array([0.1, 0.2, 0.3, 0.4])
    return SampleSet(wi, wo, values, weights)


MODEL = np.array([[0.5, 2.5], [0.5, 0.0], [1.0, 1.0], [4.0, 1.0]])


def test_l2_is_the_plain_sum_of_squares():
    s = _samples()
    assert metrics.error("l2", s, MODEL) == pytest.approx(0.25 + 0.25 + 0.0 + 0.0625 + 4.0 + 1.0 + 4.0 + 0.0)


def test_cosine_l2_weights_by_cos_theta_i_squared():
    s = _samples()
    cos = np.cos(np.radians([0.0, 30.0, 60.0, 85.0]))
    diff = s.values - MODEL
    assert metrics.error("cosine_l2", s, MODEL) == pytest.approx(float(np.sum((diff * cos[:, None]) ** 2)))


def test_ngan_drops_samples_beyond_80_degrees_and_takes_the_weighted_rms():
    s = _samples()
    cos = np.cos(np.radians([0.0, 30.0, 60.0]))  # the 85-degree sample is dropped
    w = s.weights[:3]
    diff = (s.values - MODEL)[:3]
    expected = math.sqrt(np.sum(w[:, None] * (diff * cos[:, None]) ** 2) / (np.sum(w) * 2))
    assert metrics.error("ngan", s, MODEL) == pytest.approx(expected)


def test_log_metric_is_low_et_al_e2():
    s = _samples()
    cos = np.cos(np.radians([0.0, 30.0, 60.0, 85.0]))[:, None]
    d = np.log(1.0 + s.values * cos) - np.log(1.0 + MODEL * cos)
    expected = np.sum(s.weights[:, None] * d * d) / (np.sum(s.weights) * 2)
    assert metrics.error("log", s, MODEL) == pytest.approx(float(expected))


def test_negative_model_values_count_as_zero_in_the_log_metric():
    s = _samples()
    assert metrics.error("log", s, -np.ones_like(MODEL)) == pytest.approx(metrics.error("log", s, np.zeros_like(MODEL)))


@pytest.mark.parametrize("metric", metrics.LINEAR_METRICS)
def test_weighting_reproduces_the_linear_metrics(metric):
    s = _samples()
    w = metrics.weighting(metric, s)
    value = w.scale * float(np.sum(w.weights[:, None] * (s.values - MODEL) ** 2))
    assert (math.sqrt(value) if w.root else value) == pytest.approx(metrics.error(metric, s, MODEL))


def test_every_metric_is_zero_for_a_perfect_model_and_reported_together():
    s = _samples()
    errors = metrics.all_errors(s, s.values)
    assert set(errors) == set(metrics.METRICS)
    assert all(v == 0.0 for v in errors.values())


def test_all_errors_agrees_with_each_metric_alone():
    s = _samples()
    model = MODEL * 1.3 - 0.1
    assert metrics.all_errors(s, model) == pytest.approx({m: metrics.error(m, s, model) for m in metrics.METRICS})


@pytest.mark.parametrize("block", [100, metrics.REPORT_BLOCK])
@pytest.mark.parametrize("workers", [1, 2, 3])
def test_errors_in_parts_and_threads_equal_the_whole(workers, block):
    # The fit's report evaluates the model part by part in threads; the sums must not depend
    # on the split, and each part must see its own samples (a model that is a function of the
    # directions, so a misplaced part would change the errors).
    rng = np.random.default_rng(4)
    wi, wo = (sph(rng.uniform(0, 85, 1001), rng.uniform(0, 360, 1001)) for _ in range(2))
    s = SampleSet(wi, wo, rng.uniform(0, 2, (1001, 3)), rng.uniform(0.1, 1, 1001))

    def evaluate(dirs):
        return np.stack([dirs.env["wi_z"] * dirs.env["wo_z"], dirs.env["wi_x"] ** 2, dirs.env["wo_y"] + 1.0], axis=-1)

    whole = metrics.all_errors(s, evaluate(s.directions))
    assert metrics.all_errors_of(s, evaluate, workers=workers, block=block) == pytest.approx(whole, rel=1e-12)


# -- the report on mirror pairs -----------------------------------------------------------------

SYMMETRIC = Stack.linear([Lobe.make("lambert", [0.2, 0.3, 0.1]),
                          Lobe.make("cook_torrance", [0.5, 0.4, 0.6], alpha_x=0.15, alpha_y=0.3, f0=0.3),
                          Lobe.make("lafortune", [0.2, 0.2, 0.3], cx=-0.8, cy=-0.6, cz=0.9, n=30.0)])


@pytest.fixture(scope="module")
def noisy_table() -> merl.MerlSource:
    """A MERL table whose data has no symmetry at all (uniform noise), a corner of it invalid,
    so that each sample's own data must meet the model value it shares with its partner."""
    values = np.random.default_rng(5).uniform(0.0, 2.0, (90, 90, 180, 3))
    values[30:40, 10:20, 150:170] = -1.0
    return merl.MerlSource(values, positions="centres")


@pytest.mark.parametrize("block", [10_000, metrics.REPORT_BLOCK])
@pytest.mark.parametrize("workers", [1, 2])
def test_the_report_on_mirror_pairs_equals_the_report_on_every_sample(noisy_table, workers, block):
    s = noisy_table.samples()
    assert SYMMETRIC.mirror_symmetric and s.mirror is not None
    whole = metrics.all_errors(s, SYMMETRIC.eval(s.directions))
    paired = metrics.all_errors_of(s, SYMMETRIC.eval, workers=workers, block=block, symmetric=True)
    assert paired == pytest.approx(whole, rel=1e-12)
    assert metrics.data_errors(s) == pytest.approx(metrics.all_errors(s, np.zeros_like(s.values)), rel=1e-12)


def test_the_mirror_report_evaluates_one_sample_of_each_pair(noisy_table):
    """Not a path that is never taken: a model that is not mirror symmetric (f = wi_x) reported as
    if it were gets other errors, and the model is evaluated at about half the samples."""
    s = noisy_table.samples()
    seen = []

    def evaluate(dirs):
        seen.append(dirs.shape[0])
        return np.repeat(dirs.env["wi_x"][:, None] + 1.0, 3, axis=1)

    honest = metrics.all_errors_of(s, evaluate)
    assert sum(seen) == len(s)
    seen.clear()
    fooled = metrics.all_errors_of(s, evaluate, symmetric=True)
    assert 0.5 * len(s) < sum(seen) < 0.52 * len(s)
    assert abs(fooled["l2"] / honest["l2"] - 1.0) > 1e-3


def test_a_fit_on_a_merl_table_reports_the_errors_of_every_sample(noisy_table):
    result = fit(noisy_table, "lambert+cook_torrance", max_iterations=3)
    s = noisy_table.samples()
    assert result.errors == pytest.approx(metrics.all_errors(s, result.stack.eval(s.directions)), rel=1e-12)


def test_only_stacks_of_reciprocal_mirror_symmetric_lobes_are_mirror_symmetric():
    assert not Stack.linear([Lobe.make("lambert", [0.5]), Lobe.make("blender_glossy", [1.0])]).mirror_symmetric
    assert not Stack.linear([Lobe.make("blender_diffuse", [1.0]), Lobe.make("blender_sheen", [1.0])]).mirror_symmetric
    assert Stack.linear([Lobe.make("blender_diffuse", [1.0]), Lobe.make("ward", [1.0])]).mirror_symmetric


@pytest.mark.parametrize("symmetric", [True, False])
def test_prepare_makes_what_the_report_reads_in_a_thread(noisy_table, symmetric):
    table = merl.MerlSource(noisy_table.values(), positions="centres")  # a sample set of its own
    s = table.samples()
    lobes = [lobe for _, lobe in SYMMETRIC.all_lobes()]
    thread = metrics.prepare(s, symmetric, lobes)
    thread.join()
    assert not thread.is_alive() and "data_errors" in s.memo
    assert ("mirror_layout" in s.memo) == symmetric and ("metric_terms" in s.memo) == (not symmetric)
    assert metrics.data_errors(s) == pytest.approx(metrics.all_errors(s, np.zeros_like(s.values)), rel=1e-12)
    # What the lobes' values take of the report's directions alone is stored there, and the
    # report that reads it gives the errors of a fresh evaluation.
    directions = s.memo["mirror_layout"].directions if symmetric else s.directions
    for lobe in lobes:
        names = evaluate.split_program(lobe.type, lobe.options_key, False).names
        assert names <= directions.env.keys() and names
    fresh = merl.MerlSource(noisy_table.values(), positions="centres").samples()
    assert (metrics.all_errors_of(s, SYMMETRIC.eval, symmetric=symmetric)
            == metrics.all_errors_of(fresh, SYMMETRIC.eval, symmetric=symmetric))


def test_prepare_leaves_a_failure_to_the_report():
    rng = np.random.default_rng(8)
    wi, wo = (sph(rng.uniform(0, 85, 500), rng.uniform(0, 360, 500)) for _ in range(2))

    def broken():
        raise RuntimeError("mirror pairs unknown")

    s = SampleSet(wi, wo, rng.uniform(0, 2, (500, 3)), rng.uniform(0.1, 1, 500), mirror=broken)
    metrics.prepare(s, True).join()  # no exception escapes the thread
    with pytest.raises(RuntimeError, match="mirror pairs unknown"):
        metrics.all_errors_of(s, lambda dirs: np.ones(dirs.shape + (3,)), symmetric=True)
