"""Run functions of (wi, wo, inputs) through Blender and moderngl, one value per case.

Every backend gets the same float32 cases and gives back an (N, C) array:

- :func:`render_blocks`: a render (Cycles with OSL or SVM, or EEVEE) in which each pixel is
  one case. A grid of unit quads, one per pixel, under an orthographic camera; each quad
  carries its case as face attributes, read by Attribute nodes into the material under test,
  which emits the value. One sample, a box pixel filter far narrower than a pixel (the sample
  stays inside its quad), no denoising, clamping or view transform; read back from a 32-bit
  float EXR. Case k of the grid sits at column ``k % width`` and row ``k // width`` from the
  bottom, which is where Blender's image pixels (rows bottom to top) put it.
- :func:`geometry_nodes_eval`: a geometry-nodes evaluator as a modifier on a point cloud
  whose positions are wo and whose point attributes are wi and every input.
- :func:`glsl_eval`: a GLSL 4.3 compute shader run by moderngl on EGL (Mesa llvmpipe).

EEVEE keeps its film in half floats (measured: 512.25 comes back as 512), so an EEVEE
material emits each value split into three parts that half floats hold exactly
(:func:`split_emission`, :func:`join_split`), one case and channel per pixel; and it reads only
14 attributes of a mesh, so node-group materials read their inputs :func:`packed` in vectors.
"""

from __future__ import annotations

import importlib
import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import bpy
import numpy as np

#: The installed extension's module, as Blender names a package of the user repository.
EXTENSION = "bl_ext.user_default.brdf_workbench"
#: Face attribute holding each case's index, which the mapping checks read back.
CASE_INDEX = "case_index"
#: Per-case power of two that brings a value near 1 before :func:`split_emission` (exact).
SPLIT_SCALE = "split_scale"
#: Integer parts of the split: a value v near 1 is emitted as (floor(512 v), floor(2048 r), r')
#: with r = frac(512 v) and r' = frac(2048 r): integers below 2048 and a fraction, all exact in
#: half floats but the last, whose rounding (2^-12) costs 2^-32 of v.
_SPLIT = (512.0, 2048.0)

#: (backend, subject) -> worst errors, filled by the equality tests, printed by conftest.
MEASURED: dict[tuple[str, str], dict[str, float]] = {}


@dataclass(frozen=True)
class Cases:
    """N cases in float32: directions (N, 3) and named per-case values (N,) or (N, 3)."""

    wi: np.ndarray
    wo: np.ndarray
    inputs: Mapping[str, np.ndarray]

    def __post_init__(self):
        for name, values in {"wi": self.wi, "wo": self.wo, **self.inputs}.items():
            if np.asarray(values).dtype != np.float32:
                raise TypeError(f"case values are float32 (what Blender stores); {name} is not")

    def __len__(self) -> int:
        return len(self.wi)

    def attributes(self) -> dict[str, np.ndarray]:
        return {"wi": self.wi, "wo": self.wo, **self.inputs}


# ---------------------------------------------------------------------------------------------
# Blender state


def enabled(module: str) -> bool:
    """Whether the add-on or extension ``module`` is enabled and loaded."""
    import addon_utils  # importable once bpy is

    return addon_utils.check(module)[1]


def reset_blender(module: str | None = EXTENSION) -> None:
    """Factory settings with an empty file, Cycles enabled, and ``module`` (an add-on or
    extension) enabled again if the reset turned it off."""
    import addon_utils

    bpy.ops.wm.read_factory_settings(use_empty=True)
    addon_utils.enable("cycles", default_set=True)
    if module is not None and not enabled(module) and \
            addon_utils.enable(module, default_set=True, handle_error=_reraise) is None:
        raise RuntimeError(f"could not enable {module}")


def _reraise(error: BaseException) -> None:
    raise error


def extension_module(name: str = ""):
    """A module of the installed extension, e.g. ``extension_module("brdf_addon.nodes.node_groups")``."""
    return importlib.import_module(f"{EXTENSION}.{name}" if name else EXTENSION)


# ---------------------------------------------------------------------------------------------
# Renders: one case per pixel


def grid_scene(engine: str, width: int, height: int, osl: bool = False) -> bpy.types.Scene:
    """The current scene emptied and set up for exact per-pixel read-back, with an orthographic
    camera over ``width`` x ``height`` unit quads whose lower-left corner is the origin.
    ``engine``: "CYCLES" or "EEVEE" (whose id depends on the Blender version)."""
    scene = bpy.context.scene
    for obj in list(scene.collection.objects):
        bpy.data.objects.remove(obj)
    render = scene.render
    render.engine = engine if engine == "CYCLES" else extension_module("brdf_addon.compat").EEVEE
    render.resolution_x, render.resolution_y = width, height
    render.resolution_percentage = 100
    render.film_transparent = False
    render.use_compositing = False
    render.use_sequencer = False
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.view_settings.exposure = 0.0
    scene.view_settings.gamma = 1.0
    scene.world = bpy.data.worlds.new("black")
    scene.world.color = (0.0, 0.0, 0.0)
    if scene.world.node_tree is not None:  # Blender 5: a new world has a grey Background node
        background = scene.world.node_tree.nodes.get("Background")
        if background is not None:
            background.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
    if engine == "CYCLES":
        cycles = scene.cycles
        cycles.device = "CPU"
        cycles.shading_system = osl
        cycles.samples = 1
        cycles.use_adaptive_sampling = False
        cycles.use_denoising = False
        cycles.pixel_filter_type = "BOX"
        cycles.filter_width = 0.01  # the minimum: the sample lands within 0.005 px of the centre
        cycles.sample_clamp_direct = 0.0
        cycles.sample_clamp_indirect = 0.0
        cycles.max_bounces = 0
        cycles.seed = 0
    else:
        scene.eevee.taa_render_samples = 1
        render.filter_size = 0.0

    camera = bpy.data.objects.new("grid camera", bpy.data.cameras.new("grid camera"))
    scene.collection.objects.link(camera)
    camera.data.type = "ORTHO"
    camera.data.sensor_fit = "AUTO"  # ortho_scale spans the longer image side
    camera.data.ortho_scale = float(max(width, height))
    camera.data.clip_start, camera.data.clip_end = 0.1, 10.0
    camera.location = (width / 2.0, height / 2.0, 5.0)
    camera.rotation_euler = (0.0, 0.0, 0.0)  # looking down -z, image up along +y
    scene.camera = camera
    return scene


def grid_object(scene: bpy.types.Scene, width: int, height: int, attributes: Mapping[str, np.ndarray],
                material_index: np.ndarray, materials: Sequence[bpy.types.Material]) -> bpy.types.Object:
    """``width`` x ``height`` unit quads, face k = row * width + column spanning [column,
    column + 1] x [row, row + 1]. ``attributes`` (a value or 3-vector per case, zero beyond the
    cases) become face attributes, with :data:`CASE_INDEX` (the case's index in the grid)
    unless given; ``material_index`` picks
    each case's material."""
    nx, ny = width + 1, height + 1
    gx, gy = np.meshgrid(np.arange(nx, dtype=np.float32), np.arange(ny, dtype=np.float32))
    co = np.stack([gx.ravel(), gy.ravel(), np.zeros(nx * ny, np.float32)], axis=-1)
    col, row = np.meshgrid(np.arange(width), np.arange(height))
    corner = (row * nx + col).ravel()
    faces = width * height

    mesh = bpy.data.meshes.new("grid")
    mesh.vertices.add(nx * ny)
    mesh.vertices.foreach_set("co", co.ravel())
    mesh.loops.add(4 * faces)
    loops = np.stack([corner, corner + 1, corner + 1 + nx, corner + nx], axis=-1)
    mesh.loops.foreach_set("vertex_index", loops.ravel().astype(np.int32))
    mesh.polygons.add(faces)
    mesh.polygons.foreach_set("loop_start", (4 * np.arange(faces)).astype(np.int32))
    mesh.update(calc_edges=True)
    assert not mesh.validate(), "the grid mesh was invalid"

    n = len(material_index)
    for name, values in {CASE_INDEX: np.arange(n, dtype=np.float32), **attributes}.items():
        padded = np.zeros((faces,) + np.shape(values)[1:], np.float32)
        padded[:n] = values
        kind, key = ("FLOAT_VECTOR", "vector") if padded.ndim == 2 else ("FLOAT", "value")
        mesh.attributes.new(name, kind, "FACE").data.foreach_set(key, padded.ravel())
    for material in materials:
        mesh.materials.append(material)
    index = np.zeros(faces, np.int32)
    index[:n] = material_index
    mesh.polygons.foreach_set("material_index", index)

    obj = bpy.data.objects.new("grid", mesh)
    scene.collection.objects.link(obj)
    return obj


def render_exr(scene: bpy.types.Scene, path: Path) -> np.ndarray:
    """Render to a 32-bit float EXR at ``path`` with the add-on's own read-back; its RGBA pixels
    (height, width, 4), rows from the bottom."""
    return extension_module("brdf_addon.lab.render_scene").render(scene, path).pixels[::-1]


def render_blocks(engine: str, blocks: Sequence[tuple[bpy.types.Material, Cases]], path: Path,
                  width: int = 256, osl: bool = False) -> list[np.ndarray]:
    """One render of every block's cases, each block under its own material; per block its
    pixels (n, 4) in case order. Attributes a block lacks are 0 on its faces; a block that
    brings its own :data:`CASE_INDEX` (its index within the block) has it emitted by materials
    that show the index, so a caller can check where every pixel came from."""
    n = sum(len(cases) for _, cases in blocks)
    height = math.ceil(n / width)
    scene = grid_scene(engine, width, height, osl)
    names = sorted({name for _, cases in blocks for name in cases.attributes()})
    attributes = {}
    for name in names:
        shape = next(np.shape(c.attributes()[name])[1:] for _, c in blocks if name in c.attributes())
        attributes[name] = np.concatenate([
            c.attributes().get(name, np.zeros((len(c),) + shape, np.float32)) for _, c in blocks
        ])
    material_index = np.concatenate([np.full(len(c), k, np.int32) for k, (_, c) in enumerate(blocks)])
    grid_object(scene, width, height, attributes, material_index, [m for m, _ in blocks])
    pixels = render_exr(scene, path).reshape(-1, 4)[:n]
    starts = np.cumsum([0] + [len(c) for _, c in blocks])
    return [pixels[a:b] for a, b in itertools.pairwise(starts)]


# ---------------------------------------------------------------------------------------------
# Materials


def _new_material(name: str) -> tuple[bpy.types.Material, bpy.types.NodeTree]:
    material = bpy.data.materials.new(name)
    if material.node_tree is None:  # before Blender 5, a material gets its tree on request
        material.use_nodes = True
    material.node_tree.nodes.clear()
    return material, material.node_tree


def _attribute(tree: bpy.types.NodeTree, name: str, vector: bool = False) -> bpy.types.NodeSocket:
    node = tree.nodes.new("ShaderNodeAttribute")
    node.attribute_type = "GEOMETRY"
    node.attribute_name = name
    return node.outputs["Vector" if vector else "Fac"]


def _components(tree: bpy.types.NodeTree, name: str) -> list[bpy.types.NodeSocket]:
    separate = tree.nodes.new("ShaderNodeSeparateXYZ")
    tree.links.new(_attribute(tree, name, vector=True), separate.inputs[0])
    return list(separate.outputs)


def packed(values: Sequence[np.ndarray]) -> dict[str, np.ndarray]:
    """Per-case scalars three to a vector attribute, ``pack0``, ``pack1``, ...: EEVEE reads
    only 14 generic attributes of a mesh (measured on bpy 5.0.1: the 15th and later read 0),
    so a stack's inputs travel in vectors, and under the same names for every stack."""
    values = list(values)
    values += [np.zeros_like(values[0]) if values else np.zeros(0, np.float32)] * (-len(values) % 3)
    return {f"pack{k}": np.stack(values[3 * k:3 * k + 3], axis=-1) for k in range(len(values) // 3)}


def _math(tree: bpy.types.NodeTree, operation: str, a, b=None) -> bpy.types.NodeSocket:
    """A Math node; ``a`` and ``b`` are sockets or numbers."""
    node = tree.nodes.new("ShaderNodeMath")
    node.operation = operation
    for socket, value in zip(node.inputs, (a, b)):
        if isinstance(value, bpy.types.NodeSocket):
            tree.links.new(value, socket)
        elif value is not None:
            socket.default_value = value
    return node.outputs[0]


def _emit(tree: bpy.types.NodeTree, channels: Sequence[bpy.types.NodeSocket | None]) -> None:
    """Surface emission of colour (channels[0], channels[1], channels[2]), strength 1; missing
    channels are 0."""
    combine = tree.nodes.new("ShaderNodeCombineXYZ")  # a vector feeds a colour socket as is
    for k, socket in enumerate(channels):
        if socket is not None:
            tree.links.new(socket, combine.inputs[k])
    emission = tree.nodes.new("ShaderNodeEmission")
    emission.inputs["Strength"].default_value = 1.0
    tree.links.new(combine.outputs[0], emission.inputs["Color"])
    output = tree.nodes.new("ShaderNodeOutputMaterial")
    tree.links.new(emission.outputs[0], output.inputs["Surface"])


def split_emission(tree: bpy.types.NodeTree, value: bpy.types.NodeSocket) -> None:
    """Emit ``value`` times the case's :data:`SPLIT_SCALE` as three parts exact in half floats
    (see :data:`_SPLIT`); every operation is exact in float32 (powers of two, floor, and the
    difference of a number and its floor)."""
    v = _math(tree, "MULTIPLY", value, _attribute(tree, SPLIT_SCALE))
    a = _math(tree, "MULTIPLY", v, _SPLIT[0])
    a_int = _math(tree, "FLOOR", a)
    b = _math(tree, "MULTIPLY", _math(tree, "SUBTRACT", a, a_int), _SPLIT[1])
    b_int = _math(tree, "FLOOR", b)
    _emit(tree, [a_int, b_int, _math(tree, "SUBTRACT", b, b_int)])


def join_split(pixels: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """The values :func:`split_emission` emitted, from pixels (n, 4) and the cases' scales."""
    p = pixels.astype(np.float64)
    return (p[:, 0] + (p[:, 1] + p[:, 2]) / _SPLIT[1]) / _SPLIT[0] / scale


def split_scale(reference: np.ndarray) -> np.ndarray:
    """Per value, the power of two 2^-floor(log2 |reference|) (1 for 0), within float32's range."""
    magnitude = np.abs(np.asarray(reference, np.float64))
    exponent = np.floor(np.log2(np.where(magnitude > 0, magnitude, 1.0)))
    return np.exp2(-np.clip(exponent, -100, 100)).astype(np.float32)


def case_index_material(name: str = "case index") -> bpy.types.Material:
    """Emits (k, k / 2, k + 1/4) for case k: the pixel-to-case mapping check."""
    material, tree = _new_material(name)
    index = _attribute(tree, CASE_INDEX)
    _emit(tree, [index, _math(tree, "MULTIPLY", index, 0.5), _math(tree, "ADD", index, 0.25)])
    return material


def group_material(name: str, group: bpy.types.NodeTree, sockets: Sequence[str],
                   channels: Sequence[str], split: bool = False) -> bpy.types.Material:
    """Attribute nodes -> the shader node group ``group`` -> Emission. The group's ``wi`` and
    ``wo`` read the attributes of those names, and ``sockets`` in order read the values
    :func:`packed` stores. Direct: the outputs ``channels`` are red, green and blue, or for one
    channel red with the case index in green. ``split``: the channel that the case's 0/1
    vector attribute ``mask`` picks, emitted by :func:`split_emission`."""
    material, tree = _new_material(name)
    call = tree.nodes.new("ShaderNodeGroup")
    call.node_tree = group
    for direction in ("wi", "wo"):
        tree.links.new(_attribute(tree, direction, vector=True), call.inputs[direction])
    values = [v for k in range(math.ceil(len(sockets) / 3)) for v in _components(tree, f"pack{k}")]
    for socket, value in zip(sockets, values):
        tree.links.new(value, call.inputs[socket])
    outputs = [call.outputs[c] for c in channels]
    if split:
        assert len(outputs) <= 3, "the mask has three components"
        chosen = None
        for out, mask in zip(outputs, _components(tree, "mask")):
            term = _math(tree, "MULTIPLY", out, mask)
            chosen = term if chosen is None else _math(tree, "ADD", chosen, term)
        split_emission(tree, chosen)
    else:
        _emit(tree, outputs + [_attribute(tree, CASE_INDEX)] if len(outputs) == 1 else outputs)
    return material


def osl_material(name: str, source: str, sockets: Sequence[str]) -> bpy.types.Material:
    """Attribute nodes -> a Script node running ``source`` (an INTERNAL text) -> Surface from
    its closure output ``C``. ``sockets`` name both the attributes and the shader parameters
    they feed."""
    extension_module("brdf_addon.compat").ensure_oslquery()
    # A Script node compiles through the scene's render engine: with EEVEE it stays empty.
    bpy.context.scene.render.engine = "CYCLES"
    material, tree = _new_material(name)
    text = bpy.data.texts.new(f"{name}.osl")
    text.write(source)
    script = tree.nodes.new("ShaderNodeScript")
    script.mode = "INTERNAL"
    script.script = text
    missing = [s for s in [*sockets, "C"] if s not in script.inputs and s not in script.outputs]
    if missing:
        raise RuntimeError(f"OSL shader {name!r} did not compile (no sockets {missing}):\n{source}")
    for attribute in sockets:
        # Scalars through the Vector output's x: under OSL, the Attribute node's Fac of a float
        # attribute is one ulp off in Blender 5.3.1 (exact in 5.0.1); its Vector is exact in both.
        value = _attribute(tree, attribute, vector=True)
        if attribute not in ("wi", "wo"):
            separate = tree.nodes.new("ShaderNodeSeparateXYZ")
            tree.links.new(value, separate.inputs[0])
            value = separate.outputs["X"]
        tree.links.new(value, script.inputs[attribute])
    output = tree.nodes.new("ShaderNodeOutputMaterial")
    tree.links.new(script.outputs["C"], output.inputs["Surface"])
    return material


# ---------------------------------------------------------------------------------------------
# Geometry nodes


def geometry_nodes_eval(group: bpy.types.NodeTree, cases: Cases, sockets: Mapping[str, str],
                        outputs: Sequence[str]) -> np.ndarray:
    """The modifier group ``group`` on a point cloud with positions wo: ``sockets`` maps case
    attributes (stored per point) to the modifier inputs that read them; returns the point
    attributes ``outputs`` of the evaluated mesh, (n, len(outputs))."""
    n = len(cases)
    mesh = bpy.data.meshes.new("cases")
    mesh.vertices.add(n)
    mesh.vertices.foreach_set("co", cases.wo.ravel())
    for name, values in cases.attributes().items():
        if name != "wo":
            kind, key = ("FLOAT_VECTOR", "vector") if values.ndim == 2 else ("FLOAT", "value")
            mesh.attributes.new(name, kind, "POINT").data.foreach_set(key, values.ravel())
    obj = bpy.data.objects.new("cases", mesh)
    bpy.context.scene.collection.objects.link(obj)
    modifier = obj.modifiers.new("evaluate", "NODES")
    modifier.node_group = group
    identifiers = {item.name: item.identifier for item in group.interface.items_tree
                   if item.item_type == "SOCKET" and item.in_out == "INPUT"}
    compat = extension_module("brdf_addon.compat")
    for attribute, socket in sockets.items():
        compat.set_modifier_attribute(modifier, identifiers[socket], attribute)
    evaluated = obj.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
    result = np.empty((len(outputs), n), np.float32)
    for k, name in enumerate(outputs):
        evaluated.attributes[name].data.foreach_get("value", result[k])
    return result.T


# ---------------------------------------------------------------------------------------------
# GLSL through moderngl

_CONTEXT = []


def gl_context():
    """One standalone EGL context for the session (Mesa llvmpipe here)."""
    if not _CONTEXT:
        import moderngl

        _CONTEXT.append(moderngl.create_context(standalone=True, backend="egl", require=430))
    return _CONTEXT[0]


COMPUTE_FRAME = """\
#version 430
layout(local_size_x = 64) in;
layout(std430, binding = 0) readonly buffer Cases {{ float cases[]; }};
layout(std430, binding = 1) writeonly buffer Values {{ float values[]; }};
uniform uint n_cases;

{functions}

void main() {{
    uint i = gl_GlobalInvocationID.x;
    if (i >= n_cases) return;
    uint k = i * {stride}u;
    vec3 wi = vec3(cases[k], cases[k + 1u], cases[k + 2u]);
    vec3 wo = vec3(cases[k + 3u], cases[k + 4u], cases[k + 5u]);
    float f[{channels}];
    {call}
    for (uint c = 0u; c < {channels}u; ++c) values[i * {channels}u + c] = f[c];
}}
"""


def compute_source(functions: str, call: str, n_inputs: int, channels: int) -> str:
    """A compute shader evaluating ``call`` (statements writing ``f[0..channels-1]`` from
    ``wi``, ``wo`` and ``input(j)``) for every case; ``functions`` is the code it calls."""
    body = call
    for j in reversed(range(n_inputs)):  # reversed: input(1) must not match inside input(10)
        body = body.replace(f"input({j})", f"cases[k + {6 + j}u]")
    return COMPUTE_FRAME.format(functions=functions, call=body, stride=6 + n_inputs, channels=channels)


def glsl_eval(functions: str, call: str, cases: Cases, inputs: Sequence[str], channels: int,
              buffers: Mapping[int, tuple[str, np.ndarray]]) -> np.ndarray:
    """:func:`compute_source` compiled and run over ``cases``, whose ``inputs`` are
    ``input(0)``, ``input(1)``, ...; returns (n, channels) float32. ``buffers`` are the tables
    ``functions`` read from storage buffers, bound as a host embedding them binds them:
    ``fitting.backends.glsl.storage_buffers()``, binding -> (table name, float32 entries)."""
    ctx = gl_context()
    columns = [cases.wi, cases.wo] + [cases.inputs[name][:, None] for name in inputs]
    data = np.ascontiguousarray(np.hstack(columns), np.float32)
    n = len(cases)
    with ctx:  # current again: EEVEE renders make their own context current in this process
        shader = ctx.compute_shader(compute_source(functions, call, len(inputs), channels))
        source, values = ctx.buffer(data.tobytes()), ctx.buffer(reserve=4 * n * channels)
        tables = {binding: ctx.buffer(np.asarray(entries, np.float32).tobytes())
                  for binding, (_, entries) in buffers.items()}
        try:
            source.bind_to_storage_buffer(0)
            values.bind_to_storage_buffer(1)
            for binding, table in tables.items():
                table.bind_to_storage_buffer(binding)
            shader["n_cases"] = n
            shader.run(group_x=math.ceil(n / 64))
            return np.frombuffer(values.read(), np.float32).reshape(n, channels).copy()
        finally:
            for buffer in [source, values, *tables.values()]:
                buffer.release()
            shader.release()
