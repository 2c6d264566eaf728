"""Blender's Principled BSDF, one colour channel: ``blender_principled`` (Cycles
``svm/closure.h`` CLOSURE_BSDF_PRINCIPLED_ID; transmission, subsurface and emission at their
defaults: 0). Option ``blender``: ``"4_2"`` (4.2: no Diffuse Roughness socket, a coat
neither energy-compensated nor estimated from a table), ``"4_5"`` (4.5), ``"5_0"`` (5.0: 4.5's
closure with 5.0's thin film) or ``"5_3"`` (5.3, which rebuilt the layering:
``principled_bsdf_emission``, ``bsdf_coat_setup``, ``closure_layer_albedo``).

Cycles builds it as layers, top down, each weighting what lies below by one minus the layer's
albedo estimate, w starting at 1:

1. Sheen (Sheen Weight > 1e-5): the Sheen closure (:func:`~fitting.lobes.native.sheen.sheen`)
   times Sheen Weight and Sheen Tint; w *= saturate(1 - Sheen Weight max(Sheen Tint) A) (the
   largest channel: 4.5's ``closure_layering_weight``, 5.3's ``reduce_max`` of the weight).
2. Coat (Coat Weight > 1e-5): GGX at Coat Roughness^2 with the exact dielectric Fresnel of Coat
   IOR, from 4.5 always energy-compensated (Multiscatter GGX with F_ss = Kulla and Conty's fit
   of the dielectric's average). Its estimate est = mix(F0, 1, s), s Cycles'
   ``ggx_gen_schlick_ior_s`` table at (roughness, the view cosine, sqrt((IOR - 1) / (IOR + 1)))
   (4.2: the Fresnel at the view, F(cos_o), ``bsdf_microfacet_estimate_albedo``'s smooth-surface
   fallback, the closure uncompensated), and the Coat Tint's Beer law along the refracted view,
   T = tint^(1 / cos_t), weigh the layers below:
   4.2, 4.5: w *= saturate(1 - Coat Weight E_c (1 + F_ms (1 - E) / E) est) mix(1, T, Coat Weight)
   (the estimate times the closure's weight, which carries Multiscatter GGX's darkening; 1 in
   4.2);
   5.3: w *= saturate(1 - Coat Weight (1 - T (1 - est))) (OpenPBR 1.1's coat: the estimate
   alone, its table 32^3 and indexed by the square root of the view cosine).
3. Metallic (> 1e-5): the F82-Tint conductor of saturate(Base Color) and min(Specular Tint, 1)
   with the anisotropic GGX of Roughness; w *= 1 - Metallic.
4. Specular (unless its IOR comes out 1): F0 = ((IOR - 1) / (IOR + 1))^2 times 2 Specular IOR
   Level, the IOR that F0 gives, and the generalized Schlick Fresnel mix(F0 Specular Tint, 1, s)
   with s the real dielectric Fresnel remapped from [F0, 1] to [0, 1]. With d the layer's
   Multiscatter darkening (comp E, 1 for ``ggx``) and est its estimate (the table above at this
   layer's roughness): 4.2, 4.5: w *= saturate(1 - max over channels of d est) (over the channels
   with weight left; 0 where the Fresnel at the view is 0 in every channel); 5.3:
   w *= saturate(1 - d max over channels of est), this channel's own d.
5. Diffuse: the Diffuse closure of Base Color and Diffuse Roughness (its form of the release;
   4.2: Lambert), times w.

In 4.2 a microfacet layer is a mirror (f = 0 for a point light) up to alpha_x alpha_y = 5e-7, in
4.5 and later up to 2e-10, as for the Glossy BSDF.

**Thin film** (Thin Film Thickness above 0.1 nm, :mod:`.thin_film`: 4.2 and 4.5 its form "4_2",
5.0 and 5.3 "5_0"): from 5.0 the metallic layer's Fresnel is the film's over its F82 base (4.2
and 4.5 leave the metal bare), and the specular layer exists even where its IOR
comes out 1: its Fresnel is the film's over the dielectric of that IOR, F, scaled towards the
tinted F0 by mix(1, F0 tint / F0_real, saturate((F - 1) / (F0_real - 1))) (where F0_real > 1e-5).
No table estimates a film's albedo: the layer's estimate is that Fresnel at the view, and its
maximum over the channels takes every channel's own sensitivity and Specular Tint
(``specular_tint_0`` to ``_2``, :func:`channel_maxima`). Energy compensation ignores the film.

Distribution ``multi_ggx`` (the default) compensates specular and metallic as the Glossy and
Metallic BSDFs do. The layering reads the view alone: not reciprocal.

**Channels.** The layering takes the largest channel of the sheen's and the specular layer's
estimates (4.2, 4.5: over the channels with weight left: a Coat Weight of 1 and a Coat Tint channel
of 0 black one out; 5.3: over all); both grow with their tint, so the largest is the one of the
largest such tint channel. 4.5 skips the specular estimate where the layer's Fresnel at the view
is 0 in every channel, a blacked-out one included: towards Brewster's angle of a high IOR that
leaves F0 times the largest Specular Tint channel of all. The lobe of channel c therefore takes
that channel's Base Color, Specular Tint, Coat Tint and Sheen Tint and, as
``specular_tint_max``, ``specular_tint_max_all`` and ``sheen_tint_max``, those largest tint
channels (:func:`channel_maxima`; the three lobes of a Fixed stack share them). Under a thin film
the specular layer's estimate is no longer ordered by its tint: every channel's Specular Tint
enters (``specular_tint_0`` to ``_2``) with that channel's sensitivity; ``channel`` says which
channel the lobe is. No other channel enters.
"""

from __future__ import annotations

from ... import expr as m
from ..base import LobeType, Param
from ..sampling import cosine_pdf, cosine_sample
from . import tables, thin_film, versions
from .cycles import (
    F82_COS,
    ROUGHNESS_SQ_THRESH,
    ROUGHNESS_SQ_THRESH_4_2,
    f82,
    f82_average,
    f82_b_from_tint,
    ggx_albedo,
    ggx_energy_compensation,
    metallic_alphas,
    microfacet_reflection,
    mix,
    saturate,
)
from .diffuse import diffuse
from .nodes import NodeSpec
from .sheen import sheen

#: ``CLOSURE_WEIGHT_CUTOFF``: layers with a weight at or below it are not made.
WEIGHT_CUTOFF = 1e-5

NODE = NodeSpec(
    "ShaderNodeBsdfPrincipled",
    {"base_color": "Base Color", "metallic": "Metallic", "roughness": "Roughness", "ior": "IOR",
     "ior_level": "Specular IOR Level", "specular_tint": "Specular Tint", "anisotropic": "Anisotropic",
     "anisotropic_rotation": "Anisotropic Rotation", "coat_weight": "Coat Weight",
     "coat_roughness": "Coat Roughness", "coat_ior": "Coat IOR", "coat_tint": "Coat Tint",
     "sheen_weight": "Sheen Weight", "sheen_roughness": "Sheen Roughness", "sheen_tint": "Sheen Tint",
     "diffuse_roughness": "Diffuse Roughness", "thin_film_thickness": "Thin Film Thickness",
     "thin_film_ior": "Thin Film IOR"},
    options={"distribution": ("distribution", {"multi_ggx": "MULTI_GGX", "ggx": "GGX"})},
    colour=("base_color", "specular_tint", "coat_tint", "sheen_tint"),
    absent={"4_2": ("diffuse_roughness",)},  # the socket is new in 4.3
)

PARAMS = (
    Param("base_color", 0.8, 0.0, 1.0, "this channel of the Base Color socket"),
    Param("metallic", 0.0, 0.0, 1.0, "the Metallic socket"),
    Param("roughness", 0.5, 0.0, 1.0, "the Roughness socket; alpha = roughness^2"),
    Param("ior", 1.5, 1.0, 10.0, "the IOR socket (of the specular layer)"),
    Param("ior_level", 0.5, 0.0, 1.0, "the Specular IOR Level socket: F0 times twice it"),
    Param("specular_tint", 1.0, 0.0, 1.0, "this channel of the Specular Tint socket"),
    Param("specular_tint_max", 1.0, 0.0, 1.0, "the largest channel of the Specular Tint socket"),
    Param("specular_tint_max_all", 1.0, 0.0, 1.0,
          "the largest channel of the Specular Tint socket, channels a full coat blacks out included"),
    Param("anisotropic", 0.0, 0.0, 1.0, "the Anisotropic socket"),
    Param("anisotropic_rotation", 0.0, 0.0, 1.0, "the Anisotropic Rotation socket, in turns"),
    Param("coat_weight", 0.0, 0.0, 1.0, "the Coat Weight socket"),
    Param("coat_roughness", 0.03, 0.0, 1.0, "the Coat Roughness socket"),
    Param("coat_ior", 1.5, 1.0, 4.0, "the Coat IOR socket"),
    Param("coat_tint", 1.0, 0.0, 1.0, "this channel of the Coat Tint socket"),
    Param("sheen_weight", 0.0, 0.0, 1.0, "the Sheen Weight socket"),
    Param("sheen_roughness", 0.5, 0.0, 1.0, "the Sheen Roughness socket"),
    Param("sheen_tint", 1.0, 0.0, 1.0, "this channel of the Sheen Tint socket"),
    Param("sheen_tint_max", 1.0, 0.0, 1.0, "the largest channel of the Sheen Tint socket"),
    Param("diffuse_roughness", 0.0, 0.0, 1.0, "the Diffuse Roughness socket (Oren-Nayar sigma; none in 4.2: Lambert)"),
    *thin_film.PARAMS,
    *(Param(f"specular_tint_{c}", 1.0, -1.0, 1.0, f"channel {c} of the Specular Tint socket, for a thin film's "
            "layering estimate; -1 where the coat leaves that channel out of the maximum (4.5, 5.0)") for c in range(3)),
)
#: Parameters that are not sockets but follow from them (:func:`channel_maxima`).
CHANNEL_MAXIMA = ("specular_tint_max", "specular_tint_max_all", "sheen_tint_max",
                  "specular_tint_0", "specular_tint_1", "specular_tint_2")


def channel_maxima(specular_tint, sheen_tint, coat_weight, coat_tint, form: str = "4_5") -> dict:
    """The :data:`CHANNEL_MAXIMA` from the RGB sockets (arrays (..., 3), the weights (...,)) for
    the lobe's ``blender`` form: the largest tint channel; ``specular_tint_max`` in 4.2 to 5.0
    among the channels the coat leaves some weight (a Coat Weight of 1 with a Coat Tint channel
    of 0 blacks that channel out, and ``closure_layering_weight``'s safe division leaves it out
    of the maximum), in 5.3 among all (``closure_layer_albedo`` takes the maximum of the
    estimate before it meets the weight); ``specular_tint_max_all`` among all (4.2 to 5.0's
    ``is_zero`` of the Fresnel at the view, before the weight); and each channel of the
    Specular Tint as ``specular_tint_<c>``, -1 where the same channel is left out."""
    import numpy as np

    coat_weight = np.asarray(coat_weight)[..., None]
    kept = ~((coat_weight >= 1.0) & (np.asarray(coat_tint) <= 0.0)) | (form == "5_3")
    channels = np.where(kept, specular_tint, -1.0)
    return {"specular_tint_max": np.max(np.maximum(channels, 0.0), axis=-1),
            "specular_tint_max_all": np.max(specular_tint, axis=-1), "sheen_tint_max": np.max(sheen_tint, axis=-1),
            **{f"specular_tint_{c}": channels[..., c] for c in range(3)}}


def fresnel_dielectric(cos_i, eta):
    """Unpolarised Fresnel reflectance into a dielectric of relative index ``eta`` >= 1
    (``fresnel_dielectric_polarized``)."""
    cos_i = m.max(cos_i, 0.0)
    cos_t = m.safe_sqrt(eta * eta - (1.0 - cos_i * cos_i)) / eta
    r_s = (cos_i - eta * cos_t) / m.max(cos_i + eta * cos_t, m.TINY)
    r_p = (eta * cos_i - cos_t) / m.max(eta * cos_i + cos_t, m.TINY)
    return 0.5 * (r_s * r_s + r_p * r_p)


def fresnel_dielectric_average(eta):
    """Kulla and Conty's fit of 2 int F(cos) cos dcos for eta >= 1 (``fresnel_dielectric_Fss``)."""
    return (eta - 1.0) / (4.08567 + 1.00071 * eta)


def f0_from_ior(eta):
    return ((eta - 1.0) / (eta + 1.0)) * ((eta - 1.0) / (eta + 1.0))


def ior_from_f0(f0):
    root = m.sqrt(m.clamp(f0, 0.0, 0.99))
    return (1.0 + root) / (1.0 - root)


def albedo_estimate(ax, ay, cos_o, eta, f0, form: str):
    """Cycles' estimate of a dielectric microfacet layer's albedo, mix(f0, 1, s), s from the
    release's ``ggx_gen_schlick_ior_s`` at ((alpha_x alpha_y)^(1/4), cos_o or its square root,
    sqrt((eta - 1) / (eta + 1))) (``bsdf_microfacet_estimate_albedo``)."""
    table_set = tables.DIELECTRIC_SET[form]
    s = tables.lookup(table_set, "ggx_gen_schlick_ior_s", m.sqrt(m.sqrt(ax * ay)),
                      tables.view_index(table_set, cos_o), m.safe_sqrt((eta - 1.0) / (eta + 1.0)))
    return mix(f0, 1.0, s)


def brdf(wi, wo, p, opt):
    # 5.0 is 4.5's closure with 5.0's thin film, 4.2 and 4.5 share theirs (on the specular layer
    # alone).
    form, multi = opt[versions.OPTION], opt["distribution"] == "multi_ggx"
    film_form = "4_2" if form in ("4_2", "4_5") else "5_0"
    form = "4_5" if form == "5_0" else form
    rebuilt = form == "5_3"  # 5.3's layering (bsdf_coat_setup, closure_layer_albedo)
    early = form == "4_2"  # 4.2's coat (no compensation, no table) and Lambert diffuse
    singular = ROUGHNESS_SQ_THRESH_4_2 if early else ROUGHNESS_SQ_THRESH
    mu = wo.z
    w = m.const(1.0)
    total = m.const(0.0)

    # Sheen
    sheen_f, sheen_albedo = sheen(wi, wo, p["sheen_roughness"])
    sheen_on = m.land(m.gt(p["sheen_weight"], WEIGHT_CUTOFF), m.gt(sheen_albedo, 0.0))
    total = total + m.select(sheen_on, p["sheen_weight"] * p["sheen_tint"] * sheen_f, 0.0)
    w = w * m.select(sheen_on, saturate(1.0 - p["sheen_weight"] * p["sheen_tint_max"] * sheen_albedo), 1.0)

    # Coat
    coat_on = m.gt(p["coat_weight"], WEIGHT_CUTOFF)
    coat_ior = m.max(p["coat_ior"], 1.0)
    coat_alpha = saturate(p["coat_roughness"]) * saturate(p["coat_roughness"])
    coat_ss, cos_d = microfacet_reflection(wi, wo, coat_alpha, coat_alpha, "ggx", singular_below=singular)
    if early:
        # 4.2's bsdf_microfacet_setup_fresnel_dielectric neither compensates the coat nor has a
        # table for a plain dielectric: its estimate is the Fresnel at the view, a smooth one's.
        coat_comp = 1.0
        estimate = fresnel_dielectric(mu, coat_ior)
    else:
        coat_comp = ggx_energy_compensation(coat_alpha, coat_alpha, mu, fresnel_dielectric_average(coat_ior), form)
        estimate = m.select(m.gt(coat_ior, 1.0), albedo_estimate(coat_alpha, coat_alpha, mu, coat_ior,
                                                                f0_from_ior(coat_ior), form), 0.0)
    coat_f = p["coat_weight"] * w * fresnel_dielectric(cos_d, coat_ior) * coat_ss * coat_comp
    total = total + m.select(coat_on, coat_f, 0.0)
    cos_t = m.safe_sqrt(1.0 - (1.0 - mu * mu) / (coat_ior * coat_ior))
    tint = m.pow(m.max(p["coat_tint"], 0.0), 1.0 / m.max(cos_t, m.TINY))
    if rebuilt:
        coat_w = saturate(1.0 - p["coat_weight"] * (1.0 - tint * (1.0 - estimate)))
    else:
        # The layer's weight carries the darkening comp / energy_scale = comp E (none in 4.2).
        darkening = 1.0 if early else coat_comp * ggx_albedo(coat_alpha, coat_alpha, mu, form)
        coat_w = saturate(1.0 - p["coat_weight"] * darkening * estimate) * mix(1.0, tint, p["coat_weight"])
    w = w * m.select(coat_on, coat_w, 1.0)

    # Metallic
    ax, ay = metallic_alphas(p["roughness"], p["anisotropic"])
    metal_ss, cos_d = microfacet_reflection(wi, wo, ax, ay, "ggx", p["anisotropic_rotation"], singular)
    f0_metal = saturate(p["base_color"])
    b = f82_b_from_tint(f0_metal, m.min(p["specular_tint"], 1.0))
    film = thin_film.on(p)
    metal_f = f82(cos_d, f0_metal, b)
    if film_form == "5_0":  # 4.2 to 4.5 leave the metal bare
        metal_f = m.select(film, thin_film.f82_tint(p, cos_d, f0_metal, f82(F82_COS, f0_metal, b)), metal_f)
    metal_f = metal_f * metal_ss
    if multi:
        metal_f = metal_f * ggx_energy_compensation(ax, ay, mu, f82_average(f0_metal, b), form)
    metal_on = m.gt(p["metallic"], WEIGHT_CUTOFF)
    total = total + m.select(metal_on, p["metallic"] * w * metal_f, 0.0)
    w = w * m.select(metal_on, 1.0 - saturate(p["metallic"]), 1.0)

    # Specular
    ior = m.max(p["ior"], 1e-5)
    f0 = f0_from_ior(ior) * 2.0 * m.max(p["ior_level"], 0.0)
    eta = ior_from_f0(f0)
    spec_on = m.gt(m.select(film, 1.0, m.select(m.gt(eta, 1.0), 1.0, 0.0)), 0.5)
    f0_real = f0_from_ior(eta)
    remap = saturate((fresnel_dielectric(cos_d, eta) - f0_real) / m.max(1.0 - f0_real, m.TINY))

    def film_fresnel(cos_i, f0_tinted, channel):
        """The film's Fresnel over the layer's dielectric, scaled towards the tinted F0
        (``generalized_schlick_fresnel``)."""
        value = thin_film.dielectric({**p, "channel": channel}, cos_i, eta, film_form)
        scale = mix(1.0, f0_tinted / m.max(f0_real, m.TINY), saturate((value - 1.0) / (f0_real - 1.0)))
        return m.select(m.gt(f0_real, 1e-5), value * scale, value)

    def layer(tint, channel=p["channel"]):
        """(f, Multiscatter's darkening, the albedo estimate) of the specular layer with tint
        ``tint`` in colour channel ``channel``."""
        f0_tinted = saturate(f0 * tint)
        f = m.select(film, film_fresnel(cos_d, f0_tinted, channel), mix(f0_tinted, 1.0, remap)) * metal_ss
        darkening = 1.0
        if multi:
            average = mix(f0_tinted, 1.0, saturate((fresnel_dielectric_average(eta) - f0_real)
                                                   / m.max(1.0 - f0_real, m.TINY)))
            comp = ggx_energy_compensation(ax, ay, mu, average, form)
            f = f * comp
            darkening = comp * ggx_albedo(ax, ay, mu, form)
        estimate = m.select(film, film_fresnel(mu, f0_tinted, channel), albedo_estimate(ax, ay, mu, eta, f0_tinted, form))
        return f, darkening, estimate

    spec_f, spec_darkening, _ = layer(p["specular_tint"])
    _, max_darkening, max_estimate = layer(p["specular_tint_max"])
    if rebuilt:
        spec_share = spec_darkening * max_estimate
    else:
        # The estimate starts from the Fresnel at the view's cosine and gives 0 where that is 0
        # in every channel, blacked-out ones included: with no F0 left (Specular Tint black)
        # where the real dielectric's Fresnel dips below its F0 (towards Brewster's angle, for
        # high IORs).
        remap_view = saturate((fresnel_dielectric(mu, eta) - f0_real) / m.max(1.0 - f0_real, m.TINY))
        reflects = m.gt(m.max(remap_view, saturate(f0 * p["specular_tint_max_all"])), 0.0)
        spec_share = m.select(reflects, max_darkening * max_estimate, 0.0)
    # Under a film: the largest of every channel's own estimate (4.5: times its darkening, over
    # the channels the coat leaves).
    shares = []
    for c in range(3):
        tint = p[f"specular_tint_{c}"]
        _, darkening, estimate = layer(m.max(tint, 0.0), float(c))
        shares.append(estimate if rebuilt else m.select(m.gt(tint, -0.5), darkening * estimate, 0.0))
    largest = m.max(m.max(shares[0], shares[1]), shares[2])
    spec_share = m.select(film, spec_darkening * largest if rebuilt else largest, spec_share)
    total = total + m.select(spec_on, w * spec_f, 0.0)
    w = w * m.select(spec_on, saturate(1.0 - spec_share), 1.0)

    # Diffuse (4.2's node has no Diffuse Roughness: Lambert, the Oren-Nayar form at roughness 0)
    roughness = 0.0 if early else p["diffuse_roughness"]
    return total + w * diffuse(wi, wo, m.max(p["base_color"], 0.0), roughness, form)




LOBE = LobeType(
    id="blender_principled",
    title="Blender Principled BSDF",
    params=PARAMS,
    brdf=brdf,
    sample=cosine_sample,
    pdf=cosine_pdf,
    reference="Cycles svm/closure.h (CLOSURE_BSDF_PRINCIPLED_ID), closure/bsdf_microfacet.h, closure/bsdf_util.h, "
    "closure/bsdf_sheen.h, closure/bsdf_oren_nayar.h; C. Kulla, A. Conty, Revisiting physically based shading at "
    "Imageworks, 2017; OpenPBR Surface 1.1.",
    energy="Layers weighted by one minus the albedo of the layers above: albedo about at most 1 for colours <= 1 "
    "(the estimates are Cycles' tables, not exact integrals).",
    albedo_bound=None,
    options={"distribution": ("multi_ggx", "ggx"), versions.OPTION: ("4_5", "4_2", "5_0", "5_3")},
    widths=("roughness", "coat_roughness", "sheen_roughness"),
    switches=("specular_tint_max_all",),
    isotropic_when=lambda q: q["anisotropic"] == 0.0,
    reciprocal=False,
    mirror_symmetric=False,  # the Anisotropic Rotation socket turns the tangent
)
