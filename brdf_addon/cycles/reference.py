"""The Cycles reference material: a stack (or a measured source) rendered exactly by OSL.

The material's surface is emission whose radiance the integrator shaders of ``osl/``
compute: one ``brdf_light`` Script node per point, spot or sun light of the scene and one
``brdf_area_light`` node per area light (its fixed points, :mod:`fitting.render.area_light`),
every input driven live by the light object, with shadow rays; and, when the world shows an
environment image, one ``brdf_environment`` node that integrates it by multiple importance
sampling. Nothing is made for lights or a world texture that the scene does not have.
Because the material only emits, it is the direct lighting of the BRDF and nothing else:
render it with Cycles' OSL shading system (:func:`.osl.use_cycles`).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import bpy

from ...fitting.render import area_light, envmap, measured_table, osl_integrators
from ...fitting.sources.base import Source
from ...fitting.stack import Stack
from .. import compat
from ..nodes import builder, lights
from ..nodes.frame import tangent_node
from .osl import script_node, source_text

#: Node names, so a rebuild or a test finds them.
LIGHT_NODE = "BRDF light: {}"
#: The ``Kind`` input of ``brdf_light`` per light type (osl/brdf_light.osl).
LIGHT_KINDS = {"POINT": 0, "SPOT": 1, "SUN": 2}
ENVIRONMENT_NODE = "BRDF environment"
#: The integrators' output: the radiance the material emits.
RADIANCE = "Radiance"


def build_material(
    scene: bpy.types.Scene,
    name: str,
    material_header: str,
    anisotropic: bool,
    samples: int = 16,
    shadows: bool = True,
    tangent: str = "radial_z",
    cache_dir: Path | None = None,
    configure: Callable[[bpy.types.Node], None] | None = None,
    area_grid: int = area_light.DEFAULT_GRID,
) -> bpy.types.Material:
    """A reference material for the BRDF whose ``brdf_material.h`` is ``material_header``
    (see :mod:`fitting.render.osl_integrators`), for the lights and world of ``scene``. ``samples``:
    environment samples per strategy and shading point. ``tangent``: the tangent frame of
    anisotropic BRDFs (see :func:`~brdf_addon.nodes.frame.tangent_node`); isotropic ones get no Tangent node.
    ``configure`` is called on every Script node made (e.g. to connect a data texture).
    ``area_grid``: area lights are evaluated at ``area_grid`` x ``area_grid`` points."""
    material = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    tree = builder.cleared(compat.material_tree(material))
    material.cycles.emission_sampling = "NONE"  # it is a reference image, not a lamp for others
    b = builder.Builder(tree)
    tangent_socket = tangent_node(b, tangent).outputs["Tangent"] if anisotropic else None

    texts: dict[str, bpy.types.Text] = {}

    def text(suffix: str, shader: str, headers: dict[str, str] | None = None) -> bpy.types.Text:
        """The integrator ``shader`` for this BRDF as the text "``name`` ``suffix``", generated once."""
        if suffix not in texts:
            texts[suffix] = source_text(f"{name} {suffix}",
                                        osl_integrators.shader_source(shader, material_header, headers))
        return texts[suffix]

    scripts = [_light_node(tree, text, light, area_grid, shadows) for light in lights.exact_lights(scene)]
    world = lights.world_environment(scene)
    if world is not None:
        node = script_node(tree, text("environment.osl", osl_integrators.ENVIRONMENT), ENVIRONMENT_NODE, RADIANCE)
        node.inputs["Environment"].default_value = str(world.path)
        table = envmap.sampling_table_file(world.path, cache_dir)
        node.inputs["SamplingTable"].default_value = str(table)
        node.inputs["Width"].default_value, node.inputs["Height"].default_value = world.image.size
        node.inputs["Strength"].default_value = world.strength
        node.inputs["Samples"].default_value = samples
        node.inputs["Shadows"].default_value = shadows
        scripts.append(node)
    for node in scripts:
        if tangent_socket is not None:
            tree.links.new(tangent_socket, node.inputs["Tangent"])
        if configure is not None:
            configure(node)

    output = tree.nodes.new("ShaderNodeOutputMaterial")
    output.target = "CYCLES"
    surface = None
    for node in scripts:
        if surface is None:
            surface = node.outputs[RADIANCE]
            continue
        add = tree.nodes.new("ShaderNodeAddShader")
        tree.links.new(surface, add.inputs[0])
        tree.links.new(node.outputs[RADIANCE], add.inputs[1])
        surface = add.outputs[0]
    if surface is not None:
        tree.links.new(surface, output.inputs["Surface"])
    builder.arrange(tree, row=220.0)
    return material


def _light_node(tree: bpy.types.NodeTree, text: Callable[..., bpy.types.Text], light: bpy.types.Object,
                grid: int, shadows: bool) -> bpy.types.Node:
    """The Script node lighting the material by ``light``, its inputs driven by the light.
    ``text(suffix, shader, headers)`` gives the integrator's text, one per integrator (and per area
    shape and grid), shared by the lights that use it."""
    kind = light.data.type
    if kind == "AREA":
        shape = light.data.shape
        script = text(f"area light {shape.lower()} {grid}.osl", osl_integrators.AREA_LIGHT,
                      {osl_integrators.AREA_POINTS_HEADER: area_light.osl_points(shape, grid)})
        node = script_node(tree, script, LIGHT_NODE.format(light.name), RADIANCE)
        lights.drive_location(node.inputs["LightPosition"], light)
        lights.drive_area_extents((node.inputs["ExtentX"], node.inputs["ExtentY"]), light)
        lights.drive_axis(node.inputs["LightAxisZ"], light, "Z")
        lights.drive_spread(node.inputs["Spread"], light)
        lights.drive_intensity(node.inputs["LightIntensity"], light, 1.0 / grid**2)
    else:
        node = script_node(tree, text("light.osl", osl_integrators.LIGHT), LIGHT_NODE.format(light.name), RADIANCE)
        node.inputs["Kind"].default_value = LIGHT_KINDS[kind]
        lights.drive_intensity(node.inputs["LightIntensity"], light)
        if kind == "SUN":
            lights.drive_axis(node.inputs["LightDirection"], light, "Z")
        else:
            lights.drive_location(node.inputs["LightPosition"], light)
        if kind == "SPOT":
            lights.drive_spot_axes(tuple(node.inputs[f"SpotAxis{axis}"] for axis in "XYZ"), light)
            lights.drive_spot(node.inputs["SpotCone"], light)
    node.inputs["Shadows"].default_value = shadows and light.data.use_shadow  # as Cycles' own light
    return node


def stack_material(scene: bpy.types.Scene, stack: Stack, name: str = "BRDF reference (Cycles)",
                   **options) -> bpy.types.Material:
    """:func:`build_material` for a lobe stack (its folded OSL function and lobe samplers)."""
    return build_material(scene, name, osl_integrators.stack_material(stack), not stack.isotropic, **options)


def source_material(scene: bpy.types.Scene, source: Source, name: str = "BRDF source (Cycles)",
                    sizes: tuple[int, int, int] = measured_table.DEFAULT_SIZES, cache_dir: Path | None = None,
                    **options) -> bpy.types.Material:
    """:func:`build_material` for a measured or simulated isotropic source, rendered directly
    from its half/difference table (:mod:`fitting.render.measured_table`), cached in ``cache_dir``."""
    if not source.isotropic:
        raise ValueError(f"{source.name}: only isotropic sources render from a half/difference table")
    table = measured_table.table_file(source, cache_dir, sizes)
    return build_material(scene, name, osl_integrators.table_material(table, sizes), False,
                          cache_dir=cache_dir, **options)
