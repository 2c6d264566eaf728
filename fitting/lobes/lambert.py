"""Lambertian lobe: f = 1 / pi, the ideal diffuse reflector (Lambert 1760).

Directional albedo is exactly 1 for every incident direction, so the lobe conserves
energy for any scale <= 1.
"""

from __future__ import annotations

import math

from .. import expr as m
from .base import LobeType
from .sampling import cosine_pdf, cosine_sample


def brdf(wi, wo, p, opt):
    return m.const(1.0 / math.pi)




LOBE = LobeType(
    id="lambert",
    title="Lambertian",
    params=(),
    brdf=brdf,
    sample=cosine_sample,
    pdf=cosine_pdf,
    reference="J. H. Lambert, Photometria, 1760.",
    energy="Albedo is exactly 1: any scale <= 1 conserves energy.",
    albedo_bound=1.0,
    constant=True,
)
