"""Hemisphere preview of a material's BRDF (the paper's section 5), built with geometry nodes.

A preview is up to three objects, each carrying :data:`MATERIAL_KEY` (its material's name)
and :data:`ROLE_KEY`:

- ``model``: a geodesic hemisphere (:mod:`fitting.display.geodesic`) whose geometry-nodes modifier
  moves every vertex (a unit direction wo) to ``wo * size * t(f(wi, wo))``: f from the
  material's geometry function group (:func:`~brdf_addon.nodes.node_groups.build_function_group`),
  one channel or the luminance, through the transfer t (linear, log or cube root, as in
  :func:`fitting.display.views.transfer`). The same modifier draws the incident and mirror
  directions as thin tubes, one instance beside the hemisphere's mesh (which keeps its
  vertices in order). wi comes from the modifier's Theta and Phi inputs or, with Use Light,
  from the ``light`` empty's location through an Object Info node, so dragging the empty
  updates the preview without Python.
- ``data``: a measured or simulated source as points over the model: its values written by
  Python as point attributes ``brdf_data_<channel>`` (NaN written as 0, with
  ``brdf_data_valid``) at the vertices of a coarser hemisphere (:func:`data_level`: two
  levels below the model's, a dot every 4 degrees by default, so the model shows between
  them) for the current wi, displaced by the same display nodes; invalid points are deleted.
  Parented to the model, drawn in a second colour, each dot of radius :data:`POINT_RADIUS`
  of the farthest one's distance. Or, with Raw Samples, the source's samples whose incident
  direction is near wi. The model's surface is translucent (:data:`MODEL_ALPHA`) in renders
  and in the viewport's Solid mode, so data inside it stays visible.
  The source is the material's (:func:`brdf_addon.material.sources.loaded_source`; a script
  may give one with :func:`show_source`); a depsgraph handler of :mod:`brdf_addon.ui.preview`
  rewrites the values when the light moves.
- ``light``: the empty, parented to the model.

Structure and values are kept apart as in :mod:`brdf_addon.nodes.node_groups`: a parameter
change writes the socket values of the function node inside the modifier group (one
re-evaluation), a setting (theta, channel, transfer) writes modifier inputs, and only a change
of the stack's structure rebuilds the modifier group's nodes (its interface, and so every
modifier's input values, never changes). The preview follows its material's stack through
:data:`brdf_addon.material.sync.stack_listeners` (:func:`stack_changed`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import bpy
import numpy as np

from ...fitting.display import geodesic
from ...fitting.display.views import LOG_GAIN, REC709, TRANSFERS
from ...fitting.sources.base import Source
from ...fitting.stack import Stack
from .. import compat
from ..material import sources
from ..nodes import builder, node_groups

MATERIAL_KEY = "brdf_workbench_material"
ROLE_KEY = "brdf_workbench_preview"
#: On a hemisphere mesh: its geodesic level.
LEVEL_KEY = "brdf_workbench_level"
#: On a data object: the wi its attributes were written for (skips needless rewrites).
DATA_WI_KEY = "brdf_workbench_data_wi"
#: On a data object: the channel names of the source it shows, comma-separated.
CHANNELS_KEY = "brdf_workbench_channels"
DATA_PREFIX = "brdf_data_"
VALID_ATTRIBUTE = "brdf_data_valid"
LEVELS = {"LOW": geodesic.DEFAULT_LEVEL - 1, "DEFAULT": geodesic.DEFAULT_LEVEL, "HIGH": geodesic.HIGH_LEVEL}
#: Colours (viewport and render) of the model, the data and the two direction lines.
COLOURS = {"model": (1.0, 0.42, 0.08, 1.0), "data": (0.15, 0.45, 1.0, 1.0),
           "incident": (1.0, 0.85, 0.1, 1.0), "mirror": (0.85, 0.85, 0.85, 1.0)}
#: Alpha of the model's surface: the data's dots inside it show through.
MODEL_ALPHA = 0.45
#: A data dot's radius relative to the distance of the farthest dot (the shown extent).
POINT_RADIUS = 0.016
#: Direction lines: their length and radius relative to the preview size.
LINE_LENGTH, LINE_RADIUS = 1.25, 0.008
#: Raw samples shown as points: those whose incident direction lies within this angle of wi.
POINTS_TOLERANCE_DEG = 2.5

# Modifier inputs shared by the model and data groups (name, socket type, default, min, max).
_DISPLAY_INPUTS = (
    ("Channel", "NodeSocketInt", 0, 0, 64),  # 0: luminance, c + 1: channel c
    ("Transfer", "NodeSocketInt", 0, 0, len(TRANSFERS) - 1),  # index into TRANSFERS
    ("Log Gain", "NodeSocketFloat", LOG_GAIN, 1e-3, 1e6),
    ("Size", "NodeSocketFloat", 1.0, 0.0, 1e6),
)
_MODEL_INPUTS = (
    ("Theta", "NodeSocketFloat", math.radians(45.0), 0.0, math.pi / 2),
    ("Phi", "NodeSocketFloat", 0.0, -2 * math.pi, 2 * math.pi),
    ("Use Light", "NodeSocketBool", False, None, None),
    ("Light", "NodeSocketObject", None, None, None),
)


# ---------------------------------------------------------------------------------------------
# Finding things


def preview_objects(material: bpy.types.Material, role: str | None = None) -> list[bpy.types.Object]:
    """The material's preview objects (of one role: ``model``, ``data`` or ``light``)."""
    return [obj for obj in bpy.data.objects if obj.get(MATERIAL_KEY) == material.name
            and (role is None or obj.get(ROLE_KEY) == role)]


def evaluator_name(material: bpy.types.Material) -> str:
    return f"BRDF {material.name} (preview)"


def function_name(material: bpy.types.Material) -> str:
    return f"{evaluator_name(material)} (function)"


def data_group_name(material: bpy.types.Material) -> str:
    return f"BRDF {material.name} (preview data)"


def settings(material: bpy.types.Material):
    """The material's preview settings (``BRDFWB_Preview`` of :mod:`brdf_addon.ui.preview`)."""
    return material.brdf_workbench_preview


def show_source(material: bpy.types.Material, source: Source | None) -> None:
    """Make ``source``, one a script made rather than a file, the material's source (None: no
    source; see :func:`.sources.set_source`) and overlay it on the preview now."""
    if source is None:
        sources.clear_source(material)
    else:
        sources.set_source(material, "", source)
    refresh_data(material, force=True)


# ---------------------------------------------------------------------------------------------
# Node building


def _ensure_interface(group: bpy.types.NodeTree, inputs) -> None:
    """Geometry in and out plus ``inputs``, created once: modifiers keep their values."""
    if group.interface.items_tree:
        return
    iface = group.interface
    iface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    for name, socket_type, default, lo, hi in inputs:
        sock = iface.new_socket(name, in_out="INPUT", socket_type=socket_type)
        if default is not None:
            sock.default_value = default
        if lo is not None:
            sock.min_value, sock.max_value = lo, hi
        if name in ("Theta", "Phi"):
            sock.subtype = "ANGLE"
    iface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")


def _display(b: builder.Builder, group_in: bpy.types.Node, values: Sequence[bpy.types.NodeSocket],
             direction: bpy.types.NodeSocket) -> bpy.types.NodeSocket:
    """The displaced position ``direction * Size * t(value)``, the value being the luminance
    (Channel 0) or channel Channel - 1 of ``values``, t the transfer numbered Transfer."""
    if len(values) == 3:
        weighted = [b.math("MULTIPLY", v, w) for v, w in zip(values, REC709)]
        luminance = b.math("ADD", b.math("ADD", weighted[0], weighted[1]), weighted[2])
    else:
        luminance = values[0]
        for v in values[1:]:
            luminance = b.math("ADD", luminance, v)
        luminance = b.math("DIVIDE", luminance, float(len(values)))
    value = b.index_switch(group_in.outputs["Channel"], [luminance, *values])
    gain = group_in.outputs["Log Gain"]
    # log(1 + k f) / log(1 + k): the base of the logarithm cancels.
    log = b.math("DIVIDE", b.math("LOGARITHM", b.math("ADD", b.math("MULTIPLY", value, gain), 1.0), 2.0),
                 b.math("LOGARITHM", b.math("ADD", gain, 1.0), 2.0))
    cbrt = b.math("POWER", value, 1.0 / 3.0)
    shown = b.index_switch(group_in.outputs["Transfer"], [value, log, cbrt])
    radius = b.math("MULTIPLY", shown, group_in.outputs["Size"])
    return b.scale(direction, radius)


def _direction_line(b: builder.Builder, group_in: bpy.types.Node, direction: bpy.types.NodeSocket,
                    material: bpy.types.Material) -> bpy.types.NodeSocket:
    """A thin tube (a mesh: curves on a mesh object do not render) from the origin along
    ``direction``, of a fixed length: Size scales the BRDF (often tiny or huge), not the frame."""
    line = b.node("GeometryNodeCurvePrimitiveLine")
    b.connect(line.inputs["End"], b.scale(direction, LINE_LENGTH))
    profile = b.node("GeometryNodeCurvePrimitiveCircle")
    profile.inputs["Resolution"].default_value = 8
    profile.inputs["Radius"].default_value = LINE_RADIUS
    tube = b.node("GeometryNodeCurveToMesh")
    b.connect(tube.inputs["Curve"], line.outputs[0])
    b.connect(tube.inputs["Profile Curve"], profile.outputs["Curve"])
    shade = b.node("GeometryNodeSetMaterial")
    b.connect(shade.inputs["Geometry"], tube.outputs[0])
    shade.inputs["Material"].default_value = material
    return shade.outputs[0]


def _incident_direction(b: builder.Builder, group_in: bpy.types.Node) -> bpy.types.NodeSocket:
    """wi from Theta and Phi, or the Light object's location relative to the preview."""
    theta, phi = group_in.outputs["Theta"], group_in.outputs["Phi"]
    sin_theta = b.math("SINE", theta)
    from_angles = b.combine(b.math("MULTIPLY", sin_theta, b.math("COSINE", phi)),
                            b.math("MULTIPLY", sin_theta, b.math("SINE", phi)), b.math("COSINE", theta))
    info = b.node("GeometryNodeObjectInfo", transform_space="RELATIVE")
    b.connect(info.inputs["Object"], group_in.outputs["Light"])
    from_light = b.vector("NORMALIZE", info.outputs["Location"])
    return b.switch("VECTOR", group_in.outputs["Use Light"], from_angles, from_light)


def model_group(material: bpy.types.Material, stack: Stack) -> bpy.types.NodeTree:
    """The model modifier group, with the stack's values; rebuilt only for a new structure."""
    key = node_groups.structure_key(stack)
    function = bpy.data.node_groups.get(function_name(material))
    if function is None or function.get(node_groups.STRUCTURE_KEY) != key:
        # Only a new structure needs the function group rebuilt; values go to the node below.
        function = node_groups.build_function_group(stack, function_name(material), node_groups.GEOMETRY)
    name = evaluator_name(material)
    group = bpy.data.node_groups.get(name)
    if group is None or group.bl_idname != node_groups.GEOMETRY:
        group = bpy.data.node_groups.new(name, node_groups.GEOMETRY)
    _ensure_interface(group, _DISPLAY_INPUTS + _MODEL_INPUTS)
    call = group.nodes.get("BRDF")
    if call is None or group.get(node_groups.STRUCTURE_KEY) != key or call.node_tree != function:
        group.nodes.clear()
        b = builder.Builder(group)
        group_in, group_out = b.node("NodeGroupInput"), b.node("NodeGroupOutput")
        call = b.node("GeometryNodeGroup", node_tree=function, name="BRDF", label="BRDF")
        wi = _incident_direction(b, group_in)
        wo = b.node("GeometryNodeInputPosition").outputs[0]
        b.connect(call.inputs["wi"], wi)
        b.connect(call.inputs["wo"], wo)
        values = [call.outputs[c] for c in node_groups.channel_names(stack)]
        place = b.node("GeometryNodeSetPosition")
        b.connect(place.inputs["Geometry"], group_in.outputs["Geometry"])
        b.connect(place.inputs["Position"], _display(b, group_in, values, wo))
        mirror = b.vector("MULTIPLY", wi, (-1.0, -1.0, 1.0))
        # The lines as one instance: the object's mesh stays the hemisphere, vertex for vertex.
        lines = b.node("GeometryNodeJoinGeometry")
        for line in (_direction_line(b, group_in, wi, colour_material("incident")),
                     _direction_line(b, group_in, mirror, colour_material("mirror"))):
            b.connect(lines.inputs[0], line)
        instance = b.node("GeometryNodeGeometryToInstance")
        b.connect(instance.inputs[0], lines.outputs[0])
        join = b.node("GeometryNodeJoinGeometry")
        b.connect(join.inputs[0], place.outputs[0])
        b.connect(join.inputs[0], instance.outputs[0])
        b.connect(group_out.inputs["Geometry"], join.outputs[0])
        group[node_groups.STRUCTURE_KEY] = key
        builder.arrange(group, row=160.0)
    node_groups.set_node_values(call, stack)
    return group


def data_group(material: bpy.types.Material, channel_names: Sequence[str]) -> bpy.types.NodeTree:
    """The data modifier group for sources with these channels (rebuilt when they change)."""
    key = ",".join(channel_names)
    name = data_group_name(material)
    group = bpy.data.node_groups.get(name)
    if group is None or group.bl_idname != node_groups.GEOMETRY:
        group = bpy.data.node_groups.new(name, node_groups.GEOMETRY)
    _ensure_interface(group, _DISPLAY_INPUTS)
    if group.get(node_groups.STRUCTURE_KEY) != key or not group.nodes:
        group.nodes.clear()
        b = builder.Builder(group)
        group_in, group_out = b.node("NodeGroupInput"), b.node("NodeGroupOutput")
        values = []
        for channel in channel_names:
            attribute = b.node("GeometryNodeInputNamedAttribute", data_type="FLOAT")
            attribute.inputs["Name"].default_value = DATA_PREFIX + channel
            values.append(attribute.outputs["Attribute"])
        valid = b.node("GeometryNodeInputNamedAttribute", data_type="BOOLEAN")
        valid.inputs["Name"].default_value = VALID_ATTRIBUTE
        drop = b.node("GeometryNodeDeleteGeometry", domain="POINT")
        b.connect(drop.inputs["Geometry"], group_in.outputs["Geometry"])
        b.connect(drop.inputs["Selection"], b.math("LESS_THAN", valid.outputs["Attribute"], 0.5))
        place = b.node("GeometryNodeSetPosition")
        b.connect(place.inputs["Geometry"], drop.outputs[0])
        b.connect(place.inputs["Position"], _display(b, group_in, values, b.node("GeometryNodeInputPosition").outputs[0]))
        # Dots sized by the shown extent: Size is the radius of f = 1, which can be anything.
        extent = b.node("GeometryNodeAttributeStatistic", data_type="FLOAT", domain="POINT")
        b.connect(extent.inputs["Geometry"], place.outputs[0])
        b.connect(extent.inputs["Attribute"], b.vector("LENGTH", b.node("GeometryNodeInputPosition").outputs[0]))
        points = b.node("GeometryNodeMeshToPoints")
        b.connect(points.inputs["Mesh"], place.outputs[0])
        b.connect(points.inputs["Radius"], b.math("MULTIPLY", extent.outputs["Max"], POINT_RADIUS))
        # A point cloud carries no object material: the dots get theirs here.
        shade = b.node("GeometryNodeSetMaterial")
        b.connect(shade.inputs["Geometry"], points.outputs[0])
        shade.inputs["Material"].default_value = colour_material("data")
        b.connect(group_out.inputs["Geometry"], shade.outputs[0])
        group[node_groups.STRUCTURE_KEY] = key
        builder.arrange(group, row=160.0)
    return group


# ---------------------------------------------------------------------------------------------
# Meshes, materials and objects


def colour_material(kind: str) -> bpy.types.Material:
    """A plain material of colour ``COLOURS[kind]`` (in the viewport and in renders)."""
    name = f"BRDF Workbench {kind}"
    material = bpy.data.materials.get(name)
    if material is None:
        material = bpy.data.materials.new(name)
        colour = COLOURS[kind]
        alpha = MODEL_ALPHA if kind == "model" else 1.0
        material.diffuse_color = (*colour[:3], alpha)  # Solid mode draws this alpha too
        bsdf = next((n for n in compat.material_tree(material).nodes if n.bl_idname == "ShaderNodeBsdfPrincipled"), None)
        if bsdf is not None:
            bsdf.inputs["Base Color"].default_value = colour
            bsdf.inputs["Roughness"].default_value = 0.6
            bsdf.inputs["Alpha"].default_value = alpha
    return material


def fill_mesh(mesh: bpy.types.Mesh, vertices: np.ndarray, faces: np.ndarray | None = None) -> None:
    """Replace the mesh's geometry (and attributes) by ``vertices`` (V, 3) and triangles (F, 3)."""
    mesh.clear_geometry()
    mesh.vertices.add(len(vertices))
    mesh.vertices.foreach_set("co", np.ascontiguousarray(vertices, np.float32).ravel())
    if faces is not None and len(faces):
        mesh.loops.add(3 * len(faces))
        mesh.loops.foreach_set("vertex_index", np.ascontiguousarray(faces, np.int32).ravel())
        mesh.polygons.add(len(faces))
        mesh.polygons.foreach_set("loop_start", np.arange(0, 3 * len(faces), 3, dtype=np.int32))
    mesh.update(calc_edges=True)


def fill_hemisphere(mesh: bpy.types.Mesh, level: int) -> None:
    fill_mesh(mesh, *geodesic.hemisphere(level))
    mesh[LEVEL_KEY] = level


def _new_object(material: bpy.types.Material, role: str, name: str, data, collection, parent=None):
    obj = bpy.data.objects.new(name, data)
    obj[MATERIAL_KEY] = material.name
    obj[ROLE_KEY] = role
    collection.objects.link(obj)
    if parent is not None:
        obj.parent = parent
    return obj


def _modifier(obj: bpy.types.Object) -> bpy.types.Modifier | None:
    return next((m for m in obj.modifiers if m.type == "NODES"), None)


def set_inputs(obj: bpy.types.Object, values: dict) -> None:
    """Write modifier inputs by socket name (unknown names are skipped) and tag the object."""
    modifier = _modifier(obj)
    identifiers = {item.name: item.identifier for item in modifier.node_group.interface.items_tree
                   if item.item_type == "SOCKET" and item.in_out == "INPUT"}
    for name, value in values.items():
        if name in identifiers and compat.modifier_input(modifier, identifiers[name]) != value:
            compat.set_modifier_input(modifier, identifiers[name], value)
    obj.update_tag()


def create_preview(material: bpy.types.Material, stack: Stack, collection: bpy.types.Collection,
                   location=(0.0, 0.0, 0.0)) -> bpy.types.Object:
    """The material's preview (created once; later calls refresh it): the model hemisphere, the
    light empty and, when a source is loaded, the data overlay. Returns the model object."""
    level = LEVELS[settings(material).resolution]
    models = preview_objects(material, "model")
    if models:
        model = models[0]
    else:
        mesh = bpy.data.meshes.new(f"{material.name} BRDF hemisphere")
        fill_hemisphere(mesh, level)
        mesh.materials.append(colour_material("model"))
        model = _new_object(material, "model", f"{material.name} BRDF preview", mesh, collection)
        model.location = location
        model.modifiers.new("BRDF preview", "NODES")
    _modifier(model).node_group = model_group(material, stack)
    if not preview_objects(material, "light"):
        light = _new_object(material, "light", f"{material.name} BRDF light", None, collection, model)
        light.empty_display_type = "SPHERE"
        light.empty_display_size = 0.04
        place_light(material)
    apply_settings(material)
    refresh_data(material, force=True)
    return model


def remove_preview(material: bpy.types.Material) -> None:
    """Delete the material's preview objects, their meshes and modifier groups."""
    for obj in preview_objects(material):
        data = obj.data
        bpy.data.objects.remove(obj)
        if isinstance(data, bpy.types.Mesh) and data.users == 0:
            bpy.data.meshes.remove(data)
    for name in (evaluator_name(material), data_group_name(material), function_name(material)):
        group = bpy.data.node_groups.get(name)
        if group is not None and group.users == 0:
            bpy.data.node_groups.remove(group)


def stack_changed(material: bpy.types.Material, stack: Stack) -> None:
    """Bring the preview's modifier group up to date: socket values, or a rebuild of its nodes
    when the stack's structure changed (then the settings are written again: the channel
    count may have changed). Nothing happens for a material without a preview."""
    if preview_objects(material, "model"):
        group = bpy.data.node_groups.get(evaluator_name(material))
        rebuilt = group is None or group.get(node_groups.STRUCTURE_KEY) != node_groups.structure_key(stack)
        model_group(material, stack)
        if rebuilt:
            apply_settings(material)


# ---------------------------------------------------------------------------------------------
# Settings and the incident direction


def channel_index(material: bpy.types.Material, channels: int) -> int:
    """The Channel input for the settings: 0 for luminance, c + 1 for channel c (kept in range)."""
    chosen = settings(material).channel
    return 0 if chosen == "LUMINANCE" else min(int(chosen), channels - 1) + 1


def apply_settings(material: bpy.types.Material) -> None:
    """Write the preview settings into every preview modifier (values only, never a rebuild)
    and bring the data overlay to the current incident direction."""
    s = settings(material)
    lights = preview_objects(material, "light")
    display = _display_inputs(material)
    props = material.brdf_workbench
    for model in preview_objects(material, "model"):
        set_inputs(model, {**display, "Channel": channel_index(material, props.channels),
                           "Theta": s.theta_i, "Phi": s.phi_i, "Use Light": bool(s.use_light and lights),
                           "Light": lights[0] if lights else None})
    for data in preview_objects(material, "data"):
        _apply_data_settings(material, data)
    refresh_data(material)


def _display_inputs(material: bpy.types.Material) -> dict:
    """The modifier inputs the model and the data share: the transfer and the size."""
    s = settings(material)
    return {"Transfer": TRANSFERS.index(s.transfer), "Log Gain": s.log_gain, "Size": s.size}


def _apply_data_settings(material: bpy.types.Material, data: bpy.types.Object) -> None:
    channels = len(data.get(CHANNELS_KEY, "f0").split(","))
    set_inputs(data, {**_display_inputs(material), "Channel": channel_index(material, channels)})
    data.hide_viewport = data.hide_render = not settings(material).show_data


def angles_direction(theta: float, phi: float) -> np.ndarray:
    return np.array([math.sin(theta) * math.cos(phi), math.sin(theta) * math.sin(phi), math.cos(theta)])


def light_direction(material: bpy.types.Material) -> np.ndarray | None:
    """The light empty's direction seen from the model (what the modifier's Object Info reads)."""
    models, lights = preview_objects(material, "model"), preview_objects(material, "light")
    if not models or not lights:
        return None
    relative = np.array(models[0].matrix_world.inverted() @ lights[0].matrix_world.translation)
    length = float(np.linalg.norm(relative))
    return relative / length if length > 0 else np.array([0.0, 0.0, 1.0])


def incident_direction(material: bpy.types.Material) -> np.ndarray:
    """wi as the model modifier computes it: from the light when Use Light, else the sliders."""
    s = settings(material)
    from_light = light_direction(material) if s.use_light else None
    return from_light if from_light is not None else angles_direction(s.theta_i, s.phi_i)


def place_light(material: bpy.types.Material) -> None:
    """Put the light empty on the sliders' direction, at the end of the incident line."""
    s = settings(material)
    for light in preview_objects(material, "light"):
        light.location = angles_direction(s.theta_i, s.phi_i) * LINE_LENGTH  # the line's length is fixed


def sliders_from_light(material: bpy.types.Material) -> None:
    """Set the theta and phi sliders to the light empty's direction."""
    wi = light_direction(material)
    if wi is not None:
        s = settings(material)
        s.theta_i = min(math.acos(max(-1.0, min(1.0, float(wi[2])))), math.pi / 2)
        s.phi_i = math.atan2(float(wi[1]), float(wi[0]))


# ---------------------------------------------------------------------------------------------
# Measured and simulated data


def _data_object(material: bpy.types.Material, channel_names: Sequence[str]) -> bpy.types.Object:
    datas, models = preview_objects(material, "data"), preview_objects(material, "model")
    if datas:
        obj = datas[0]
    else:
        mesh = bpy.data.meshes.new(f"{material.name} BRDF data")
        mesh.materials.append(colour_material("data"))
        model = models[0]
        collection = model.users_collection[0] if model.users_collection else bpy.context.scene.collection
        obj = _new_object(material, "data", f"{material.name} BRDF data", mesh, collection, model)
        obj.modifiers.new("BRDF data", "NODES")
    obj[CHANNELS_KEY] = ",".join(channel_names)
    modifier = _modifier(obj)
    group = data_group(material, channel_names)
    if modifier.node_group != group:
        modifier.node_group = group
    _apply_data_settings(material, obj)  # a new object's modifier starts at the defaults (Size 1)
    return obj


def data_level(model_level: int) -> int:
    """The geodesic level of the data's dots: two below the model's (16 times fewer), so each
    dot stands apart and the model's surface shows between them."""
    return max(model_level - 2, 1)


def set_source_values(obj: bpy.types.Object, source: Source, wi: np.ndarray, level: int) -> None:
    """Write ``source.eval(wi, v)`` at every vertex direction v of the level-``level`` hemisphere
    as ``brdf_data_<channel>`` (NaN as 0) and ``brdf_data_valid`` on the object's mesh."""
    mesh = obj.data
    vertices, _ = geodesic.hemisphere(level)
    if mesh.get(LEVEL_KEY) != level or len(mesh.vertices) != len(vertices) or not len(mesh.polygons):
        fill_hemisphere(mesh, level)
    _write_values(mesh, source, np.asarray(source.eval(wi[None, :], vertices), float))
    obj[DATA_WI_KEY] = [float(x) for x in wi]


def _write_values(mesh: bpy.types.Mesh, source: Source, values: np.ndarray) -> None:
    columns = np.ascontiguousarray(np.asarray(values).T, np.float32)  # foreach_set is slow on strided arrays
    finite = np.isfinite(columns)
    valid = np.logical_and.reduce(finite, axis=0)
    columns[:, ~valid] = 0.0
    for channel, column in zip(source.channel_names, columns):
        _attribute(mesh, DATA_PREFIX + channel, "FLOAT").data.foreach_set("value", column)
    _attribute(mesh, VALID_ATTRIBUTE, "BOOLEAN").data.foreach_set("value", valid)
    mesh.update_tag()


def _attribute(mesh: bpy.types.Mesh, name: str, kind: str):
    attribute = mesh.attributes.get(name)
    if attribute is None or attribute.data_type != kind or attribute.domain != "POINT":
        if attribute is not None:
            mesh.attributes.remove(attribute)
        attribute = mesh.attributes.new(name, kind, "POINT")
    return attribute


#: Material session uid -> the source its overlay was last written from.
_WRITTEN: dict[int, Source] = {}
#: Material session uid -> (source, its raw samples), for the points display.
_SAMPLES: dict[int, tuple[Source, object]] = {}


def nearby_samples(source: Source, wi: np.ndarray, key: int,
                   tolerance_deg: float = POINTS_TOLERANCE_DEG) -> tuple[np.ndarray, np.ndarray]:
    """The source's raw samples whose incident direction lies within ``tolerance_deg`` of wi
    (for an isotropic source: whose theta_i does, each turned about the normal to wi's
    azimuth): their outgoing directions (N, 3) and values (N, C)."""
    cached = _SAMPLES.get(key)
    if cached is None or cached[0] is not source:
        cached = _SAMPLES[key] = (source, source.samples())
    samples = cached[1]
    if source.isotropic:
        theta = np.arccos(np.clip(samples.wi[:, 2], -1.0, 1.0))
        near = np.abs(theta - math.acos(float(np.clip(wi[2], -1.0, 1.0)))) <= math.radians(tolerance_deg)
        turn = math.atan2(wi[1], wi[0]) - np.arctan2(samples.wi[near, 1], samples.wi[near, 0])
        wo = samples.wo[near]
        c, s = np.cos(turn), np.sin(turn)
        wo = np.stack([c * wo[:, 0] - s * wo[:, 1], s * wo[:, 0] + c * wo[:, 1], wo[:, 2]], axis=-1)
    else:
        near = samples.wi @ wi >= math.cos(math.radians(tolerance_deg))
        wo = samples.wo[near]
    return wo, samples.values[near]


def set_sample_points(obj: bpy.types.Object, source: Source, wi: np.ndarray, key: int) -> None:
    """The object's mesh as the raw samples near wi: a vertex per sample at its wo."""
    wo, values = nearby_samples(source, wi, key)
    fill_mesh(obj.data, wo)
    obj.data[LEVEL_KEY] = -1
    _write_values(obj.data, source, np.asarray(values, float))
    obj[DATA_WI_KEY] = [float(x) for x in wi]


def refresh_data(material: bpy.types.Material, source: Source | None = None, force: bool = False) -> bool:
    """Bring the data overlay to the current wi (creating it when a source is loaded and
    the preview exists). Returns whether values were written: not when there is no source
    or no preview, or the overlay already shows this wi."""
    if source is None:
        source = sources.loaded_source(material)
    s = settings(material)
    if source is None or not s.show_data or not preview_objects(material, "model"):
        return False
    obj = _data_object(material, source.channel_names)
    wi = incident_direction(material)
    written = obj.get(DATA_WI_KEY)
    if (not force and _WRITTEN.get(material.session_uid) is source and written is not None
            and np.allclose(list(written), wi, rtol=0.0, atol=1e-7)):
        return False
    if s.data_points:
        set_sample_points(obj, source, wi, material.session_uid)
    else:
        set_source_values(obj, source, wi, data_level(LEVELS[s.resolution]))
    _WRITTEN[material.session_uid] = source
    return True


def set_resolution(material: bpy.types.Material) -> None:
    """Refill the hemispheres with the settings' resolution and rewrite the data."""
    level = LEVELS[settings(material).resolution]
    for model in preview_objects(material, "model"):
        if model.data.get(LEVEL_KEY) != level:
            fill_hemisphere(model.data, level)
    refresh_data(material, force=True)
