"""Blender's Metallic BSDF, one colour channel, in its two Fresnel modes:
``blender_metallic_f82`` (F82 Tint) and ``blender_metallic_conductor`` (Physical Conductor).

Sockets: Base Color -> ``base_color`` and Edge Tint -> ``edge_tint`` (F82), or IOR -> ``ior``
and Extinction -> ``extinction`` (conductor: the complex index n + ik of this channel);
Roughness -> ``roughness``, Anisotropy -> ``anisotropy``, Rotation -> ``rotation``; the node's
distribution -> option ``distribution`` (``ggx``, ``beckmann``). Cycles 4.5 to 5.3
(``svm/closure.h`` CLOSURE_BSDF_F82_CONDUCTOR / PHYSICAL_CONDUCTOR; the node is new in 4.3,
so 4.2 has none): alpha = roughness^2 stretched by sqrt(1 - 0.9 anisotropy)
(:func:`~fitting.lobes.native.cycles.metallic_alphas`), and

    f = F(h . wi) D(h) / (4 cos_i cos_o (1 + Lambda(wi) + Lambda(wo)))

with F the F82-Tint model of saturate(base_color) and saturate(edge_tint) (Kutz et al. 2021)
or the exact conductor Fresnel of n + ik (option ``blender="5_0"``, 5.0 and later; ``"4_5"``:
the approximation without the transmitted angle that 4.5 used). Thin Film Thickness and Thin Film IOR
(5.0 and later; 4.5's node has neither socket) put a film on the base (:mod:`.thin_film`): its
reflectance replaces F, a conductor's of n + ik, or an F82 base's read as the conductor that
F0 and the value at 82 degrees give; ``channel`` names the lobe's colour channel. Multiscatter GGX multiplies single scattering by 1 + F_ms (1 - E) / E with the
Fresnel's average F_ss without the film (F82: mix(F0, 1, 1/21) - b / 126; conductor: that of the F82 model fitted
to it at 0 and 82 degrees), E from Cycles' table at the view cosine: not reciprocal.

Each channel is its own lobe (F is not linear in its parameters): a Fixed stack, scale 1.
Reciprocal; albedo at most max F <= 1.
"""

from __future__ import annotations

from ... import expr as m
from ..base import LobeType, Param
from . import thin_film, versions
from .cycles import (
    DISTRIBUTIONS,
    F82_COS,
    conductor,
    conductor_4_5,
    f82,
    f82_average,
    f82_b_from_tint,
    f82_b_from_value,
    ggx_energy_compensation,
    metallic_alphas,
    microfacet_pdf,
    microfacet_reflection,
    microfacet_sample,
    rotated,
    saturate,
    unrotated,
)
from .nodes import NodeSpec

_SURFACE_SOCKETS = {"roughness": "Roughness", "anisotropy": "Anisotropy", "rotation": "Rotation",
                    "thin_film_thickness": "Thin Film Thickness", "thin_film_ior": "Thin Film IOR"}
_SINCE = {"thin_film_thickness": (5, 0), "thin_film_ior": (5, 0)}
_DISTRIBUTION = {"distribution": ("distribution", {"ggx": "GGX", "beckmann": "BECKMANN", "multi_ggx": "MULTI_GGX"})}
NODE_F82 = NodeSpec("ShaderNodeBsdfMetallic", {"base_color": "Base Color", "edge_tint": "Edge Tint", **_SURFACE_SOCKETS},
                    {"fresnel_type": "F82"}, _DISTRIBUTION, colour=("base_color", "edge_tint"), since=_SINCE)
NODE_CONDUCTOR = NodeSpec("ShaderNodeBsdfMetallic", {"ior": "IOR", "extinction": "Extinction", **_SURFACE_SOCKETS},
                          {"fresnel_type": "PHYSICAL_CONDUCTOR"}, _DISTRIBUTION, colour=("ior", "extinction"),
                          since=_SINCE)

SURFACE = (
    Param("roughness", 0.5, 0.0, 1.0, "the Roughness socket; alpha = roughness^2"),
    Param("anisotropy", 0.0, 0.0, 1.0, "the Anisotropy socket: alpha_x / alpha_y = 1 / (1 - 0.9 anisotropy)"),
    Param("rotation", 0.0, 0.0, 1.0, "the Rotation socket: the tangent turned about the normal, in turns"),
)


def _conductor_fresnel(p, opt):
    """F(cos) of the conductor (under the film, if any) and its average F_ss without the film: Cycles fits the F82 model to its values at
    0 and about 82 degrees and takes that model's average (``fresnel_conductor_Fss``)."""
    fresnel = conductor_4_5 if opt[versions.OPTION] == "4_5" else conductor
    n, k = m.max(p["ior"], 0.0), m.max(p["extinction"], 0.0)
    f0, f_82 = fresnel(1.0, n, k), fresnel(F82_COS, n, k)
    average = saturate(f82_average(f0, f82_b_from_value(f0, f_82)))
    return (lambda cos_d: m.select(thin_film.on(p), thin_film.conductor(p, cos_d, n, k), fresnel(cos_d, n, k))), average


def _f82_fresnel(p, opt):
    """F(cos) of the F82-Tint model (under the film, if any) and its average F_ss without the
    film (``fresnel_f82_Fss``)."""
    f0 = saturate(p["base_color"])
    b = f82_b_from_tint(f0, saturate(p["edge_tint"]))
    g = f82(F82_COS, f0, b)
    return (lambda cos_d: m.select(thin_film.on(p), thin_film.f82_tint(p, cos_d, f0, g), f82(cos_d, f0, b))), \
        f82_average(f0, b)


def _lobe(fresnel):
    def brdf(wi, wo, p, opt):
        ax, ay = metallic_alphas(p["roughness"], p["anisotropy"])
        f, cos_d = microfacet_reflection(wi, wo, ax, ay, opt["distribution"], p["rotation"])
        value, average = fresnel(p, opt)
        if opt["distribution"] == "multi_ggx":
            f = f * ggx_energy_compensation(ax, ay, wo.z, average, opt[versions.OPTION])
        return value(cos_d) * f

    def sample(wi, u1, u2, p, opt):
        ax, ay = metallic_alphas(p["roughness"], p["anisotropy"])
        return unrotated(microfacet_sample(rotated(wi, p["rotation"]), u1, u2, ax, ay, opt["distribution"]),
                         p["rotation"])

    def pdf(wi, wo, p, opt):
        ax, ay = metallic_alphas(p["roughness"], p["anisotropy"])
        return microfacet_pdf(rotated(wi, p["rotation"]), rotated(wo, p["rotation"]), ax, ay, opt["distribution"])

    return brdf, sample, pdf


_REFERENCE = ("Cycles closure/bsdf_microfacet.h, closure/bsdf_util.h; B. Walter et al., EGSR 2007; ")
_ENERGY = ("Single scattering with Fresnel at most 1: albedo at most 1, so any scale <= 1 conserves energy; "
           "Multiscatter GGX restores the energy single scattering loses, to about F_ss.")


def _isotropic(q) -> bool:
    return q["anisotropy"] == 0.0


F82 = LobeType(
    "blender_metallic_f82",
    "Blender Metallic BSDF (F82 Tint)",
    (Param("base_color", 0.8, 0.0, 1.0, "this channel of the Base Color socket: reflectance at normal incidence"),
     Param("edge_tint", 1.0, 0.0, 1.0, "this channel of the Edge Tint socket: the tint near 82 degrees"),
     *SURFACE, *thin_film.PARAMS),
    *_lobe(_f82_fresnel),
    reference=_REFERENCE + "M. Kutz et al., Novel aspects of the Adobe Standard Material, 2021.",
    energy=_ENERGY,
    albedo_bound=None,
    options={"distribution": DISTRIBUTIONS, versions.OPTION: ("4_5", "5_3")},
    widths=("roughness",),
    isotropic_when=_isotropic,
    reciprocal=False,  # Multiscatter GGX's energy compensation reads the view's cosine alone
    mirror_symmetric=False,  # the Rotation socket turns the tangent
)

CONDUCTOR = LobeType(
    "blender_metallic_conductor",
    "Blender Metallic BSDF (Physical Conductor)",
    (Param("ior", 2.757, 0.01, 20.0, "this channel of the IOR socket: the real part n of the index (the "
           "socket goes down to 0, where the Fresnel equations are 0 / 0 at normal incidence for k = 0)"),
     Param("extinction", 3.867, 0.0, 20.0, "this channel of the Extinction socket: the imaginary part k"),
     *SURFACE, *thin_film.PARAMS),
    *_lobe(_conductor_fresnel),
    reference=_REFERENCE + "M. Born, E. Wolf, Principles of Optics, 7th ed., section 14.4.1.",
    energy=_ENERGY,
    albedo_bound=None,
    options={"distribution": DISTRIBUTIONS, versions.OPTION: ("5_0", "4_5", "5_3")},
    widths=("roughness",),
    isotropic_when=_isotropic,
    reciprocal=False,
    mirror_symmetric=False,  # the Rotation socket turns the tangent
)
