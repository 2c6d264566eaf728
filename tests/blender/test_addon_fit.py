"""The Fit operator end to end on the installed extension: the worker thread and its progress,
cancelling (the best stack kept), failures (the material unchanged), the history and its
restore, undo, and the scripting API.

In background mode there is no event loop to drive a modal operator, so the operator's
``invoke`` runs the job synchronously. The threaded path is exercised two ways: by starting
the job the modal operator starts (``material_fit.fit_job(material).start()``), polling it as the
modal timer does and finishing it with the same ``finish_fit``; and by running the operator's
own ``start_modal`` and ``modal`` methods on a plain object (bpy cannot instantiate an
Operator) with a stand-in window manager, feeding them timer and Esc events.
"""

from __future__ import annotations

import json
import threading
import time
from types import SimpleNamespace

import bpy
import numpy as np
import pytest

from tests.blender import bpy_harness
from tests.blender.addon_helpers import addon, draw_panel, fitting, material_state, on, preset_path
from tests.helpers import upper_hemisphere


def _truth():
    return fitting("stackfile").load(preset_path())


def _fitting_material(name: str = "Fitted", **settings) -> bpy.types.Material:
    """A material whose source is the Lambert + Lafortune preset, with fit settings."""
    material = bpy.data.materials.new(name)
    material.use_fake_user = True
    with on(material):
        assert bpy.ops.brdfwb.source_load(filepath=str(preset_path())) == {"FINISHED"}
    props = material.brdf_workbench
    props.fit_model = "lambert+lafortune"
    props.fit_samples_auto = False  # a count: the tests' fits stay small
    props.fit_samples = 3000
    for key, value in settings.items():
        setattr(props, key, value)
    return material


def _far_initial_stack():
    """Lambert + Lafortune some way from the preset (a broad lobe; LM needs about 9 iterations)."""
    Lobe, Stack = fitting("stack").Lobe, fitting("stack").Stack
    return Stack.linear([Lobe.make("lambert", [0.5, 0.5, 0.5]),
                         Lobe.make("lafortune", [0.2, 0.2, 0.2], cx=-0.5, cy=-0.5, cz=0.7, n=5.0)],
                        channel_names=("red", "green", "blue"))


def _wait(job, timeout: float = 120.0) -> int:
    """Poll as the modal timer does until the job ends; how many polls found it still running."""
    running = 0
    deadline = time.monotonic() + timeout
    while not job.poll():
        assert time.monotonic() < deadline, "the fit did not end"
        running += 1
        time.sleep(0.005)
    return running


def _values(stack, n: int = 500) -> np.ndarray:
    rng = np.random.default_rng(7)
    wi, wo = upper_hemisphere(rng, n, 0.05), upper_hemisphere(rng, n, 0.05)
    return stack.eval(wi, wo)


def test_the_fit_operator_recovers_the_stack_the_source_was_made_from(wb):
    api, sync = addon("api"), addon("material.sync")
    material = _fitting_material()
    with on(material):
        assert bpy.ops.brdfwb.fit_source() == {"FINISHED"}
    props = material.brdf_workbench
    fitted = api.get_stack(material)
    assert [lobe.type for _, lobe in fitted.all_lobes()] == ["lambert", "lafortune"]
    np.testing.assert_allclose(_values(fitted), _values(_truth()), rtol=1e-5)

    assert len(props.fits) == 1 and props.active_fit == 0
    record = json.loads(props.fits[0].record_json)
    assert record["settings"]["model"] == "lambert+lafortune"
    assert record["settings"]["metric"] == "ngan"
    assert props.fits[0].error == pytest.approx(record["errors"]["ngan"], rel=1e-6, abs=1e-30)
    assert props.fit_status.startswith("Fit converged")
    assert fitted.fits == (record,)
    group = bpy.data.node_groups[sync.group_name(material)]
    assert any(n.bl_idname == "ShaderNodeGroup" and n.node_tree == group for n in material.node_tree.nodes)


def test_invoke_in_background_mode_runs_the_fit_to_its_end(wb):
    material = _fitting_material()
    with on(material):
        assert bpy.ops.brdfwb.fit_source("INVOKE_DEFAULT") == {"FINISHED"}
    assert len(material.brdf_workbench.fits) == 1


def test_the_fit_runs_in_a_worker_thread_and_reports_progress(wb):
    material_fit, jobs = addon("material.fit"), addon("material.jobs")
    material = _fitting_material(fit_from_stack=True)
    addon("api").set_stack(material, _far_initial_stack())
    job = material_fit.fit_job(material)
    work, reports = job.work, []
    job.work = lambda progress, should_stop: work(
        lambda i, cost: (reports.append((threading.get_ident(), i, cost)), progress(i, cost)), should_stop)
    job.start()
    assert jobs.running(material) is job
    polls_while_running = _wait(job)
    assert jobs.running(material) is None
    assert polls_while_running > 0, "the UI thread was blocked"
    assert reports and {ident for ident, _, _ in reports} == {job._thread.ident} != {threading.get_ident()}
    assert job.progress == reports[-1][1:]
    assert material_fit.progress_text(job) == f"Fitting: iteration {reports[-1][1]}, cost {reports[-1][2]:.6g} (Esc to stop)"
    costs = [cost for _, _, cost in reports]
    assert costs == sorted(costs, reverse=True), "LM reports the best cost so far"

    result = material_fit.finish_fit(job)
    np.testing.assert_allclose(_values(addon("api").get_stack(material)), _values(_truth()), rtol=1e-4)
    assert json.loads(material.brdf_workbench.fits[-1].record_json)["iterations"] == result.iterations


def test_cancel_at_the_first_iteration_keeps_the_best_stack_so_far(wb):
    material_fit, metrics = addon("material.fit"), fitting("fit.metrics")
    material = _fitting_material(fit_from_stack=True)
    addon("api").set_stack(material, _far_initial_stack())
    job = material_fit.fit_job(material)
    work = job.work  # Esc pressed as the first iteration is reported
    job.work = lambda progress, should_stop: work(lambda i, c: (progress(i, c), job.cancel()), should_stop)
    job.start()
    _wait(job)
    result = material_fit.finish_fit(job)

    assert (result.stop_reason, result.iterations) == ("cancelled", 1)
    props = material.brdf_workbench
    assert props.fit_status.startswith("Fit stopped, best kept")
    record = json.loads(props.fits[-1].record_json)
    assert record["stop_reason"] == "cancelled"
    kept = addon("api").get_stack(material)
    samples = addon("material.sources").loaded_source(material).samples()
    initial_error = metrics.error("ngan", samples, _far_initial_stack().eval(samples.wi, samples.wo))
    kept_error = metrics.error("ngan", samples, kept.eval(samples.wi, samples.wo))
    assert kept_error == pytest.approx(result.errors["ngan"], rel=1e-4)
    assert kept_error < initial_error


def test_the_cancel_operator_stops_a_running_fit(wb):
    material_fit = addon("material.fit")
    material = _fitting_material(fit_samples=0)
    with on(material), pytest.raises(RuntimeError, match="poll"):
        bpy.ops.brdfwb.fit_cancel()
    job = material_fit.fit_job(material).start()
    with on(material):
        assert not bpy.ops.brdfwb.fit_source.poll()  # one job per material
        assert bpy.ops.brdfwb.fit_cancel() == {"FINISHED"}
    _wait(job)
    result = material_fit.finish_fit(job)
    assert result.stop_reason == "cancelled"
    assert len(material.brdf_workbench.fits) == 1


class _WindowManager:
    """What a modal operator asks of Blender's window manager, recorded."""

    def __init__(self):
        self.timers, self.handlers, self.windows = [], [], []

    def event_timer_add(self, step, window=None):
        self.timers.append(step)
        return step

    def event_timer_remove(self, timer):
        self.timers.remove(timer)

    def modal_handler_add(self, operator):
        self.handlers.append(operator)
        return True


class _Workspace:
    def __init__(self):
        self.status = []

    def status_text_set(self, text):
        self.status.append(text)


def _driven(operator_class):
    """The operator's own methods (its class and mixins, not Blender's bases) on a plain object,
    its reports recorded."""
    ours = [cls for cls in reversed(operator_class.__mro__) if cls.__module__.startswith(bpy_harness.EXTENSION)]
    methods = {name: value for cls in ours for name, value in vars(cls).items()
               if callable(value) and not name.startswith("__")}
    reports = []
    methods["report"] = lambda self, kind, text: reports.append((set(kind), text))
    return type("Driven", (), methods)(), reports


def _context(material) -> SimpleNamespace:
    return SimpleNamespace(material=material, window=object(), window_manager=_WindowManager(),
                           workspace=_Workspace())


TIMER = SimpleNamespace(type="TIMER", value="NOTHING")


def _tick_until_done(operator, context) -> set[str]:
    """Timer events, as Blender sends them, until the operator ends; its last answer."""
    deadline = time.monotonic() + 120
    while (answer := operator.modal(context, TIMER)) == {"PASS_THROUGH"}:
        assert time.monotonic() < deadline, "the job did not end"
        time.sleep(0.01)
    return answer


@pytest.mark.parametrize("press_esc", [False, True])
def test_the_modal_operator_polls_on_its_timer_and_esc_stops_the_fit(wb, press_esc):
    jobs, ui_jobs = addon("material.jobs"), addon("ui.jobs")
    material = _fitting_material(fit_samples=0)
    operator, reports = _driven(bpy.types.BRDFWB_OT_fit_source)
    context = _context(material)
    wm, workspace = context.window_manager, context.workspace
    esc = SimpleNamespace(type="ESC", value="PRESS")
    mouse = SimpleNamespace(type="MOUSEMOVE", value="NOTHING")

    assert operator.start_modal(context) == {"RUNNING_MODAL"}
    assert wm.handlers == [operator] and wm.timers == [ui_jobs.POLL_INTERVAL_S]
    assert jobs.running(material) is operator._job
    assert operator.modal(context, mouse) == {"PASS_THROUGH"}  # Blender stays usable
    if press_esc:
        assert operator.modal(context, esc) == {"RUNNING_MODAL"}
    assert _tick_until_done(operator, context) == {"FINISHED"} and wm.timers == []
    assert workspace.status[0].startswith("Fitting") and workspace.status[-1] is None
    props = material.brdf_workbench
    record = json.loads(props.fits[-1].record_json)
    if press_esc:
        assert "Stopping the fit" in workspace.status[-2]
        assert record["stop_reason"] == "cancelled" and reports[-1][0] == {"WARNING"}
        assert props.fit_status.startswith("Fit stopped, best kept")
    else:
        assert record["stop_reason"].startswith("converged") and reports[-1][0] == {"INFO"}
    assert jobs.running(material) is None


def test_a_failing_modal_fit_reports_and_leaves_the_material_unchanged(wb):
    material = _fitting_material(fit_model="lambert+nosuchlobe")
    before = material_state(material)
    operator, reports = _driven(bpy.types.BRDFWB_OT_fit_source)
    context = _context(material)
    assert operator.start_modal(context) == {"RUNNING_MODAL"}
    assert _tick_until_done(operator, context) == {"CANCELLED"} and context.window_manager.timers == []
    assert reports[-1][0] == {"ERROR"} and "nosuchlobe" in reports[-1][1]
    assert material_state(material) == before


def test_a_failed_fit_says_why_on_the_material_and_a_fit_whose_material_went_is_dropped(wb):
    fit = addon("material.fit")
    material = _fitting_material(fit_model="lambert+nosuchlobe")
    with pytest.raises(Exception, match="nosuchlobe"):
        fit.finish_fit(fit.fit_job(material).run())
    assert material.brdf_workbench.fit_status.startswith("Fit failed: ") and "nosuchlobe" in material.brdf_workbench.fit_status

    gone = _fitting_material("Gone")
    job = fit.fit_job(gone).run()
    assert job.error is None and job.result is not None
    bpy.data.materials.remove(gone)
    with pytest.raises(addon("material.fit").FitSetupError, match="material 'Gone' is gone; the fit was dropped"):
        fit.finish_fit(job)


def test_a_modal_fit_that_blender_ends_stops_and_writes_nothing(wb):
    """Blender calls ``cancel`` when it ends a modal operator itself (a file is loaded)."""
    jobs = addon("material.jobs")
    material = _fitting_material(fit_samples=0)
    before = material_state(material)
    operator, _ = _driven(bpy.types.BRDFWB_OT_fit_source)
    context = _context(material)
    assert operator.start_modal(context) == {"RUNNING_MODAL"}
    operator.cancel(context)
    assert operator._job.cancelled and context.window_manager.timers == [] and context.workspace.status[-1] is None
    operator._job._thread.join(120)
    assert jobs.running(material) is None
    assert material_state(material) == before


def test_the_modal_simulation_writes_its_source_when_done(wb, tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    material = bpy.data.materials.new("Simulated")
    operator, reports = _driven(bpy.types.BRDFWB_OT_source_simulate)
    operator.model, operator.params, operator.resolution = "Lambertian_BRDF_Model", "", 5
    context = _context(material)
    assert operator.start_modal(context) == {"RUNNING_MODAL"}
    assert _tick_until_done(operator, context) == {"FINISHED"}, reports
    assert context.workspace.status[0].startswith("Simulating Lambertian_BRDF_Model")
    assert material.brdf_workbench.source_path.startswith(str(tmp_path))


@pytest.mark.parametrize("case, message", [
    ("no source", "no source"),
    ("unknown lobe", "nosuchlobe"),
    ("unknown optimizer", "unknown optimizer"),
    ("invalid stack", "invalid initial stack: channel_names"),
    ("channel count", "initial stack has 1 channels, the source 3"),
])
def test_a_fit_that_cannot_run_is_reported_and_leaves_the_material_unchanged(wb, case, message):
    api, stack = addon("api"), fitting("stack")
    if case == "no source":
        material = bpy.data.materials.new("No source")
    else:
        material = _fitting_material()
    api.set_stack(material, _far_initial_stack())
    props = material.brdf_workbench
    if case == "unknown lobe":
        props.fit_model = "lambert+nosuchlobe"
    elif case == "unknown optimizer":
        props.fit_optimizer = "simplex"
    elif case == "invalid stack":
        props.fit_from_stack = True
        props.channel_names = "red,green"
    elif case == "channel count":
        props.fit_from_stack = True
        api.set_stack(material, stack.Stack.linear([stack.Lobe.make("lambert", 0.5)]))
    before = material_state(material)
    with on(material), pytest.raises(RuntimeError, match=message):
        bpy.ops.brdfwb.fit_source()
    assert material_state(material) == before


def test_restore_brings_back_an_earlier_fit(wb):
    api = addon("api")
    material = _fitting_material()
    first = api.fit(material, "lambert")
    api.fit(material, "lambert+lafortune")
    props = material.brdf_workbench
    assert len(props.fits) == 2 and props.active_fit == 1
    props.active_fit = 0
    with on(material):
        assert bpy.ops.brdfwb.fit_restore() == {"FINISHED"}
    restored = api.get_stack(material)
    assert [lobe.type for _, lobe in restored.all_lobes()] == ["lambert"]
    np.testing.assert_allclose(_values(restored), _values(first.stack), rtol=1e-6)
    assert len(props.fits) == 2


def test_undo_and_redo_a_fit(wb):
    api = addon("api")
    material = _fitting_material()
    api.set_stack(material, _far_initial_stack())
    before = material_state(material)
    bpy.ops.ed.undo_push(message="before the fit")
    with on(material):  # undo=True: the undo step the UI would push
        bpy.ops.brdfwb.fit_source("EXEC_DEFAULT", True)
    fitted = material_state(bpy.data.materials["Fitted"])
    assert fitted != before
    bpy.ops.ed.undo()
    assert material_state(bpy.data.materials["Fitted"]) == before
    bpy.ops.ed.redo()
    assert material_state(bpy.data.materials["Fitted"]) == fitted


def test_the_api_fit_takes_explicit_options_and_leaves_the_settings_alone(wb):
    api = addon("api")
    material = _fitting_material()
    settings_before = {k: getattr(material.brdf_workbench, k) for k in ("fit_model", "fit_metric", "fit_samples")}
    result = api.fit(material, "lambert", metric="l2", samples=500, max_iterations=5, seed=3)
    assert result.settings["metric"] == "l2" and result.settings["samples"] == 500
    assert result.settings["seed"] == 3 and result.settings["max_iterations"] == 5
    record = json.loads(material.brdf_workbench.fits[-1].record_json)
    assert record["settings"] == result.settings
    assert {k: getattr(material.brdf_workbench, k) for k in settings_before} == settings_before


def test_the_panel_fits_automatically_by_default_and_0_means_all_samples(wb):
    material_fit = addon("material.fit")
    material = bpy.data.materials.new("Defaults")
    props = material.brdf_workbench
    assert props.fit_samples_auto and material_fit.settings(material)[1]["samples"] == "auto"
    props.fit_samples_auto = False
    props.fit_samples = 0
    assert material_fit.settings(material)[1]["samples"] is None
    props.fit_samples = 500
    assert material_fit.settings(material)[1]["samples"] == 500
    fitted = _fitting_material("Automatic", fit_samples_auto=True)
    result = addon("api").fit(fitted, "lambert")
    assert result.settings["samples"] == "auto"
    assert json.loads(fitted.brdf_workbench.fits[-1].record_json)["settings"]["samples"] == "auto"


def test_the_source_and_fit_panels_draw_what_exists_in_every_state(wb):
    for name in ("BRDFWB_PT_source", "BRDFWB_PT_fit"):
        assert getattr(bpy.types, name).bl_parent_id == "BRDFWB_PT_material"
    empty = bpy.data.materials.new("Empty")
    assert ("label", "No source: load measured data, simulate, or pick from the gallery") in \
        draw_panel("BRDFWB_PT_source", empty)
    assert ("prop", "merl_positions") in draw_panel("BRDFWB_PT_source", empty)
    assert {("prop", "fit_samples_auto"), ("prop", "fit_samples")} <= set(draw_panel("BRDFWB_PT_fit", empty))
    assert ("operator", "brdfwb.fit_source") in draw_panel("BRDFWB_PT_fit", empty)

    material = _fitting_material(fit_samples=0)
    addon("api").fit(material, "lambert", samples=500)
    source_lines = draw_panel("BRDFWB_PT_source", material)
    assert ("label", "lambert_lafortune.json") in source_lines and ("label", "StackSource") in source_lines
    assert ("prop", "merl_positions") not in source_lines  # a stack file has no entry positions
    fit_lines = draw_panel("BRDFWB_PT_fit", material)
    assert ("list", "fits") in fit_lines and ("operator", "brdfwb.fit_restore") in fit_lines
    assert any(kind == "label" and text.startswith("Stopped: ") for kind, text in fit_lines)

    job = addon("material.fit").fit_job(material).start()
    job.status = "Fitting: iteration 3, cost 0.5 (Esc to stop)"
    running = draw_panel("BRDFWB_PT_fit", material)
    assert ("operator", "brdfwb.fit_cancel") in running and ("label", job.status) in running
    assert ("operator", "brdfwb.fit_source") not in running
    job.cancel()
    job.wait()
