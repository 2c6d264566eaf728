"""The native material: a native stack (:mod:`fitting.fit.native`) as the material's node tree
of Blender's own BSDF nodes, nothing else: no drivers, no scripts, no group of ours, so it
renders in Cycles and EEVEE under every light and world, and with the add-on removed.

:func:`build` replaces the material's nodes, as Set Up Rendering does for the exact
material: one BSDF node per lobe of the stack (:func:`fitting.fit.native.node_settings`; one
Principled BSDF for a Principled stack), summed by Add Shader nodes into a Material Output
for all engines. An anisotropic stack's nodes take their tangent from one Tangent node,
radial about the object's z axis, the exact material's default frame. The nodes are named
``BRDF native ...``, so :func:`is_built` (and the panel) can tell a native tree from the
exact one.
"""

from __future__ import annotations

from collections.abc import Sequence

import bpy

from ...fitting.fit.native import NodeSetting, node_settings
from ...fitting.stack import Stack
from .. import compat
from ..nodes import builder
from ..nodes.frame import tangent_node

#: Prefix of every node :func:`build` makes.
NODE_PREFIX = "BRDF native"
#: The tangent frame of anisotropic native materials (as the exact materials' default).
TANGENT = "radial_z"


def _socket(node: bpy.types.Node, name: str) -> bpy.types.NodeSocket:
    # By name among the enabled inputs: Blender keeps disabled duplicates of some sockets.
    return next(s for s in node.inputs if s.name == name and s.enabled)


def _set(socket: bpy.types.NodeSocket, value) -> None:
    if isinstance(value, tuple):
        socket.default_value = (*value, 1.0) if socket.type == "RGBA" else value
    else:
        socket.default_value = value


def _bsdf(b: builder.Builder, setting: NodeSetting, index: int, tangent) -> bpy.types.NodeSocket:
    node = b.node(setting.node, **setting.properties)
    node.name = f"{NODE_PREFIX} {index}: {setting.lobe}"
    for name, value in setting.inputs.items():
        _set(_socket(node, name), value)
    if tangent is not None and "Tangent" in node.inputs:  # the Diffuse and Sheen BSDFs have none
        b.connect(_socket(node, "Tangent"), tangent)
    return node.outputs[0]


def build(material: bpy.types.Material, stack: Stack, version: Sequence[int] | None = None) -> bpy.types.Material:
    """Make ``material``'s node tree the native ``stack``'s nodes (checked for ``version``:
    the running Blender's, when given); NativeError, the tree untouched, for a stack no node
    tree computes."""
    settings = node_settings(stack, version)
    tree = builder.cleared(compat.material_tree(material))
    b = builder.Builder(tree)
    tangent = None
    if not stack.isotropic:
        node = tangent_node(b, TANGENT)
        node.name = f"{NODE_PREFIX} tangent"
        tangent = node.outputs["Tangent"]
    total = None
    for index, setting in enumerate(settings):
        shader = _bsdf(b, setting, index, tangent)
        if total is not None:
            add = b.node("ShaderNodeAddShader")
            add.name = f"{NODE_PREFIX} add {index}"
            b.connect(add.inputs[0], total)
            b.connect(add.inputs[1], shader)
            shader = add.outputs[0]
        total = shader
    output = b.node("ShaderNodeOutputMaterial")
    output.name = f"{NODE_PREFIX} output"
    output.target = "ALL"
    b.connect(output.inputs["Surface"], total)
    builder.arrange(tree)
    return material


def is_built(material: bpy.types.Material) -> bool:
    """Whether the material's active output is a native tree's."""
    tree = material.node_tree
    return tree is not None and any(node.name == f"{NODE_PREFIX} output" and node.is_active_output
                                    for node in tree.nodes)
