"""Long work (fits, simulations) off Blender's UI thread: the job, and one per material.

A :class:`Job` runs one function in a worker thread. The function is given plain Python
values (never Blender data) and two hooks: ``progress(*values)``, whose values cross to the
UI thread through a queue, and ``should_stop()``, which turns true once the job is
cancelled. numpy releases the GIL in its heavy loops, so Blender stays responsive. The UI
thread takes what the worker queued with :meth:`Job.poll`; :meth:`Job.run` runs the same
work to its end in the calling thread (scripts, background mode).

At most one job runs per material (:func:`running`), which is what Cancel finds. The modal
operator around a job is :class:`brdf_addon.ui.jobs.JobOperator`.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable
from typing import Any

import bpy

Work = Callable[[Callable[..., None], Callable[[], bool]], Any]

_RUNNING: dict[str, Job] = {}


class Job:
    """``work(progress, should_stop)`` run once, in a worker thread or in the caller's.

    After :meth:`poll` returns True, :attr:`result` holds what ``work`` returned, or
    :attr:`error` the exception it raised (its traceback reaches into the worker).
    """

    def __init__(self, work: Work, material: bpy.types.Material, kind: str):
        self.work = work
        #: Blender data can be replaced under a running job (undo, file load): look the
        #: material up again by name when the job ends.
        self.material_name = material.name
        self.kind = kind
        self.progress: tuple = ()
        #: The progress in words, as the operator last showed it.
        self.status = ""
        self.result: Any = None
        self.error: BaseException | None = None
        self._stop = threading.Event()
        self._events: queue.SimpleQueue = queue.SimpleQueue()
        self._thread: threading.Thread | None = None
        self._done = False

    # -- the worker side --------------------------------------------------------------------

    def _report(self, *values) -> None:
        self._events.put(("progress", values))

    def _run(self) -> None:
        try:
            outcome = ("done", self.work(self._report, self._stop.is_set))
        except BaseException as e:  # noqa: BLE001 - handed to the UI thread, which reports it
            outcome = ("error", e)
        self._events.put(outcome)

    # -- the UI side ------------------------------------------------------------------------

    @property
    def cancelled(self) -> bool:
        return self._stop.is_set()

    @property
    def done(self) -> bool:
        return self._done

    def start(self) -> Job:
        """Run in a worker thread; registered as the material's running job until it ends."""
        if self.material_name in _RUNNING:
            raise RuntimeError(f"material {self.material_name!r} already has a {self.kind} running")
        _RUNNING[self.material_name] = self
        self._thread = threading.Thread(target=self._run, name=f"brdfwb {self.kind}", daemon=True)
        self._thread.start()
        return self

    def run(self) -> Job:
        """Run to the end in the calling thread (scripts, background mode)."""
        self._run()
        self.poll()
        return self

    def cancel(self) -> None:
        """Ask the work to stop; it ends at its next ``should_stop()`` with what it has."""
        self._stop.set()

    def poll(self) -> bool:
        """Take what the worker queued; True once the work has returned or raised."""
        while not self._done:
            try:
                kind, payload = self._events.get_nowait()
            except queue.Empty:
                break
            if kind == "progress":
                self.progress = payload
            else:
                if kind == "done":
                    self.result = payload
                else:
                    self.error = payload
                self._done = True
                if _RUNNING.get(self.material_name) is self:
                    del _RUNNING[self.material_name]
        return self._done

    def wait(self, timeout: float | None = None) -> bool:
        """Block until the worker ends (or ``timeout`` passes); :meth:`poll`'s answer."""
        if self._thread is not None:
            self._thread.join(timeout)
        return self.poll()

    def material(self) -> bpy.types.Material | None:
        return bpy.data.materials.get(self.material_name)

    def finished_material(self, status: str, failed: str, gone: type[Exception]) -> bpy.types.Material:
        """The material of a job that has returned, for writing its result: where the work
        raised, its property ``status`` says ``failed: error`` and the error is re-raised;
        where the material has gone meanwhile, ``gone`` is raised. Nothing else is touched."""
        material = self.material()
        if self.error is not None:
            if material is not None:
                setattr(material.brdf_workbench, status, f"{failed}: {self.error}")
            raise self.error
        if material is None:
            raise gone(f"material {self.material_name!r} is gone; the {self.kind} was dropped")
        return material

    def iteration_text(self, doing: str, stopping: str) -> str:
        """The progress line of an iterative job whose progress is (iteration, cost)."""
        if self.cancelled:
            return stopping
        if not self.progress:
            return f"{doing}: preparing samples…"
        iteration, cost = self.progress
        return f"{doing}: iteration {iteration}, cost {cost:.6g} (Esc to stop)"


def reporting(report: Callable[..., None], progress: Callable[..., None] | None) -> Callable[..., None]:
    """A job's ``report`` hook, calling the caller's own ``progress`` too where one is given
    (both in the job's thread)."""
    if progress is None:
        return report

    def both(*values) -> None:
        report(*values)
        progress(*values)

    return both


def running(material: bpy.types.Material) -> Job | None:
    """The job running for ``material``, if any (one whose operator Blender ended, at a file
    load, leaves the registry once its worker has stopped)."""
    job = _RUNNING.get(material.name)
    return None if job is None or job.poll() else job


def cancel_all() -> None:
    """Stop every running job (the add-on is being disabled)."""
    for job in list(_RUNNING.values()):
        job.cancel()
