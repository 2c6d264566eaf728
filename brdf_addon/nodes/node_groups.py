"""Blender node groups built from a stack's backend-neutral node graph.

One builder serves shader and geometry node trees alike (Math, Separate XYZ and group
sockets exist in both). Every parameter and scale is a group input socket carrying the
lobe metadata's range, so moving a slider changes a socket value and never the tree; only
a change of structure (lobe added, removed or retyped, channel count) rebuilds it. The
structure is compared first: a value change builds no expression graph
(:func:`fitting.stack_graph.input_values`), and a new structure is traced and lowered once
for every group built for it (:func:`function_graph`).
"""

from __future__ import annotations

import bpy
import numpy as np

from ...fitting import lobes
from ...fitting.backends.nodes import TEXEL, NodeGraph, Ref, lower
from ...fitting.expr import TABLES
from ...fitting.stack import Stack
from ...fitting.stack_graph import input_values, param_name, scale_name, stack_graph
from . import builder

SHADER = "ShaderNodeTree"
GEOMETRY = "GeometryNodeTree"
#: Custom property on a group: the structure it was built for (see :func:`structure_key`).
STRUCTURE_KEY = "brdf_workbench_structure"
#: Lowered graphs kept by structure key: a material's shader group and its preview's
#: geometry group are built for the same structure one after the other.
_GRAPHS_KEPT = 8
_graphs: dict[str, NodeGraph] = {}


def channel_names(stack: Stack) -> list[str]:
    return list(stack.channel_names or [f"f{c}" for c in range(stack.channels)])


def structure_key(stack: Stack) -> str:
    """:attr:`fitting.stack.Stack.structure` as the text a group keeps in :data:`STRUCTURE_KEY`."""
    return repr(stack.structure)


#: Blender keeps a name to 63 bytes (``MAX_NAME``): a longer socket name would not be found again.
MAX_SOCKET_NAME = 63


def socket_labels(stack: Stack) -> dict[str, str]:
    """Graph input name -> socket name shown in the UI (e.g. ``l0_n`` -> ``1 Lafortune: n``;
    the lobe's id for its title where the name would be longer than Blender keeps)."""
    labels: dict[str, str] = {}
    names = channel_names(stack)
    for index, term in enumerate(stack.terms(include_zero=True)):
        title = f"{index + 1} {term.lobe.lobe_type.title}"
        for p in term.lobe.lobe_type.params:
            label = f"{title}: {p.name}"
            if len(label.encode()) > MAX_SOCKET_NAME:
                label = f"{index + 1} {term.lobe.type}: {p.name}"
            labels[param_name(index, p.name)] = label
        for k in range(len(term.lobe.scale)):
            channel = names[k if term.channel is None else term.channel]
            labels[scale_name(index, k)] = f"{title}: scale {channel}"
    return labels


def _param_ranges(stack: Stack) -> dict[str, lobes.Param]:
    ranges = {}
    for index, term in enumerate(stack.terms(include_zero=True)):
        for p in term.lobe.lobe_type.params:
            ranges[param_name(index, p.name)] = p
    return ranges


def function_graph(stack: Stack, key: str | None = None) -> NodeGraph:
    """The stack's "variables" graph lowered to math nodes. It depends on the structure alone
    (values are inputs), so it is kept by ``key`` (:func:`structure_key`) and traced once."""
    key = structure_key(stack) if key is None else key
    graph = _graphs.pop(key, None)
    if graph is None:
        graph = lower(stack_graph(stack, "variables").channels)
        if len(_graphs) >= _GRAPHS_KEPT:
            del _graphs[next(iter(_graphs))]  # the least recently used
    _graphs[key] = graph
    return graph


def build_function_group(stack: Stack, name: str, tree_type: str = SHADER) -> bpy.types.NodeTree:
    """A node group ``f(wi, wo; parameters, scales) -> one float per channel`` (+ ``Color``
    for three channels). Reuses an existing group of that name when its structure matches,
    so only its socket values change; otherwise rebuilds it in place (materials keep it)."""
    key = structure_key(stack)
    group = bpy.data.node_groups.get(name)
    if group is None or group.bl_idname != tree_type:
        group = bpy.data.node_groups.new(name, tree_type)
    if group.get(STRUCTURE_KEY) != key or not group.nodes:
        group.nodes.clear()
        group.interface.clear()
        _build(group, stack, function_graph(stack, key))
        group[STRUCTURE_KEY] = key
    set_values(group, stack)
    return group


def set_values(group: bpy.types.NodeTree, stack: Stack) -> None:
    """Write the stack's parameter and scale values into the group's input defaults and into
    every node that uses the group (Blender copies interface defaults into a group node only
    when the node is created, so existing nodes must be written too)."""
    values = input_values(stack)
    labels = socket_labels(stack)
    for input_name, value in values.items():
        item = group.interface.items_tree.get(labels[input_name])
        if item is not None and item.default_value != _stored(value):
            item.default_value = value
    for node in group_nodes(group):
        set_node_values(node, stack, values, labels)


def set_node_values(node: bpy.types.Node, stack: Stack, values: dict[str, float] | None = None,
                    labels: dict[str, str] | None = None) -> None:
    """The stack's parameters and scales as one group node's own socket values (unlinked
    sockets only; a value already there is not written again, so nothing is re-evaluated)."""
    values = input_values(stack) if values is None else values
    labels = socket_labels(stack) if labels is None else labels
    for input_name, value in values.items():
        socket = node.inputs.get(labels[input_name])
        if socket is not None and not socket.is_linked and socket.default_value != _stored(value):
            socket.default_value = value


def _stored(value: float) -> float:
    """``value`` as a float socket keeps it, in single precision: what a written value reads
    back as. A slider moves one value, and a write costs Blender far more than this
    comparison (measured), so only the values that differ are written."""
    return float(np.float32(value))


def group_nodes(group: bpy.types.NodeTree) -> list[bpy.types.Node]:
    """Every node in materials and node groups that calls ``group``."""
    trees = [m.node_tree for m in bpy.data.materials if m.node_tree is not None]
    trees += [g for g in bpy.data.node_groups if g is not group]
    return [n for tree in trees for n in tree.nodes
            if n.bl_idname in ("ShaderNodeGroup", "GeometryNodeGroup") and n.node_tree == group]


def _build(group: bpy.types.NodeTree, stack: Stack, graph: NodeGraph) -> None:
    labels = socket_labels(stack)
    ranges = _param_ranges(stack)
    values = input_values(stack)
    iface = group.interface
    for direction in ("wi", "wo"):
        iface.new_socket(direction, in_out="INPUT", socket_type="NodeSocketVector")
    for input_name in values:  # every parameter and scale, even those the graph folded away
        sock = iface.new_socket(labels[input_name], in_out="INPUT", socket_type="NodeSocketFloat")
        p = ranges.get(input_name)
        sock.min_value, sock.max_value = (p.lo, p.hi) if p else (0.0, 1e6)
        sock.default_value = values[input_name]
        if p:
            sock.description = p.doc
    for channel in channel_names(stack):
        iface.new_socket(channel, in_out="OUTPUT", socket_type="NodeSocketFloat")
    if stack.channels == 3:
        iface.new_socket("Color", in_out="OUTPUT", socket_type="NodeSocketColor")

    b = builder.Builder(group)
    group_in, group_out = b.node("NodeGroupInput"), b.node("NodeGroupOutput")
    sources = {}
    for direction in ("wi", "wo"):
        for axis, socket in zip("xyz", b.separate(group_in.outputs[direction])):
            sources[f"{direction}_{axis}"] = socket
    for input_name in values:
        sources[input_name] = group_in.outputs[labels[input_name]]
    made: list[bpy.types.NodeSocket] = []

    def operand(ref: Ref):
        if ref.kind == "const":
            return ref.value
        return sources[ref.value] if ref.kind == "input" else made[ref.value]

    for node in graph.nodes:
        if node.operation.startswith(TEXEL):
            made.append(_texel(b, group, node.operation.removeprefix(TEXEL), list(map(operand, node.args))))
        else:
            made.append(b.math(node.operation, *map(operand, node.args)))
    for channel, ref in zip(channel_names(stack), graph.outputs):
        b.connect(group_out.inputs[channel], operand(ref))
    if stack.channels == 3:  # Combine XYZ works in both tree types, unlike Combine Color
        b.connect(group_out.inputs["Color"], b.combine(*map(operand, graph.outputs)))
    builder.arrange(group)


def table_image(name: str) -> bpy.types.Image:
    """Table ``name`` as a float image, x along its width and y, then z, along its height;
    every channel holds the entry (read back through the exact Alpha output)."""
    data = TABLES[name]
    rows = data.reshape(-1, data.shape[-1])  # (z, y) rows of x
    image_name = f"brdf_table {name}"
    image = bpy.data.images.get(image_name)
    if image is None or tuple(image.size) != (rows.shape[1], rows.shape[0]):
        if image is not None:
            bpy.data.images.remove(image)
        image = bpy.data.images.new(image_name, rows.shape[1], rows.shape[0], alpha=True, float_buffer=True)
        image.colorspace_settings.name = "Non-Color"
        image.alpha_mode = "CHANNEL_PACKED"
        image.use_half_precision = False  # GPUs would get a half-float texture: 1e-3 off
    image.pixels.foreach_set(np.repeat(rows.astype(np.float32).ravel(), 4))
    image.update()
    return image


def _texel(b: builder.Builder, group: bpy.types.NodeTree, name: str, args: list) -> bpy.types.NodeSocket:
    """Entry (i, j, k) of table ``name``: its image read at the texel's centre with Closest
    interpolation, through the image's exact Alpha output."""
    image = table_image(name)
    width, height = image.size
    i, *rest = args
    u = b.math("MULTIPLY_ADD", i, 1.0 / width, 0.5 / width)
    v = 0.5
    if rest:  # row j + k n_y of the image
        j, *k = rest
        row = b.math("MULTIPLY_ADD", k[0], float(TABLES[name].shape[1]), j) if k else j
        v = b.math("MULTIPLY_ADD", row, 1.0 / height, 0.5 / height)
    if group.bl_idname == GEOMETRY:
        read = b.node("GeometryNodeImageTexture", interpolation="Closest", extension="EXTEND")
        read.inputs["Image"].default_value = image
    else:
        read = b.node("ShaderNodeTexImage", interpolation="Closest", extension="EXTEND", image=image)
    b.connect(read.inputs["Vector"], b.combine(u, v, 0.0))
    return read.outputs["Alpha"]


def math_node_count(group: bpy.types.NodeTree) -> int:
    return sum(1 for n in group.nodes if n.bl_idname == "ShaderNodeMath")


def build_geometry_evaluator(stack: Stack, name: str) -> bpy.types.NodeTree:
    """A geometry-nodes modifier group: for every point, wo = its position (unit vectors on
    the preview hemisphere) and wi = the ``wi`` input (a single value or a named attribute);
    stores f per channel as point attributes ``brdf_<channel>`` for the preview and for
    read-back. Parameters and scales are forwarded to the function group."""
    function = build_function_group(stack, f"{name} (function)", GEOMETRY)
    group = bpy.data.node_groups.get(name)
    if group is None or group.bl_idname != GEOMETRY:
        group = bpy.data.node_groups.new(name, GEOMETRY)
    group.nodes.clear()
    group.interface.clear()
    iface = group.interface
    iface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    iface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    forwarded = [item for item in function.interface.items_tree
                 if item.item_type == "SOCKET" and item.in_out == "INPUT" and item.name != "wo"]
    for item in forwarded:
        sock = iface.new_socket(item.name, in_out="INPUT", socket_type=item.socket_type)
        for attr in ("min_value", "max_value", "default_value", "description"):
            if hasattr(item, attr):
                setattr(sock, attr, getattr(item, attr))
    b = builder.Builder(group)
    group_in, group_out = b.node("NodeGroupInput"), b.node("NodeGroupOutput")
    call = b.node("GeometryNodeGroup", node_tree=function)
    b.connect(call.inputs["wo"], b.node("GeometryNodeInputPosition").outputs[0])
    for item in forwarded:
        b.connect(call.inputs[item.name], group_in.outputs[item.name])
    geometry = group_in.outputs["Geometry"]
    for channel in channel_names(stack):
        store = b.node("GeometryNodeStoreNamedAttribute", data_type="FLOAT", domain="POINT")
        store.inputs["Name"].default_value = f"brdf_{channel}"
        b.connect(store.inputs["Geometry"], geometry)
        b.connect(store.inputs["Value"], call.outputs[channel])
        geometry = store.outputs["Geometry"]
    b.connect(group_out.inputs["Geometry"], geometry)
    builder.arrange(group, row=160.0)
    return group
