"""A material's native material: Blender's own BSDF nodes for its stack or for its data, the job
that makes it, and the record the material keeps of it.

Two ways in, both for the running Blender (``bpy.app.version``): from the material's stack
(:func:`stack_job`, :func:`fitting.fit.make_native.make_native`: mapped where its lobes are
Blender closures, else refitted onto native models on the stack's own samples) and from its
source (:func:`source_job`, :func:`fitting.fit.native.fit_native` with the material's native
model and fit settings, reported beside the best of the material's lobe stacks, its current
one and those of its fit history, on the same samples). The work runs in a
:class:`~brdf_addon.material.jobs.Job` on plain values; only a finished job writes to the
material (:func:`finish`): ``native_json`` holds the :class:`NativeRecord`, and the stack, its
source and its fit history stay as they are, so the exact view is one click away (Set Up
Rendering) and the native one too (the record rebuilds its nodes without a refit). The node
tree is :mod:`brdf_addon.native.material`'s.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from typing import Any

import bpy

from ...fitting import stackfile
from ...fitting.fit import Progress, metrics
from ...fitting.fit.make_native import make_native, unexpressed
from ...fitting.fit.native import fit_native, is_native_model, node_settings, release, version_text
from ...fitting.sources.base import Source
from ...fitting.stack import Stack, StackError
from . import convert, jobs, sources
from .fit import settings


class NativeSetupError(ValueError):
    """A native material that cannot be made: no source, an invalid stack."""


@dataclass(frozen=True)
class NativeRecord:
    """A native material as the material keeps it: its stack (with its source and history),
    what it was made from (``stack`` or ``source``) and a key of that (the stack's values or
    the source's reference, to tell when it changed), the release it follows, and the report
    (errors on every metric, how it was made, what it does not express)."""

    stack: Stack
    made_from: str
    key: str
    blender: tuple[int, int]
    report: dict

    def to_json(self) -> str:
        return json.dumps({"stack": stackfile.dump(self.stack), "made_from": self.made_from, "key": self.key,
                           "blender": list(self.blender), "report": self.report})

    @classmethod
    def from_json(cls, text: str) -> NativeRecord:
        doc = json.loads(text)
        return cls(stackfile.loads(json.dumps(doc["stack"]), "native material"), doc["made_from"], doc["key"],
                   tuple(doc["blender"]), doc["report"])


def running_version() -> tuple[int, int]:
    return release(bpy.app.version)


def stack_key(stack: Stack) -> str:
    return json.dumps(stackfile.dump(replace(stack, fits=(), source=None)), sort_keys=True)


def source_key(source: Source) -> str:
    return json.dumps(source.reference(), sort_keys=True)


def stored(material: bpy.types.Material) -> NativeRecord | None:
    """The material's native record, or None (none made, or unreadable)."""
    text = material.brdf_workbench.native_json
    if not text:
        return None
    try:
        return NativeRecord.from_json(text)
    except (KeyError, TypeError, ValueError):
        return None


def stale(material: bpy.types.Material, record: NativeRecord) -> str:
    """Why the record no longer stands for the material ('' while it does): the stack or the
    source changed since, or this Blender computes its closures otherwise."""
    try:
        node_settings(record.stack, running_version())
    except ValueError as e:
        return str(e)
    if record.made_from == "stack":
        try:
            current = convert.to_stack(material.brdf_workbench)
        except StackError:
            return "the stack is invalid"
        return "" if stack_key(current) == record.key else "the stack changed since it was made"
    source = sources.loaded_source(material)
    return "" if source is not None and source_key(source) == record.key else "the source changed since it was made"


def stack_job(material: bpy.types.Material, models: list[str] | None = None,
              progress: Progress | None = None) -> jobs.Job:
    """A job making the material's stack native (``models``: refit onto these native models
    only; ``progress(iteration, cost)`` also called); NativeSetupError when the stack is invalid."""
    try:
        stack = convert.to_stack(material.brdf_workbench)
    except StackError as e:
        raise NativeSetupError(f"invalid stack: {e}") from None
    if not any(True for _ in stack.all_lobes()):
        raise NativeSetupError("the stack has no lobes")
    version, samples = running_version(), material.brdf_workbench.fit_samples or None

    def work(report, should_stop):
        conversion = make_native(stack, version, models, samples=samples, progress=jobs.reporting(report, progress),
                                 should_stop=should_stop)
        return NativeRecord(conversion.native, "stack", stack_key(stack), version, conversion.report())

    return jobs.Job(work, material, "native material")


def source_job(material: bpy.types.Material, model: str | None = None, source: Source | None = None,
               progress: Progress | None = None, **options: Any) -> jobs.Job:
    """A job fitting the material's source (or ``source``) directly to the native ``model``
    (default: the material's native model) with the material's fit settings (``options``
    override them); NativeSetupError when there is no source."""
    source = source or sources.loaded_source(material)
    if source is None:
        raise NativeSetupError("no source: load measured data or simulate one first")
    try:
        _, defaults = settings(material)
    except StackError as e:
        raise NativeSetupError(f"invalid stack: {e}") from None
    options = {**defaults, **options}
    options.pop("representation", None)
    model = (model or material.brdf_workbench.native_model).strip()
    version = running_version()
    compared = _lobe_stacks(material, source.channels)

    def work(report, should_stop):
        result = fit_native(source, model, version, **options, progress=jobs.reporting(report, progress),
                            should_stop=should_stop)
        everything = source.samples(None, options.get("seed", 0))
        rows = [{"model": label, "errors": metrics.all_errors_of(everything, stack.eval)} for label, stack in compared]
        best = min(rows, key=lambda row: row["errors"][result.metric], default=None)
        doc = {**result.report(), "method": "fitted", "model": model, "blender": version_text(version), "compare": rows,
               "best_stack": best, "unexpressed": unexpressed(everything, result.stack)}
        return NativeRecord(result.stack, "source", source_key(source), version, doc)

    return jobs.Job(work, material, "native material")


def _lobe_stacks(material: bpy.types.Material, channels: int) -> list[tuple[str, Stack]]:
    """The material's lobe stacks of ``channels`` channels: its current stack and every stack
    of its fit history, each once, labelled."""
    props = material.brdf_workbench
    found: dict[str, tuple[str, Stack]] = {}
    try:
        current = convert.to_stack(props)
        found[stack_key(current)] = ("current stack", current)
    except StackError:
        pass
    for item in props.fits:
        try:
            record = json.loads(item.record_json)
            stack = stackfile.loads(json.dumps(record["stack"]), "fit history")
        except (KeyError, TypeError, ValueError):
            continue
        found.setdefault(stack_key(stack), (item.label or "fit", stack))
    return [(label, stack) for label, stack in found.values() if stack.channels == channels]


def finish(job: jobs.Job) -> NativeRecord:
    """Write a finished job's record to its material and return it; the job's error re-raised
    (the record and everything else unchanged) when it failed."""
    material = job.finished_material("native_status", "Native material failed", NativeSetupError)
    record: NativeRecord = job.result
    props = material.brdf_workbench
    props.native_json = record.to_json()
    props.native_status = done_text(record)
    return record


def progress_text(job: jobs.Job) -> str:
    return job.iteration_text("Native material", "Stopping; the best native material so far is kept…")


def done_text(record: NativeRecord) -> str:
    report = record.report
    how = report["method"]
    onto = f" onto {report['model']}" if is_native_model(report["model"]) else " from the mapping"
    onto = "" if how in ("native", "mapped") else onto
    return f"Native material ({how}{onto}, Blender {version_text(record.blender)}): ngan {report['errors']['ngan']:.4g}"
