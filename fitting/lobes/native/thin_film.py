"""Cycles' thin-film Fresnel, written once over the math interface: the reflectance of a
dielectric film of Thin Film Thickness (nm) and Thin Film IOR on a dielectric, a conductor or an
F82-Tint base, for one colour channel (``fresnel_iridescence`` in ``kernel/closure/bsdf_util.h``,
read from the sources bpy 4.2.23, 4.5.18, 5.0.1 and 5.3.1 ship). Two forms (:data:`FORMS`):
``"5_0"`` (5.0 and later, ``fresnel_iridescence_channel``; any base) and ``"4_2"`` (4.2 to 4.5,
the same in both; a dielectric base only, the Principled's specular layer).

Belcour and Barla (2017, "A Practical Extension to Microfacet Theory for the Modeling of Varying
Iridescence", eq. 10) sum the film's multiple reflections as a Fourier series in the optical path
difference OPD = 2 n_film d cos theta_film and integrate each term against the channel's
spectral sensitivity in closed form:

    R = R12 + Rs + sum_{m=1..3} 2 C_m Re(phasor^m conj(S_c(m OPD))),
    Rs = T121^2 R23 / (1 - R12 R23), C_m = (Rs - T121) (R12 R23)^(m/2),

per polarisation (s, p) with R12 and R23 the reflectances of the top (air to film) and bottom
(film to base) interfaces, T121 = 1 - R12, and phasor = exp(i (phi23 + phi21)) their phase
shifts; the result is the mean of the two, saturated. In 5.0, S_c is the Fourier transform of channel
c's sensitivity in wavenumber, a table (``tables/thin_film_5_0.json``, made by
``bench/thin_film_table.py`` from the CIE 1931 observer and Blender's default scene-linear
space, Linear Rec.709) read as Cycles reads it, linear between 512 OPDs from 0 to
60000 / (2 pi) nm. Below 1 nm the film's index blends to the ambient one (smoothstep); total
internal reflection at either interface gives 1. The ambient medium is air (index 1): the
closures here are reflections seen from outside.

4.2 to 4.5 (``iridescence_lookup_sensitivity``) sum the series in CIE XYZ instead, with the
Gaussian fit of the CIE functions' transforms of Belcour and Barla's reference code: for XYZ
component j, G_j(OPD) = a_j sqrt(2 pi v_j) cos(mu_j phi) exp(-v_j phi^2) / 1.0685e-7 at
phi = 2 pi OPD 1e-9 (X with a second Gaussian), the phasor being real there (a dielectric base:
phases 0 or pi). The XYZ result is multiplied by the working space's white point (illuminant E
to it, "just multiply by the white point") and taken to RGB by the working space's matrix,
Linear Rec.709's (:data:`XYZ_TO_REC709`), then saturated: channel c is the sum with
S_c = sum_j M[c, j] w_j G_j, w = M^-1 (1, 1, 1) (its rows sum to 1, so the first terms pass
unchanged). The film's index blends to air's below 30 nm (smoothstep), not 1 nm.

Which channel a lobe is enters as the parameter ``channel`` (0 red, 1 green, 2 blue): the
sensitivities differ per channel, while every other parameter of a native lobe is the
channel's own socket value.
"""

from __future__ import annotations

import math

from ... import expr as m
from ..base import Param
from . import tables
from .cycles import conductor_polarized, conductor_terms, f82, f82_b_from_value, mix, saturate

#: ``THINFILM_THICKNESS_CUTOFF`` (kernel/svm/types.h), 0.1f: films at or below it (nm) are no
#: film. The float32 value, so that a socket of 0.1 is no film here as there.
THICKNESS_CUTOFF = 0.10000000149011612
#: The table's OPD range: it covers 0 to 60000 / (2 pi) nm in 512 entries.
_OPD_SCALE = 2.0 * math.pi / 60000.0
_SET = "thin_film_5_0"
#: The film's forms, the first release of each: 4.2 to 4.5 the Gaussian XYZ fit, 5.0 the table.
FORMS = ("4_2", "5_0")
#: Below this thickness (nm) the film's index blends to air's, by form.
_BLEND = {"4_2": 30.0, "5_0": 1.0}
#: CIE XYZ (D65) -> Linear Rec.709, as Blender's OCIO config writes it (``Linear Rec.709``'s
#: ``from_scene_reference`` after ``ACES-AP0_to_CIE-XYZ-D65_BFD``), 4.2 to 5.3 alike.
XYZ_TO_REC709 = ((3.2409699, -1.5373832, -0.4986108),
                 (-0.9692436, 1.8759675, 0.0415551),
                 (0.0556301, -0.2039770, 1.0569715))
#: 4.2's Gaussian fit per XYZ component: (amplitude, mean, variance), and X's second Gaussian
#: (its amplitude already times sqrt(2 pi v)); all divided by the norm.
_GAUSSIANS = ((5.4856e-13, 1.6810e06, 4.3278e09), (4.4201e-13, 1.7953e06, 9.3046e09),
              (5.2481e-13, 2.2084e06, 6.6121e09))
_GAUSSIAN_X2 = (1.64408e-8, 2.2399e06, 4.5282e09)
_GAUSSIAN_NORM = 1.0685e-7

PARAMS = (
    Param("thin_film_thickness", 0.0, 0.0, 100000.0, "the Thin Film Thickness socket, in nm: 0 (at most 0.1) "
          "is no film"),
    Param("thin_film_ior", 1.33, 1.0, 1000.0, "the Thin Film IOR socket: the film's index of refraction"),
    Param("channel", 0.0, 0.0, 2.0, "which colour channel this lobe is (0 red, 1 green, 2 blue): the thin "
          "film's spectral sensitivity; not a socket"),
)


def on(p) -> m.Expr:
    """Whether the lobe's parameters make a film (Thickness above the cutoff)."""
    return m.gt(p["thin_film_thickness"], THICKNESS_CUTOFF)


def _sensitivity(channel, opd) -> tuple[m.Expr, m.Expr]:
    """(Re, Im) of S_c at ``opd`` (nm), the table read at 2 pi OPD / 60000 and row ``channel``."""
    x, row = opd * _OPD_SCALE, channel * 0.5
    return tables.lookup(_SET, "re", x, row), tables.lookup(_SET, "im", x, row)


def _xyz_weights() -> tuple[tuple[float, ...], ...]:
    """M diag(w), w = M^-1 (1, 1, 1): XYZ to the working space after the white point."""
    import numpy as np

    matrix = np.array(XYZ_TO_REC709)
    return tuple(tuple(row) for row in (matrix * np.linalg.solve(matrix, np.ones(3))).tolist())


def _sensitivity_4_2(channel, opd) -> tuple[m.Expr, m.Expr]:
    """(S_c, 0) at ``opd`` (nm) from the Gaussian fit in XYZ taken to channel ``channel`` (a
    real phasor, a dielectric base's, reads the real part alone)."""
    phase = opd * (2.0 * math.pi * 1e-9)
    phase_sq = phase * phase
    xyz = [a * math.sqrt(2.0 * math.pi * v) / _GAUSSIAN_NORM * m.cos(mu * phase) * m.exp(-v * phase_sq)
           for a, mu, v in _GAUSSIANS]
    a, mu, v = _GAUSSIAN_X2
    xyz[0] = xyz[0] + a / _GAUSSIAN_NORM * m.cos(mu * phase) * m.exp(-v * phase_sq)
    rows = [sum((w * g for w, g in zip(row[1:], xyz[1:])), row[0] * xyz[0]) for row in _xyz_weights()]
    # Linear between the channels, as 5.0's table is read between its rows.
    return mix(mix(rows[0], rows[1], saturate(channel)), rows[2], saturate(channel - 1.0)), m.const(0.0)


_SENSITIVITY = {"4_2": _sensitivity_4_2, "5_0": _sensitivity}


def _dielectric_polarized(cos_i, eta):
    """(R_s, R_p, cos_t, sign_s, sign_p, tir) into relative index ``eta`` from cos_i >= 0:
    the reflectances, the refracted cosine (positive), the sign of each reflected amplitude
    (its phase shift, 0 or pi) and whether the light is totally reflected
    (``fresnel_dielectric_polarized``)."""
    cos_t_sq = eta * eta - (1.0 - cos_i * cos_i)
    tir = m.select(m.gt(cos_t_sq, 0.0), 0.0, 1.0)
    cos_t = m.safe_sqrt(cos_t_sq) / eta
    r_s = (cos_i - eta * cos_t) / m.max(cos_i + eta * cos_t, m.TINY)
    r_p = (eta * cos_i - cos_t) / m.max(eta * cos_i + cos_t, m.TINY)
    sign_s = m.select(m.gt(0.0, r_s), -1.0, 1.0)
    sign_p = m.select(m.gt(0.0, r_p), -1.0, 1.0)
    return r_s * r_s, r_p * r_p, cos_t, sign_s, sign_p, tir


def _conductor_polarized(cos_i, eta1, n, k, f_82=None):
    """(R_s, R_p, phasor_s, phasor_p) of a conductor n + ik under a medium of index eta1 at
    cos_i (``fresnel_conductor_polarized``): the phasors exp(i phi) as (re, im) pairs, phi_s =
    phi_p at normal incidence. With ``f_82`` the reflectances are the F82-Tint model of the
    conductor's F0 relative to eta1 and that value at 82 degrees instead."""
    u_sq, v_sq = conductor_terms(cos_i, eta1, n, k)
    if f_82 is None:
        r_s, r_p = conductor_polarized(cos_i, eta1, n, k)
    else:
        n_rel, k_rel_sq = n / eta1, k * k / (eta1 * eta1)
        f0 = ((n_rel - 1.0) * (n_rel - 1.0) + k_rel_sq) / ((n_rel + 1.0) * (n_rel + 1.0) + k_rel_sq)
        r_s = r_p = f82(cos_i, f0, f82_b_from_value(f0, f_82))
    nk_sq = n * n + k * k
    re_s = eta1 * eta1 * cos_i * cos_i - u_sq - v_sq
    im_s = -2.0 * eta1 * cos_i * m.sqrt(v_sq)
    re_p = nk_sq * cos_i * nk_sq * cos_i - eta1 * eta1 * (u_sq + v_sq)
    im_p = 2.0 * eta1 * cos_i * (2.0 * n * k * m.sqrt(u_sq) - (n * n - k * k) * m.sqrt(v_sq))
    return r_s, r_p, _unit(re_s, im_s), _unit(re_p, im_p)


def _unit(re, im):
    """(re, im) / |re + i im|, and (1, 0) where that is 0."""
    mag = m.sqrt(re * re + im * im)
    zero = m.gt(m.TINY, mag)
    return m.select(zero, 1.0, re / m.max(mag, m.TINY)), m.select(zero, 0.0, im / m.max(mag, m.TINY))


def _airy(sensitivity, channel, r12, r23, opd, phasor):
    """One polarisation's Airy sum to third order (``iridescence_airy_summation_channel``) with
    the form's ``sensitivity``."""
    t121 = 1.0 - r12
    r123 = r12 * r23
    root = m.safe_sqrt(r123)
    rs = t121 * t121 * r23 / m.max(1.0 - r123, m.TINY)
    total = rs + r12
    cm = rs - t121
    acc_re, acc_im = phasor
    for order in (1, 2, 3):
        cm = cm * root
        s_re, s_im = sensitivity(channel, order * opd)
        total = total + cm * 2.0 * (acc_re * s_re + acc_im * s_im)
        acc_re, acc_im = acc_re * phasor[0] - acc_im * phasor[1], acc_re * phasor[1] + acc_im * phasor[0]
    return total


def _film_ior(p, form):
    """The film's index, blended towards air's below the form's 1 or 30 nm."""
    d, blend = p["thin_film_thickness"], _BLEND[form]
    t = saturate(d / blend)
    blended = mix(1.0, p["thin_film_ior"], t * t * (3.0 - 2.0 * t))
    return m.select(m.gt(blend, d), blended, m.max(p["thin_film_ior"], 1e-5))


def _reflectance(p, cos_i, bottom, form="5_0"):
    """The film's reflectance at cos_i over the base whose interface ``bottom`` gives
    (R23_s, R23_p, phasor23_s, phasor23_p, tir) from the film's index and its refracted cosine,
    in the film's ``form``."""
    film = _film_ior(p, form)
    r12_s, r12_p, cos_2, sign_s, sign_p, tir12 = _dielectric_polarized(m.max(cos_i, 0.0), film)
    r23_s, r23_p, ph23_s, ph23_p, tir23 = bottom(film, cos_2)
    opd = 2.0 * film * p["thin_film_thickness"] * cos_2
    # exp(i (phi23 + phi21)): phi21 = phi12 + pi, a sign on the top interface's real phasor.
    phasor_s = (-sign_s * ph23_s[0], -sign_s * ph23_s[1])
    phasor_p = (-sign_p * ph23_p[0], -sign_p * ph23_p[1])
    sensitivity = _SENSITIVITY[form]
    value = saturate(0.5 * (_airy(sensitivity, p["channel"], r12_s, r23_s, opd, phasor_s)
                            + _airy(sensitivity, p["channel"], r12_p, r23_p, opd, phasor_p)))
    return m.select(m.gt(tir12 + tir23, 0.0), 1.0, value)


def dielectric(p, cos_i, eta, form="5_0"):
    """The film's reflectance over a dielectric of index ``eta`` (relative to air), in the
    film's ``form`` (:data:`FORMS`)."""
    def bottom(film, cos_2):
        r_s, r_p, _, sign_s, sign_p, tir = _dielectric_polarized(cos_2, eta / film)
        return r_s, r_p, (sign_s, 0.0), (sign_p, 0.0), tir

    return _reflectance(p, cos_i, bottom, form)


def conductor(p, cos_i, n, k):
    """The film's reflectance over a conductor of index n + ik (Physical Conductor)."""
    def bottom(film, cos_2):
        return (*_conductor_polarized(cos_2, film, n, k), 0.0)

    return _reflectance(p, cos_i, bottom)


def f82_tint(p, cos_i, f0, g):
    """The film's reflectance over an F82-Tint base of F0 ``f0`` and value ``g`` at 82 degrees
    (the model's at cos = 1/7): the base read as the conductor whose n and k follow from them (Gulbrandsen 2014,
    "Artist Friendly Metallic Fresnel": n = mix((1 + sqrt r) / (1 - sqrt r), (1 - r) / (1 + r), g),
    k^2 = (r (n + 1)^2 - (n - 1)^2) / (1 - r), r = min(F0, 0.999)), its interface the F82 model
    refitted to the film's index."""
    r = m.min(f0, 0.999)
    root = m.sqrt(r)
    n = mix((1.0 + root) / (1.0 - root), (1.0 - r) / (1.0 + r), g)
    k = m.safe_sqrt((r * (n + 1.0) * (n + 1.0) - (n - 1.0) * (n - 1.0)) / (1.0 - r))

    def bottom(film, cos_2):
        return (*_conductor_polarized(cos_2, film, n, k, g), 0.0)

    return _reflectance(p, cos_i, bottom)
