"""Keep a material's node groups and energy readout in step with its properties.

A property edit costs a socket-value update of the existing groups; only a change of structure
(a lobe added, removed, retyped or muted, the channel count or representation) rebuilds them.
The maximum albedo is recomputed shortly after edits stop (a timer), so dragging a slider
stays smooth.

Edits reach this module through :data:`.properties.edit_listeners` (subscribed at
register()); what shows the stack elsewhere (the hemisphere preview) subscribes to
:data:`stack_listeners`, so nothing here imports what is built on it.
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import contextmanager

import bpy

from ...fitting import albedo
from ...fitting.stack import Stack, StackError
from .. import compat
from ..nodes import node_groups
from . import convert, properties

ENERGY_DELAY_S = 0.3
INVALID_PREFIX = "invalid stack: "
_pending_energy: set[str] = set()
_suspended = 0
#: Called with (material, stack) once the material's node group shows the stack.
stack_listeners: list[Callable[[bpy.types.Material, Stack], None]] = []
#: No classes: what this module registers is its listener (see register()).
classes = ()


@contextmanager
def suspended():
    """Batch many property writes (loading a stack) into one sync at the end."""
    global _suspended
    _suspended += 1
    try:
        yield
    finally:
        _suspended -= 1


def group_name(material: bpy.types.Material) -> str:
    return f"BRDF {material.name}"


def current_stack(material: bpy.types.Material) -> Stack | None:
    """The material's stack, or None (with the reason in fit_status) when a value is invalid."""
    props = material.brdf_workbench
    try:
        return convert.to_stack(props)
    except StackError as e:
        props.fit_status = f"{INVALID_PREFIX}{e}"
        return None


def material_changed(material: bpy.types.Material) -> None:
    props = material.brdf_workbench
    if _suspended or not props.enabled:
        return
    stack = current_stack(material)
    if stack is None:
        return
    group = node_groups.build_function_group(stack, group_name(material), node_groups.SHADER)
    structure = group.get(node_groups.STRUCTURE_KEY, "")
    if props.structure != structure:
        props.structure = structure
    ensure_group_node(material, group)
    for listener in stack_listeners:
        listener(material, stack)
    schedule_energy(material)


def ensure_group_node(material: bpy.types.Material, group: bpy.types.NodeTree) -> bpy.types.Node:
    """The material's node that evaluates its BRDF group (added once, never duplicated)."""
    tree = compat.material_tree(material)
    for node in tree.nodes:
        if node.bl_idname == "ShaderNodeGroup" and node.node_tree == group:
            return node
    node = tree.nodes.new("ShaderNodeGroup")
    node.node_tree = group
    node.label = "BRDF Workbench"
    node.location = (-400.0, 300.0)
    return node


def update_energy(material: bpy.types.Material) -> None:
    """Recompute the maximum albedo per channel now."""
    props = material.brdf_workbench
    stack = current_stack(material)
    if stack is None:
        return
    result = albedo.max_albedo(stack)
    values = list(result.values) + [0.0] * (len(props.max_albedo) - len(result.values))
    props.max_albedo = values[: len(props.max_albedo)]


def schedule_energy(material: bpy.types.Material) -> None:
    name = material.name
    if name in _pending_energy:
        return
    _pending_energy.add(name)

    def run():
        _pending_energy.discard(name)
        mat = bpy.data.materials.get(name)
        if mat is not None:
            update_energy(mat)

    bpy.app.timers.register(run, first_interval=ENERGY_DELAY_S)


def set_stack(material: bpy.types.Material, stack: Stack, keep_history: bool = False) -> None:
    """Write ``stack`` into the material (one undo step for the caller's operator) and sync."""
    props = material.brdf_workbench
    with suspended():
        props.enabled = True
        convert.from_stack(props, stack, keep_history)
    material_changed(material)
    update_energy(material)


def register() -> None:
    """Every edit of a material's properties syncs it."""
    if material_changed not in properties.edit_listeners:
        properties.edit_listeners.append(material_changed)


def unregister() -> None:
    if material_changed in properties.edit_listeners:
        properties.edit_listeners.remove(material_changed)
