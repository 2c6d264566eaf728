"""Native materials in Blender (issue 14, "From any stack or source to a native material"): the
Native Material and Fit to Native operators and the scripting API, the node tree of Blender's
own BSDF nodes they build, its render in Cycles against the native stack's numpy prediction
(every pixel one direction pair, the closure harness's scene), and the same .blend rendered by
a Blender that never had the extension installed.

Runtime, 2 loaded cores, bpy 5.0.1: about 40 s after the extension is installed.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import bpy
import numpy as np
import pytest

from tests.blender import bpy_harness
from tests.blender.addon_helpers import addon, draw_panel, fitting, material_state, on, preset_path
from tests.helpers import upper_hemisphere


def _version():
    return fitting("fit.native").release(bpy.app.version)


def _has_principled() -> bool:
    return fitting("lobes.native").available("blender_principled", bpy.app.version)


def _lambert_ggx():
    Lobe, Stack = fitting("stack").Lobe, fitting("stack").Stack
    return Stack.linear([Lobe.make("lambert", [0.2, 0.3, 0.4]),
                         Lobe.make("cook_torrance", [0.5, 0.5, 0.5], alpha_x=0.2, alpha_y=0.2, f0=1.0)])


def _tree(material) -> list[tuple[str, str]]:
    return sorted((node.bl_idname, node.name) for node in material.node_tree.nodes)


def test_native_material_builds_blender_nodes_and_keeps_the_stack(wb):
    api = addon("api")
    material = bpy.data.materials.new("Paint")
    api.set_stack(material, _lambert_ggx())
    props = material.brdf_workbench
    stack_before = json.dumps(fitting("stackfile").dump(api.get_stack(material)))
    with on(material):
        assert bpy.ops.brdfwb.native_material() == {"FINISHED"}
    kinds = [node.bl_idname for node in material.node_tree.nodes]
    assert sorted(kinds) == ["ShaderNodeAddShader", "ShaderNodeBsdfAnisotropic", "ShaderNodeBsdfDiffuse",
                             "ShaderNodeOutputMaterial"]
    assert material.node_tree.animation_data is None or not material.node_tree.animation_data.drivers
    glossy = next(n for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeBsdfAnisotropic")
    # The mapped colour, refitted for Cycles' masking: within a few per mille.
    assert glossy.distribution == "GGX" and tuple(glossy.inputs["Color"].default_value)[:3] == pytest.approx(
        (0.5, 0.5, 0.5), rel=1e-2)
    assert addon("native.material").is_built(material)
    # The stack, its history and source stay; the record says how the native one was made.
    assert json.dumps(fitting("stackfile").dump(api.get_stack(material))) == stack_before
    record = addon("material.native").stored(material)
    assert record.made_from == "stack" and record.report["method"] == "refitted"
    assert record.report["model"] == "mapped, refitted" and record.report["notes"]
    assert props.native_status.startswith("Native material (refitted")
    assert [image.name for image in addon("preview.views").sphere_images(material)] == [
        "BRDF Paint native reference", "BRDF Paint native native", "BRDF Paint native difference"]

    # The exact view and back: the record is used again, no refit.
    with on(material):
        assert bpy.ops.brdfwb.render_setup(engine="EEVEE") == {"FINISHED"}
    assert not addon("native.material").is_built(material)
    json_before = props.native_json
    with on(material):
        assert bpy.ops.brdfwb.native_material() == {"FINISHED"}
    assert props.native_json == json_before and addon("native.material").is_built(material)
    # A changed stack makes it out of date; the operator makes it again.
    props.lobes[0].scale_color = (0.6, 0.6, 0.6)
    assert addon("material.native").stale(material, record) == "the stack changed since it was made"
    with on(material):
        assert bpy.ops.brdfwb.native_material() == {"FINISHED"}
    assert props.native_json != json_before


def test_fit_to_native_fits_the_source_and_reports_the_best_lobe_stack(wb):
    api = addon("api")
    material = bpy.data.materials.new("Measured")
    api.load_source(material, str(preset_path()))
    props = material.brdf_workbench
    props.fit_samples = 3000
    api.fit(material, "lambert+lafortune")
    props.native_model = "diffuse+glossy:ggx"
    with on(material):
        assert bpy.ops.brdfwb.fit_native() == {"FINISHED"}
    record = addon("material.native").stored(material)
    report = record.report
    assert record.made_from == "source" and report["method"] == "fitted" and report["model"] == "diffuse+glossy:ggx"
    # The current stack (float32 on the material) and the fit's record (float64) both compete.
    assert [row["model"] for row in report["compare"]] == ["current stack", props.fits[0].label]
    assert report["best_stack"]["model"] == props.fits[0].label and report["best_stack"]["errors"]["ngan"] < 1e-9
    assert report["errors"]["ngan"] > report["best_stack"]["errors"]["ngan"]
    assert [lobe.type for _, lobe in api.get_stack(material).all_lobes()] == ["lambert", "lafortune"]
    assert len(props.fits) == 1  # the lobe-stack history is the stack's own
    assert {node.bl_idname for node in material.node_tree.nodes} >= {"ShaderNodeBsdfDiffuse",
                                                                      "ShaderNodeBsdfAnisotropic"}


def _unchanged(material) -> tuple[str, list]:
    return material_state(material), _tree(material)


@pytest.mark.parametrize(("case", "message"), [
    ("no source", "no source"),
    ("bad model", "not linear in its colour"),
    ("unknown node", "not a Blender node"),
    ("two channels", "1 or 3 channels"),
])
def test_a_native_material_that_cannot_be_made_leaves_the_material_unchanged(wb, case, message):
    api, stack = addon("api"), fitting("stack")
    material = bpy.data.materials.new("Unchanged")
    api.set_stack(material, _lambert_ggx())
    with on(material):
        assert bpy.ops.brdfwb.render_setup(engine="EEVEE") == {"FINISHED"}
    if case in ("bad model", "unknown node"):
        api.load_source(material, str(preset_path()))
        material.brdf_workbench.native_model = "diffuse+glossy:multi_ggx" if case == "bad model" else "wood"
    if case == "two channels":
        api.set_stack(material, stack.Stack.linear([stack.Lobe.make("lambert", [0.5, 0.5])]))
    before = _unchanged(material)
    operator = bpy.ops.brdfwb.native_material if case == "two channels" else bpy.ops.brdfwb.fit_native
    with on(material), pytest.raises(RuntimeError, match=message):
        operator()
    assert _unchanged(material) == before


def test_the_api_makes_native_materials_for_the_running_release(wb):
    api = addon("api")
    material = bpy.data.materials.new("Scripted")
    Lobe, Stack = fitting("stack").Lobe, fitting("stack").Stack
    api.set_stack(material, Stack.linear([Lobe.make("lambert", [0.2, 0.4, 0.6])]))
    record = api.make_native(material)
    assert record.report["method"] == "mapped" and record.report["errors"]["ngan"] == 0.0
    forms = fitting("lobes.native.versions")
    assert record.stack.lobes[0].options == forms.options_for("blender_diffuse", bpy.app.version)
    assert record.blender == _version()
    calls = []
    source = fitting("sources.stack_source").StackSource(api.get_stack(material))
    record = api.fit_native(material, "diffuse+glossy:ggx", source=source, progress=lambda i, c: calls.append(i),
                            samples=2000)
    assert record.report["errors"]["ngan"] < 1e-10 and calls  # the glossy lobe's scale solved to 0


# -- the native tree renders what the native stack computes -------------------------------------


def _native_stacks():
    """Isotropic native stacks of the running release: a Linear mix and, where written, a
    Principled BSDF with every layer it fits."""
    Lobe, Stack = fitting("stack").Lobe, fitting("stack").Stack
    forms = fitting("lobes.native.versions")
    diffuse, glossy = (forms.options_for(lobe, bpy.app.version) for lobe in ("blender_diffuse", "blender_glossy"))
    mix = Stack.linear([Lobe.make("blender_diffuse", [0.2, 0.3, 0.4], diffuse, base_color=1.0, roughness=0.0),
                        Lobe.make("blender_glossy", [0.6, 0.5, 0.4], {"distribution": "ggx", **glossy},
                                  base_color=1.0, roughness=0.35),
                        Lobe.make("blender_sheen", [0.3, 0.3, 0.5], base_color=1.0, roughness=0.4)])
    stacks = {"mix": mix}
    if _has_principled():
        nm = fitting("fit.native").native_model("principled+coat", 3, bpy.app.version, isotropic=True)
        colours = ((0.8, 0.3), (0.5, 0.6), (0.2, 0.9))
        stacks["principled"] = Stack.fixed([[nm.template.lobes[c][0].with_params(
            base_color=b, coat_tint=t, metallic=0.3, roughness=0.4, ior_level=0.6, coat_weight=0.5,
            coat_roughness=0.2, diffuse_roughness=0.5)] for c, (b, t) in enumerate(colours)])
    return stacks


def test_the_native_tree_renders_what_its_stack_computes(wb, tmp_path):
    """Cycles renders the built tree, one (wi, wo) pair per pixel; f per pixel against the
    native stack in numpy: within 1 % wherever f is above 1e-3 /sr (the lobes are rough, the
    pairs away from grazing, so Cycles' float32 resolves them: docs/native.md)."""
    bpy_harness.reset_blender()
    harness = addon("lab.native_closures")
    stacks = _native_stacks()
    rng = np.random.default_rng(14)
    n = 3000
    wi, wo = upper_hemisphere(rng, n, 0.15), upper_hemisphere(rng, n, 0.15)
    gamma = np.arccos(np.clip(np.sum(wi * wo, axis=-1), -1, 1))
    keep = (gamma > 0.02) & (gamma < np.pi - 0.02)
    wi, wo = wi[keep], wo[keep]
    materials = []
    for name, stack in stacks.items():
        material = bpy.data.materials.new(f"native {name}")
        addon("native.material").build(material, stack, bpy.app.version)
        materials.append(material)
    index = np.repeat(np.arange(len(stacks)), len(wi))
    wi_all, wo_all = np.tile(wi, (len(stacks), 1)), np.tile(wo, (len(stacks), 1))
    wi_px, wo_px, f = harness.measure_materials(bpy.context.scene, ["CYCLES"], materials, index, wi_all, wo_all,
                                                tmp_path, width=100)
    for k, (name, stack) in enumerate(stacks.items()):
        part = index == k
        want = stack.eval(wi_px[part], wo_px[part])
        got = f["CYCLES"][part]
        big = want > 1e-3
        rel = np.abs(got - want)[big] / want[big]
        assert big.sum() > 0.5 * big.size, name
        assert rel.max() < 0.01, (name, rel.max())


RENDER_SCRIPT = r"""
import importlib.util
import json
import sys

import bpy

blend, out, prefix = sys.argv[1:]
bpy.ops.wm.open_mainfile(filepath=blend)
scene = bpy.context.scene
scene.render.filepath = out
bpy.ops.render.render(write_still=True)
material = bpy.data.materials["Native"]
tree = material.node_tree
try:
    extension = importlib.util.find_spec("bl_ext.user_default.brdf_workbench") is not None
except ModuleNotFoundError:  # not even the repository's package
    extension = False
report = {
    "extension": extension,
    "addons": sorted(bpy.context.preferences.addons.keys()),
    "nodes": sorted(node.bl_idname for node in tree.nodes),
    "drivers": len(tree.animation_data.drivers) if tree.animation_data else 0,
}
print(prefix + json.dumps(report))
"""
REPORT_PREFIX = "NATIVE-REPORT "


def test_the_native_material_renders_the_same_without_the_extension(wb, tmp_path):
    """Saved with the extension enabled, rendered in a Blender whose user folder never had it:
    the same pixels, from Blender's own nodes alone."""
    bpy_harness.reset_blender()
    scene_tools, api = addon("lab.render_scene"), addon("api")
    scene = bpy.context.scene
    objects = scene_tools.comparison_scene(scene, "sphere", "point", 40)
    scene_tools.use_cycles(scene, 4, False)
    material = bpy.data.materials.new("Native")
    api.set_stack(material, next(iter(_native_stacks().values())))
    api.make_native(material)
    scene_tools.assign(objects, material)
    settings = scene.render.image_settings
    settings.file_format, settings.color_depth, settings.color_mode = "OPEN_EXR", "32", "RGBA"
    blend = tmp_path / "native.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    here = scene_tools.render(scene, tmp_path / "with.exr").pixels
    assert here[..., :3].max() > 0.05

    env = {k: v for k, v in os.environ.items() if not k.startswith("BLENDER_USER_") and k != "XDG_CONFIG_HOME"}
    env.update(HOME=str(tmp_path / "home"), BLENDER_USER_RESOURCES=str(tmp_path / "no-extension"))
    out = tmp_path / "without.exr"
    run = subprocess.run([sys.executable, "-c", RENDER_SCRIPT, str(blend), str(out), REPORT_PREFIX],
                         check=False, capture_output=True, text=True, env=env, cwd=tmp_path, timeout=300)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    (line,) = [line for line in run.stdout.splitlines() if line.startswith(REPORT_PREFIX)]
    report = json.loads(line.removeprefix(REPORT_PREFIX))
    assert not report["extension"] and not any("brdf" in name for name in report["addons"])
    assert report["drivers"] == 0 and all(kind.startswith(("ShaderNodeBsdf", "ShaderNodeAddShader",
                                                          "ShaderNodeOutput")) for kind in report["nodes"])
    image = bpy.data.images.load(str(out), check_existing=False)
    there = np.empty(image.size[0] * image.size[1] * 4, np.float32)
    image.pixels.foreach_get(there)
    there = there.reshape(image.size[1], image.size[0], 4)[::-1]
    np.testing.assert_allclose(there, here, atol=1e-6)


# -- the panel ---------------------------------------------------------------------------------


def test_the_native_panel_shows_the_error_what_is_missing_and_the_spheres(wb):
    api = addon("api")
    assert bpy.types.BRDFWB_PT_native.bl_parent_id == "BRDFWB_PT_material"
    material = bpy.data.materials.new("Shown")
    lines = draw_panel("BRDFWB_PT_native", material)
    assert ("operator", "brdfwb.native_material") in lines and any("None made yet" in t for _, t in lines)
    stack = fitting("stackfile").load(preset_path("retroreflective"))
    api.set_stack(material, stack)
    material.brdf_workbench.fit_samples = 3000
    api.make_native(material, models=["diffuse+glossy:ggx"])
    lines = draw_panel("BRDFWB_PT_native", material)
    labels = [text for kind, text in lines if kind == "label"]
    assert any(text.startswith("Error against the stack: ngan ") for text in labels)
    assert "lobes[1] lafortune" in " ".join(labels) and "lobes[2] blinn_phong" in " ".join(labels)
    assert any(text.startswith("back-scatter: ") for text in labels)
    assert sum(kind == "icon" for kind, _ in lines) == 3
    assert any(text.startswith("Difference: blue darker") for text in labels)
    material.brdf_workbench.lobes[0].scale_color = (0.1, 0.1, 0.1)
    assert any(text.startswith("Out of date: the stack changed") for _, text in draw_panel("BRDFWB_PT_native", material))
