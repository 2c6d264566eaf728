"""What an EEVEE material's node network costs the GPU, counted before any material is touched.

EEVEE compiles a material's nodes (node groups inlined, so a group counts once per call) into
one fragment shader, and two of the GPU's limits bind the exact material's large networks
(docs/rendering.md, "Limits"; numbers measured there):

- **The node tree's uniform block.** Every unlinked float, vector and colour input of a node
  whose value is shown becomes one member of the ``_node_tree`` uniform block (Blender's
  ``gpu_node_graph.cc``, ``gpu_uniformbuffer_link``: a node's inputs are passed to its GPU
  function whether its operation uses them or not, so a Math node's hidden third input counts
  too); a group call's unlinked inputs become value nodes, one member each
  (``ntree_shader_groups_expand_inputs``), and the material's Cryptomatte hash is one more
  float. The block is laid out std140, largest first, a float packed behind each vec3
  (``gpu_uniform_buffer.cc``): 16 bytes per colour or vector, 4 per float left over, rounded
  up to 16. That count falls short of the size Blender 5.3.1 reports for the real networks,
  by an amount that follows the Vector Math and Separate XYZ nodes (not found in the source):
  fitted to three of the exact material's networks that do not link (:data:`MEASURED_EXTRA`),
  the estimate is within 0.1 % of all three and of a fourth. Older releases report more for the
  same networks, by a factor fitted to each (:data:`RELEASE_SCALE`, within 0.1 % of every size
  measured): 1.3 % more in 5.0.1, 26 % in 4.5.18, 32 % in 4.2.23 (whose networks are smaller).
  A uniform block may hold 64 KiB (``GL_MAX_UNIFORM_BLOCK_SIZE`` of llvmpipe, and of the usual
  desktop drivers, not measured here); past it the shader does not link.
- **Samplers.** Each distinct (image, interpolation, extension) that the network reads is one
  sampler (``gpu_node_graph_add_texture``), beside EEVEE's own in the same shader; together
  they must fit the GPU's fragment-shader texture units
  (``gpu.capabilities.max_textures_frag_get``). Measured on llvmpipe (32 units): in 5.3.1 30
  images link, 31 do not, and EEVEE says "uses too many samplers. (33/32)", so its own are 2;
  in 4.2.23, 4.5.18 and 5.0.1 32 link and 33 do not ("Too many fragment shader texture
  samplers"): none.

A material that fails either renders in EEVEE's error colour, with the reason only in the
console, so :func:`check` refuses it with the reason instead.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

import bpy

from ...fitting.stack import Stack

#: ``GL_MAX_UNIFORM_BLOCK_SIZE`` (bytes) of llvmpipe and the usual desktop drivers.
UNIFORM_BLOCK_BYTES = 65536
#: Samplers of EEVEE's own in a material's deferred surface shader, by release (measured, module
#: docs); a release not measured is taken to have the most of them.
EEVEE_SAMPLERS = {(4, 2): 0, (4, 5): 0, (5, 0): 0, (5, 3): 2}
#: Fragment-shader texture units where ``gpu.capabilities`` cannot be asked (no GPU context):
#: llvmpipe's, the smallest of the drivers measured.
DEFAULT_TEXTURE_UNITS = 32
#: Bytes per node of these types beyond the count of their inputs, fitted to the sizes Blender
#: 5.3.1 reports (docs/rendering.md, "Limits": residuals of at most 96 bytes).
MEASURED_EXTRA = {"ShaderNodeVectorMath": 24, "ShaderNodeSeparateXYZ": 34}
#: The size each release reports over the count fitted to 5.3.1, fitted to the same networks
#: there (docs/rendering.md, "Limits"); a release not measured takes the newest measured one
#: before it.
RELEASE_SCALE = {(4, 2): 1.318, (4, 5): 1.2585, (5, 0): 1.013, (5, 3): 1.0}
#: The release whose networks :data:`MEASURED_EXTRA` was fitted to.
FITTED_RELEASE = (5, 3)
#: Bytes an estimate may be short by there (the fit's residuals, rounded up); the fraction by
#: which it may be short in the other releases measured (their scale's residuals, at most
#: 0.1 %, rounded up), and in releases not measured.
ESTIMATE_MARGIN = 128
MEASURED_RELEASE_MARGIN = 0.002
OTHER_RELEASE_MARGIN = 0.02
#: Socket types whose unlinked value is a uniform.
_UNIFORM_TYPES = {"RGBA", "VECTOR", "VALUE"}
#: Nodes that do not reach the shader themselves.
_NOT_COMPILED = {"NodeGroupInput", "NodeGroupOutput", "NodeReroute", "NodeFrame"}
_IMAGE_NODES = {"ShaderNodeTexImage", "ShaderNodeTexEnvironment"}


class ShaderLimitError(ValueError):
    """A material whose EEVEE shader would exceed one of the GPU's limits."""


@dataclass(frozen=True)
class ShaderCost:
    """What a node network asks of EEVEE: the bytes of its uniform block and its samplers."""

    uniform_bytes: int
    samplers: int

    def over(self, texture_units: int | None = None) -> list[str]:
        """The limits this network exceeds, each as a sentence (none: it compiles)."""
        units = texture_units or texture_units_available()
        reasons = []
        if self.uniform_bytes + estimate_margin(self.uniform_bytes) > UNIFORM_BLOCK_BYTES:
            reasons.append(f"its node values need a uniform block of about {self.uniform_bytes:,} bytes, "
                           f"more than the GPU's {UNIFORM_BLOCK_BYTES:,}")
        own = eevee_samplers()
        if self.samplers + own > units:
            reasons.append(f"it reads {self.samplers} images, and with EEVEE's own {own} that is "
                           f"more than the GPU's {units} texture units")
        return reasons


def _release() -> tuple[int, int]:
    return tuple(bpy.app.version[:2])


def _release_scale() -> float:
    """:data:`RELEASE_SCALE` of the running release, or of the newest measured release before it
    (the oldest measured where none is)."""
    older = [release for release in RELEASE_SCALE if release <= _release()]
    return RELEASE_SCALE[max(older) if older else min(RELEASE_SCALE)]


def eevee_samplers() -> int:
    """The samplers of EEVEE's own in a material's shader in the running release."""
    return EEVEE_SAMPLERS.get(_release(), max(EEVEE_SAMPLERS.values()))


def estimate_margin(uniform_bytes: int) -> int:
    """Bytes by which an estimate of ``uniform_bytes`` may fall short in the running release."""
    if _release() == FITTED_RELEASE:
        return ESTIMATE_MARGIN
    return math.ceil((MEASURED_RELEASE_MARGIN if _release() in RELEASE_SCALE else OTHER_RELEASE_MARGIN)
                     * uniform_bytes)


def texture_units_available() -> int:
    """The fragment shader's texture units of the running GPU, where Blender can tell."""
    try:
        import gpu

        return gpu.capabilities.max_textures_frag_get()
    except (ImportError, SystemError, RuntimeError):  # no GPU context (background, before a render)
        return DEFAULT_TEXTURE_UNITS


def shader_cost(tree: bpy.types.NodeTree) -> ShaderCost:
    """The :class:`ShaderCost` of ``tree``'s nodes (module docs)."""
    uniforms: Counter[str] = Counter()
    images: set[tuple] = set()
    _count(tree, uniforms, images)
    floats = uniforms["VALUE"] + 1  # + the Cryptomatte hash
    vec3 = uniforms["VECTOR"]
    size = 16 * (uniforms["RGBA"] + vec3) + 4 * max(floats - vec3, 0) + uniforms["extra"]
    return ShaderCost(16 * math.ceil(size * _release_scale() / 16), len(images))


def _count(tree: bpy.types.NodeTree, uniforms: Counter, images: set) -> None:
    for node in tree.nodes:
        if node.mute or node.bl_idname in _NOT_COMPILED:
            continue
        uniforms["extra"] += MEASURED_EXTRA.get(node.bl_idname, 0)
        if node.bl_idname == "ShaderNodeGroup" and node.node_tree is not None:
            _count(node.node_tree, uniforms, images)
        if node.bl_idname in _IMAGE_NODES and node.image is not None:
            images.add((node.image.name, node.interpolation, node.extension))
        for socket in node.inputs:
            if socket.type in _UNIFORM_TYPES and not socket.is_linked and not socket.hide_value:
                uniforms[socket.type] += 1


def describe_stack(stack: Stack) -> str:
    """The stack in a few words: its representation, channels and lobes."""
    lobes = stack.lobes if stack.representation == "linear" else stack.lobes[0]
    names = " + ".join(lobe.type + (f" ({lobe.options['distribution']})" if "distribution" in lobe.options else "")
                       for lobe in lobes)
    return f"the {stack.representation} {stack.channels}-channel stack {names}"


def check(cost: ShaderCost, material_name: str, stack: Stack) -> None:
    """Raise :class:`ShaderLimitError` naming the material, the stack and each limit exceeded,
    if ``cost`` does not fit the GPU."""
    reasons = cost.over()
    if reasons:
        raise ShaderLimitError(
            f"{material_name!r} was left as it is: EEVEE cannot compile the exact material of "
            f"{describe_stack(stack)} in this scene: {'; '.join(reasons)}. Use Native Material to render "
            "it in EEVEE (Blender's own BSDF nodes, any number of lights), or light it with fewer lights "
            "or without the world image")
