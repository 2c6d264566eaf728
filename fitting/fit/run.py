"""Fitting any source to a lobe stack (the paper's section 6, made fast).

The default optimiser is Levenberg-Marquardt with exact Jacobians and *variable projection*
(Golub & Pereyra 1973, with Kaufman's 1975 Jacobian): for the linear metrics the scales
enter the model linearly, so at every step they are eliminated by a non-negative linear
least-squares solve per channel (as Ngan et al. 2005 do for Linear stacks) and LM moves only
the few lobe parameters. Fixed stacks use the same machinery with one column per lobe feeding
its own channel. The log metric is not linear in the scales; there LM moves scales and
parameters together. ``baseline`` is the paper's set-up for comparison: LM with
forward-difference Jacobians, the scales solved by least squares inside every evaluation
(jointly with the parameters for the log metric), from the given or default values.

A model string starts from data-driven guesses screened on a small subset
(:mod:`fitting.fit.start`); a stack starts from its own values (a refit:
``fit(source, previous.stack)``). By default (``samples="auto"``) a source with more than
:data:`POLISH_SAMPLES` samples (a MERL table has 1.1 million) is fitted on a stratified subset
of :data:`AUTO_SAMPLES` (its LM stopped by the same predicted-decrease test as the polish,
:data:`SUBSET_PTOL`), and the result polished on a larger one of :data:`POLISH_SAMPLES`: LM
with exact derivatives, stopped once the Gauss-Newton step predicts a relative decrease below
:data:`POLISH_PTOL` (usually after one or two Jacobians), with energy conservation checked on
that set (where the subset's optimum needed it, a refit under the constraint). Smaller sources
are fitted on all their samples. Measured on MERL tables, this keeps every metric within 0.1 %
of the all-sample fit at a small fraction of its time (bench/README.md). ``samples=None`` fits
on all samples from the start, ``samples=N`` on a subset of about N without the polish. Errors
are always reported under every metric on *all* valid samples.

Every returned stack conserves energy (maximum directional albedo <= 1 per channel, as
:func:`fitting.albedo.max_albedo` measures it): if the optimum does not, the scales are solved
again under albedo <= 1 at the directions ``max_albedo`` searches (a small quadratic
programme), parameters and scales are refitted from there under nlopt's albedo constraint
(:mod:`fitting.fit.nlopt`), and the better of the two is kept, with any excess left between
those directions removed by scaling the channel down. The reported errors are those of the
returned stack.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from ..sources.base import SampleSet, Source
from ..stack import Stack
from ..stackfile import dump
from . import blas, metrics
from .energy import conserve_energy, refit_under_energy
from .lm import Cancelled, LMResult
from .model import Constraints, FitError, StackModel, model_string, parse_model
from .nlopt import algorithms, run_nlopt
from .problem import Problem, Progress
from .start import choose_start

OPTIMIZERS = ("lm", "lm-joint", "baseline")
#: Starting points tried (short LM runs on the screening subset) for a model string.
DEFAULT_STARTS = 4
#: ``samples="auto"``: sources with more than POLISH_SAMPLES samples are fitted on a subset of
#: this many, then polished on POLISH_SAMPLES of them.
AUTO_SAMPLES = 20000
#: The polish's subset: a 20,000-sample fit of a MERL table is 0.01-0.08 % above the all-sample
#: fit, 50,000 samples 0.001 % under ngan; polished on 100,000, 14 of the 16 fits measured are
#: within 0.05 % of the all-sample fit and the other two are a sharp clear coat under cosine_l2
#: (+0.5 %: its dense peak decides that metric, and no subset size settles it) and a fit whose
#: energy constraint is active (bench/README.md). Sources no larger are fitted on all samples.
POLISH_SAMPLES = 100000
#: The polish stops when the Gauss-Newton step predicts a relative decrease of the cost below
#: this (the cost is the metric itself for l2, cosine_l2 and log, its square for ngan).
POLISH_PTOL = 1e-4
#: The fit on the automatic subset stops when the Gauss-Newton step predicts a relative decrease
#: of its cost below this: the polish takes over from there.
SUBSET_PTOL = 1e-4
#: Iterations the polish may take at most.
POLISH_ITERATIONS = 20


@dataclass
class FitResult:
    """What a fit returns (in the manner of scipy.optimize.least_squares)."""

    stack: Stack
    #: Error of ``stack`` under every metric on all valid samples of the source.
    errors: dict[str, float]
    metric: str
    optimizer: str
    iterations: int
    evaluations: int
    wall_time_s: float
    stop_reason: str
    message: str
    samples_used: int
    samples_total: int
    energy_rescaled: bool
    settings: dict = field(default_factory=dict)
    #: Every metric of f = 0 on all valid samples: the data's own size, which ``errors`` are
    #: read against (:attr:`relative_errors`).
    data_errors: dict[str, float] = field(default_factory=dict)
    #: The polish after a fit on the automatic subset (``samples="auto"``): samples,
    #: iterations, evaluations, stop_reason, message and the relative decrease it gave (of the
    #: cost on its samples; of the fitted metric on all samples where it refitted under an
    #: active energy constraint); None when there was none.
    polish: dict | None = None

    @property
    def relative_errors(self) -> dict[str, float]:
        """``errors`` over the data's own (``data_errors``): 0.03 is 3 % of the data missed."""
        return metrics.relative(self.errors, self.data_errors)

    @property
    def success(self) -> bool:
        return self.stop_reason.startswith("converged") or self.stop_reason == "max_iterations"

    def history_entry(self) -> dict:
        """The record a stack file keeps of this fit (the paper stores every fit)."""
        return {
            "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "settings": dict(self.settings),
            "errors": dict(self.errors),
            "data_errors": dict(self.data_errors),
            "time_s": self.wall_time_s,
            "iterations": self.iterations,
            "evaluations": self.evaluations,
            "stop_reason": self.stop_reason,
            "samples_used": self.samples_used,
            "samples_total": self.samples_total,
            "polish": self.polish,
            "energy_rescaled": self.energy_rescaled,
            "stack": {k: v for k, v in dump(self.stack).items() if k not in ("fits", "source")},
        }

    def report(self) -> dict:
        return {"errors": dict(self.errors), "data_errors": dict(self.data_errors),
                "relative_errors": self.relative_errors, "time_s": self.wall_time_s, "iterations": self.iterations,
                "evaluations": self.evaluations, "stop_reason": self.stop_reason, "message": self.message,
                "samples_used": self.samples_used, "samples_total": self.samples_total, "polish": self.polish,
                "metric": self.metric, "optimizer": self.optimizer, "energy_rescaled": self.energy_rescaled,
                "settings": dict(self.settings), "source": self.stack.source}


def append_history(stack: Stack, result: FitResult) -> Stack:
    """``stack`` with ``result`` appended to its fits (a stack file holds every fit made)."""
    return replace(stack, fits=tuple(stack.fits) + (result.history_entry(),))


# -- the fit ----------------------------------------------------------------------------------


def _optimizer_names() -> str:
    return f"{', '.join(OPTIMIZERS)}, nlopt:NAME (e.g. nlopt:LN_BOBYQA)"


def fit(
    source: Source,
    model: str | Stack,
    representation: str = "linear",
    metric: str = "ngan",
    optimizer: str = "lm",
    samples: int | str | None = "auto",
    seed: int = 0,
    max_iterations: int = 100,
    starts: int | None = None,
    progress: Progress | None = None,
    should_stop: Callable[[], bool] | None = None,
    constraints: Constraints | None = None,
) -> FitResult:
    """Fit ``source`` with the structure (and, for a Stack, the starting values) of ``model``.

    ``samples``: "auto" (the default: for sources larger than :data:`POLISH_SAMPLES`, a subset of
    :data:`AUTO_SAMPLES`, then a polish on POLISH_SAMPLES; all samples for smaller ones), None
    (all samples from the start) or N (a stratified subset of about N, no polish); errors are
    always on all samples. ``starts``: how many screened starting points are polished before
    the fit (default 4 for a model string; a Stack is its own start, unless ``starts`` is given).
    ``progress(iteration, cost)`` is called after every iteration; ``should_stop()``
    returning True ends the fit with the best stack so far (stop reason ``cancelled``).
    ``constraints``: parameters tied or held and scales held, by lobe path of the template
    (:class:`~fitting.fit.model.Constraints`; native materials, :mod:`fitting.fit.native`).
    """
    start_time = time.perf_counter()
    if metric not in metrics.METRICS:
        raise FitError(f"unknown metric {metric!r}; metrics: {', '.join(metrics.METRICS)}")
    if optimizer not in OPTIMIZERS and not optimizer.startswith("nlopt:"):
        raise FitError(f"unknown optimizer {optimizer!r}; optimizers: {_optimizer_names()}")
    if optimizer.startswith("nlopt:"):
        name = optimizer.split(":", 1)[1]
        if name.strip().upper() not in algorithms():
            raise FitError(f"unknown nlopt algorithm {name!r}; valid: {', '.join(algorithms())}")
    if isinstance(max_iterations, bool) or not isinstance(max_iterations, int) or max_iterations < 0:
        raise FitError(f"max_iterations must be an integer >= 0, got {max_iterations!r}")
    if samples is not None and samples != "auto" and (isinstance(samples, bool) or not isinstance(samples, int)
                                                       or samples < 1):
        raise FitError(f"samples must be 'auto', a positive integer or None (all), got {samples!r}")
    if isinstance(model, Stack):
        template, user_start = model, True
        if template.channels != source.channels:
            raise FitError(f"initial stack has {template.channels} channels, the source {source.channels}")
    else:
        template = parse_model(model, source.channels, representation, source.channel_names)
        user_start = False
    if not any(True for _ in template.all_lobes()):
        raise FitError("the model has no lobes to fit")
    everything = source.samples(None, seed)
    if len(everything) == 0:
        raise FitError(f"source {source.name!r} has no valid samples to fit")
    polish = samples == "auto" and len(everything) > POLISH_SAMPLES
    count = (AUTO_SAMPLES if polish else None) if samples == "auto" else samples
    whole = not (count and count < len(everything))
    # The report's terms are made on the other core while the fit works (metrics.prepare), and
    # with them what its lobes take of the directions alone, unless the fit itself works on the
    # same directions (then its Problem stores them).
    report_terms = None
    if len(everything) >= metrics.PARALLEL_MIN_SAMPLES:
        own = metrics.reads_pairs(everything, template.mirror_symmetric) or not whole  # not the fit's
        report_terms = metrics.prepare(everything, template.mirror_symmetric,
                                       [lobe for _, lobe in template.all_lobes()] if own else ())
    subset = everything if whole else source.samples(count, seed)
    stack_model = StackModel(template, isotropic=source.isotropic, constraints=constraints)
    problem = Problem(stack_model, subset, metric)
    if len(problem) == 0:
        raise FitError(f"no sample of source {source.name!r} counts under the {metric} metric "
                       f"(ngan ignores theta above 80 degrees); try --metric l2")
    if len(problem) * problem.model.channels < problem.n_unknowns:
        raise FitError(f"source {source.name!r} has {len(problem)} usable sample(s) x {source.channels} "
                       f"channel(s), fewer than the {problem.n_unknowns} unknowns of "
                       f"{model_string(template)!r}: use a simpler model or more data")
    # The baseline is the paper's method: LM from the given (or default) values, no screening.
    automatic = not user_start and optimizer != "baseline"
    n_starts = starts if starts is not None else (DEFAULT_STARTS if automatic else 1)
    settings = {"model": model if isinstance(model, str) else model_string(template),
                "initial": "stack" if user_start else ("automatic" if automatic else "defaults"),
                "representation": template.representation, "metric": metric, "optimizer": optimizer,
                "samples": "all" if samples is None else samples, "samples_used": len(subset),
                "polish": {"samples": POLISH_SAMPLES, "ptol": POLISH_PTOL,
                           "max_iterations": POLISH_ITERATIONS} if polish else None,
                "seed": seed, "max_iterations": max_iterations, "starts": n_starts,
                **({"constraints": constraints.describe()} if constraints is not None else {})}

    def check() -> None:
        if should_stop is not None and should_stop():
            raise Cancelled

    def report(iteration: int, cost: float) -> None:
        if progress is not None:
            progress(iteration, cost)
        check()

    lo, hi = stack_model.bounds()
    x0 = np.clip(stack_model.encode(template), lo, hi)
    scales0 = stack_model.scales_matrix(template) if not automatic else None
    notes = []
    start = None
    if n_starts > 1 or automatic:
        with blas.one_thread():  # the start works on a few thousand samples
            start = choose_start(problem, x0, n_starts, check, seed)
        x0, notes = start.x, [f"start: {start.note}"]
        scales0 = start.scales
    if start is not None and start.cancelled:
        values, _ = stack_model.columns(x0, problem.dirs, False)
        s = problem.start_scales(values)
        x, scales, lm = x0, s, LMResult(x0, problem.metric_cost(values, s), 0, 0, 0, "cancelled",
                                        "cancelled while choosing a start; best start kept", 0.0)
    elif optimizer.startswith("nlopt:"):
        x, scales, lm = run_nlopt(problem, optimizer.split(":", 1)[1], template, max_iterations, report,
                                  x0=x0, scales0=scales0)
    else:
        joint = optimizer == "lm-joint" or (optimizer == "baseline" and not problem.linear)
        # Before a polish the subset's optimum need not be reached closely: the polish moves on
        # from wherever it is, on samples that decide the result better (bench/README.md).
        with blas.for_samples(len(problem)):
            x, scales, lm = problem.local_fit(x0, max_iterations, report, joint=joint, scales0=scales0,
                                              finite_differences=optimizer == "baseline",
                                              ptol=SUBSET_PTOL if polish else 0.0)

    if lm.status == "failed" and not np.isfinite(lm.cost):
        raise FitError(f"fit of {source.name!r} failed: {lm.message}")
    polished = None
    status = lm.status
    stack, energy_note, rescaled = conserve_energy(problem, x, scales, refit=status != "cancelled", check=check)
    if polish and lm.status != "cancelled":
        larger = source.samples(POLISH_SAMPLES, seed)
        with blas.for_samples(len(larger)):
            stack, energy_note, rescaled, polished = _polish(Problem(stack_model, larger, metric), everything,
                                                             stack, energy_note, rescaled, x, scales,
                                                             optimizer == "lm-joint", report, check)
        polished["samples"] = len(larger)
        notes.append(f"polished on {len(larger)} samples: {polished['message']}")
        status = "cancelled" if polished["stop_reason"] == "cancelled" else status
    stack = replace(stack, source=source.reference())
    if report_terms is not None:
        report_terms.join()
    errors = metrics.all_errors_of(everything, stack.eval, symmetric=stack.mirror_symmetric)
    message = "; ".join([lm.message, *notes, *([energy_note] if energy_note else [])])
    iterations = lm.iterations + (polished["iterations"] if polished else 0)
    evaluations = lm.evaluations + (polished["evaluations"] if polished else 0)
    return FitResult(stack, errors, metric, optimizer, iterations, evaluations,
                     time.perf_counter() - start_time, status, message, len(subset), len(everything),
                     rescaled, settings, metrics.data_errors(everything), polished)


def _polish(problem: Problem, everything: SampleSet, stack: Stack, energy_note: str, rescaled: bool,
            x: np.ndarray, scales: np.ndarray, joint: bool, report: Progress, check: Callable[[], None]
            ) -> tuple[Stack, str, bool, dict]:
    """The subset's fit (``stack``, made energy conserving as ``energy_note`` says and
    ``rescaled`` whether that changed it, from the optimum ``x``, ``scales``) polished on the
    problem's larger sample set; returns (stack, its energy note, whether energy conservation
    changed it, what the polish did).

    Where the subset's optimum conserves energy, LM from it (exact derivatives, variable
    projection for the linear metrics unless ``joint``) until the Gauss-Newton step predicts a
    relative decrease below POLISH_PTOL, the result made energy conserving on these samples,
    kept if it lowers the cost on them. Where the constraint is active, the subset's repaired
    stack refitted under it (:func:`~fitting.fit.energy.refit_under_energy`), kept if it lowers
    the fitted metric on ``everything``: with the constraint active, the repair moves the
    result more than the samples do, and a few grazing samples can decide l2 (measured in
    bench/README.md), so the larger subset alone is no judge."""
    if rescaled:
        refit = refit_under_energy(problem, stack, check)
        record = {"iterations": 0, "evaluations": 0, "stop_reason": "energy_refit", "cost_decrease": 0.0,
                  "message": "kept the subset's energy-conserving fit: a refit under the constraint did not "
                             "lower the error on all samples"}
        if refit is None:
            return stack, energy_note, rescaled, record
        before, after = (metrics.error(problem.metric, everything, s.eval(everything.directions))
                         for s in (stack, refit[0]))
        if not after < before:
            return stack, energy_note, rescaled, record
        return refit[0], f"{energy_note}; polished: {refit[1]}", True, {
            **record, "message": "refitted under the active energy constraint",
            "cost_decrease": (before - after) / before}
    xp, sp, lm = problem.local_fit(x, POLISH_ITERATIONS, report, joint=joint or not problem.linear,
                                   scales0=scales, ptol=POLISH_PTOL)
    record = {"iterations": lm.iterations, "evaluations": lm.evaluations,
              "stop_reason": lm.status, "message": f"{lm.message} after {lm.evaluations} evaluation(s)",
              "cost_decrease": 0.0}
    # The subset's stack is (x, scales) as it was, so its cost here is where LM started.
    before = lm.initial_cost
    if lm.status == "failed" or not lm.cost < before:
        return stack, energy_note, rescaled, record
    polished, note, changed = conserve_energy(problem, xp, sp, refit=lm.status != "cancelled", check=check)
    after = problem.stack_cost(polished) if changed else lm.cost
    if not after < before:
        return stack, energy_note, rescaled, {**record, "message": record["message"] + "; kept the subset's fit, which "
                                                                            "conserves energy at a lower cost"}
    return polished, note, changed, {**record, "cost_decrease": (before - after) / before}
