"""The EEVEE material: a stack evaluated exactly per pixel for each analytic light, plus the
prefiltered environment when the world shows an HDRI, emitted as radiance.

For every point and spot light of the scene the material computes
    L = f(wi, wo) * I * cos(theta_i) / r^2 (times the spot's cone attenuation),
for a sun L = f(wi, wo) * E * cos(theta_i), and for an area light the sum over its fixed
points (:mod:`fitting.render.area_light`), with f from the stack's shader node group
(:func:`~brdf_addon.nodes.node_groups.build_function_group`), the light's position, axes, cone,
size and what it emits driven live from the light object (:mod:`brdf_addon.nodes.lights`
gives Blender's radiometry for each type; an area light's shape and grid are fixed when the
material is built),
the view direction from the Geometry node, and the tangent frame from a Tangent node for
anisotropic stacks (for isotropic ones the tangent points towards the view, which needs no
mesh data).

Shadows come from EEVEE itself: a white Diffuse BSDF lit by the same lights, read by Shader
to RGB, is what EEVEE shades including its shadow maps, E_shadowed / pi; divided by the
unshadowed E / pi = sum I cos / (pi r^2) that the material computes, it is the fraction of
the light that reaches the point. With one light that fraction is exact; with several it is
their irradiance-weighted mean, applied to all of them (EEVEE offers no per-light shadow
term in a material). Where E is below 1e-6 of the light the fraction is taken as 1 (the
light's contribution there is zero anyway). The probe also sees the world's lighting, so
under an HDRI the world's share is taken off first, as EEVEE keeps it: first-order spherical
harmonics of the world image (:func:`.environment.eevee_world_diffuse`): not the exact
irradiance, which would make the shadows too dark, and not nothing, which leaves them too
light (docs/rendering.md, EEVEE, gives the errors measured for each).

The environment's terms are occluded by cones through the scene's signed distance field
(:func:`.environment.occluder`), baked when the material is built.

Nothing is made that the scene does not need: no light nodes without lights, no
environment nodes without a world image, no Tangent node for an isotropic stack.
"""

from __future__ import annotations

import math
from pathlib import Path

import bpy

from ...fitting.render import area_light
from ...fitting.stack import Stack
from .. import compat
from ..nodes import builder, lights, node_groups
from ..nodes.frame import Frame, shading_frame, tangent_node
from . import environment, limits

#: Labels of the nodes that other code (and tests) look for.
LIGHT_LABEL = "BRDF light: {}"
SHADOW_LABEL = "BRDF shadow probe"
GROUP_LABEL = "BRDF function"
#: Smallest unshadowed irradiance (relative to 1 W/m^2) below which the shadow fraction is 1.
SHADOW_FLOOR = 1e-6
#: Custom property of the material: the area grid it was built with (:func:`build_material`).
AREA_GRID_PROPERTY = "brdf_area_grid"


def _colour(b: builder.Builder, group_node: bpy.types.Node, channels: int) -> bpy.types.NodeSocket:
    if channels == 3:
        return group_node.outputs["Color"]
    if channels == 1:
        f = group_node.outputs[0]
        return b.combine(f, f, f)
    raise ValueError(f"materials render 1- or 3-channel stacks as colour; this one has {channels} channels")


def lobe_response(b: builder.Builder, frame: Frame, group: bpy.types.NodeTree,
                  stack: Stack, direction) -> bpy.types.NodeSocket:
    """f(l, v) as colour for the world direction ``direction`` (unit) towards a light."""
    call = b.node("ShaderNodeGroup", label=GROUP_LABEL)
    call.node_tree = group
    node_groups.set_node_values(call, stack)
    b.connect(call.inputs["wi"], frame.local(b, direction))
    b.connect(call.inputs["wo"], frame.view_local)
    return _colour(b, call, stack.channels)


def _driven(b: builder.Builder, light: bpy.types.Object, what: str) -> bpy.types.Node:
    """A vector node for one driven value of ``light`` (its socket ``inputs[0]``)."""
    return b.constant_vector(LIGHT_LABEL.format(light.name) + " " + what)


def _smoothstep(b: builder.Builder, x) -> bpy.types.NodeSocket:
    """t^2 (3 - 2 t), t = clamp(x, 0, 1) (Cycles' ``smoothstepf``)."""
    t = b.math("MINIMUM", b.math("MAXIMUM", x, 0.0), 1.0)
    return b.math("MULTIPLY", b.math("MULTIPLY", t, t), b.math("SUBTRACT", 3.0, b.math("MULTIPLY", t, 2.0)))


def _spot_attenuation(b: builder.Builder, light: bpy.types.Object, direction) -> bpy.types.NodeSocket:
    """The spot's smoothstep for the unit ``direction`` towards the light (module docs of
    :mod:`brdf_addon.nodes.lights`): z is its cosine from the spot's axis in the light's scaled frame."""
    axes = [_driven(b, light, f"spot axis {axis}") for axis in "XYZ"]
    lights.drive_spot_axes(tuple(node.inputs[0] for node in axes), light)
    cone = _driven(b, light, "spot cone")
    lights.drive_spot(cone.inputs[0], light)
    local = b.combine(*(b.vector("DOT_PRODUCT", direction, node.outputs[0]) for node in axes))
    z = b.math("DIVIDE", b.separate(local)[2], b.vector("LENGTH", local))
    edge, slope, _ = b.separate(cone.outputs[0])
    return _smoothstep(b, b.math("MULTIPLY", b.math("SUBTRACT", z, edge), slope))


def _point_light(b: builder.Builder, frame: Frame, response, light: bpy.types.Object):
    """(radiance f I cos / r^2, unshadowed diffuse radiance I cos / (pi r^2)) of a point light,
    times the cone's attenuation for a spot."""
    location = _driven(b, light, "location")
    lights.drive_location(location.inputs[0], light)
    intensity = _driven(b, light, "intensity")
    lights.drive_intensity(intensity.inputs[0], light)
    to_light = b.vector("SUBTRACT", location.outputs[0], frame.position)
    r2 = b.vector("DOT_PRODUCT", to_light, to_light)
    direction = b.vector("NORMALIZE", to_light)
    cosine = b.math("MAXIMUM", b.vector("DOT_PRODUCT", direction, frame.normal), 0.0)
    falloff = b.math("DIVIDE", cosine, r2)
    if light.data.type == "SPOT":
        falloff = b.math("MULTIPLY", falloff, _spot_attenuation(b, light, direction))
    irradiance = b.scale(intensity.outputs[0], falloff)
    return b.vector("MULTIPLY", response(direction), irradiance), b.scale(irradiance, 1.0 / math.pi)


def _sun_light(b: builder.Builder, frame: Frame, response, light: bpy.types.Object):
    """(radiance f E cos, unshadowed diffuse radiance E cos / pi) of a sun, lit from its +z axis."""
    axis = _driven(b, light, "direction")
    lights.drive_axis(axis.inputs[0], light, "Z")
    strength = _driven(b, light, "irradiance")
    lights.drive_intensity(strength.inputs[0], light)
    direction = axis.outputs[0]
    cosine = b.math("MAXIMUM", b.vector("DOT_PRODUCT", direction, frame.normal), 0.0)
    irradiance = b.scale(strength.outputs[0], cosine)
    return b.vector("MULTIPLY", response(direction), irradiance), b.scale(irradiance, 1.0 / math.pi)


def _area_light(b: builder.Builder, frame: Frame, response, light: bpy.types.Object, grid: int):
    """(radiance, unshadowed diffuse radiance) of an area light summed over its fixed points
    (:mod:`fitting.render.area_light`): each f (L_e A / N) cos_i cos_l S / r^2, S the spread's
    attenuation."""
    points = area_light.points(light.data.shape, grid)
    location = _driven(b, light, "location")
    lights.drive_location(location.inputs[0], light)
    extents = [_driven(b, light, f"extent {axis}") for axis in "XY"]
    lights.drive_area_extents(tuple(node.inputs[0] for node in extents), light)
    facing = _driven(b, light, "axis Z")  # the light emits along -z: cos_l = (direction to it) . z
    lights.drive_axis(facing.inputs[0], light, "Z")
    spread = _driven(b, light, "spread")
    lights.drive_spread(spread.inputs[0], light)
    intensity = _driven(b, light, "intensity")
    lights.drive_intensity(intensity.inputs[0], light, 1.0 / len(points))
    tan_half, normalisation, _ = b.separate(spread.outputs[0])
    radiance = weights = None
    for a, c in points.tolist():
        at = location.outputs[0]
        for scale, extent in ((a, extents[0]), (c, extents[1])):
            if abs(scale) > 1e-12:
                at = b.vector("ADD", at, b.scale(extent.outputs[0], scale))
        to_light = b.vector("SUBTRACT", at, frame.position)
        r2 = b.vector("DOT_PRODUCT", to_light, to_light)
        direction = b.vector("NORMALIZE", to_light)
        cos_i = b.math("MAXIMUM", b.vector("DOT_PRODUCT", direction, frame.normal), 0.0)
        cos_l = b.math("MAXIMUM", b.vector("DOT_PRODUCT", direction, facing.outputs[0]), 0.0)
        tan_l = b.math("DIVIDE", b.math("SQRT", b.math("SUBTRACT", 1.0, b.math("MULTIPLY", cos_l, cos_l))), cos_l)
        attenuation = b.math("MAXIMUM", b.math("MULTIPLY", b.math("SUBTRACT", tan_half, tan_l), normalisation), 0.0)
        weight = b.math("DIVIDE", b.math("MULTIPLY", b.math("MULTIPLY", cos_i, cos_l), attenuation), r2)
        lit = b.scale(response(direction), weight)
        radiance = lit if radiance is None else b.vector("ADD", radiance, lit)
        weights = weight if weights is None else b.math("ADD", weights, weight)
    return (b.vector("MULTIPLY", radiance, intensity.outputs[0]),
            b.scale(intensity.outputs[0], b.math("DIVIDE", weights, math.pi)))


def _shadow_fraction(b: builder.Builder, unshadowed: bpy.types.NodeSocket,
                     world_diffuse: bpy.types.NodeSocket | None) -> bpy.types.NodeSocket:
    """EEVEE's shadowed over the unshadowed diffuse radiance of the lights, summed over colour
    channels; ``world_diffuse``, the world's share of what the probe sees, is taken off first."""
    diffuse = b.node("ShaderNodeBsdfDiffuse", label=SHADOW_LABEL)
    diffuse.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    to_rgb = b.node("ShaderNodeShaderToRGB", label=SHADOW_LABEL)
    b.connect(to_rgb.inputs["Shader"], diffuse.outputs["BSDF"])
    probe = to_rgb.outputs["Color"]
    if world_diffuse is not None:
        probe = b.vector("SUBTRACT", probe, world_diffuse)
    ones = (1.0, 1.0, 1.0)
    shadowed = b.vector("DOT_PRODUCT", probe, ones)
    expected = b.vector("DOT_PRODUCT", unshadowed, ones)
    ratio = b.math("DIVIDE", shadowed, b.math("MAXIMUM", expected, SHADOW_FLOOR))
    lit = b.math("GREATER_THAN", expected, SHADOW_FLOOR)
    # fraction = lit ? min(ratio, 1) : 1
    return b.math("ADD", b.math("MULTIPLY", lit, b.math("SUBTRACT", b.math("MINIMUM", ratio, 1.0), 1.0)), 1.0)


def build_material(scene: bpy.types.Scene, stack: Stack, name: str = "BRDF (EEVEE)", tangent: str = "radial_z",
                   shadows: bool = True, cache_dir: Path | None = None,
                   area_grid: int = area_light.DEFAULT_GRID) -> bpy.types.Material:
    """The material for ``stack`` under the lights and world of ``scene`` (see module docs).
    ``tangent`` chooses the frame of anisotropic stacks (see
    :func:`~brdf_addon.nodes.frame.tangent_node`); ``cache_dir`` holds prefiltered environment
    maps; ``area_grid``: area lights are evaluated at ``area_grid`` x ``area_grid`` points, or
    fewer where EEVEE's uniform block would not hold the material (each point calls the
    stack's function once): the grid used is the material's :data:`AREA_GRID_PROPERTY`, for
    the Cycles reference to use the same.

    The network is built first in a scratch material and measured there
    (:func:`.limits.shader_cost`); one that EEVEE could not compile raises
    :class:`.limits.ShaderLimitError` and leaves the material ``name`` as it was."""
    has_area = any(light.data.type == "AREA" for light in lights.exact_lights(scene))
    groups = set(bpy.data.node_groups)
    scratch = bpy.data.materials.new(f"{name} (EEVEE limits)")
    try:
        while True:
            _build(scratch, scene, stack, tangent, shadows, cache_dir, area_grid)
            cost = limits.shader_cost(scratch.node_tree)
            if not has_area or area_grid == 1 or not cost.over():
                break
            area_grid -= 1
    finally:
        bpy.data.materials.remove(scratch)
        for group in set(bpy.data.node_groups) - groups:  # the scratch's function and field groups
            if group.users == 0:
                bpy.data.node_groups.remove(group)
    limits.check(cost, name, stack)
    material = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    _build(material, scene, stack, tangent, shadows, cache_dir, area_grid)
    material[AREA_GRID_PROPERTY] = area_grid
    return material


def _group_name(material_name: str) -> str:
    """The name of the stack's function group in the material ``material_name``."""
    return f"{material_name} function"


def _build(material: bpy.types.Material, scene: bpy.types.Scene, stack: Stack, tangent: str, shadows: bool,
           cache_dir: Path | None, area_grid: int) -> None:
    """:func:`build_material` into ``material`` for one area grid."""
    tree = builder.cleared(compat.material_tree(material))
    b = builder.Builder(tree)
    tangent_socket = None if stack.isotropic else tangent_node(b, tangent).outputs["Tangent"]
    frame = shading_frame(b, tangent_socket)

    terms = []
    scene_lights = lights.exact_lights(scene)
    world = lights.world_environment(scene)
    groups = []

    def function_group() -> bpy.types.NodeTree:
        """The stack's function group, made once and only when something is lit by it."""
        if not groups:
            groups.append(node_groups.build_function_group(stack, _group_name(material.name), node_groups.SHADER))
        return groups[0]

    def response(direction) -> bpy.types.NodeSocket:
        """f for a world direction towards a light, one call of the function group."""
        return lobe_response(b, frame, function_group(), stack, direction)

    if scene_lights:
        radiance = unshadowed = None
        for light in scene_lights:
            kind = light.data.type
            if kind == "SUN":
                r, u = _sun_light(b, frame, response, light)
            elif kind == "AREA":
                r, u = _area_light(b, frame, response, light, area_grid)
            else:
                r, u = _point_light(b, frame, response, light)
            radiance = r if radiance is None else b.vector("ADD", radiance, r)
            unshadowed = u if unshadowed is None else b.vector("ADD", unshadowed, u)
        if shadows:
            world_diffuse = None if world is None else environment.eevee_world_diffuse(b, frame, world)
            radiance = b.scale(radiance, _shadow_fraction(b, unshadowed, world_diffuse))
        terms.append(radiance)
    if world is not None:
        occluder = environment.occluder(scene, world, cache_dir) if shadows else None
        terms.append(environment.environment_radiance(b, frame, stack, world, cache_dir, response, occluder))

    output = b.node("ShaderNodeOutputMaterial")
    output.target = "EEVEE"
    if terms:
        total = terms[0]
        for term in terms[1:]:
            total = b.vector("ADD", total, term)
        emission = b.node("ShaderNodeEmission")
        emission.inputs["Strength"].default_value = 1.0
        b.connect(emission.inputs["Color"], total)
        b.connect(output.inputs["Surface"], emission.outputs["Emission"])
    builder.arrange(tree)
