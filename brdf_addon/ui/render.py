"""The Set Up Rendering operator: the material renders its stack in EEVEE
(:mod:`brdf_addon.eevee.material`) or as the Cycles OSL reference
(:mod:`brdf_addon.cycles.reference`); the BRDF Workbench panel's two render buttons; and the
Scene Lighting panel: what in the scene the exact material does not see
(:func:`brdf_addon.nodes.lights.unseen`), with the switch to the native material beside it."""

from __future__ import annotations

import bpy
from bpy.props import EnumProperty

from ...fitting.stack import StackError
from ..cycles import osl as cycles_osl
from ..cycles import reference as cycles_reference
from ..eevee import limits as eevee_limits
from ..eevee import material as eevee_material
from ..material import convert
from ..nodes import lights
from .base import MaterialOperator, SubPanel, context_material

#: The operator that turns the material into Blender's own BSDF nodes (``api.make_native``),
#: drawn beside the list of what the exact material does not see.
NATIVE_OPERATOR = "brdfwb.native_material"


class BRDFWB_OT_render_setup(MaterialOperator, bpy.types.Operator):
    """Make this material render its stack: EEVEE's exact point-light and prefiltered-HDRI
    network, or the Cycles OSL reference (shadow rays, importance-sampled world). Replaces the
    material's nodes; its stack, source and history stay. An EEVEE network too large for the
    GPU is refused and the material left as it was"""

    bl_idname = "brdfwb.render_setup"
    bl_label = "Set Up Rendering"
    engine: EnumProperty(name="Engine", items=[("EEVEE", "EEVEE", "Exact per-light evaluation, prefiltered HDRI"),
                                               ("CYCLES", "Cycles (OSL reference)", "Shadow rays and MIS; needs OSL")])

    @classmethod
    def poll(cls, context) -> bool:
        material = context_material(context)
        return material is not None and len(material.brdf_workbench.lobes) > 0

    def execute(self, context):
        material = context_material(context)
        try:
            stack = convert.to_stack(material.brdf_workbench)
        except StackError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        if stack.channels not in (1, 3):
            self.report({"ERROR"}, f"Renders show 1 or 3 channels as colour; this stack has {stack.channels}")
            return {"CANCELLED"}
        scene = context.scene
        if self.engine == "EEVEE":
            try:
                eevee_material.build_material(scene, stack, name=material.name)
            except eevee_limits.ShaderLimitError as e:
                self.report({"ERROR"}, str(e))
                return {"CANCELLED"}
        else:
            cycles_reference.stack_material(scene, stack, name=material.name)
            if scene.render.engine == "CYCLES":  # the reference is an OSL shader
                cycles_osl.use_cycles(scene, cpu=False)
        self.report({"INFO"}, f"{material.name} now renders its stack in {self.engine.title()}")
        return {"FINISHED"}


class BRDFWB_PT_scene_lighting(SubPanel, bpy.types.Panel):
    """What lights this material in the scene that its exact material (EEVEE network or Cycles
    reference) does not see; the native material sees all of it."""

    bl_label = "Scene Lighting"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        material = context_material(context)
        missing = lights.unseen(context.scene, material)
        seen = lights.exact_lights(context.scene)
        layout.label(text=f"Exact material: {len(seen)} light{'s' if len(seen) != 1 else ''}"
                          f"{' and the world image' if lights.world_environment(context.scene) else ''}",
                     icon="LIGHT")
        col = layout.column(align=True)
        col.label(text="Not seen by the exact material:")
        for line in missing:
            col.label(text=line, icon="DOT")
        layout.operator(NATIVE_OPERATOR, text="Use Native Material (sees all of it)", icon="NODE_MATERIAL")


classes = (BRDFWB_OT_render_setup, BRDFWB_PT_scene_lighting)
