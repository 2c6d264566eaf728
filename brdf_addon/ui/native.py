"""Properties ▸ Material ▸ BRDF Workbench ▸ Native Material: the operators that make the
material a native one, Blender's own BSDF nodes (from its stack: *Native Material*, beside the
render buttons; from its source: *Fit to Native*, beside *Fit*), and the panel that shows the
native material's error against what it approximates, what it cannot express, and the two lit
spheres with their difference in false colour.

:mod:`brdf_addon.material.native` makes the record (in the background) and keeps it on the
material; :func:`use_native` turns a record into the material's node tree
(:mod:`brdf_addon.native.material`) and its sphere images (:mod:`brdf_addon.preview.views`).
A record still current is used again at once, without a refit; Set Up Rendering brings the
exact material back, and Native Material the native one.
"""

from __future__ import annotations

import json

import bpy
from bpy.props import BoolProperty

from ...fitting import stackfile
from ..material import jobs, native, sources
from ..native import material as native_material
from ..preview import views
from .base import MaterialOperator, SubPanel, context_material
from .jobs import JobOperator, draw_running

#: Sphere images of a native material carry the difference's saturation as this property.
SCALE_KEY = "difference_scale"


def reference_of(material: bpy.types.Material, record: native.NativeRecord):
    """What the native material approximates: the stack it was made from (kept in its source
    reference), or the material's data source; None where that is gone."""
    if record.made_from == "stack":
        return stackfile.loads(json.dumps(record.stack.source["stack"]), "native material source")
    return sources.loaded_source(material)


def use_native(material: bpy.types.Material, record: native.NativeRecord) -> None:
    """The record as the material's node tree and sphere images (NativeError, the material
    unchanged, where this Blender computes its closures otherwise; no spheres where what it
    approximates no longer opens)."""
    native_material.build(material, record.stack, native.running_version())
    reference = reference_of(material, record)
    if reference is not None:
        scale = views.update_native_spheres(material, reference, record.stack)
        views.sphere_images(material)[-1][SCALE_KEY] = scale
    else:  # the data no longer open: no spheres rather than another record's
        for image in views.sphere_images(material):
            bpy.data.images.remove(image)


class _NativeOperator(MaterialOperator, JobOperator):
    """A job that makes a native record, then uses it."""

    @classmethod
    def poll(cls, context) -> bool:
        material = context_material(context)
        return material is not None and jobs.running(material) is None

    def progress_text(self, job: jobs.Job) -> str:
        return native.progress_text(job)

    def show_progress(self, context, job: jobs.Job) -> None:
        material = job.material()
        if material is not None:
            material.brdf_workbench.native_status = native.progress_text(job)
        JobOperator.show_progress(self, context, job)

    def finish_job(self, context, job: jobs.Job) -> set[str]:
        try:
            record = native.finish(job)
            use_native(job.material(), record)
        except ValueError as e:  # NativeError, FitError, SourceError, StackError; bugs propagate
            self.report({"ERROR"}, f"Native material failed: {e}")
            return {"CANCELLED"}
        self.report({"INFO"}, native.done_text(record))
        return {"FINISHED"}


class BRDFWB_OT_native_material(_NativeOperator, bpy.types.Operator):
    """Make this material Blender's own BSDF nodes for its stack: mapped where its lobes are Blender closures, else refitted in the background (Esc keeps the best so far); its stack, source and history stay"""

    bl_idname = "brdfwb.native_material"
    bl_label = "Native Material"
    again: BoolProperty(name="Make Again", description="Make it again even where the stored one is current")

    def _current(self, context) -> native.NativeRecord | None:
        material = context_material(context)
        record = native.stored(material)
        if self.again or record is None or record.made_from != "stack" or native.stale(material, record):
            return None
        return record

    def execute(self, context):
        record = self._current(context)
        return self._reuse(context, record) if record is not None else JobOperator.execute(self, context)

    def invoke(self, context, event):
        record = self._current(context)
        return self._reuse(context, record) if record is not None else JobOperator.invoke(self, context, event)

    def _reuse(self, context, record: native.NativeRecord) -> set[str]:
        use_native(context_material(context), record)
        self.report({"INFO"}, native.done_text(record))
        return {"FINISHED"}

    def start_job(self, context) -> jobs.Job | None:
        try:
            return native.stack_job(context_material(context))
        except native.NativeSetupError as e:
            self.report({"ERROR"}, f"Cannot make a native material: {e}")
            return None


class BRDFWB_OT_fit_native(_NativeOperator, bpy.types.Operator):
    """Fit the material's source directly to Blender's own BSDF nodes (the Native Model) in the background; Esc keeps the best so far; its stack and history stay"""

    bl_idname = "brdfwb.fit_native"
    bl_label = "Fit to Native"

    def start_job(self, context) -> jobs.Job | None:
        try:
            return native.source_job(context_material(context))
        except native.NativeSetupError as e:
            self.report({"ERROR"}, f"Cannot fit to native: {e}")
            return None


def _draw_report(layout, record: native.NativeRecord) -> None:
    report = record.report
    col = layout.column(align=True)
    against = "the stack" if record.made_from == "stack" else "the data"
    col.label(text=f"Error against {against}: ngan {report['errors']['ngan']:.4g}")
    col.label(text="  ".join(f"{name} {value:.3g}" for name, value in report["errors"].items() if name != "ngan"))
    best = report.get("best_stack")
    if best is not None:
        col.label(text=f"Best lobe stack ({best['model']}): ngan {best['errors']['ngan']:.4g}")
    for note in report.get("notes", []):
        col.label(text=note, icon="INFO")
    unexpressed = report.get("unexpressed", {})
    missing = [lobe for lobe in unexpressed.get("lobes", []) if lobe["counterpart"] is None]
    if missing:
        box = layout.box()
        box.label(text="No native counterpart (refitted):")
        for lobe in missing:
            box.label(text=f"{lobe['path']} {lobe['type']}: {lobe['share']:.0%} of the reflected light")
    box = layout.box()
    box.label(text="Error by region (share of the error / of the samples):")
    for region in unexpressed.get("regions", []):
        excess = region["error_share"] > 2.0 * region["weight_share"]
        box.label(text=f"{region['region']}: {region['error_share']:.0%} / {region['weight_share']:.0%}",
                  icon="ERROR" if excess else "NONE")


class BRDFWB_PT_native(SubPanel, bpy.types.Panel):
    """The native material: how it was made, its error, what it misses, the lit spheres."""

    bl_label = "Native Material"

    def draw(self, context):
        material = context.material
        props = material.brdf_workbench
        layout = self.layout
        job = jobs.running(material)
        row = layout.row(align=True)
        if job is not None and job.kind == "native material":
            draw_running(layout, job)
        else:
            row.operator("brdfwb.native_material", icon="MATERIAL")
            row.operator("brdfwb.render_setup", text="Exact", icon="SHADING_RENDERED").engine = "EEVEE"
        record = native.stored(material)
        if record is None:
            layout.label(text="None made yet: Native Material (from the stack) or Fit to Native (from the source)",
                         icon="INFO")
            return
        if props.native_status:
            layout.label(text=props.native_status)
        reason = native.stale(material, record)
        if reason:
            layout.label(text=f"Out of date: {reason}", icon="ERROR")
        layout.label(text="Native nodes in use" if native_material.is_built(material) else
                     "The material shows another tree; Native Material uses these nodes again",
                     icon="CHECKMARK" if native_material.is_built(material) else "INFO")
        _draw_report(layout, record)
        images = views.sphere_images(material)
        if images:
            row = layout.row()
            for image in images:
                col = row.column()
                col.label(text=image.name.removeprefix(f"BRDF {material.name} native ").capitalize())
                col.template_icon(icon_value=layout.icon(image), scale=5.0)
            if SCALE_KEY in images[-1]:
                layout.label(text=f"Difference: blue darker, orange brighter, full at "
                                  f"{images[-1][SCALE_KEY]:.0%} of the peak")


classes = (BRDFWB_OT_native_material, BRDFWB_OT_fit_native, BRDFWB_PT_native)
