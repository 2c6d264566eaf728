"""Fit the material's source to a lobe stack: the job, and what its end writes to the material.

The settings (model string or the current stack as initial guess, representation, metric,
optimiser, samples: automatic, or a count with 0 for all) are read on the UI thread (:func:`settings`); :func:`fitting.fit.fit`
then runs in a :class:`~brdf_addon.material.jobs.Job`'s worker thread with its ``progress``
and ``should_stop`` hooks (:func:`fit_job`). A cancelled fit still returns its best stack.
Only a returned fit touches the material (:func:`finish_fit`): its stack replaces the lobes
(the fit history kept) and its record joins the history. A fit that fails leaves the stack
and history as they were. The operator that runs a fit modally, showing
:func:`progress_text` and :func:`done_text`, is :mod:`brdf_addon.ui.fit`'s; scripts call
:func:`brdf_addon.api.fit`.
"""

from __future__ import annotations

from typing import Any

import bpy

from ...fitting import fit as fitting_fit
from ...fitting.sources.base import Source
from ...fitting.stack import Stack, StackError
from . import convert, jobs, sources, sync


class FitSetupError(ValueError):
    """A fit that cannot start: no source, an invalid initial stack."""


def settings(material: bpy.types.Material) -> tuple[str | Stack, dict[str, Any]]:
    """The material's fit settings: the model (its stack when ``fit_from_stack``) and the
    keyword arguments of :func:`fitting.fit.fit`. StackError when the stack is invalid."""
    props = material.brdf_workbench
    model: str | Stack = convert.to_stack(props) if props.fit_from_stack else props.fit_model.strip()
    options = {"representation": props.representation, "metric": props.fit_metric,
               "optimizer": props.fit_optimizer.strip(),
               "samples": "auto" if props.fit_samples_auto else props.fit_samples or None}
    return model, options


def fit_job(material: bpy.types.Material, model: str | Stack | None = None, source: Source | None = None,
            progress: fitting_fit.Progress | None = None, **options: Any) -> jobs.Job:
    """A job fitting ``source`` (default: the material's) with ``model`` (default: the
    material's settings); ``options`` override the material's keyword arguments of
    :func:`fitting.fit.fit`; ``progress(iteration, cost)`` is also called, in the thread that
    runs the job. FitSetupError when there is nothing to fit."""
    if source is None:
        source = sources.loaded_source(material)
        if source is None:
            path = material.brdf_workbench.source_path
            raise FitSetupError(f"the source {path!r} does not open" if path
                                else "no source: load measured data or simulate one first")
    try:
        default_model, default_options = settings(material)
    except StackError as e:
        raise FitSetupError(f"invalid initial stack: {e}") from None
    model = default_model if model is None else model
    options = {**default_options, **options}

    def work(report, should_stop):
        return fitting_fit.fit(source, model, **options, progress=jobs.reporting(report, progress),
                               should_stop=should_stop)

    return jobs.Job(work, material, "fit")


def finish_fit(job: jobs.Job) -> fitting_fit.FitResult:
    """Write a returned fit to its material (stack, history record, status) and return it;
    the job's error re-raised (the material's stack and history unchanged) when it failed."""
    material = job.finished_material("fit_status", "Fit failed", FitSetupError)
    result: fitting_fit.FitResult = job.result
    sync.set_stack(material, result.stack, keep_history=True)
    props = material.brdf_workbench
    convert.add_fit_record(props, result.history_entry())
    props.active_fit = len(props.fits) - 1
    props.fit_status = done_text(result)
    return result


def progress_text(job: jobs.Job) -> str:
    return job.iteration_text("Fitting", "Stopping the fit; the best stack so far is kept…")


def done_text(result: fitting_fit.FitResult) -> str:
    stopped = "stopped, best kept" if result.stop_reason == "cancelled" else result.stop_reason
    rescaled = "; scales reduced to conserve energy" if result.energy_rescaled else ""
    return (f"Fit {stopped}: {result.metric} error {result.errors[result.metric]:.4g}, "
            f"{result.iterations} iterations, {result.wall_time_s:.2f} s{rescaled}")
