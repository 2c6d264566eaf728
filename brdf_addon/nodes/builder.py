"""One builder for Blender node trees, shader and geometry nodes alike: a node per call, its
inputs sockets (linked) or constants (set); and the one layout that makes a built tree readable.
"""

from __future__ import annotations

from collections.abc import Sequence

import bpy


class Builder:
    """Adds nodes to ``tree``; inputs are sockets (linked) or constants (set)."""

    def __init__(self, tree: bpy.types.NodeTree):
        self.tree = tree

    def node(self, kind: str, label: str | None = None, **properties) -> bpy.types.Node:
        node = self.tree.nodes.new(kind)
        for key, value in properties.items():
            setattr(node, key, value)
        if label:
            node.label = label
        return node

    def connect(self, socket: bpy.types.NodeSocket, value) -> None:
        """Link ``value`` into ``socket`` if it is a socket, else set it (a number fills every
        component of a vector or colour socket); None leaves the socket as it is."""
        if isinstance(value, bpy.types.NodeSocket):
            self.tree.links.new(value, socket)
        elif value is not None:
            if isinstance(value, (int, float)) and hasattr(socket.default_value, "__len__"):
                value = [float(value)] * len(socket.default_value)
            socket.default_value = value

    def math(self, operation: str, a, b=None, c=None) -> bpy.types.NodeSocket:
        node = self.node("ShaderNodeMath", operation=operation)
        node.hide = True
        for socket, value in zip(node.inputs, (a, b, c)):
            self.connect(socket, value)
        return node.outputs[0]

    def vector(self, operation: str, a, b=None) -> bpy.types.NodeSocket:
        """A Vector Math node's result (its float output for DOT_PRODUCT and LENGTH)."""
        node = self.node("ShaderNodeVectorMath", operation=operation)
        node.hide = True
        for socket, value in zip(node.inputs, (a, b)):
            self.connect(socket, value)
        return node.outputs["Value" if operation in ("DOT_PRODUCT", "LENGTH", "DISTANCE") else "Vector"]

    def scale(self, v, factor) -> bpy.types.NodeSocket:
        """v * factor (a vector times a float socket or number)."""
        node = self.node("ShaderNodeVectorMath", operation="SCALE")
        node.hide = True
        self.connect(node.inputs[0], v)
        self.connect(node.inputs["Scale"], factor)
        return node.outputs["Vector"]

    def combine(self, x, y, z) -> bpy.types.NodeSocket:
        node = self.node("ShaderNodeCombineXYZ")
        node.hide = True
        for socket, value in zip(node.inputs, (x, y, z)):
            self.connect(socket, value)
        return node.outputs[0]

    def separate(self, v) -> tuple[bpy.types.NodeSocket, ...]:
        node = self.node("ShaderNodeSeparateXYZ")
        node.hide = True
        self.connect(node.inputs[0], v)
        return tuple(node.outputs)

    def lerp(self, a, b, factor) -> bpy.types.NodeSocket:
        """a + (b - a) * factor for vectors or colours a, b and a float factor."""
        return self.vector("ADD", a, self.scale(self.vector("SUBTRACT", b, a), factor))

    def constant_vector(self, label: str, value: Sequence[float] = (0.0, 0.0, 0.0)) -> bpy.types.Node:
        """A Vector Math ADD node holding ``value`` in its first input (what drivers animate)."""
        node = self.node("ShaderNodeVectorMath", label=label, operation="ADD")
        node.inputs[0].default_value = value
        node.inputs[1].default_value = (0.0, 0.0, 0.0)
        return node

    def index_switch(self, index, values: Sequence, data_type: str = "FLOAT") -> bpy.types.NodeSocket:
        """Geometry nodes: ``values[index]``."""
        node = self.node("GeometryNodeIndexSwitch", data_type=data_type)
        while len(node.index_switch_items) < len(values):
            node.index_switch_items.new()
        self.connect(node.inputs["Index"], index)
        for k, value in enumerate(values):
            self.connect(node.inputs[k + 1], value)
        return node.outputs[0]

    def switch(self, input_type: str, condition, if_false, if_true) -> bpy.types.NodeSocket:
        """Geometry nodes: ``if_true`` where ``condition``, else ``if_false``."""
        node = self.node("GeometryNodeSwitch", input_type=input_type)
        self.connect(node.inputs["Switch"], condition)
        self.connect(node.inputs["False"], if_false)
        self.connect(node.inputs["True"], if_true)
        return node.outputs[0]


def cleared(tree: bpy.types.NodeTree) -> bpy.types.NodeTree:
    """``tree`` emptied for a build: no nodes, and no drivers left pointing at the old ones."""
    if tree.animation_data:
        tree.animation_data_clear()
    tree.nodes.clear()
    return tree


def arrange(tree: bpy.types.NodeTree, row: float = 40.0, column: float = 200.0) -> None:
    """Lay the nodes out left to right in columns by their longest path from a node without
    inputs, ``row`` apart within a column, so that the tree reads from its inputs to its output
    when opened."""
    nodes = list(tree.nodes)
    index = {node: k for k, node in enumerate(nodes)}
    feeds: list[list[int]] = [[] for _ in nodes]
    waiting = [0] * len(nodes)
    for link in tree.links:
        a, b = index[link.from_node], index[link.to_node]
        feeds[a].append(b)
        waiting[b] += 1
    depth = [0] * len(nodes)
    ready = [k for k, count in enumerate(waiting) if count == 0]
    while ready:  # Kahn's topological order; a node's depth is final once all its inputs are
        k = ready.pop()
        for j in feeds[k]:
            depth[j] = max(depth[j], depth[k] + 1)
            waiting[j] -= 1
            if waiting[j] == 0:
                ready.append(j)
    rows: dict[int, int] = {}
    locations = []
    for d in depth:
        rows[d] = rows.get(d, 0) + 1
        locations += (column * d, -row * rows[d])
    tree.nodes.foreach_set("location", locations)  # one by one they cost more than the nodes (measured)
