"""Sampling building blocks shared by the lobes, written over the math interface."""

from __future__ import annotations

import math

from .. import expr as m
from ..expr import Expr, Vec3

TWO_PI = 2.0 * math.pi


def abs_(x: Expr) -> Expr:
    return m.max(x, -x)


def sin_from_cos(c: Expr) -> Expr:
    return m.safe_sqrt(1.0 - c * c)


def spherical(cos_theta: Expr, phi: Expr) -> Vec3:
    """Unit vector at polar cosine ``cos_theta`` and azimuth ``phi`` around +z."""
    s = sin_from_cos(cos_theta)
    return Vec3(s * m.cos(phi), s * m.sin(phi), cos_theta)


def cosine_hemisphere(u1: Expr, u2: Expr) -> Vec3:
    """Malley's method: density cos(theta) / pi over the upper hemisphere."""
    r = m.sqrt(u1)
    phi = TWO_PI * u2
    return Vec3(r * m.cos(phi), r * m.sin(phi), m.safe_sqrt(1.0 - u1))


def cosine_hemisphere_pdf(wo: Vec3) -> Expr:
    return m.max(wo.z, 0.0) * (1.0 / math.pi)


def cosine_sample(wi: Vec3, u1: Expr, u2: Expr, p, opt) -> Vec3:
    """The sampler of a lobe sampled by its cosine alone (:func:`cosine_hemisphere`), in the
    signature of :attr:`~fitting.lobes.base.LobeType.sample`: diffuse-like lobes share it."""
    return cosine_hemisphere(u1, u2)


def cosine_pdf(wi: Vec3, wo: Vec3, p, opt) -> Expr:
    """The density of :func:`cosine_sample`, in the signature of the lobes' ``pdf``."""
    return cosine_hemisphere_pdf(wo)


def from_slopes(sx: Expr, sy: Expr) -> Vec3:
    """The microfacet normal whose slopes are (sx, sy): normalize(-sx, -sy, 1)."""
    return m.normalize(Vec3(-sx, -sy, 1.0))


def upper_half_vector(wi: Vec3, wo: Vec3) -> Vec3:
    """normalize(wi + wo) turned into the upper hemisphere: the normal that mirrors wi to wo."""
    h = m.normalize(wi + wo)
    return m.vec_select(m.gt(h.z, 0.0), h, -h)


def reflected_pdf(wi: Vec3, wo: Vec3, pdf_h: Expr) -> Expr:
    """Density of wo = reflect(wi, h) for h drawn with solid-angle density pdf_h:
    the Jacobian |d omega_h / d omega_o| = 1 / (4 |wo . h|) (Walter et al. 2007, eq. 14)."""
    h = m.normalize(wi + wo)
    return pdf_h / (4.0 * m.max(m.dot(wo, h), m.TINY))


def frame_around(n: Vec3) -> tuple[Vec3, Vec3]:
    """Two unit vectors completing the unit ``n`` to an orthonormal frame, without branches
    (Duff et al. 2017, "Building an Orthonormal Basis, Revisited", listing 3)."""
    sign = m.select(m.gt(n.z, 0.0), 1.0, -1.0)
    a = -1.0 / (sign + n.z)
    b = n.x * n.y * a
    t = Vec3(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x)
    s = Vec3(b, sign + n.y * n.y * a, -n.y)
    return t, s


def cosine_power_around(axis: Vec3, exponent: Expr, u1: Expr, u2: Expr) -> Vec3:
    """Direction with density (n + 1) / (2 pi) max(axis . w, 0)^n over the sphere."""
    local = spherical(m.pow(u1, 1.0 / (exponent + 1.0)), TWO_PI * u2)
    t, s = frame_around(axis)
    return t * local.x + s * local.y + axis * local.z


def cosine_power_pdf(axis: Vec3, exponent: Expr, w: Vec3) -> Expr:
    return (exponent + 1.0) * (1.0 / TWO_PI) * m.pow(m.max(m.dot(axis, w), 0.0), exponent)


def schlick(f0: Expr, cos_d: Expr) -> Expr:
    """Schlick's Fresnel approximation f0 + (1 - f0)(1 - cos)^5 (Schlick 1994, eq. 24)."""
    c = 1.0 - m.clamp(cos_d, 0.0, 1.0)
    c2 = c * c
    return f0 + (1.0 - f0) * (c2 * c2 * c)
