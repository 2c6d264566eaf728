"""Fitting run time against error: every optimiser beside the paper's method, in one process.

For each source, lobe model, optimiser and sample count, ``fitting.fit.fit`` is timed (median
wall time of the repeats, configurations run alternately so a busy machine slows them alike)
and its error read on *all* valid samples of the source. Every row is compared with the
**baseline** run in the same process: ``optimizer="baseline"`` (the paper's method:
box-constrained LM with forward-difference Jacobians) on all samples, same source, same model,
same starting point. speed-up = baseline time / row time; error ratio = row error / baseline
error.

Sources (their sample sets are drawn once and cached, so the times are the fits' own):

- ``scatmech``: the bundled SCATMECH particle simulation, the paper's Figure 9
  (``fitting/presets/scatmech_subsurface_particles.npz``, a tabulated 24 x 24 x 24 isotropic
  table, 12,696 samples);
- ``synthetic-lafortune``, ``synthetic-3-lobe``: analytic stacks (``StackSource``, the
  (45, 45, 90) half/difference grid, 137,100 samples) times (1 + 0.01 eps), eps drawn once,
  uniform with unit variance;
- ``merl-paint``: a blue-metallic-paint-like Lambert + Lafortune + Ashikhmin-Shirley stack with
  the same 1 % noise, written by ``fitting.sources.merl.save`` to a temporary ``.binary`` (the
  full 1,458,000-entry table) and read back by ``merl.load``: 1,111,432 samples.

Starting points: every optimiser starts from the model's defaults (the stack ``parse_model``
gives, passed as a ``Stack``, which is the baseline's start); ``lm auto`` is LM from the model
string, with the automatic start (screening and multi-starts, timed with the fit). The
``default`` row is ``fit(source, model, metric=...)`` with every other option left at its
default (``samples="auto"``: a 20,000-sample subset polished on 100,000), what the CLI, the
API, the panel and ``brdf_fit`` do unless told otherwise.

Targets (issue 5): Lambert + Lafortune at least 50x faster than the baseline at no higher error
on all samples (error ratio <= 1 + ``--tolerance`` under the fitted metric) and under 1 s; the
three-lobe models under 2 s at no higher error. Targets (issue 15), for every model: the
default at least 50x faster than the baseline at no higher error, and at least 25x faster
than ``--samples all`` (``lm auto`` on all samples) at an L2 error at most 0.5 % higher. And
the whole command, cold (a fresh ``python -m fitting fit TABLE.binary --model
lambert+lafortune --metric l2 -o out.json`` in a subprocess: import, load, fit, report) on a
MERL table of the ``lambert_lafortune`` preset with 1 % noise, under 1 s. Verdicts come from
the measured rows.

    .venv/bin/python bench/fit_pareto.py                 # 4 models, 3 repeats: about 25 minutes
    .venv/bin/python bench/fit_pareto.py --quick         # 2 models, 1 repeat, about a minute
    .venv/bin/python bench/fit_pareto.py --out out/fit_pareto.png   # also writes out/fit_pareto.json
    .venv/bin/python bench/fit_pareto.py --sources merl-paint --command-only  # the cold command alone
    .venv/bin/python bench/fit_pareto.py --sources merl-paint --default-only  # the issue-15 rows alone
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import argparse
import json
import math
import os
import platform
import resource
import statistics
import subprocess
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from fitting import stackfile
from fitting.fit import fit, parse_model
from fitting.fit.metrics import METRICS
from fitting.sources import StackSource, merl, scatmech, tabulated
from fitting.sources.base import SampleSet, Source
from fitting.sources.sampling import systematic_subset
from fitting.stack import Lobe, Stack

MODELS = ("lambert+lafortune", "lambert+lafortune+ashikhmin_shirley", "lambert+cook_torrance",
          "lambert+2*lafortune")
QUICK_MODELS = MODELS[:2]
OPTIMIZERS = ("lm", "lm-joint", "nlopt:LN_BOBYQA", "baseline")
QUICK_OPTIMIZERS = ("lm", "nlopt:LN_BOBYQA", "baseline")
#: Sample counts of the rows; None is all samples ("auto", the default path, is its own row).
SAMPLES: tuple[int | None, ...] = (5000, 20000, None)
QUICK_SAMPLES: tuple[int | None, ...] = (5000, 20000)
NOISE = 0.01
#: Targets (issue 5): speed-up and time for Lambert + Lafortune, time for three lobes.
TWO_LOBE_MODEL = "lambert+lafortune"
THREE_LOBE_MODELS = ("lambert+lafortune+ashikhmin_shirley", "lambert+2*lafortune")
TARGET_SPEEDUP = 50.0
TARGET_TWO_LOBE_S = 1.0
TARGET_THREE_LOBE_S = 2.0
#: Targets (issue 15): the default against the baseline and against all samples, and the
#: whole command, cold.
TARGET_DEFAULT_SPEEDUP = 50.0
TARGET_DEFAULT_VS_ALL = 25.0
TARGET_DEFAULT_L2 = 0.005
TARGET_COMMAND_S = 1.0
COMMAND_MODEL = "lambert+lafortune"
SOURCES = ("scatmech", "synthetic-lafortune", "synthetic-3-lobe", "merl-paint")
SCATMECH_PRESET = scatmech.PRESETS["subsurface_particles"].path
RGB = ("red", "green", "blue")


class CachedSource(Source):
    """A fixed sample set as a source: ``samples(count, seed)`` is the systematic subset the
    table sources take (``fitting.sources.sampling.systematic_subset``), each drawn once."""

    def __init__(self, name: str, everything: SampleSet, isotropic: bool, channel_names: tuple[str, ...],
                 description: str):
        self.name, self.channel_names, self.description = name, channel_names, description
        self._isotropic = isotropic
        self._sets: dict[tuple[int | None, int], SampleSet] = {(None, 0): everything}

    @property
    def isotropic(self) -> bool:
        return self._isotropic

    def eval(self, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
        raise NotImplementedError("a benchmark source has samples only")

    def samples(self, count: int | None = None, seed: int = 0) -> SampleSet:
        key = (count, seed)
        if key not in self._sets:
            self._sets[key] = systematic_subset(self._sets[(None, 0)], count, seed)
        return self._sets[key]

    def reference(self) -> dict:
        return {"kind": "benchmark", "name": self.name}


def _noise(shape: tuple[int, ...], seed: int) -> np.ndarray:
    """1 + NOISE eps, eps uniform on [-sqrt 3, sqrt 3] (zero mean, unit variance), drawn once."""
    return 1.0 + NOISE * np.random.default_rng(seed).uniform(-math.sqrt(3.0), math.sqrt(3.0), shape)


def _rgb(lobes_: list[Lobe]) -> Stack:
    return Stack.linear(lobes_, channels=3, channel_names=RGB)


#: A blue metallic paint's look: a dark blue base, a broad flake lobe, a sharp clear coat.
PAINT = _rgb([
    Lobe("lambert", {}, (0.010, 0.018, 0.085)),
    Lobe("lafortune", {"cx": -1.0, "cy": -1.0, "cz": 1.0, "n": 40.0}, (0.25, 0.32, 0.55)),
    Lobe("ashikhmin_shirley", {"nu": 1500.0, "nv": 1500.0, "rs": 0.04}, (0.6, 0.6, 0.6)),
])
#: A rough dielectric with haze: no model of the benchmark matches it exactly.
HAZY = _rgb([
    Lobe("lambert", {}, (0.35, 0.22, 0.12)),
    Lobe("cook_torrance", {"alpha_x": 0.12, "alpha_y": 0.12, "f0": 0.9}, (0.45, 0.45, 0.45), {"distribution": "ggx"}),
    Lobe("lafortune", {"cx": -1.0, "cy": -1.0, "cz": 1.0, "n": 6.0}, (0.25, 0.25, 0.25)),
])


def _scatmech() -> CachedSource:
    table = tabulated.load(SCATMECH_PRESET)
    return CachedSource("scatmech", table.samples(), table.isotropic, table.channel_names,
                        "SCATMECH Subsurface_Particle_BRDF_Model preset, 24^3 tabulated")


def _synthetic(name: str, stack: Stack, what: str, seed: int) -> CachedSource:
    analytic = StackSource(stack, name=name)
    clean = analytic.samples()
    noisy = SampleSet(clean.wi, clean.wo, clean.values * _noise(clean.values.shape, seed), clean.weights)
    return CachedSource(name, noisy, analytic.isotropic, analytic.channel_names,
                        f"{what}, 1 % noise, (45, 45, 90) half/difference grid")


def noisy_table(stack: Stack, path: Path, seed: int) -> Path:
    """``stack`` written as a MERL table at ``path``, with the benchmark's 1 % noise."""
    values = merl.tabulate(StackSource(stack))
    values = values * _noise(values.shape, seed)  # NaN (below the horizon) stays NaN: written as invalid
    merl.save(merl.MerlSource(values), path)
    return path


def _merl_paint() -> CachedSource:
    with tempfile.TemporaryDirectory() as folder:
        table = merl.load(noisy_table(PAINT, Path(folder) / "blue-metallic-paint-like.binary", 3))
    return CachedSource("merl-paint", table.samples(), table.isotropic, table.channel_names,
                        "lambert+lafortune+ashikhmin_shirley paint, 1 % noise, MERL .binary written and read")


def _merl_lafortune() -> CachedSource:
    """The whole command's table: the lambert_lafortune preset as a MERL table, 1 % noise."""
    with tempfile.TemporaryDirectory() as folder:
        table = merl.load(noisy_table(stackfile.load(stackfile.preset_path("lambert_lafortune")),
                                      Path(folder) / "lambert-lafortune.binary", 4))
    return CachedSource("merl-lafortune", table.samples(), table.isotropic, table.channel_names,
                        "lambert_lafortune preset, 1 % noise, MERL .binary written and read")


SOURCE_BUILDERS: dict[str, Callable[[], CachedSource]] = {
    "scatmech": _scatmech,
    "synthetic-lafortune": lambda: _synthetic("synthetic-lafortune", stackfile.load(
        stackfile.preset_path("lambert_lafortune")), "lambert_lafortune preset", 1),
    "synthetic-3-lobe": lambda: _synthetic("synthetic-3-lobe", HAZY, "lambert + cook_torrance (ggx) + lafortune", 2),
    "merl-paint": _merl_paint,
    "merl-lafortune": _merl_lafortune,  # not in SOURCES: the command's table, for --per-metric
}


@dataclass(frozen=True)
class Config:
    optimizer: str
    #: "defaults" (the baseline's start, passed as a Stack) or "auto" (the model string).
    start: str
    #: A count, None (all samples) or "auto" (the default path).
    samples: int | str | None

    @property
    def label(self) -> str:
        if self.is_default:
            return "default"
        return self.optimizer + (" auto" if self.start == "auto" else "")

    @property
    def is_reference(self) -> bool:
        return self.optimizer == "baseline" and self.samples is None

    @property
    def is_default(self) -> bool:
        return self.samples == "auto"

    @property
    def is_all(self) -> bool:
        """``--samples all``: the default's settings on every sample from the start."""
        return self.optimizer == "lm" and self.start == "auto" and self.samples is None


#: The default path: fit(source, model, metric=...) and nothing else.
DEFAULT = Config("lm", "auto", "auto")
ALL_SAMPLES = Config("lm", "auto", None)


@dataclass
class Row:
    source: str
    model: str
    config: Config
    samples_used: int
    times_s: list[float] = field(default_factory=list)
    errors: dict[str, float] = field(default_factory=dict)
    iterations: int = 0
    evaluations: int = 0
    stop_reason: str = ""
    energy_rescaled: bool = False
    speedup: float = math.nan
    error_ratio: dict[str, float] = field(default_factory=dict)

    @property
    def time_s(self) -> float:
        return statistics.median(self.times_s)


def configs(optimizers: tuple[str, ...], counts: tuple[int | None, ...], quick: bool) -> list[Config]:
    """Every optimiser at every count from the defaults, LM's automatic start too, the reference
    (baseline on all samples), the default path and the default's settings on all samples (in
    quick mode too). In quick mode the baseline runs only as the reference."""
    out = [Config("baseline", "defaults", None), DEFAULT]
    if None not in counts:
        out.append(ALL_SAMPLES)
    for count in counts:
        for optimizer in optimizers:
            if optimizer == "baseline" and (quick or count is None):
                continue
            out.append(Config(optimizer, "defaults", count))
            if optimizer == "lm":
                out.append(Config("lm", "auto", count))
    return out


def _warm_up(models: tuple[str, ...], optimizers: tuple[str, ...]) -> None:
    """Compile every lobe program and import every optimiser once, outside the timings."""
    tiny = StackSource(PAINT, sampling=(8, 8, 16))
    for model in models:
        for optimizer in optimizers:
            fit(tiny, parse_model(model, 3, "linear", RGB), optimizer=optimizer, max_iterations=2)
        fit(tiny, model, max_iterations=2)


def run_source(source: CachedSource, models: tuple[str, ...], plan: list[Config], repeats: int, metric: str,
               log: Callable[[str], None]) -> list[Row]:
    total = len(source.samples())
    rows: dict[tuple[str, Config], Row] = {}
    for repeat in range(repeats):
        order = [(m, c) for m in models for c in plan]
        if repeat % 2:
            order.reverse()  # alternate, so a slow spell of the machine does not hit one end only
        for model, config in order:
            if isinstance(config.samples, int) and config.samples >= total:
                continue  # the same fit as on all samples
            start = model if config.start == "auto" else parse_model(model, source.channels, "linear",
                                                                     source.channel_names)
            began = time.perf_counter()
            result = fit(source, start, metric=metric, optimizer=config.optimizer, samples=config.samples)
            elapsed = time.perf_counter() - began
            row = rows.setdefault((model, config), Row(source.name, model, config, result.samples_used))
            row.times_s.append(elapsed)
            row.errors, row.iterations, row.evaluations = dict(result.errors), result.iterations, result.evaluations
            row.stop_reason, row.energy_rescaled = result.stop_reason, result.energy_rescaled
            log(f"  [{repeat + 1}/{repeats}] {model} {config.label} {_count(config.samples)}: {elapsed:.3f} s, "
                f"{metric} {result.errors[metric]:.6g}")
    out = list(rows.values())
    for model in models:
        reference = next(r for r in out if r.model == model and r.config.is_reference)
        for row in (r for r in out if r.model == model):
            row.speedup = reference.time_s / row.time_s
            row.error_ratio = {k: _ratio(row.errors[k], reference.errors[k]) for k in row.errors}
    return out


def _ratio(value: float, reference: float) -> float:
    if reference == 0.0:
        return 1.0 if value == 0.0 else math.inf
    return value / reference


def _ratio_text(ratio: float) -> str:
    return f"{ratio:.5f}" if ratio < 1e3 else f"{ratio:.3g}"


def _count(samples: int | str | None) -> str:
    return "all" if samples is None else samples if isinstance(samples, str) else f"{samples:,}"


def print_table(source: CachedSource, rows: list[Row], metric: str) -> None:
    print(f"\n{source.name}: {source.description}; {len(source.samples()):,} samples; fitted metric {metric}")
    header = (f"{'model':<36} {'optimizer':<16} {'samples':>9} {'time s':>8} {'speed-up':>9} "
              f"{'L2 (all)':>11} {'L2 ratio':>9} {'Ngan (all)':>11} {'Ngan ratio':>10} {'it':>4} {'evals':>6}  stop")
    print(header)
    print("-" * len(header))
    for row in rows:
        mark = "*" if row.config.is_reference else " "
        print(f"{row.model:<36} {row.config.label + mark:<16} {_count(row.config.samples):>9} {row.time_s:>8.3f} "
              f"{row.speedup:>8.1f}x {row.errors['l2']:>11.5g} {_ratio_text(row.error_ratio['l2']):>9} "
              f"{row.errors['ngan']:>11.6g} {_ratio_text(row.error_ratio['ngan']):>10} {row.iterations:>4} "
              f"{row.evaluations:>6}  {row.stop_reason}{' (energy rescaled)' if row.energy_rescaled else ''}")
    print("* the baseline (the paper's method, all samples): the reference of its model's ratios")


@dataclass
class Verdict:
    source: str
    target: str
    passed: bool
    detail: str


def _best(rows: list[Row], model: str, metric: str, tolerance: float) -> Row | None:
    """The fastest row of ``model`` other than the paper's method at no higher error."""
    fair = [r for r in rows if r.model == model and r.config.optimizer != "baseline"
            and r.error_ratio[metric] <= 1.0 + tolerance]
    return min(fair, key=lambda r: r.time_s, default=None)


def _describe(row: Row, metric: str) -> str:
    return (f"{row.config.label}, {_count(row.config.samples)} samples: {row.time_s:.3f} s, {row.speedup:.1f}x, "
            f"{metric} ratio {row.error_ratio[metric]:.5f}")


#: (model, target, test of the deciding row)
TARGETS: tuple[tuple[str, str, Callable[[Row], bool]], ...] = (
    (TWO_LOBE_MODEL, f">= {TARGET_SPEEDUP:g}x", lambda r: r.speedup >= TARGET_SPEEDUP),
    (TWO_LOBE_MODEL, f"< {TARGET_TWO_LOBE_S:g} s", lambda r: r.time_s < TARGET_TWO_LOBE_S),
    *((m, f"< {TARGET_THREE_LOBE_S:g} s", lambda r: r.time_s < TARGET_THREE_LOBE_S) for m in THREE_LOBE_MODELS),
)


def verdicts(source: str, rows: list[Row], metric: str, tolerance: float) -> list[Verdict]:
    """Each target of a model the source's rows include, decided by the fastest row (other than
    the paper's method) at no higher error."""
    out = []
    models = {r.model for r in rows}
    for model, target, test in TARGETS:
        if model not in models:
            continue
        best = _best(rows, model, metric, tolerance)
        out.append(Verdict(source, f"{model} {target} at no higher error", best is not None and test(best),
                           _describe(best, metric) if best else "no row reaches the baseline's error"))
    return out


#: The default path's targets are judged on sources at least this large: on smaller ones the
#: baseline itself takes a second or less, and the fixed costs bound every ratio.
LARGE_SOURCE = 500_000


def _find(rows: list[Row], model: str, test: Callable[[Config], bool]) -> Row | None:
    return next((r for r in rows if r.model == model and test(r.config)), None)


def default_rows(source: CachedSource, rows: list[Row], metric: str) -> list[tuple[str, Row, Row, Row]]:
    """Per model: (model, the default row, the baseline reference, the all-samples row)."""
    out = []
    for model in dict.fromkeys(r.model for r in rows):
        default, reference = _find(rows, model, lambda c: c.is_default), _find(rows, model, lambda c: c.is_reference)
        everything = _find(rows, model, lambda c: c.is_all)
        if default and reference and everything:
            out.append((model, default, reference, everything))
    return out


def print_default_table(source: CachedSource, rows: list[Row], metric: str) -> None:
    print(f"\n{source.name}: the default path (samples auto) against the baseline and against --samples all")
    header = (f"{'model':<36} {'default s':>9} {'baseline s':>10} {'speed-up':>9} {metric + ' ratio':>11} "
              f"{'all s':>8} {'vs all':>8} {'L2 vs all':>10} {metric + ' vs all':>12}")
    print(header)
    print("-" * len(header))
    for model, default, reference, everything in default_rows(source, rows, metric):
        print(f"{model:<36} {default.time_s:>9.3f} {reference.time_s:>10.3f} {default.speedup:>8.1f}x "
              f"{_ratio_text(default.error_ratio[metric]):>11} {everything.time_s:>8.3f} "
              f"{everything.time_s / default.time_s:>7.1f}x "
              f"{_ratio_text(_ratio(default.errors['l2'], everything.errors['l2'])):>10} "
              f"{_ratio_text(_ratio(default.errors[metric], everything.errors[metric])):>12}")


def default_verdicts(source: CachedSource, rows: list[Row], metric: str, tolerance: float) -> list[Verdict]:
    """The issue-15 targets of the default path, for every model, on a large source."""
    if len(source.samples()) < LARGE_SOURCE:
        return []
    out = []
    for model, default, reference, everything in default_rows(source, rows, metric):
        ratio = default.error_ratio[metric]
        out.append(Verdict(source.name, f"{model} default >= {TARGET_DEFAULT_SPEEDUP:g}x the baseline at no higher "
                                        f"error", default.speedup >= TARGET_DEFAULT_SPEEDUP and ratio <= 1 + tolerance,
                           f"{default.time_s:.3f} s, {default.speedup:.1f}x, {metric} ratio {ratio:.5f}"))
        faster = everything.time_s / default.time_s
        l2 = _ratio(default.errors["l2"], everything.errors["l2"])
        out.append(Verdict(source.name, f"{model} default >= {TARGET_DEFAULT_VS_ALL:g}x --samples all, L2 "
                                        f"<= +{TARGET_DEFAULT_L2:.1%}",
                           faster >= TARGET_DEFAULT_VS_ALL and l2 <= 1 + TARGET_DEFAULT_L2,
                           f"{default.time_s:.3f} s against {everything.time_s:.3f} s: {faster:.1f}x, "
                           f"L2 ratio {l2:.5f}"))
    return out


def cold_command(table: Path, folder: Path, repeats: int, log: Callable[[str], None]
                 ) -> dict[str, list[float]]:
    """Wall times of the whole command in a fresh interpreter, default and ``--samples all``, and
    the CPU time (user + system) each took (``<name> cpu``): on a machine other work keeps busy
    the wall time is the CPU time plus the wait for a core. One untimed run first writes the
    bytecode caches (as any installation has them), which ``PYTHONDONTWRITEBYTECODE`` in the
    environment would otherwise forbid."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    root = Path(__file__).resolve().parents[1]
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(root), env.get("PYTHONPATH")]))
    base = [sys.executable, "-m", "fitting", "fit", str(table), "--model", COMMAND_MODEL, "--metric", "l2",
            "-o", str(folder / "out.json")]
    variants = {"default": base, "--samples all": [*base, "--samples", "all"]}
    times: dict[str, list[float]] = {key: [] for name in variants for key in (name, f"{name} cpu")}
    subprocess.run(base, env=env, check=True, capture_output=True)
    for repeat in range(repeats):
        for name, argv in variants.items() if repeat % 2 == 0 else reversed(variants.items()):
            cpu = resource.getrusage(resource.RUSAGE_CHILDREN)
            began = time.perf_counter()
            subprocess.run(argv, env=env, check=True, capture_output=True)
            times[name].append(time.perf_counter() - began)
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            times[f"{name} cpu"].append(after.ru_utime + after.ru_stime - cpu.ru_utime - cpu.ru_stime)
            log(f"  command [{repeat + 1}/{repeats}] {name}: {times[name][-1]:.3f} s, "
                f"cpu {times[f'{name} cpu'][-1]:.3f} s")
    return times


def per_metric(source: CachedSource, models: tuple[str, ...], repeats: int, log: Callable[[str], None]) -> list[dict]:
    """The default against ``--samples all`` under every metric fitted (the 0.1 % rule is per
    metric: l2 weighs the specular peak and grazing angles more than ngan)."""
    out = []
    for model in models:
        for metric in METRICS:
            times: dict[str, list[float]] = {"auto": [], "all": []}
            errors: dict[str, dict[str, float]] = {}
            rescaled = {}
            for repeat in range(repeats):
                for key in ("auto", "all") if repeat % 2 == 0 else ("all", "auto"):
                    began = time.perf_counter()
                    result = fit(source, model, metric=metric, samples=None if key == "all" else "auto")
                    times[key].append(time.perf_counter() - began)
                    errors[key], rescaled[key] = dict(result.errors), result.energy_rescaled
            row = {"model": model, "metric": metric, "auto_s": statistics.median(times["auto"]),
                   "all_s": statistics.median(times["all"]),
                   "ratio": _ratio(errors["auto"][metric], errors["all"][metric]),
                   "l2_ratio": _ratio(errors["auto"]["l2"], errors["all"]["l2"]),
                   "energy_rescaled": rescaled["auto"] or rescaled["all"]}
            log(f"  {model} {metric}: default {row['auto_s']:.3f} s, all {row['all_s']:.3f} s, ratio {row['ratio']:.6f}")
            out.append(row)
    print(f"\n{source.name}: the default against --samples all under every metric fitted (median of {repeats})")
    header = f"{'model':<36} {'metric':<10} {'default s':>9} {'all s':>8} {'vs all':>8} {'ratio':>9} {'L2 ratio':>9}"
    print(header)
    print("-" * len(header))
    for row in out:
        print(f"{row['model']:<36} {row['metric']:<10} {row['auto_s']:>9.3f} {row['all_s']:>8.3f} "
              f"{row['all_s'] / row['auto_s']:>7.1f}x {_ratio_text(row['ratio']):>9} {_ratio_text(row['l2_ratio']):>9}"
              f"{'  (energy rescaled)' if row['energy_rescaled'] else ''}")
    print("ratio: the default's error under the metric fitted over --samples all's; L2 ratio: the same for L2")
    return out


MARKERS = {"lm": "o", "lm auto": "P", "lm-joint": "s", "baseline": "*", "default": "D"}
NLOPT_MARKER = "^"
SIZES = {5000: 25, 20000: 45, "auto": 60, None: 75}


def plot(results: dict[str, list[Row]], metric: str, path: Path, subtitle: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    plain = FuncFormatter(lambda v, _: f"{v:.4g}")
    one_two_five = FuncFormatter(lambda v, _: f"{v:.4g}" if f"{v:.1e}"[:3] in ("2.0", "5.0") else "")

    names = list(results)
    columns = min(2, len(names))
    lines = math.ceil(len(names) / columns)
    fig, axes = plt.subplots(lines, columns, figsize=(7.0 * columns, 5.0 * lines), squeeze=False)
    models = list(dict.fromkeys(r.model for rows in results.values() for r in rows))
    colours = {m: f"C{i}" for i, m in enumerate(models)}
    labels = list(dict.fromkeys(r.config.label for rows in results.values() for r in rows
                                if not r.config.is_reference))
    for ax, name in zip(axes.ravel(), names):
        for row in results[name]:
            marker = MARKERS.get(row.config.label, NLOPT_MARKER)
            size = SIZES.get(row.config.samples, 45) * (4 if row.config.is_reference else 1)
            ax.scatter(row.time_s, row.errors[metric], s=size, marker=marker, c=colours[row.model],
                       edgecolors="black" if row.config.is_reference else "none", linewidths=1.2, alpha=0.85,
                       zorder=3 if row.config.is_reference else 2)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.xaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        ax.xaxis.set_major_formatter(plain)
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.yaxis.set_major_formatter(plain)
        low, high = ax.get_ylim()
        ax.yaxis.set_minor_formatter(plain if high < 10.0 * low else one_two_five)
        ax.set_title(name)
        ax.set_xlabel("median wall time (s)")
        ax.set_ylabel(f"{metric} error on all samples")
        ax.grid(True, which="both", alpha=0.3)
    for ax in axes.ravel()[len(names):]:
        ax.axis("off")
    handles = [Line2D([], [], ls="", marker="o", color=colours[m], label=m) for m in models]
    handles += [Line2D([], [], ls="", marker=MARKERS.get(lbl, NLOPT_MARKER), color="grey", label=lbl)
                for lbl in labels]
    handles += [Line2D([], [], ls="", marker="*", color="grey", markeredgecolor="black", markersize=14,
                       label="baseline, all samples (reference)")]
    handles += [Line2D([], [], ls="", marker="o", color="grey", markersize=math.sqrt(s), label=f"{_count(n)} samples")
                for n, s in SIZES.items()]
    fig.suptitle(f"Fit time against error on all samples ({subtitle})")
    fig.tight_layout()
    fig.legend(handles=handles, loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8, frameon=False)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)


def _machine() -> dict:
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    load = " ".join(f"{v:.2f}" for v in os.getloadavg()) if hasattr(os, "getloadavg") else "unknown"
    return {"cores": cores, "platform": platform.platform(), "python": platform.python_version(),
            "numpy": np.__version__, "processor": platform.processor() or platform.machine(), "load": load,
            "date": time.strftime("%Y-%m-%d %H:%M")}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help="two models, subsets of 5,000 and 20,000 samples, one repeat")
    parser.add_argument("--out", type=Path, default=Path("out/fit_pareto.png"),
                        help="the plot (PNG); the table goes beside it as .json")
    parser.add_argument("--repeats", type=int, help="timed runs of every row (default 3, quick 1)")
    parser.add_argument("--metric", default="ngan", help="the metric fitted (default ngan)")
    parser.add_argument("--sources", default=",".join(SOURCES),
                        help=f"comma-separated, of {', '.join(SOURCE_BUILDERS)} (default {','.join(SOURCES)})")
    parser.add_argument("--tolerance", type=float, default=1e-3,
                        help="'no higher error': error ratio <= 1 + this, under the fitted metric (default 1e-3)")
    parser.add_argument("--command-repeats", type=int, default=5,
                        help="timed runs of the whole command, cold (default 5; 0 skips it)")
    parser.add_argument("--command-only", action="store_true", help="time the whole command only")
    parser.add_argument("--models", help=f"comma-separated lobe models (default {','.join(MODELS)}; quick: the "
                                         f"first two)")
    parser.add_argument("--default-only", action="store_true",
                        help="only the rows the issue-15 targets read: the baseline, the default and "
                             "--samples all (every model, the repeats asked for)")
    parser.add_argument("--per-metric", action="store_true",
                        help="only the default against --samples all, fitted under every metric")
    args = parser.parse_args(argv)
    names = [s.strip() for s in args.sources.split(",") if s.strip()]
    unknown = [s for s in names if s not in SOURCE_BUILDERS]
    if unknown:
        parser.error(f"unknown source(s) {', '.join(unknown)}; sources: {', '.join(SOURCES)}")
    if args.repeats is not None and args.repeats < 1:
        parser.error(f"--repeats must be at least 1, got {args.repeats}")
    repeats = args.repeats or (1 if args.quick else 3)
    models = tuple(m.strip() for m in args.models.split(",") if m.strip()) if args.models else \
        QUICK_MODELS if args.quick else MODELS
    optimizers = QUICK_OPTIMIZERS if args.quick else OPTIMIZERS
    plan = configs(optimizers, QUICK_SAMPLES if args.quick else SAMPLES, args.quick)
    if args.default_only:
        plan = [c for c in plan if c.is_reference or c.is_default or c.is_all]
    machine = _machine()

    def log(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    print(f"fit_pareto: {machine['cores']} cores, {machine['platform']}, numpy {machine['numpy']}; "
          f"median of {repeats}; metric {args.metric}; seed 0; load average {machine['load']}")
    began = time.perf_counter()
    if args.per_metric:
        rows = {name: per_metric(SOURCE_BUILDERS[name](), models, repeats, log) for name in names}
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.with_name(args.out.stem + "_per_metric.json").write_text(
            json.dumps({"machine": machine, "repeats": repeats, "rows": rows}, indent=1))
        print(f"total {time.perf_counter() - began:.0f} s")
        return 0
    results: dict[str, list[Row]] = {}
    sources: dict[str, CachedSource] = {}
    all_verdicts: list[Verdict] = []
    if not args.command_only:
        _warm_up(models, optimizers)
        log(f"warm-up {time.perf_counter() - began:.1f} s")
    for name in [] if args.command_only else names:
        prepared = time.perf_counter()
        source = sources[name] = SOURCE_BUILDERS[name]()
        log(f"{name}: {len(source.samples()):,} samples prepared in {time.perf_counter() - prepared:.1f} s")
        results[name] = run_source(source, models, plan, repeats, args.metric, log)
        print_table(source, results[name], args.metric)
        print_default_table(source, results[name], args.metric)
        all_verdicts += verdicts(name, results[name], args.metric, args.tolerance)
        all_verdicts += default_verdicts(source, results[name], args.metric, args.tolerance)

    command: dict[str, list[float]] = {}
    if args.command_repeats > 0:
        with tempfile.TemporaryDirectory() as folder:
            table = noisy_table(stackfile.load(stackfile.preset_path("lambert_lafortune")),
                                Path(folder) / "lambert-lafortune.binary", 4)
            command = cold_command(table, Path(folder), args.command_repeats, log)
        median = {k: statistics.median(v) for k, v in command.items()}
        default_s, all_s = median["default"], median["--samples all"]
        print(f"\nthe whole command, cold: python -m fitting fit TABLE.binary --model {COMMAND_MODEL} --metric l2 "
              f"-o out.json (lambert_lafortune preset, 1 % noise; median of {args.command_repeats}): default "
              f"{default_s:.3f} s (cpu {median['default cpu']:.3f} s), --samples all {all_s:.3f} s "
              f"(cpu {median['--samples all cpu']:.3f} s), {all_s / default_s:.1f}x")
        all_verdicts.append(Verdict("command", f"whole command, cold, < {TARGET_COMMAND_S:g} s",
                                    default_s < TARGET_COMMAND_S,
                                    f"{default_s:.3f} s wall, {median['default cpu']:.3f} s cpu"))

    print(f"\ntargets (no higher error: {args.metric} ratio <= {1 + args.tolerance:g}; "
          f"fastest such row other than the baseline; {machine['cores']} cores):")
    for v in all_verdicts:
        print(f"  {'PASS' if v.passed else 'MISS'}  {v.source:<20} {v.target:<62} {v.detail}")
    print(f"total {time.perf_counter() - began:.0f} s")
    if args.command_only:
        return 0

    subtitle = f"{args.metric}, {machine['cores']} cores, median of {repeats}"
    plot(results, args.metric, args.out, subtitle)
    table = args.out.with_suffix(".json")
    table.write_text(json.dumps({
        "machine": machine, "metric": args.metric, "repeats": repeats, "quick": args.quick,
        "tolerance": args.tolerance,
        "sources": {n: {"description": s.description, "samples": len(s.samples())} for n, s in sources.items()},
        "rows": [{**asdict(r), "time_s": r.time_s, "reference": r.config.is_reference}
                 for rows in results.values() for r in rows],
        "targets": [asdict(v) for v in all_verdicts],
        "command": command,
    }, indent=1, allow_nan=True))
    print(f"wrote {args.out} and {table}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
