"""Blender's own BSDF nodes rendered so that every pixel is one (wi, wo) pair, and f read back:
the proof that the native lobes (``fitting/lobes/native``) are what Cycles computes.

The scene is :mod:`fitting.render.facet_probe`'s: one small triangle per pixel under an
orthographic camera and one point light of radius 0 that casts no shadows, on a black world.
Each triangle's material is the node of the lobe under test, every socket fed by an Attribute
node from the triangle's own face attributes (``p_<parameter>``: a float, or three floats for
a colour or vector socket, one per channel; the tangent from ``tangent``), so every pixel has
its own parameters. Cycles renders one sample per pixel with no bounces: its first sample goes
through the pixel centre, a point light is sampled exactly, so the render is deterministic and
f = L r^2 / (I cos_i) holds per pixel to float32 precision. EEVEE renders the same scene
(its own approximations, measured, not asserted).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import bpy
import numpy as np

from ...fitting import expr, lobes
from ...fitting.evaluate import Directions, lobe_sample, lobe_value
from ...fitting.lobes.native import ALPHAS, NODES, setup_name, setups, thin_film, versions
from ...fitting.lobes.native.cycles import F82_COS, f82, f82_b_from_tint, metallic_alphas, saturate
from ...fitting.lobes.native.principled import CHANNEL_MAXIMA, channel_maxima
from ...fitting.lobes.native.sheen import albedo as sheen_albedo
from ...fitting.numpy_eval import Program
from ...fitting.render import facet_probe
from .. import compat
from ..nodes import builder, lights
from . import render_scene

TANGENT = "facet_tangent"


def attribute_name(param: str, channels: int = 1) -> str:
    """The face attribute feeding parameter ``param``: ``p_<param>``, or ``p_<param>_rgb`` for
    the three channels of a colour or vector socket (the Principled's IOR is a float, the
    Metallic's a vector: both can share a scene)."""
    return f"p_{param}_rgb" if channels == 3 else f"p_{param}"


@dataclass(frozen=True)
class Variant:
    """One node set-up under test: a native lobe type and its options."""

    lobe: str
    options: Mapping[str, str]

    @property
    def name(self) -> str:
        return setup_name(self.lobe, dict(self.options))


def variants(version: Sequence[int]) -> list[Variant]:
    """Every native node set-up Blender ``version`` has (:func:`fitting.lobes.native.setups`)."""
    return [Variant(lobe_id, options) for lobe_id, options in setups(version)]


def _socket(node: bpy.types.Node, name: str) -> bpy.types.NodeSocket:
    # Sockets by name: bpy 4.x and 5.x name them alike; a disabled duplicate never matches.
    return next(s for s in node.inputs if s.name == name and s.enabled)


def closure_material(variant: Variant) -> bpy.types.Material:
    """A material whose surface is ``variant``'s node, its sockets read from face attributes."""
    spec = NODES[variant.lobe]
    material = bpy.data.materials.new(variant.name)
    tree = builder.cleared(compat.material_tree(material))
    node = tree.nodes.new(spec.node)
    for prop, value in spec.properties(variant.options).items():
        setattr(node, prop, value)
    for param, socket_name in spec.sockets_for(variant.options).items():
        if not spec.has_socket(param, bpy.app.version):
            continue
        socket = _socket(node, socket_name)
        channels = 3 if socket.type in ("RGBA", "VECTOR") else 1
        tree.links.new(_attribute(tree, attribute_name(param, channels), socket.type), socket)
    tangent = [s for s in node.inputs if s.name == "Tangent"]
    if tangent:
        tree.links.new(_attribute(tree, TANGENT, "VECTOR"), tangent[0])
    output = tree.nodes.new("ShaderNodeOutputMaterial")
    tree.links.new(node.outputs[0], output.inputs["Surface"])
    return material


def _attribute(tree: bpy.types.NodeTree, name: str, socket_type: str) -> bpy.types.NodeSocket:
    node = tree.nodes.new("ShaderNodeAttribute")
    node.attribute_type = "GEOMETRY"
    node.attribute_name = name
    return node.outputs[{"RGBA": "Color", "VECTOR": "Vector"}.get(socket_type, "Fac")]


def position_material() -> bpy.types.Material:
    """Emits the shading point's position: what each pixel's ray hit."""
    material = bpy.data.materials.new("hit position")
    tree = builder.cleared(compat.material_tree(material))
    geometry = tree.nodes.new("ShaderNodeNewGeometry")
    emission = tree.nodes.new("ShaderNodeEmission")
    output = tree.nodes.new("ShaderNodeOutputMaterial")
    tree.links.new(geometry.outputs["Position"], emission.inputs["Color"])
    tree.links.new(emission.outputs["Emission"], output.inputs["Surface"])
    return material


def build_scene(scene: bpy.types.Scene, layout: facet_probe.Layout, attributes: Mapping[str, np.ndarray],
                materials: Sequence[bpy.types.Material], material_index: np.ndarray) -> bpy.types.Object:
    """Empty ``scene`` and fill it with the layout's triangles (face attributes ``attributes``,
    per face ``materials[material_index]``), the camera, the light and a black world."""
    render_scene.clear_scene(scene)
    render_scene.film(scene, 1)
    scene.render.resolution_x, scene.render.resolution_y = layout.width, layout.height
    render_scene.black_world(scene)
    n = len(layout.centres)
    mesh = bpy.data.meshes.new("facets")
    mesh.vertices.add(3 * n)
    mesh.vertices.foreach_set("co", layout.corners.reshape(-1).astype(np.float32))
    mesh.loops.add(3 * n)
    mesh.loops.foreach_set("vertex_index", np.arange(3 * n, dtype=np.int32))
    mesh.polygons.add(n)
    mesh.polygons.foreach_set("loop_start", np.arange(0, 3 * n, 3, dtype=np.int32))
    mesh.polygons.foreach_set("loop_total", np.full(n, 3, np.int32))
    mesh.polygons.foreach_set("material_index", np.asarray(material_index, np.int32))
    mesh.polygons.foreach_set("use_smooth", np.zeros(n, bool))  # shading normal = geometric normal
    mesh.update()
    mesh.validate()
    for name, values in {TANGENT: layout.tangents, **attributes}.items():
        values = np.asarray(values, np.float32)
        attribute = mesh.attributes.new(name, "FLOAT" if values.ndim == 1 else "FLOAT_VECTOR", "FACE")
        attribute.data.foreach_set("value" if values.ndim == 1 else "vector", values.reshape(-1))
    for material in materials:
        mesh.materials.append(material)
    obj = bpy.data.objects.new("facets", mesh)
    obj.visible_shadow = False  # no triangle shadows another
    scene.collection.objects.link(obj)
    x, y, top, scale = layout.camera
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    camera.data.type = "ORTHO"
    camera.data.ortho_scale = scale
    camera.data.clip_start = 1e-5
    camera.data.clip_end = top - float(layout.centres[:, 2].min()) + 1.0
    camera.location = (x, y, top)
    scene.collection.objects.link(camera)
    scene.camera = camera
    light = render_scene.add_point_light(scene, tuple(facet_probe.LIGHT), facet_probe.LIGHT_POWER)
    light.data.use_shadow = False
    if hasattr(light.data, "use_soft_falloff"):
        light.data.use_soft_falloff = False
    return obj


def render(scene: bpy.types.Scene, engine: str, path: Path, n: int) -> np.ndarray:
    """RGB radiance (n, 3) of the first ``n`` pixels in Blender's order (rows from the bottom);
    ``engine`` is ``"CYCLES"`` or ``"EEVEE"`` (whichever id the running Blender gives it)."""
    if engine == "CYCLES":
        render_scene.use_cycles(scene, 1, False)
        scene.cycles.light_sampling_threshold = 0.0
        scene.cycles.blur_glossy = 0.0
    else:
        engines = scene.render.bl_rna.properties["engine"].enum_items.keys()
        scene.render.engine = "BLENDER_EEVEE_NEXT" if "BLENDER_EEVEE_NEXT" in engines else "BLENDER_EEVEE"  # 4.x
        scene.eevee.taa_render_samples = 1
        lights.exact_eevee_lights(scene)
    pixels = render_scene.render(scene, path).pixels[::-1]
    return pixels.reshape(-1, 4)[:n, :3].astype(np.float64)


@dataclass(frozen=True)
class Measured:
    """One variant's pixels: the pairs as rendered (local frames), their parameters (a float
    array per scalar parameter, (n, 3) per colour or vector one) and f per channel (n, 3)."""

    variant: Variant
    wi: np.ndarray
    wo: np.ndarray
    params: Mapping[str, np.ndarray]
    f: np.ndarray

    def channel_params(self, channel: int) -> dict[str, np.ndarray]:
        """The parameters of colour channel ``channel``: every lobe is one channel's."""
        return {name: (v[:, channel] if v.ndim == 2 else v).astype(np.float64) for name, v in self.params.items()}


def measure(scene: bpy.types.Scene, engines: Sequence[str], cases: Sequence[tuple[Variant, np.ndarray, np.ndarray, Mapping[str, np.ndarray]]],
            out_dir: Path, width: int = 100) -> dict[str, list[Measured]]:
    """Render every case set (variant, wi, wo, params) in one scene per engine; per engine a
    :class:`Measured` per case set (:func:`measure_materials` with each variant's node fed
    from the cases' face attributes)."""
    sizes = [len(c[1]) for c in cases]
    keys = sorted({(name, np.ndim(values)) for c in cases for name, values in c[3].items()})
    attributes = {}
    for name, ndim in keys:
        channels = 3 if ndim == 2 else 1
        attributes[attribute_name(name, channels)] = np.concatenate([
            np.asarray(c[3][name], np.float32) if name in c[3] and np.ndim(c[3][name]) == ndim
            else np.zeros((size, 3) if channels == 3 else (size,), np.float32)
            for c, size in zip(cases, sizes)])
    index = np.repeat(np.arange(len(cases), dtype=np.int32), sizes)
    wi_px, wo_px, f = measure_materials(scene, engines, [closure_material(c[0]) for c in cases], index,
                                        np.concatenate([c[1] for c in cases]), np.concatenate([c[2] for c in cases]),
                                        out_dir, width, attributes)
    starts = np.cumsum([0, *sizes])
    return {engine: [Measured(c[0], wi_px[a:b], wo_px[a:b], {name: np.asarray(v, np.float32) for name, v in c[3].items()},
                              f[engine][a:b]) for c, a, b in zip(cases, starts[:-1], starts[1:])]
            for engine in engines}


def measure_materials(scene: bpy.types.Scene, engines: Sequence[str], materials: Sequence[bpy.types.Material],
                      index: np.ndarray, wi: np.ndarray, wo: np.ndarray, out_dir: Path, width: int = 100,
                      attributes: Mapping[str, np.ndarray] | None = None
                      ) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Pair k (wi, wo) rendered with ``materials[index[k]]`` in one scene per engine: the pairs
    as rendered (wi, wo, local frames) and per engine f (n, 3). The pairs are recomputed from
    the hit points of a Cycles position render (the camera's pixel centres are exact to
    float32, but a grazing triangle turns that rounding into a visible step along the ray),
    and shared by every engine."""
    n = len(wi)
    layout = facet_probe.place(wi, wo, width)
    obj = build_scene(scene, layout, attributes or {}, [*materials, position_material()],
                      np.full(n, len(materials), np.int32))
    points = render(scene, "CYCLES", Path(out_dir) / "positions.exr", n)
    wi_px, wo_px, r2 = facet_probe.pairs_at(layout, points, layout.tangents.astype(np.float32))
    obj.data.polygons.foreach_set("material_index", np.asarray(index, np.int32))
    obj.data.update()
    f = {engine: facet_probe.brdf_from_radiance(render(scene, engine, Path(out_dir) / f"{engine.lower()}.exr", n),
                                                wi_px, r2) for engine in engines}
    return wi_px, wo_px, f


# ---------------------------------------------------------------------------------------------
# Cases and the comparison

#: Parameter values every case set visits (clipped to the parameter's range): the ends of the
#: sockets' ranges and the thresholds where Cycles switches form (Lambert below roughness 1e-5,
#: isotropic at |anisotropy| <= 1e-4, a mirror at alpha_x alpha_y <= 2e-10: roughness 0.0037
#: is one, 0.004 is not), and sharp lobes (roughness 0.004 to 0.05; with anisotropy 3e-4 they
#: take Cycles' anisotropic branch, which keeps its precision, see :func:`cycles_rounding`).
EXTREMES = {
    "roughness": (0.0, 1e-6, 0.0037, 0.004, 0.02, 0.05, 1.0),
    "anisotropy": (-1.0, -0.99, 0.0, 1e-4, 3e-4, 0.5, 1.0),
    "rotation": (0.0, 0.5, 1.0),
    "base_color": (0.0, 0.5, 1.0),
    "edge_tint": (0.0, 1.0),
    "ior": (0.2, 1.5, 20.0),
    "extinction": (0.0, 3.0, 20.0),
    "metallic": (0.0, 1e-5, 1.0),
    "ior_level": (0.0, 0.5, 1.0),
    "specular_tint": (0.0, 1.0),
    "anisotropic": (0.0, 1.0),
    "anisotropic_rotation": (0.0, 1.0),
    "coat_weight": (0.0, 1.0),
    "coat_roughness": (0.0, 0.03, 1.0),
    "coat_ior": (1.0, 1.5, 4.0),
    "coat_tint": (0.0, 1.0),
    "sheen_weight": (0.0, 1.0),
    "sheen_roughness": (0.0, 1.0),
    "sheen_tint": (0.0, 1.0),
    "diffuse_roughness": (0.0, 1.0),
    "specular_tint_max": (1.0,),
    "specular_tint_max_all": (1.0,),
    "sheen_tint_max": (1.0,),
    # No film, either side of the 0.1 nm cutoff (the attribute path may move a value by an
    # ulp), the sub-nanometre blend, thin to thick films; film indices below and above the bases'.
    "thin_film_thickness": (0.0, 0.09, 0.11, 0.5, 100.0, 350.0, 800.0),
    "thin_film_ior": (1.0, 1.33, 2.0, 3.0),
    "channel": (0.0,),
    "specular_tint_0": (1.0,),
    "specular_tint_1": (1.0,),
    "specular_tint_2": (1.0,),
}
#: Where a parameter's range is wider than the sockets' useful one, the uniform draws' range.
TYPICAL = {"ior": (0.05, 5.0), "extinction": (0.0, 6.0), "thin_film_thickness": (0.0, 1500.0),
           "thin_film_ior": (1.0, 3.0)}
#: Share of values drawn from EXTREMES; the rest are uniform over the range.
EXTREME_SHARE = 0.3
#: f (1/sr) above which agreement is relative.
TINY_F = 1e-4


def draw_cases(variant: Variant, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, dict]:
    """``n`` pairs (wi, wo) and parameters for ``variant``. Parameters: uniform over their
    range (``TYPICAL`` where given), 30 % from ``EXTREMES``; colour and vector sockets get three
    independent channels. wo (the view): cos-uniform, a quarter grazing (80 to 89.9 degrees).
    wi (the light): 40 % cos-uniform, 10 % grazing, 45 % drawn from the lobe's own sampler
    about wo (so sharp lobes are seen where they are not negligible), 5 % below the horizon."""
    lobe = lobes.get(variant.lobe)
    colour = set(_vector_params(variant))
    params = {}
    for p in lobe.params:
        shape = (n, 3) if p.name in colour else (n,)
        lo, hi = TYPICAL.get(p.name, (p.lo, p.hi))
        lo, hi = max(lo, p.lo), min(hi, p.hi)
        uniform = rng.uniform(lo, hi, shape)
        extremes = np.clip(EXTREMES[p.name], p.lo, p.hi)
        params[p.name] = np.where(rng.random(shape) < EXTREME_SHARE, rng.choice(extremes, shape), uniform)
    spec = NODES[variant.lobe]
    for p in lobe.params:  # sockets the running node lacks stay at their default
        if p.name in spec.sockets and not spec.has_socket(p.name, bpy.app.version):
            params[p.name] = np.full(params[p.name].shape, p.default)
    if "channel" in params:  # each channel's lobe reads its own sensitivity
        params["channel"] = np.tile(np.arange(3.0), (n, 1))
    if CHANNEL_MAXIMA[0] in params:  # the Principled's largest tint channels follow from its sockets
        params.update(channel_maxima(params["specular_tint"], params["sheen_tint"], params["coat_weight"],
                                     params["coat_tint"], variant.options[versions.OPTION]))
    wo = _directions(rng, n, grazing=0.25)
    wi = _directions(rng, n, grazing=0.1)
    kind = rng.random(n)
    sampled = kind < 0.45
    channel = {name: v[:, 0] if v.ndim == 2 else v for name, v in params.items()}
    drawn = lobe_sample(variant.lobe, {k: v[sampled] for k, v in channel.items()}, wo[sampled],
                        rng.random((int(sampled.sum()), 2)), variant.options)
    wi[sampled] = drawn / np.linalg.norm(drawn, axis=-1, keepdims=True)
    below = kind > 0.95
    wi[below, 2] = -np.abs(wi[below, 2])
    for _ in range(100):  # pairs too close to (anti)parallel for the probe are drawn again
        gamma = np.arccos(np.clip(np.sum(wi * wo, axis=-1), -1.0, 1.0))
        bad = (gamma < 1.5 * facet_probe.MIN_GAMMA) | (gamma > np.pi - 1.5 * facet_probe.MIN_GAMMA)
        if not bad.any():
            break
        wi[bad] = _directions(rng, int(bad.sum()), grazing=0.1)
    return wi, wo, {name: v.astype(np.float32) for name, v in params.items()}


def default_params(variant: Variant, n: int) -> dict[str, np.ndarray]:
    """Every parameter of ``variant`` at its default for ``n`` pixels (three channels for colour
    and vector sockets): what a measurement sets before the few it varies."""
    colour = set(_vector_params(variant))
    return {p.name: np.full((n, 3) if p.name in colour else (n,), p.default, np.float32)
            for p in lobes.get(variant.lobe).params}


def _vector_params(variant: Variant) -> tuple[str, ...]:
    """Parameters whose socket is a colour or a vector: one lobe per channel."""
    return NODES[variant.lobe].colour


def _directions(rng: np.random.Generator, n: int, grazing: float) -> np.ndarray:
    """Unit vectors over the upper hemisphere, uniform in cos theta; a share ``grazing`` of
    them between 80 and 89.9 degrees from the normal."""
    z = rng.uniform(0.0, 1.0, n)
    near = rng.random(n) < grazing
    z[near] = np.cos(np.radians(rng.uniform(80.0, 89.9, int(near.sum()))))
    z = np.maximum(z, math.cos(math.radians(89.9)))
    phi = rng.uniform(0.0, 2.0 * math.pi, n)
    s = np.sqrt(1.0 - z * z)
    return np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=-1)


def reference(measured: Measured, dtype=np.float64) -> np.ndarray:
    """The lobe's f (n, 3) at the measured pairs, one channel's parameters per channel,
    evaluated in ``dtype``."""
    dirs = Directions(measured.wi, measured.wo, dtype)
    return np.stack([lobe_value(measured.variant.lobe, {k: v.astype(dtype) for k, v in measured.channel_params(c).items()},
                                dirs, measured.variant.options) for c in range(3)], axis=-1).astype(np.float64)


#: Float32 error of 1 - cos^2(theta_h) in Cycles' isotropic microfacet branch: cos_NH comes
#: from a normalised sum and a dot product, each a few ulps of 1 (2^-24) off; 8 ulps, doubled.
COS2_ERROR = 2.0 * 8.0 * 2.0**-24
#: How far (rad) Cycles' directions may be from the pairs: its normal is the cross product of
#: float32 edges, its tangent frame two float32 cross products more, its light direction
#: L - P in float32, each a few ulps off; 16 ulps together (measured: with 8, the sharpest
#: grazing lobes, roughness 0.004 stretched by anisotropy to alpha 1e-7 with f ~ 1e12, fell up
#: to 2.2 times outside).
DIRECTION_ERROR = 16.0 * 2.0**-24
#: Float32 error of an F82 Fresnel value near 0: a difference of two terms near 1, 4 ulps of 1.
FRESNEL_ERROR = 4.0 * 2.0**-24


def cycles_rounding(measured: Measured, ref: np.ndarray) -> np.ndarray:
    """The absolute error (n, 3) Cycles' own float32 evaluation can commit at each value, beyond
    which no lobe can agree with it. Two parts:

    - cancellation: where alpha_x == alpha_y Cycles evaluates D from cos_NH alone (``bsdf_D``),
      and 1 - cos^2 cancels near the mirror direction. With q = 1 - c^2 + alpha^2 c^2 off by up
      to COS2_ERROR either way (but never below alpha^2 c^2), GGX's D ~ q^-2 can be up to
      (q / max(q - COS2_ERROR, alpha^2 c^2))^2 times larger or (q / (q + COS2_ERROR))^2 times
      smaller, and Beckmann's exp(-(1 - c^2) / (c^2 alpha^2)) up to
      exp(min(COS2_ERROR, 1 - c^2) / (c^2 alpha^2)) times larger or
      exp(-COS2_ERROR / (c^2 alpha^2)) times smaller (the Principled's coat, metallic and
      specular layers: the largest of theirs); nothing for other closures and for the
      anisotropic branch, which works with the half vector's components;
    - F82: near its zero (edge tint 0) the F82 Fresnel is a difference of two terms near 1
      that float32 keeps to FRESNEL_ERROR; under a thin film that error of the model's value
      at 82 degrees moves the film's reflectance (as far as the film moves when it does),
      and the film's own value is kept to FRESNEL_ERROR;
    - sheen: where the albedo read from the (measured) table is within a factor of 2 of the 1e-5
      below which Cycles drops the closure, either side may drop it;
    - Principled: where a Coat Tint channel's tint^(1 / cos_t) is lost to float32 under a Coat
      Weight of 1, Cycles' layering leaves that channel out of its maximum; and a layer whose
      weight averaged over the channels is under 1e-5 is not made (2e-5 for the diffuse);
    - evaluation: twice the difference between the lobe evaluated in float32 and in float64,
      what float32 arithmetic costs the formula at this point (sums of nearly opposite
      directions, large exponents);
    - direction: how much f moves when wi or wo turns by DIRECTION_ERROR about either tangent
      axis (the larger move either way, summed): what float32 directions cost a sharp lobe."""
    bound = np.zeros(ref.shape)
    lobe = measured.variant.lobe
    h = measured.wi + measured.wo
    c2 = h[:, 2] ** 2 / np.sum(h * h, axis=-1)
    if lobe in ALPHAS:
        alphas = Program(list(ALPHAS[lobe](expr.var("roughness"), expr.var("anisotropy"))))
        beckmann = measured.variant.options.get("distribution") == "beckmann"
        for channel in range(3):
            p = measured.channel_params(channel)
            ax, ay = alphas({"roughness": p["roughness"], "anisotropy": p["anisotropy"]})
            bound[:, channel] = _cancellation(c2, ax, ay, beckmann) * ref[:, channel]
    if lobe == "blender_metallic_f82":
        # F = saturate(mix(f0, 1, s^5) - b cos s^6) cancels towards 0 where the tint is small:
        # float32 leaves it FRESNEL_ERROR off, that is FRESNEL_ERROR / F relatively.
        # Under a film the value is the film's over a conductor built from F0 and the model's
        # value g at 82 degrees (thin_film.f82_tint): g carries that FRESNEL_ERROR into the
        # film, which may cancel towards 0 where the film's reflections interfere.
        f0 = saturate(expr.var("base_color"))
        b = f82_b_from_tint(f0, saturate(expr.var("edge_tint")))
        film = {name: expr.var(name) for name in ("thin_film_thickness", "thin_film_ior", "channel")}
        g = f82(F82_COS, f0, b)
        fresnel = Program([expr.select(thin_film.on(film), thin_film.f82_tint(film, expr.var("c"), f0, g + offset),
                                       f82(expr.var("c"), f0, b)) for offset in (0.0, FRESNEL_ERROR, -FRESNEL_ERROR)])
        cos_d = np.sum(h * measured.wi, axis=-1) / np.linalg.norm(h, axis=-1)
        for channel in range(3):
            p = measured.channel_params(channel)
            value, up, down = (np.broadcast_to(np.asarray(v, np.float64), cos_d.shape) for v in
                               fresnel({"c": cos_d, **{k: p[k] for k in ("base_color", "edge_tint", *film)}}))
            moved = np.maximum(np.abs(up - value), np.abs(down - value))
            bound[:, channel] += (FRESNEL_ERROR + moved) / np.maximum(value, 1e-30) * ref[:, channel]
    if lobe == "blender_sheen":
        # Cycles drops the closure where the albedo it reads is below 1e-5; our table, measured,
        # puts that edge within a few 1e-6: near it f may be 0 on one side and not the other.
        albedo = Program([sheen_albedo(expr.var("mu"), expr.var("r"))])
        for channel in range(3):
            (value,) = albedo({"mu": measured.wo[:, 2], "r": measured.channel_params(channel)["roughness"]})
            bound[:, channel] += np.where(np.asarray(value) < 2e-5, ref[:, channel], 0.0)
    if lobe == "blender_principled":
        # Its coat (always isotropic) and its metallic and specular layers (where Anisotropic is
        # 0) are GGX closures: the cancellation of the one whose peak this is, the largest.
        p = measured.channel_params(0)
        coat_alpha = np.clip(p["coat_roughness"], 0.0, 1.0) ** 2
        coat = np.where(p["coat_weight"] > 1e-5, _cancellation(c2, coat_alpha, coat_alpha, False), 0.0)
        alphas = Program(list(metallic_alphas(expr.var("roughness"), expr.var("anisotropic"))))
        base = _cancellation(c2, *alphas({"roughness": p["roughness"], "anisotropic": p["anisotropic"]}), False)
        bound += np.maximum(coat, base)[:, None] * ref
        # With a Coat Weight of 1 a Coat Tint channel weighs what lies below by
        # mix(1, tint^(1 / cos_t), 1) = 1 + (tint^(1 / cos_t) - 1), which float32 rounds to 0
        # once tint^(1 / cos_t) is under 2^-25: the layering's maximum then skips the channel
        # (channel_maxima leaves out only tints that are exactly 0) and the layers below may get
        # any weight between. Such pixels are Cycles' float32, not a formula: none is asserted.
        coat_ior = np.maximum(measured.params["coat_ior"].astype(np.float64), 1.0)
        cos_t = np.sqrt(np.maximum(1.0 - (1.0 - measured.wo[:, 2] ** 2) / coat_ior**2, 1e-30))
        with np.errstate(all="ignore"):
            passed = measured.params["coat_tint"].astype(np.float64) ** (1.0 / cos_t[:, None])
        # (float64 may underflow to 0 itself: a tint above 0 is what channel_maxima keeps)
        lost = ((measured.params["coat_weight"] >= 1.0)[:, None] & (measured.params["coat_tint"] > 0.0)
                & (passed < 2.0**-25))
        bound += np.where(np.any(lost, axis=-1, keepdims=True), np.inf, 0.0)
        # bsdf_alloc makes no closure whose weight, averaged over the channels, is under 1e-5
        # (CLOSURE_WEIGHT_CUTOFF): a diffuse layer the coat tint all but blacks out in the
        # other channels may be missing, up to 3 x 1e-5 x (twice Lambert's 1 / pi) in this one.
        bound += 3e-5 * 2.0 / np.pi
    # Whatever else float32 costs this formula here: our own float32 evaluation's difference,
    # twice (Cycles rounds in its own order).
    with np.errstate(all="ignore"):
        bound += 2.0 * np.nan_to_num(np.abs(reference(measured, np.float32) - ref), posinf=1e300)
    for which in ("wi", "wo"):
        v = getattr(measured, which)
        for axis in _perpendiculars(v):
            for sign in (1.0, -1.0):  # the larger move either way: at a lobe's peak f moves to second order
                moved = np.abs(reference(replace(measured, **{which: _turned(v, axis, sign * DIRECTION_ERROR)})) - ref)
                if sign > 0:
                    largest = moved
                else:
                    bound += np.maximum(largest, moved)
    return bound


def _cancellation(c2: np.ndarray, ax, ay, beckmann: bool) -> np.ndarray:
    """The relative error of Cycles' isotropic D at cos^2(theta_h) = ``c2`` (0 where the
    closure is anisotropic in float32; :func:`cycles_rounding`'s cancellation)."""
    ax, ay = (np.broadcast_to(np.asarray(a, np.float64), c2.shape) for a in (ax, ay))
    floor = np.maximum(ax * ay * c2, 1e-20)  # singular closures (f = 0) aside
    if beckmann:
        up = np.exp(np.minimum(np.minimum(COS2_ERROR, 1.0 - c2) / floor, 700.0)) - 1.0
        down = 1.0 - np.exp(-COS2_ERROR / floor)
    else:
        q = 1.0 - c2 + floor
        up = (q / np.maximum(q - COS2_ERROR, floor)) ** 2 - 1.0
        down = 1.0 - (q / (q + COS2_ERROR)) ** 2
    return np.where(ax.astype(np.float32) == ay.astype(np.float32), np.maximum(up, down), 0.0)


def _perpendiculars(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors perpendicular to each unit vector of ``v`` and to each other."""
    helper = np.where(np.abs(v[:, 2:3]) < 0.9, [0.0, 0.0, 1.0], [1.0, 0.0, 0.0])
    a = np.cross(v, helper)
    a /= np.linalg.norm(a, axis=-1, keepdims=True)
    return a, np.cross(v, a)


def _turned(v: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """``v`` turned by ``angle`` (small) towards ``axis``, kept unit."""
    w = v + angle * axis
    return w / np.linalg.norm(w, axis=-1, keepdims=True)


def agreement(measured: Measured, ref: np.ndarray) -> dict[str, float]:
    """How far the render is from ``ref``. A value is *resolved* when it is above TINY_F and
    Cycles' own rounding (:func:`cycles_rounding`) is at most 1 % of it: there the bar is 1 %
    (``max_rel``, with its 99th percentile); ``unresolved_share`` is the share of values above
    TINY_F that are not. Over every value, ``max_ratio`` is the largest error over
    1 % of max(ref, TINY_F) + the rounding allowance (the allowance is an estimate; the test
    accepts up to 2), and ``max_abs_tiny`` the largest absolute error at or below TINY_F."""
    error = np.abs(measured.f - ref)
    rounding = cycles_rounding(measured, ref)
    size = np.maximum(ref, TINY_F)
    big = ref > TINY_F
    resolved = big & (rounding <= 0.01 * size)
    rel = error[resolved] / ref[resolved]

    def peak(a):
        return float(a.max()) if a.size else 0.0

    return {"values": int(ref.size), "relative_values": int(big.sum()), "resolved": int(resolved.sum()),
            "unresolved_share": float(1.0 - resolved.sum() / max(big.sum(), 1)),
            "max_rel": peak(rel),
            "p99_rel": float(np.percentile(rel, 99)) if rel.size else 0.0,
            "max_ratio": peak(error / (0.01 * size + rounding)),
            "max_abs_tiny": peak(error[~big])}


def deviation(test: Measured, cycles: Measured) -> dict[str, float]:
    """How far another engine's render (EEVEE) is from Cycles' at the same pixels, over the
    values where Cycles' f > TINY_F: median, 90th and 99th percentile of the relative
    difference, and the relative RMS difference (RMS difference over Cycles' RMS)."""
    big = cycles.f > TINY_F
    rel = np.abs(test.f - cycles.f)[big] / cycles.f[big]
    rms = float(np.sqrt(np.mean((test.f - cycles.f)[big] ** 2) / np.mean(cycles.f[big] ** 2))) if big.any() else 0.0
    q = np.percentile(rel, [50, 90, 99]) if rel.size else np.zeros(3)
    return {"values": int(big.sum()), "median_rel": float(q[0]), "p90_rel": float(q[1]), "p99_rel": float(q[2]),
            "rel_rms": rms}


# ---------------------------------------------------------------------------------------------
# Cycles' GGX albedo tables, measured from Cycles itself

#: Entries per axis of Cycles' ``ggx_E`` (roughness x view cosine) and ``ggx_Eavg`` tables.
GGX_TABLE_SIZE = 32


def measure_ggx_tables(scene: bpy.types.Scene, sqrt_mu: bool, out_dir: Path) -> dict[str, np.ndarray]:
    """Cycles' ``ggx_E`` (32 x 32, rows over the view cosine's index y, columns over roughness)
    and ``ggx_Eavg`` (32) as the running Blender holds them, read off renders of its own Glossy
    BSDF. At a pixel whose roughness and view cosine fall on a table node, the Multiscatter GGX
    closure is the GGX one times 1 / E (``microfacet_ggx_preserve_energy``), so E is their
    ratio, exact to float32 whatever the pair; a coloured one, with C = 0.5, is
    C f (1 + F_ms (1 - E) / E), F_ms = C E_avg / (1 - C (1 - E_avg)), which gives E_avg. Row and
    column 0 (view cosine 0, roughness 0, where no pixel can sit or a closure is a mirror) follow
    from pixels between them and their neighbours. ``sqrt_mu``: the release indexes the view
    cosine by its square root (5.3), else by itself."""
    n = GGX_TABLE_SIZE
    last = n - 1
    nodes = np.arange(1, n) / last
    # (roughness index x, view index y): every node, then x = 0.9 cells (column 0), then
    # y = 0.5 cells (row 0), then the corner.
    xs = np.concatenate([np.repeat(nodes, last), np.full(last, 0.9 / last), nodes, [0.9 / last]])
    ys = np.concatenate([np.tile(nodes, last), nodes, np.full(last, 0.5 / last), [0.5 / last]])
    mu = ys * ys if sqrt_mu else ys
    view = np.stack([np.sqrt(1.0 - mu * mu), np.zeros_like(mu), mu], axis=-1)
    alpha = xs * xs
    # The light near the mirror direction, half a lobe width towards the normal.
    theta = np.arccos(mu) - 0.5 * np.maximum(alpha, 0.05)
    theta = np.maximum(theta, 0.05)
    light = np.stack([-np.sin(theta), np.zeros_like(theta), np.cos(theta)], axis=-1)
    n_pixels = len(xs)
    attributes = {attribute_name("roughness"): xs.astype(np.float32),
                  attribute_name("anisotropy"): np.zeros(n_pixels, np.float32),
                  attribute_name("rotation"): np.zeros(n_pixels, np.float32),
                  attribute_name("base_color", 3): np.tile(np.float32([1.0, 0.5, 0.5]), (n_pixels, 1))}
    layout = facet_probe.place(light, view, 64)
    materials = [closure_material(Variant("blender_glossy", {"distribution": d})) for d in ("ggx", "multi_ggx")]
    obj = build_scene(scene, layout, attributes, materials, np.zeros(n_pixels, np.int32))
    # The same triangles under both closures: the ratio sees the same pairs, rounding and all.
    ss = render(scene, "CYCLES", Path(out_dir) / "ggx.exr", n_pixels)
    obj.data.polygons.foreach_set("material_index", np.ones(n_pixels, np.int32))
    obj.data.update()
    ms = render(scene, "CYCLES", Path(out_dir) / "multi_ggx.exr", n_pixels)
    ratio = ss[:, 0] / ms[:, 0]  # E, the colour of both R channels being 1
    darkening = ms[:, 1] / (0.5 * ss[:, 0]) - 1.0  # F_ms (1 - E) / E, colour 0.5
    k = last * last
    table = np.ones((n, n))
    table[1:, 1:] = ratio[:k].reshape(last, last).T  # [y, x]
    table[1:, 0] = (ratio[k:k + last] - 0.9 * table[1:, 1]) / 0.1
    table[0, 1:] = 2.0 * ratio[k + last:k + 2 * last] - table[1, 1:]
    corner = ratio[-1]  # 0.5 (0.1 E00 + 0.9 E01) + 0.5 (0.1 E10 + 0.9 E11), [y][x]
    table[0, 0] = (2.0 * corner - 0.9 * table[0, 1] - 0.1 * table[1, 0] - 0.9 * table[1, 1]) / 0.1
    # E_avg: F_ms (1 - E) / E is each pixel's darkening, so F_ms is a least-squares fit over the
    # pixels of one roughness (the most energy missing weighs most), and
    # F_ms = C E_avg / (1 - C (1 - E_avg)) with C = 0.5 gives E_avg = F_ms / (1 - F_ms).
    missing = (1.0 - ratio) / ratio

    def e_avg_of(index):
        f_ms = np.sum(darkening[index] * missing[index], axis=-1) / np.sum(missing[index] ** 2, axis=-1)
        return f_ms / (1.0 - f_ms)

    by_roughness = np.column_stack([np.arange(k).reshape(last, last), k + last + np.arange(last)])
    e_avg = np.ones(n)
    e_avg[1:] = e_avg_of(by_roughness)
    cell = e_avg_of(np.r_[k:k + last, len(xs) - 1])  # x = 0.9 cells: 0.1 E_avg[0] + 0.9 E_avg[1]
    e_avg[0] = (cell - 0.9 * e_avg[1]) / 0.1
    # Cycles keeps its tables to six decimals (scene/shader.tables): rounding there gives back
    # the entries the float32 renders measured to about 1e-7.
    # Tables are saturated (the precompute clips its averages to [0, 1]).
    return {"ggx_E": np.clip(np.round(table, 6), 0.0, 1.0), "ggx_Eavg": np.clip(np.round(e_avg, 6), 0.0, 1.0)}


#: Light directions (polar, azimuth in degrees, the view at azimuth 0) at which each sheen
#: table position is rendered: none can meet the view, whatever its angle. At low roughness the
#: LTC is a few milliradians wide about the normal: lights near the normal see its width (a),
#: lights a few degrees up its tail (A a^2) and lights within a degree of the horizon A / a^2.
SHEEN_LIGHTS = tuple((polar, azimuth) for polar in (1.0, 3.0, 10.0, 30.0, 60.0, 80.0, 88.0, 89.7)
                     for azimuth in (60.0, 180.0, 300.0))


def measure_sheen_table(scene: bpy.types.Scene, out_dir: Path) -> dict[str, np.ndarray]:
    """Cycles' sheen LTC table (``a``, ``b``, ``albedo``, each 32 x 32: rows over roughness,
    columns over the view cosine) as the running Blender holds it, read off its Sheen BSDF.
    The closure is A a^2 / (pi ((a x + b z)^2 + a^2 y^2 + z^2)^2) in the frame towards the view
    (``bsdf_sheen_eval``), with (a, b, A) read from the table at the view cosine and roughness:
    24 lights per pixel determine a pixel's (a, b, A) (a least-squares fit of log f), and
    pixels at every node, half-cell and cell centre determine the table entries, a linear
    least-squares problem (each pixel's values are a bilinear mix of four entries). That also
    recovers entries at nodes where Cycles drops the closure (A < 1e-5) from the pixels around
    them that it keeps; entries no kept pixel reaches stay 0 (f is 0 around them either way)."""
    from scipy.optimize import least_squares

    n = GGX_TABLE_SIZE
    last = n - 1
    x_cells = np.concatenate([[0.25], np.arange(1, 2 * last + 1) / 2.0])  # view cosine, in cells
    y_cells = np.concatenate([[1e-3 * last], np.arange(1, 2 * last + 1) / 2.0])  # roughness >= 1e-3
    xs, ys = (g.ravel() / last for g in np.meshgrid(x_cells, y_cells))
    lights = np.array([[np.sin(np.radians(t)) * np.cos(np.radians(a)), np.sin(np.radians(t)) * np.sin(np.radians(a)),
                        np.cos(np.radians(t))] for t, a in SHEEN_LIGHTS])
    k = len(lights)
    # A view a milliradian off the normal at x = 1: its frame is defined and the lookup moves by
    # 1e-5 of a cell.
    mu = np.minimum(np.repeat(xs, k), math.cos(1e-3))
    view = np.stack([np.sqrt(1.0 - mu * mu), np.zeros_like(mu), mu], axis=-1)
    light = np.tile(lights, (len(xs), 1))
    params = {"base_color": np.ones((len(mu), 3), np.float32), "roughness": np.repeat(ys, k).astype(np.float32)}
    (m,) = measure(scene, ["CYCLES"], [(Variant("blender_sheen", {}), light, view, params)], out_dir,
                   width=320)["CYCLES"]
    g = (m.f[:, 0] * np.pi).reshape(len(xs), k)
    wi, wo = m.wi.reshape(len(xs), k, 3), m.wo.reshape(len(xs), k, 3)
    length = np.hypot(wo[..., 0], wo[..., 1])  # each pixel's own frame, as rendered
    lx = (wi[..., 0] * wo[..., 0] + wi[..., 1] * wo[..., 1]) / length
    ly = (wi[..., 1] * wo[..., 0] - wi[..., 0] * wo[..., 1]) / length
    lz = wi[..., 2]
    kept = np.all(g > 0.0, axis=1) & np.all(np.isfinite(g), axis=1) & np.all(length > 1e-6, axis=1)
    values = np.zeros((len(xs), 3))
    for i in np.flatnonzero(kept):

        def residual(q, i=i):
            a, b, log_albedo = q
            quad = (a * lx[i] + b * lz[i]) ** 2 + (a * ly[i]) ** 2 + lz[i] ** 2
            return np.log(g[i]) - (log_albedo + 2.0 * np.log(abs(a)) - 2.0 * np.log(quad))

        fit = least_squares(residual, x0=[0.5, 0.0, np.log(g[i].mean())], xtol=1e-15, ftol=1e-15, gtol=1e-15)
        values[i] = [abs(fit.x[0]), fit.x[1] * np.sign(fit.x[0]), np.exp(fit.x[2])]
    # Bilinear weights of every kept pixel on the 32 x 32 entries (lookup_table_read_2D).
    weights = np.zeros((int(kept.sum()), n * n))
    for row, i in enumerate(np.flatnonzero(kept)):
        (x0, x1, tx), (y0, y1, ty) = (_cell(c * last, last) for c in (xs[i], ys[i]))
        for yy, wy in ((y0, 1.0 - ty), (y1, ty)):
            for xx, wx in ((x0, 1.0 - tx), (x1, tx)):
                weights[row, yy * n + xx] += wy * wx
    entries = np.linalg.lstsq(weights, values[kept], rcond=None)[0].reshape(n, n, 3)
    return {"a": np.maximum(entries[..., 0], 0.0), "b": entries[..., 1], "albedo": np.maximum(entries[..., 2], 0.0)}


def _cell(scaled: float, last: int) -> tuple[int, int, float]:
    """Cycles' lookup cell of a coordinate already scaled to [0, last]: (index, next, fraction)."""
    low = min(int(scaled), last)
    return low, min(low + 1, last), scaled - low


def measure_dielectric_albedo_table(scene: bpy.types.Scene, size: int, sqrt_mu: bool,
                                    out_dir: Path) -> dict[str, np.ndarray]:
    """Cycles' ``ggx_gen_schlick_ior_s`` (size^3: slices over z = sqrt((IOR - 1) / (IOR + 1)),
    rows over the view cosine's index y, columns over roughness), read off the Principled BSDF.
    With metallic, coat and sheen 0 and a Lambertian diffuse, the Principled is its specular
    layer plus the diffuse weighted by W = 1 - mix(F0, 1, s), s the table at (roughness, y, z)
    and F0 = z^4 (``closure_layering_weight`` over ``bsdf_microfacet_estimate_albedo``). A Base
    Color of (1, 0.5, 0) makes the red channel minus the blue one W / pi, the specular layer
    being grey. The first and last slice (IOR 1, where there is no specular layer, and IOR
    infinite) and row 0 (view cosine 0) follow from pixels half a cell inside."""
    last = size - 1
    cells = np.arange(size, dtype=float)
    z_cells = cells.copy()
    z_cells[0], z_cells[-1] = 0.5, last - 0.5
    y_cells = cells.copy()
    y_cells[0] = 0.5
    zz, yy, xx = (g.ravel() / last for g in np.meshgrid(z_cells, y_cells, cells, indexing="ij"))
    mu = yy * yy if sqrt_mu else yy
    mu = np.minimum(mu, math.cos(1e-3))
    view = np.stack([np.sqrt(1.0 - mu * mu), np.zeros_like(mu), mu], axis=-1)
    light = np.tile([[0.0, math.sin(math.radians(30.0)), math.cos(math.radians(30.0))]], (len(mu), 1))
    ior = (1.0 + zz * zz) / (1.0 - zz * zz)
    n = len(mu)
    variant = Variant("blender_principled", {"distribution": "ggx",
                                             **versions.options_for("blender_principled", bpy.app.version)})
    params = default_params(variant, n)
    params.update({"base_color": np.tile(np.float32([1.0, 0.5, 0.0]), (n, 1)), "roughness": xx.astype(np.float32),
                   "ior": ior.astype(np.float32)})
    (m,) = measure(scene, ["CYCLES"], [(variant, light, view, params)], out_dir, width=128)["CYCLES"]
    weight = np.pi * (m.f[:, 0] - m.f[:, 2])
    f0 = ((ior - 1.0) / (ior + 1.0)) ** 2
    s = ((1.0 - weight - f0) / (1.0 - f0)).reshape(size, size, size)  # [z, y, x] at the cells above
    table = s.copy()
    table[0] = 2.0 * s[0] - s[1]
    table[-1] = 2.0 * s[-1] - s[-2]
    table[:, 0] = 2.0 * table[:, 0] - table[:, 1]
    return {"ggx_gen_schlick_ior_s": np.clip(np.round(table, 6), 0.0, 1.0)}
