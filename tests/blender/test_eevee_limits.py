"""The exact EEVEE material refuses networks that EEVEE cannot compile, as EEVEE itself decides.

The stack is the benchmarks' Diffuse + Multiscatter GGX Glossy BSDF (three channels, Cycles'
albedo tables read as images), on the sphere-on-plinth. Each point light calls the stack's
function once, so the lights step the network's uniform block past EEVEE's 64 KiB: the renders
show where EEVEE stops linking the shader (the object in its error colour, magenta, and the
size in the console), and :func:`brdf_addon.eevee.limits.shader_cost` must put the limit
between the same two networks and name within 0.5 % the size EEVEE reports. Measured on
llvmpipe (docs/rendering.md, "Limits"): the most lights that link are 14 in 5.3.1 (15: 70,016
bytes), 13 in 5.0.1 (14: 66,160), 11 in 4.5.18 (12: 70,528) and 13 in 4.2.23 (14: 68,064). The
sky with its prefiltered maps and occlusion alone needs 76,736 bytes in 5.3.1; Set Up Rendering
refuses it and leaves the material as it was.
"""

from __future__ import annotations

import math
import re

import bpy
import numpy as np
import pytest

from tests.blender import bpy_harness
from tests.blender.render_harness import module

SIZE = 8
#: Blender's console line for a uniform block that does not fit.
TOO_BIG = re.compile(r"Uniform block _?node_tree too big \((\d+)/65536\)")
#: EEVEE's line for a shader with more samplers than texture units: "uses too many samplers" in
#: 5.3.1, "Too many fragment shader texture samplers" before (and no other line in 4.2.23).
TOO_MANY_SAMPLERS = re.compile(r"(?i)too many (fragment shader texture )?samplers")
ERROR_COLOUR = (1.0, 0.0, 1.0)


@pytest.fixture(scope="module")
def wb(workbench):
    bpy_harness.reset_blender(bpy_harness.EXTENSION)
    return workbench


@pytest.fixture(scope="module")
def sky(tmp_path_factory):
    return module("fitting.render.assets").write_sky(tmp_path_factory.mktemp("limits") / "sky.exr")


def _scene(lighting: str, lights: int, sky=None):
    """The plinth under ``lighting`` plus point lights up to ``lights`` in all."""
    render_scene = module("brdf_addon.lab.render_scene")
    scene = bpy.context.scene
    objects = render_scene.comparison_scene(scene, "plinth", lighting, SIZE, sky)
    for k in range(lights - (lighting == "point")):
        angle = 2.0 * math.pi * k / lights
        render_scene.add_point_light(scene, (5.0 * math.cos(angle), 5.0 * math.sin(angle), 5.0), name=f"extra {k}")
    return scene, objects


def _stack():
    return module("brdf_addon.lab.native_nodes").diffuse_glossy()


#: The most point lights whose network links, by release (measured, module docs).
MOST_LIGHTS = {(4, 2): 13, (4, 5): 11, (5, 0): 13, (5, 3): 14}[bpy.app.version[:2]]


@pytest.mark.parametrize(("lights", "links"), [(MOST_LIGHTS, True), (MOST_LIGHTS + 1, False)])
def test_the_estimate_puts_the_limit_where_eevee_does(wb, tmp_path, capfd, monkeypatch, lights, links):
    limits = module("brdf_addon.eevee.limits")
    render_scene = module("brdf_addon.lab.render_scene")
    scene, objects = _scene("point", lights)
    render_scene.use_eevee(scene, 1)
    # Build even what the builder refuses, to see what EEVEE makes of it.
    monkeypatch.setattr(limits, "UNIFORM_BLOCK_BYTES", 2**30)
    material = module("brdf_addon.eevee.material").build_material(scene, _stack(), cache_dir=tmp_path)
    monkeypatch.undo()
    cost = limits.shader_cost(material.node_tree)
    render_scene.assign(objects, material)
    capfd.readouterr()
    pixels = render_scene.render(scene, tmp_path / "limits.exr").pixels
    log = "".join(capfd.readouterr())
    surface = pixels[pixels[..., 3] > 0][:, :3]
    failed = np.allclose(surface, ERROR_COLOUR)
    assert failed == (not links) == bool(TOO_BIG.search(log))
    assert bool(limits.ShaderCost(cost.uniform_bytes, 0).over(texture_units=10**6)) == (not links)
    if not links:
        reported = int(TOO_BIG.search(log).group(1))
        assert cost.uniform_bytes == pytest.approx(reported, rel=0.005)


def test_set_up_rendering_refuses_what_eevee_cannot_compile_and_keeps_the_material(wb, sky):
    api = module("brdf_addon.api")
    material = bpy.data.materials.new("Too big")
    api.set_stack(material, _stack())
    scene, _ = _scene("point", 1, sky)
    with bpy.context.temp_override(material=material):
        assert bpy.ops.brdfwb.render_setup(engine="EEVEE") == {"FINISHED"}  # one light: it fits
    tree = material.node_tree
    nodes = sorted(node.name for node in tree.nodes)
    drivers = len(tree.animation_data.drivers)
    materials, groups = set(bpy.data.materials.keys()), set(bpy.data.node_groups.keys())
    scene.world = module("brdf_addon.lab.render_scene").hdri_world(scene, sky)  # + the sky: 76,736 bytes
    with bpy.context.temp_override(material=material), \
            pytest.raises(RuntimeError, match=r"'Too big'.*blender_glossy \(multi_ggx\).*uniform block.*Native Material"):
        bpy.ops.brdfwb.render_setup(engine="EEVEE")
    assert sorted(node.name for node in material.node_tree.nodes) == nodes
    assert len(material.node_tree.animation_data.drivers) == drivers  # the lights still drive it
    assert set(bpy.data.materials.keys()) == materials and set(bpy.data.node_groups.keys()) == groups


#: The most distinct images a network may read on llvmpipe's 32 texture units, by release
#: (measured): 30 beside EEVEE's own two in 5.3.1, all 32 in 4.2.23, 4.5.18 and
#: 5.0.1.
MOST_IMAGES = {(4, 2): 32, (4, 5): 32, (5, 0): 32, (5, 3): 30}[bpy.app.version[:2]]


@pytest.mark.parametrize(("images", "links"), [(MOST_IMAGES, True), (MOST_IMAGES + 1, False)])
def test_the_sampler_count_puts_the_limit_where_eevee_does(wb, tmp_path, capfd, images, links):
    """A network reading ``images`` distinct images and nothing else."""
    limits = module("brdf_addon.eevee.limits")
    render_scene = module("brdf_addon.lab.render_scene")
    scene = bpy.context.scene
    objects = render_scene.comparison_scene(scene, "sphere", "point", SIZE, None)
    render_scene.use_eevee(scene, 1)
    material = bpy.data.materials.new(f"{images} images")
    tree = module("brdf_addon.compat").material_tree(material)
    tree.nodes.clear()
    position = tree.nodes.new("ShaderNodeNewGeometry").outputs["Position"]
    total = position
    for k in range(images):
        read = tree.nodes.new("ShaderNodeTexImage")
        read.image = bpy.data.images.new(f"limits {images} {k}", 2, 2, float_buffer=True)
        tree.links.new(position, read.inputs["Vector"])
        add = tree.nodes.new("ShaderNodeVectorMath")
        tree.links.new(read.outputs["Color"], add.inputs[0])
        tree.links.new(total, add.inputs[1])
        total = add.outputs[0]
    emission = tree.nodes.new("ShaderNodeEmission")
    tree.links.new(total, emission.inputs["Color"])
    tree.links.new(emission.outputs[0], tree.nodes.new("ShaderNodeOutputMaterial").inputs["Surface"])
    render_scene.assign(objects, material)
    capfd.readouterr()
    pixels = render_scene.render(scene, tmp_path / "samplers.exr").pixels
    log = "".join(capfd.readouterr())
    units = limits.texture_units_available()  # asked after a render: EEVEE has made the GPU context
    surface = pixels[pixels[..., 3] > 0][:, :3]
    assert np.allclose(surface, ERROR_COLOUR) == (not links) == bool(TOO_MANY_SAMPLERS.search(log))
    assert bool(limits.shader_cost(tree).over(units)) == (not links)
