"""What Cycles' closures compute, written once over the math interface for the native lobes.

Every function here restates a piece of Cycles' kernel (``intern/cycles/kernel``, Apache 2.0 /
BSD-3, read from the sources bpy ships in ``scripts/addons_core/cycles/source`` for 4.2.23,
4.5.18, 5.0.1 and 5.3.1) in our own words; the file it follows is named where it lives. Cycles
evaluates a closure from the view: its ``wi`` (``sd->wi``) is our ``wo``, and the direction
towards the light, our ``wi``, is its ``wo``. Its ``eval`` returns f times the cosine at the
light; the lobes here return f.

Blender's own clamps are kept where they change a value (``saturate`` of roughness and colours,
the anisotropy limits, the roughness below which a microfacet closure is a perfect mirror and a
point light sees nothing of it), so that a lobe and the node agree over the sockets' whole
range, and guards keep every branch finite because vectorised backends evaluate both.
"""

from __future__ import annotations

import math

from ... import expr as m
from ...expr import Expr, Vec3
from ..cook_torrance import ggx_visible_normal
from ..microfacet import beckmann_d, beckmann_slopes, ggx_d
from ..sampling import abs_, from_slopes, reflected_pdf, upper_half_vector
from . import tables

#: ``BSDF_ROUGHNESS_SQ_THRESH`` (kernel/svm/types.h): at or below this alpha_x alpha_y a
#: microfacet closure is singular (a mirror), which a point light does not see. 4.2 had 5e-7
#: (roughness 0.0266), 4.5 and later 2e-10 (roughness 0.0038).
ROUGHNESS_SQ_THRESH = 2e-10
ROUGHNESS_SQ_THRESH_4_2 = 5e-7
#: Smallest alpha the formulas see, so a singular closure's (discarded) branch stays finite.
ALPHA_FLOOR = 1e-7
#: Cycles' ``FLT_MIN`` guard in the Oren-Nayar denominator.
FLT_MIN = 1.17549435e-38

DISTRIBUTIONS = ("ggx", "beckmann", "multi_ggx")


def saturate(x: Expr) -> Expr:
    return m.clamp(x, 0.0, 1.0)


def mix(a, b, t):
    """Cycles' ``mix``: a + (b - a) t."""
    return a + (b - a) * t


# ---------------------------------------------------------------------------------------------
# Roughness and the tangent frame (kernel/svm/closure.h)


def glossy_alphas(roughness: Expr, anisotropy: Expr) -> tuple[Expr, Expr]:
    """The Glossy BSDF's (alpha_x, alpha_y): alpha = saturate(roughness)^2 stretched by the
    anisotropy clamped to [-0.99, 0.99] (x shorter for positive values: alpha (1 - a) and
    alpha / (1 - a); for negative ones alpha / (1 + a) and alpha (1 + a)), isotropic where
    |a| <= 1e-4, each then saturated (bsdf_microfacet_*_setup). The same in 4.2 to 5.3."""
    alpha = saturate(roughness) * saturate(roughness)
    a = m.clamp(anisotropy, -0.99, 0.99)
    positive = m.gt(a, 0.0)
    ax = m.select(positive, alpha * (1.0 - a), alpha / (1.0 + a))
    ay = m.select(positive, alpha / (1.0 - a), alpha * (1.0 + a))
    stretched = m.gt(abs_(a), 1e-4)
    return saturate(m.select(stretched, ax, alpha)), saturate(m.select(stretched, ay, alpha))


def metallic_alphas(roughness: Expr, anisotropy: Expr) -> tuple[Expr, Expr]:
    """The Metallic (and Principled) BSDF's (alpha_x, alpha_y): alpha = saturate(roughness)^2,
    divided and multiplied by sqrt(1 - 0.9 a) for a = saturate(anisotropy) > 0, saturated."""
    alpha = saturate(roughness) * saturate(roughness)
    aspect = m.sqrt(1.0 - 0.9 * saturate(anisotropy))
    return saturate(alpha / aspect), saturate(alpha * aspect)


def rotated(v: Vec3, rotation: Expr) -> Vec3:
    """``v`` in the frame of the tangent turned by ``rotation`` turns about the normal
    (``rotate_around_axis(T, N, 2 pi rotation)``, right-handed): x' = v . T', y' = v . (N x T')."""
    c, s = m.cos(2.0 * math.pi * rotation), m.sin(2.0 * math.pi * rotation)
    return Vec3(c * v.x + s * v.y, c * v.y - s * v.x, v.z)


def unrotated(v: Vec3, rotation: Expr) -> Vec3:
    """The inverse of :func:`rotated`."""
    return rotated(v, -rotation)


# ---------------------------------------------------------------------------------------------
# Microfacet reflection (kernel/closure/bsdf_microfacet.h)


def smith_lambda(v: Vec3, ax: Expr, ay: Expr, distribution: str) -> Expr:
    """Cycles' Lambda(v) (Heitz 2014): exact for GGX, 0.5 (sqrt(1 + alpha^2 tan^2) - 1) (eq. 72);
    for Beckmann the rational fit Walter et al. 2007 give below eq. 27 in a = 1 / (alpha tan),
    ((0.396 a - 1.259) a + 1) / ((2.181 a + 3.535) a), taken as 0 where alpha^2 tan^2 < 0.39."""
    q = (ax * ax * v.x * v.x + ay * ay * v.y * v.y) / (v.z * v.z)
    if distribution == "ggx":
        return 0.5 * (m.sqrt(1.0 + q) - 1.0)
    a = 1.0 / m.sqrt(m.max(q, 0.39))
    rational = ((0.396 * a - 1.259) * a + 1.0) / ((2.181 * a + 3.535) * a)
    return m.select(m.gt(0.39, q), 0.0, rational)


def microfacet_d(h: Vec3, ax: Expr, ay: Expr, distribution: str) -> Expr:
    """D(h): GGX 1 / (pi ax ay (hx^2/ax^2 + hy^2/ay^2 + hz^2)^2), Beckmann
    exp(-(hx^2/ax^2 + hy^2/ay^2) / hz^2) / (pi ax ay hz^4) (``bsdf_aniso_D``)."""
    return ggx_d(h, ax, ay) if distribution == "ggx" else beckmann_d(h, ax, ay)


def microfacet_reflection(wi: Vec3, wo: Vec3, ax: Expr, ay: Expr, distribution: str, rotation: Expr = 0.0,
                          singular_below: float = ROUGHNESS_SQ_THRESH) -> tuple[Expr, Expr]:
    """(f without Fresnel, h . wi): D / (4 cos_i cos_o (1 + Lambda(wi) + Lambda(wo))) with
    height-correlated Smith masking, in the frame of the tangent turned by ``rotation`` turns,
    zero where alpha_x alpha_y is at or below ``singular_below`` (``bsdf_microfacet_eval``);
    and the cosine at which Fresnel terms are evaluated. The half vector is formed before the
    frame turns, as Cycles forms it in world space: for a grazing pair near the mirror
    direction wi + wo nearly cancels, and turned inputs would carry their own rounding into it."""
    axf, ayf = m.max(ax, ALPHA_FLOOR), m.max(ay, ALPHA_FLOOR)
    distribution = shape(distribution)
    h = m.normalize(wi + wo)
    wi_t, wo_t, h_t = rotated(wi, rotation), rotated(wo, rotation), rotated(h, rotation)
    masking = 1.0 + smith_lambda(wi_t, axf, ayf, distribution) + smith_lambda(wo_t, axf, ayf, distribution)
    f = microfacet_d(h_t, axf, ayf, distribution) / (4.0 * wi.z * wo.z * masking)
    return m.select(m.gt(ax * ay, singular_below), f, 0.0), m.dot(h, wi)


def shape(distribution: str) -> str:
    """The microfacet distribution of a node's distribution: Multiscatter GGX is GGX."""
    return "ggx" if distribution == "multi_ggx" else distribution


def ggx_albedo(ax: Expr, ay: Expr, cos_o: Expr, form: str) -> Expr:
    """E, GGX single scattering's directional albedo as the release's table holds it, at
    roughness (alpha_x alpha_y)^(1/4) and the view cosine (its square root from 5.3): what
    Multiscatter GGX divides by (its ``energy_scale`` is 1 / E)."""
    table_set = tables.GGX_SET[form]
    return tables.lookup(table_set, "ggx_E", m.sqrt(m.sqrt(ax * ay)), tables.view_index(table_set, cos_o))


def ggx_energy_compensation(ax: Expr, ay: Expr, cos_o: Expr, f_ss: Expr, form: str) -> Expr:
    """Multiscatter GGX's factor on single scattering (``microfacet_ggx_preserve_energy``):
    1 + F_ms (1 - E) / E, with E the single-scattering albedo from the release's table at
    roughness (alpha_x alpha_y)^(1/4) and the view cosine (its square root from 5.3), E_avg its
    average over the hemisphere, and F_ms = F_ss E_avg / (1 - F_ss (1 - E_avg)) the average
    Fresnel after many bounces (Kulla and Conty 2017) for the closure's average single-bounce
    Fresnel F_ss: 1 / E for F_ss = 1."""
    e = ggx_albedo(ax, ay, cos_o, form)
    e_avg = tables.lookup(tables.GGX_SET[form], "ggx_Eavg", m.sqrt(m.sqrt(ax * ay)))
    f_ms = f_ss * e_avg / (1.0 - f_ss * (1.0 - e_avg))
    return 1.0 + f_ms * (1.0 - e) / e


def f82_average(f0: Expr, b: Expr) -> Expr:
    """The F82 model's hemispherical average, 2 int F(cos) cos dcos = mix(F0, 1, 1/21) - b / 126
    (``fresnel_f82_Fss``)."""
    return mix(f0, 1.0, 1.0 / 21.0) - b * (1.0 / 126.0)


def f82_b_from_value(f0: Expr, f_82: Expr) -> Expr:
    """The F82 model's b for a given value at arccos(1/7) (``fresnel_f82_B``)."""
    f5 = (6.0 / 7.0) ** 5
    return (7.0 / (f5 * 6.0 / 7.0)) * (mix(f0, 1.0, f5) - f_82)


def microfacet_sample(wi: Vec3, u1: Expr, u2: Expr, ax: Expr, ay: Expr, distribution: str) -> Vec3:
    """wo mirrored about a normal drawn from GGX's visible normals (Heitz 2018), or from
    Beckmann's D(h) h_z through its Gaussian slopes."""
    axf, ayf = m.max(ax, ALPHA_FLOOR), m.max(ay, ALPHA_FLOOR)
    if shape(distribution) == "ggx":
        h = ggx_visible_normal(wi, axf, ayf, u1, u2)
    else:
        h = from_slopes(*beckmann_slopes(axf, ayf, u1, u2))
    return m.reflect(wi, h)


def microfacet_pdf(wi: Vec3, wo: Vec3, ax: Expr, ay: Expr, distribution: str) -> Expr:
    """Density of :func:`microfacet_sample`: G1(wi) max(wi . h, 0) D(h) / cos_i (visible
    normals, G1 = 1 / (1 + Lambda) exact for GGX) or D(h) h_z, mirrored (Walter et al. eq. 14)."""
    axf, ayf = m.max(ax, ALPHA_FLOOR), m.max(ay, ALPHA_FLOOR)
    distribution = shape(distribution)
    h = upper_half_vector(wi, wo)
    d = microfacet_d(h, axf, ayf, distribution)
    if distribution == "ggx":
        g1 = 1.0 / (1.0 + smith_lambda(wi, axf, ayf, "ggx"))
        pdf_h = g1 * m.max(m.dot(wi, h), 0.0) * d / wi.z
    else:
        pdf_h = d * h.z
    return reflected_pdf(wi, wo, pdf_h)


# ---------------------------------------------------------------------------------------------
# Fresnel terms (kernel/closure/bsdf_util.h)


def schlick_weight(cos_i: Expr) -> Expr:
    """(1 - cos)^5 with cos saturated."""
    s = saturate(1.0 - cos_i)
    return s * s * s * s * s


#: cos(theta) at which F82 pins its tint: theta = arccos(1/7), about 82 degrees.
F82_COS = 1.0 / 7.0


def f82_b_from_tint(f0: Expr, tint: Expr) -> Expr:
    """The F82-Tint model's b (``fresnel_f82tint_B``): Schlick's value at arccos(1/7) times
    7 / ((6/7)^6) (1 - tint), so that the model there is Schlick's value times the tint."""
    f5 = (6.0 / 7.0) ** 5
    return mix(f0, 1.0, f5) * (7.0 / (f5 * 6.0 / 7.0)) * (1.0 - tint)


def f82(cos_i: Expr, f0: Expr, b: Expr) -> Expr:
    """F82-Tint Fresnel (Kutz et al., "Novel aspects of the Adobe Standard Material", 2021;
    ``fresnel_f82``): saturate(mix(f0, 1, s^5) - b cos s^6), s = saturate(1 - cos)."""
    s = saturate(1.0 - cos_i)
    s5 = s * s * s * s * s
    return saturate(mix(f0, 1.0, s5) - b * cos_i * s5 * s)


def conductor_terms(cos_i: Expr, eta1: Expr, n: Expr, k: Expr) -> tuple[Expr, Expr]:
    """(u^2, v^2) of a conductor of complex index n + ik under a medium of index eta1 at cos_i:
    the transmitted wave's terms (Born and Wolf 14.4.1 with n + ik), each at least 0."""
    t1 = n * n - k * k - eta1 * eta1 * (1.0 - cos_i * cos_i)
    t2 = m.sqrt(t1 * t1 + 4.0 * n * n * k * k)
    return m.max(0.5 * (t2 + t1), 0.0), m.max(0.5 * (t2 - t1), 0.0)


def conductor_polarized(cos_i: Expr, eta1: Expr, n: Expr, k: Expr) -> tuple[Expr, Expr]:
    """(R_s, R_p) of a conductor of complex index n + ik under a medium of index eta1
    (``fresnel_conductor_polarized``)."""
    u2, v2 = conductor_terms(cos_i, eta1, n, k)
    u, v = m.sqrt(u2), m.sqrt(v2)
    r_s = safe_ratio((eta1 * cos_i - u) * (eta1 * cos_i - u) + v2, (eta1 * cos_i + u) * (eta1 * cos_i + u) + v2)
    t3 = (n * n - k * k) * cos_i
    t4 = 2.0 * n * k * cos_i
    r_p = safe_ratio((t3 - eta1 * u) * (t3 - eta1 * u) + (t4 - eta1 * v) * (t4 - eta1 * v),
                     (t3 + eta1 * u) * (t3 + eta1 * u) + (t4 + eta1 * v) * (t4 + eta1 * v))
    return r_s, r_p


def conductor(cos_i: Expr, n: Expr, k: Expr) -> Expr:
    """Unpolarised reflectance of a conductor of complex index n + ik under vacuum
    (Born and Wolf 14.4.1, ``fresnel_conductor_polarized`` with ambient index 1): (Rs + Rp) / 2."""
    r_s, r_p = conductor_polarized(cos_i, 1.0, n, k)
    return 0.5 * (r_s + r_p)


def conductor_4_5(cos_i: Expr, n: Expr, k: Expr) -> Expr:
    """The conductor Fresnel of Cycles 4.5 and older (``fresnel_conductor(cosi, eta, k)``), the
    common approximation without the transmitted angle:
    R_par = ((n^2 + k^2) c^2 - 2 n c + 1) / ((n^2 + k^2) c^2 + 2 n c + 1),
    R_perp = (n^2 + k^2 - 2 n c + c^2) / (n^2 + k^2 + 2 n c + c^2), F = (R_par + R_perp) / 2."""
    c2 = cos_i * cos_i
    nk = n * n + k * k
    r_par = (nk * c2 - 2.0 * n * cos_i + 1.0) / (nk * c2 + 2.0 * n * cos_i + 1.0)
    r_perp = (nk - 2.0 * n * cos_i + c2) / m.max(nk + 2.0 * n * cos_i + c2, m.TINY)
    return 0.5 * (r_par + r_perp)


def safe_ratio(a: Expr, b: Expr) -> Expr:
    """Cycles' ``safe_divide``: a / b, and 0 where b is 0."""
    return m.select(m.gt(b, 0.0), a / m.max(b, m.TINY), 0.0)


# ---------------------------------------------------------------------------------------------
# Oren-Nayar (kernel/closure/bsdf_oren_nayar.h)


#: arccos(x) = sqrt(1 - x) P(x) on [0, 1] with |error| <= 2e-8 (Abramowitz and Stegun 4.4.46):
#: written in the math interface so that every backend evaluates the same function (GLSL's
#: acos on Mesa is off by about 1e-4), well below float32 resolution.
_ACOS_COEFFS = (1.5707963050, -0.2145988016, 0.0889789874, -0.0501743046,
                0.0308918810, -0.0170881256, 0.0066700901, -0.0012624911)  # fmt: skip


def acos_01(x: Expr) -> Expr:
    """arccos(x) for 0 <= x <= 1 (Abramowitz and Stegun 4.4.46, |error| <= 2e-8)."""
    acc = m.const(_ACOS_COEFFS[-1])
    for c in reversed(_ACOS_COEFFS[:-1]):
        acc = c + x * acc
    return m.safe_sqrt(1.0 - x) * acc


def oren_nayar_g(cos_t: Expr) -> Expr:
    """Fujii's G(theta) = sin(theta - 2/3 - sin cos) + 2/3 tan (1 - sin^3), by its Taylor
    expansion pi/2 - 2/3 - cos below cos = 1e-6 (``bsdf_oren_nayar_G``, 4.5 and later)."""
    c = m.clamp(cos_t, 1e-6, 1.0)
    s = m.safe_sqrt(1.0 - c * c)
    theta = acos_01(c)
    exact = s * (theta - 2.0 / 3.0 - s * c) + (2.0 / 3.0) * (s / c) * (1.0 - s * s * s)
    return m.select(m.gt(1e-6, cos_t), (0.5 * math.pi - 2.0 / 3.0) - cos_t, exact)
