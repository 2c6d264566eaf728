"""Blender's Sheen BSDF (Microfiber), one colour channel: ``blender_sheen``.

Sockets: Color -> ``base_color``, Roughness -> ``roughness``. Cycles 4.2 to 5.3
(``closure/bsdf_sheen.h``; T. Zeltner, B. Burley, M. J.-Y. Chiang, "Practical Multiple-
Scattering Sheen Using Linearly Transformed Cosines", 2022): a linearly transformed cosine in
the frame whose tangent points towards the view,

    f = C A(mu, r) a^2 / (pi ((a x + b z)^2 + a^2 y^2 + z^2)^2)

with (x, y, z) the light in that frame, and a, b and the albedo A Cycles' fitted tables at the
view cosine mu = cos_o and r = clamp(saturate(Roughness), 1e-3, 1) (the ``sheen_4_2`` set of
:mod:`fitting.lobes.native.tables`, measured from Blender; 4.5, 5.0 and 5.3 hold the same).
Where |a| < 1e-5 or A < 1e-5 the closure is dropped (f = 0).

The colour enters linearly (a Linear stack: one lobe, the colour as scale). The LTC depends on
the view, so the lobe is not reciprocal; it is sampled by the cosine (the LTC's own sampler
draws the light for a given view, the other way round). Albedo at most A <= 1.
"""

from __future__ import annotations

import math

from ... import expr as m
from ..base import LobeType, Param
from ..sampling import cosine_pdf, cosine_sample
from . import tables
from .cycles import saturate
from .nodes import NodeSpec

NODE = NodeSpec("ShaderNodeBsdfSheen", {"base_color": "Color", "roughness": "Roughness"},
                {"distribution": "MICROFIBER"}, colour=("base_color",))


def albedo(mu, roughness):
    """The albedo A the closure reads at view cosine ``mu`` and the Roughness socket's value."""
    return tables.lookup(tables.SHEEN, "albedo", mu, _roughness(roughness))


def _roughness(roughness):
    return m.clamp(saturate(roughness), 1e-3, 1.0)


def sheen(wi, wo, roughness):
    """(f of the white closure, the albedo A it read): the Sheen closure at Roughness
    ``roughness`` (``bsdf_sheen_setup`` / ``_eval``), 0 where Cycles drops it."""
    r = _roughness(roughness)
    mu = wo.z
    a = tables.lookup(tables.SHEEN, "a", mu, r)
    b = tables.lookup(tables.SHEEN, "b", mu, r)
    albedo_ = albedo(mu, roughness)
    # The frame: tangent towards the view's azimuth (make_orthonormals_safe_tangent(N, view)).
    length = m.sqrt(m.max(wo.x * wo.x + wo.y * wo.y, m.TINY))
    x = (wi.x * wo.x + wi.y * wo.y) / length
    y = (wi.y * wo.x - wi.x * wo.y) / length
    u = a * x + b * wi.z
    q = u * u + a * a * y * y + wi.z * wi.z
    kept = m.land(m.gt(m.max(a, -a), 1e-5), m.gt(albedo_, 1e-5))
    return m.select(kept, albedo_ * a * a / (math.pi * q * q), 0.0), m.select(kept, albedo_, 0.0)


def brdf(wi, wo, p, opt):
    f, _ = sheen(wi, wo, p["roughness"])
    return p["base_color"] * f




LOBE = LobeType(
    id="blender_sheen",
    title="Blender Sheen BSDF (Microfiber)",
    params=(
        Param("base_color", 0.8, 0.0, 1.0, "this channel of the Color socket"),
        Param("roughness", 0.5, 0.0, 1.0, "the Roughness socket"),
    ),
    brdf=brdf,
    sample=cosine_sample,
    pdf=cosine_pdf,
    reference="Cycles closure/bsdf_sheen.h; T. Zeltner, B. Burley, M. J.-Y. Chiang, Practical multiple-"
    "scattering sheen using linearly transformed cosines, SIGGRAPH Talks 2022.",
    energy="An LTC (integrates to at most 1) times the fitted albedo A <= 1: albedo at most the Color value.",
    albedo_bound=1.0,
    widths=("roughness",),
    reciprocal=False,
)
