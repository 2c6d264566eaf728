"""Blender's Glossy BSDF, one colour channel: ``blender_glossy``.

Sockets: Color -> ``base_color``, Roughness -> ``roughness``, Anisotropy -> ``anisotropy``,
Rotation -> ``rotation``; the node's distribution -> option ``distribution`` (``ggx``,
``beckmann``, ``multi_ggx``). Cycles 4.2 to 5.3 alike (``svm/closure.h`` CLOSURE_BSDF_MICROFACET_*_ID,
``closure/bsdf_microfacet.h``): alpha = roughness^2, stretched by the anisotropy as
:func:`~fitting.lobes.native.cycles.glossy_alphas` says, in the frame of the tangent turned by
``rotation`` turns, and

    f = C D(h) / (4 cos_i cos_o (1 + Lambda(wi) + Lambda(wo)))

with height-correlated Smith masking, no Fresnel (the Color is the closure's weight), and
f = 0 where alpha_x alpha_y <= 2e-10 (a mirror, invisible to a point light; option
``blender="4_2"``: 5e-7, as 4.2 had it). Lambda is exact
for GGX and Walter et al.'s rational fit for Beckmann, as Cycles has it.

Multiscatter GGX is GGX times 1 + F_ms (1 - E) / E
(:func:`~fitting.lobes.native.cycles.ggx_energy_compensation`, E from Cycles' table at the view
cosine, F_ss = the colour), so it is not reciprocal.

With GGX or Beckmann the colour enters linearly, so an RGB Glossy BSDF is one shared lobe with
base_color 1 and the colour as its per-channel scale (a Linear stack); with Multiscatter GGX
it does not (a Fixed stack, one lobe per channel). Albedo at most C for GGX and Beckmann
(single scattering loses energy at high roughness); about C with Multiscatter GGX.
"""

from __future__ import annotations

from ... import expr as m
from ..base import LobeType, Param
from . import versions
from .cycles import (
    DISTRIBUTIONS,
    ROUGHNESS_SQ_THRESH,
    ROUGHNESS_SQ_THRESH_4_2,
    ggx_energy_compensation,
    glossy_alphas,
    microfacet_pdf,
    microfacet_reflection,
    microfacet_sample,
    rotated,
    unrotated,
)
from .nodes import NodeSpec

NODE = NodeSpec("ShaderNodeBsdfAnisotropic",
                {"base_color": "Color", "roughness": "Roughness", "anisotropy": "Anisotropy", "rotation": "Rotation"},
                options={"distribution": ("distribution", {"ggx": "GGX", "beckmann": "BECKMANN", "multi_ggx": "MULTI_GGX"})},
                colour=("base_color",))

PARAMS = (
    Param("base_color", 0.8, 0.0, 1.0, "this channel of the Color socket"),
    Param("roughness", 0.5, 0.0, 1.0, "the Roughness socket; alpha = roughness^2"),
    Param("anisotropy", 0.0, -1.0, 1.0, "the Anisotropy socket (clamped to [-0.99, 0.99]; > 0: rougher along y)"),
    Param("rotation", 0.0, 0.0, 1.0, "the Rotation socket: the tangent turned about the normal, in turns"),
)


def brdf(wi, wo, p, opt):
    ax, ay = glossy_alphas(p["roughness"], p["anisotropy"])
    form = opt[versions.OPTION]
    singular = ROUGHNESS_SQ_THRESH_4_2 if form == "4_2" else ROUGHNESS_SQ_THRESH
    f, _ = microfacet_reflection(wi, wo, ax, ay, opt["distribution"], p["rotation"], singular)
    if opt["distribution"] == "multi_ggx":  # the colour is the constant Fresnel F_ss
        f = f * ggx_energy_compensation(ax, ay, wo.z, m.max(p["base_color"], 0.0), form)
    return p["base_color"] * f


def sample(wi, u1, u2, p, opt):
    ax, ay = glossy_alphas(p["roughness"], p["anisotropy"])
    wo = microfacet_sample(rotated(wi, p["rotation"]), u1, u2, ax, ay, opt["distribution"])
    return unrotated(wo, p["rotation"])


def pdf(wi, wo, p, opt):
    ax, ay = glossy_alphas(p["roughness"], p["anisotropy"])
    return microfacet_pdf(rotated(wi, p["rotation"]), rotated(wo, p["rotation"]), ax, ay, opt["distribution"])


LOBE = LobeType(
    id="blender_glossy",
    title="Blender Glossy BSDF",
    params=PARAMS,
    brdf=brdf,
    sample=sample,
    pdf=pdf,
    reference="Cycles closure/bsdf_microfacet.h; B. Walter et al., EGSR 2007; E. Heitz, Understanding the "
    "masking-shadowing function, JCGT 3(2), 2014.",
    energy="Single scattering with exact (GGX) or near-exact (Beckmann) Smith masking: albedo at most the "
    "Color value. Multiscatter GGX restores the rest from Cycles' albedo table: albedo about the Color value "
    "(white: 1 to the table's interpolation, within 1e-2).",
    albedo_bound=None,
    options={"distribution": DISTRIBUTIONS, versions.OPTION: ("4_5", "4_2", "5_3")},
    widths=("roughness",),
    isotropic_when=lambda q: abs(q["anisotropy"]) <= 1e-4,
    reciprocal=False,  # Multiscatter GGX's energy compensation reads the view's cosine alone
    mirror_symmetric=False,  # the Rotation socket turns the tangent
)
