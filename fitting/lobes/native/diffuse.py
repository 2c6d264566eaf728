"""Blender's Diffuse BSDF, one colour channel: ``blender_diffuse``.

Sockets: Color -> ``base_color`` (this channel's value), Roughness -> ``roughness``. Cycles
(``svm/closure.h`` CLOSURE_BSDF_DIFFUSE_ID, ``closure/bsdf_diffuse.h``,
``closure/bsdf_oren_nayar.h``), with sigma = saturate(roughness), C = base_color:

- Lambert, f = C / pi, for roughness == 0 (4.2) or roughness < 1e-5 (4.5 and later);
- option ``blender="4_2"``: the Oren-Nayar form Cycles kept until 4.2,
  f = C (A + B t), A = 1 / (pi + (3 pi - 4) sigma / 6), B = sigma A,
  t = wi . wo - cos_i cos_o, divided by max(cos_i, cos_o) where positive;
- ``"4_5"`` (4.5, 5.0): Fujii's improved Oren-Nayar (https://mimosa-pudica.net/improved-oren-nayar.html)
  with OpenPBR's multiple-scattering term,
  f = C (A + B t + E_ms (1 - E(cos_i)) (1 - E(cos_o))), A = 1 / (pi + (pi/2 - 2/3) sigma),
  E(cos) = A pi + B G(cos) the single-scattering albedo, G Fujii's function,
  E_avg = A pi + (2 pi - 5.6) B / 3,
  E_ms = c^2 E_avg / (pi (1 - E_avg) (1 - c (1 - E_avg))), c = saturate(C);
- ``"5_3"``: the same with c in place of c^2 in E_ms (5.3 dropped the factor the closure
  weight C already carries; measured: 2.2 % brighter at roughness 0.8).

The colour enters non-linearly (E_ms), so an RGB Diffuse BSDF is a Fixed stack with one lobe
per channel, scale 1. Reciprocal (every term is symmetric in wi and wo); albedo at most C <= 1
(the multiple-scattering term restores what single scattering loses, no more).
"""

from __future__ import annotations

import math

from ... import expr as m
from ..base import LobeType, Param
from ..sampling import cosine_pdf, cosine_sample
from . import versions
from .cycles import FLT_MIN, oren_nayar_g, saturate
from .nodes import NodeSpec

NODE = NodeSpec("ShaderNodeBsdfDiffuse", {"base_color": "Color", "roughness": "Roughness"}, colour=("base_color",))
#: Below this roughness the 4.5 and later Diffuse BSDF is Lambertian (``roughness < 1e-5f``).
LAMBERT_BELOW = 1e-5


def _t(wi, wo):
    """Oren-Nayar's t: wi . wo - cos_i cos_o, over max(cos_i, cos_o) where positive."""
    t = m.dot(wi, wo) - wi.z * wo.z
    return m.select(m.gt(t, 0.0), t / (m.max(wi.z, wo.z) + FLT_MIN), t)


def diffuse(wi, wo, colour, roughness, form: str):
    """The Diffuse closure of colour ``colour`` and Roughness ``roughness`` in form ``form``
    (``bsdf_diffuse`` / ``bsdf_oren_nayar``, as the Diffuse and Principled BSDFs set it up)."""
    sigma = saturate(roughness)
    if form == "4_2":
        a = 1.0 / (math.pi + (3.0 * math.pi - 4.0) / 6.0 * sigma)
        return colour * (a + sigma * a * _t(wi, wo))
    sigma_on = m.max(sigma, LAMBERT_BELOW)  # the Lambert branch keeps this one finite
    a = 1.0 / (math.pi + sigma_on * (0.5 * math.pi - 2.0 / 3.0))
    b = sigma_on * a
    albedo = saturate(colour)
    e_avg = a * math.pi + (2.0 * math.pi - 5.6) / 3.0 * b
    reach = albedo * albedo if form == "4_5" else albedo
    e_ms = (1.0 / math.pi) * reach * (e_avg / (1.0 - e_avg)) / (1.0 - albedo * (1.0 - e_avg))
    # 1 - E(cos) is 0 at grazing (G(0) = pi/2 - 2/3 makes E exactly 1); the floor keeps float32
    # rounding from taking it below.
    missing_i = m.max(1.0 - (a * math.pi + b * oren_nayar_g(wi.z)), 0.0)
    missing_o = m.max(1.0 - (a * math.pi + b * oren_nayar_g(wo.z)), 0.0)
    oren_nayar = colour * (a + b * _t(wi, wo) + e_ms * missing_i * missing_o)
    return m.select(m.gt(LAMBERT_BELOW, roughness), colour * (1.0 / math.pi), oren_nayar)


def brdf(wi, wo, p, opt):
    return diffuse(wi, wo, p["base_color"], p["roughness"], opt[versions.OPTION])




LOBE = LobeType(
    id="blender_diffuse",
    title="Blender Diffuse BSDF",
    params=(
        Param("base_color", 0.8, 0.0, 1.0, "this channel of the Color socket"),
        Param("roughness", 0.0, 0.0, 1.0, "the Roughness socket (Oren-Nayar sigma); 0 is Lambertian"),
    ),
    brdf=brdf,
    sample=cosine_sample,
    pdf=cosine_pdf,
    reference="Cycles closure/bsdf_oren_nayar.h; Y. Fujii, A tiny improvement of Oren-Nayar reflectance "
    "model; OpenPBR Surface 1.1 (energy-preserving Oren-Nayar); M. Oren, S. K. Nayar, SIGGRAPH 1994.",
    energy="Directional albedo at most the Color value (1 for base_color = 1): any scale <= 1 conserves energy.",
    albedo_bound=1.0,
    options={versions.OPTION: ("4_5", "4_2", "5_3")},
)
