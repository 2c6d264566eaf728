"""The native lobes (``fitting/lobes/native``) against derivations written out here, in angle
form or by quadrature, independent of the lobe code: Oren-Nayar as Cycles 4.2 had it, Fujii's
G as the integral it stands for, the energy OpenPBR's multiple-scattering term restores, GGX
with height-correlated masking (Heitz 2014), Walter's Beckmann masking fit against erf,
F82-Tint at its pinned angle, the conductor Fresnel against the complex Fresnel equations, the
version forms. The renders that prove them against Blender itself are tests/blender/test_native_closures.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import special

from fitting import expr, lobes
from fitting.evaluate import Directions, lobe_value
from fitting.lobes.native import versions
from fitting.lobes.native.cycles import (
    conductor,
    conductor_4_5,
    f82,
    f82_b_from_tint,
    oren_nayar_g,
    smith_lambda,
)
from fitting.numpy_eval import Program
from tests.helpers import sph


def value(lobe, params, wi, wo, options=None) -> np.ndarray:
    """f of ``lobe`` with ``params``, the others at their defaults (no thin film)."""
    wi, wo = np.broadcast_arrays(np.atleast_2d(wi), np.atleast_2d(wo))
    return lobe_value(lobe, {**lobes.get(lobe).defaults(), **params}, Directions(wi, wo, np.float64), options)


def evaluate(fn, **inputs):
    """A function of the math interface evaluated on numpy inputs."""
    (out,) = Program([fn(**{k: expr.var(k) for k in inputs})])(inputs)
    return np.asarray(out, float)


def hemisphere_grid(n_theta=400, n_phi=400):
    """Midpoint quadrature over the upper hemisphere in (cos theta, phi): directions, weights."""
    mu = (np.arange(n_theta) + 0.5) / n_theta
    phi = (np.arange(n_phi) + 0.5) * 2 * np.pi / n_phi
    mm, pp = np.meshgrid(mu, phi, indexing="ij")
    s = np.sqrt(1 - mm * mm)
    d = np.stack([s * np.cos(pp), s * np.sin(pp), mm], axis=-1).reshape(-1, 3)
    return d, np.full(len(d), (1.0 / n_theta) * (2 * np.pi / n_phi))


# ---------------------------------------------------------------------------------------------
# Diffuse


@pytest.mark.parametrize("theta_i,theta_o,dphi", [(30, 60, 0), (60, 30, 45), (75, 80, 170), (10, 85, 90), (50, 50, 0)])
@pytest.mark.parametrize("sigma", [0.3, 1.0])
def test_diffuse_4_2_is_oren_nayar_in_angle_form(theta_i, theta_o, dphi, sigma):
    # Blender's old form: f = C (A + B max-scaled t), t = cos(dphi) sin(ti) sin(to), divided by
    # max(cos ti, cos to) where positive: A + B cos(dphi) sin(alpha) tan(beta) there.
    c = 0.7
    a = 1 / (math.pi + (3 * math.pi - 4) / 6 * sigma)
    ti, to, dp = map(math.radians, (theta_i, theta_o, dphi))
    t = math.cos(dp) * math.sin(ti) * math.sin(to)
    if t > 0:
        t = math.cos(dp) * math.sin(max(ti, to)) * math.tan(min(ti, to))
    expected = c * (a + sigma * a * t)
    got = value("blender_diffuse", {"base_color": c, "roughness": sigma}, sph(theta_i, 0.0), sph(theta_o, dphi),
                {"blender": "4_2"})
    assert got[0] == pytest.approx(expected, rel=1e-12)


def test_fujii_g_is_the_integral_of_t():
    # E(theta) = integral of (A + B t) cos over the hemisphere = A pi + B G(theta): G is the
    # integral of t cos theta_o, whatever the form calls it.
    d, w = hemisphere_grid(600, 600)
    for theta in (0.0, 20.0, 45.0, 70.0, 85.0):
        v = sph(theta, 0.0)
        t = d @ v - v[2] * d[:, 2]
        t = np.where(t > 0, t / np.maximum(v[2], d[:, 2]), t)
        expected = np.sum(t * d[:, 2] * w)
        assert evaluate(lambda c: oren_nayar_g(c), c=np.array([v[2]]))[0] == pytest.approx(expected, abs=2e-4), theta


@pytest.mark.parametrize("form", ["4_5", "5_3"])
@pytest.mark.parametrize("sigma", [0.2, 0.6, 1.0])
def test_white_oren_nayar_keeps_its_energy(form, sigma):
    # OpenPBR's multiple scattering restores what single scattering loses: albedo 1 for a white
    # surface, to the accuracy of Cycles' closed-form E_avg (a fit: (2 pi - 5.6) / 3).
    d, w = hemisphere_grid()
    for theta in (0.0, 40.0, 70.0, 85.0):
        f = value("blender_diffuse", {"base_color": 1.0, "roughness": sigma}, sph(theta, 0.0), d, {"blender": form})
        assert np.sum(f * d[:, 2] * w) == pytest.approx(1.0, abs=3e-3), theta


@pytest.mark.parametrize("form", ["4_5", "5_3"])
def test_diffuse_is_fujii_plus_openpbr_multiple_scattering(form):
    # f = C (A + B t + E_ms (1 - E(ti)) (1 - E(to))), A = 1 / (pi + (pi/2 - 2/3) sigma), B = sigma A,
    # E(theta) the single-scattering albedo (here by quadrature, not Fujii's closed form),
    # E_ms = c^k E_avg / (pi (1 - E_avg) (1 - c (1 - E_avg))), k = 2 (4.5) or 1 (5.3),
    # E_avg = A pi + (2 pi - 5.6) B / 3 (Cycles' closed form).
    sigma, c = 0.7, 0.6
    a = 1 / (math.pi + (math.pi / 2 - 2 / 3) * sigma)
    b = sigma * a
    d, w = hemisphere_grid(600, 600)

    def albedo(theta):
        v = sph(theta, 0.0)
        t = d @ v - v[2] * d[:, 2]
        t = np.where(t > 0, t / np.maximum(v[2], d[:, 2]), t)
        return np.sum((a + b * t) * d[:, 2] * w)

    e_avg = a * math.pi + (2 * math.pi - 5.6) / 3 * b
    e_ms = c ** (2 if form == "4_5" else 1) * e_avg / (math.pi * (1 - e_avg) * (1 - c * (1 - e_avg)))
    for (ti, pi_), (to, po) in [((30, 0), (60, 120)), ((80, 10), (20, 200)), ((45, 0), (45, 0))]:
        wi, wo = sph(ti, pi_), sph(to, po)
        t = wi @ wo - wi[2] * wo[2]
        t = t / max(wi[2], wo[2]) if t > 0 else t
        expected = c * (a + b * t + e_ms * (1 - albedo(ti)) * (1 - albedo(to)))
        got = value("blender_diffuse", {"base_color": c, "roughness": sigma}, wi, wo, {"blender": form})
        assert got[0] == pytest.approx(expected, rel=1e-4)


def test_diffuse_is_lambert_below_roughness_1e_5():
    d = sph(np.array([10.0, 70.0]), np.array([0.0, 180.0]))
    for form in ("4_5", "5_3"):
        f = value("blender_diffuse", {"base_color": 0.4, "roughness": 9e-6}, sph(60.0, 0.0), d, {"blender": form})
        np.testing.assert_allclose(f, 0.4 / math.pi, rtol=1e-15)
        f = value("blender_diffuse", {"base_color": 0.4, "roughness": 1e-4}, sph(60.0, 0.0), d, {"blender": form})
        assert not np.allclose(f, 0.4 / math.pi, rtol=1e-9)


# ---------------------------------------------------------------------------------------------
# Microfacet closures


def ggx_height_correlated(wi, wo, alpha):
    """Isotropic GGX with G2 = 1 / (1 + Lambda_i + Lambda_o) (Heitz 2014, eqs. 72 and 99), in angles."""
    h = (wi + wo) / np.linalg.norm(wi + wo)
    th = math.acos(h[2])
    d = alpha**2 / (math.pi * math.cos(th) ** 4 * (alpha**2 + math.tan(th) ** 2) ** 2)

    def lam(v):
        return (-1 + math.sqrt(1 + alpha**2 * math.tan(math.acos(v[2])) ** 2)) / 2

    return d / (1 + lam(wi) + lam(wo)) / (4 * wi[2] * wo[2])


@pytest.mark.parametrize("roughness", [0.1, 0.5, 0.9])
@pytest.mark.parametrize("pair", [((30, 0), (40, 170)), ((70, 20), (70, 200)), ((5, 0), (85, 90))])
def test_glossy_ggx_is_height_correlated_ggx(roughness, pair):
    wi, wo = sph(*pair[0]), sph(*pair[1])
    got = value("blender_glossy", {"base_color": 0.6, "roughness": roughness, "anisotropy": 0.0, "rotation": 0.3},
                wi, wo, {"distribution": "ggx"})
    assert got[0] == pytest.approx(0.6 * ggx_height_correlated(wi, wo, roughness**2), rel=1e-12)


def test_glossy_anisotropy_stretches_and_rotation_turns_the_tangent():
    # Anisotropy a > 0: alpha_x = alpha (1 - a), alpha_y = alpha / (1 - a); rotation r turns the
    # tangent by 2 pi r, so rotation 0.25 swaps the roles of x and y (like a -> a with x, y swapped).
    wi, wo = sph(40.0, 10.0), sph(45.0, 200.0)
    swap = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # turns by +90 degrees
    p = {"base_color": 1.0, "roughness": 0.5, "anisotropy": 0.6}
    turned = value("blender_glossy", {**p, "rotation": 0.25}, swap @ wi, swap @ wo, {"distribution": "ggx"})
    plain = value("blender_glossy", {**p, "rotation": 0.0}, wi, wo, {"distribution": "ggx"})
    assert turned[0] == pytest.approx(plain[0], rel=1e-12)
    iso = value("blender_glossy", {**p, "anisotropy": 0.0, "rotation": 0.0}, wi, wo, {"distribution": "ggx"})
    assert plain[0] != pytest.approx(iso[0], rel=1e-3)


def test_beckmann_masking_is_walters_fit_of_the_exact_lambda():
    # Cycles' Beckmann Lambda is Walter et al.'s rational fit; it is within 0.4 % of the exact
    # (erf(a) - 1) / 2 + exp(-a^2) / (2 a sqrt(pi)) in G1 = 1 / (1 + Lambda), and 0 from a = 1.6.
    a = np.linspace(0.05, 3.0, 300)
    tan2 = 1 / a**2  # alpha = 1, phi = 0
    vz = 1 / np.sqrt(1 + tan2)
    v = expr.Vec3(expr.var("x"), 0.0, expr.var("z"))
    (lam,) = Program([smith_lambda(v, 1.0, 1.0, "beckmann")])({"x": np.sqrt(1 - vz**2), "z": vz})
    exact = (special.erf(a) - 1) / 2 + np.exp(-a * a) / (2 * a * np.sqrt(np.pi))
    np.testing.assert_allclose(1 / (1 + lam), 1 / (1 + exact), rtol=4e-3)
    assert np.all(lam[a >= 1.602] == 0.0)


def test_microfacet_mirrors_are_dark():
    # alpha_x alpha_y at or below 2e-10 (4.5 on) or 5e-7 (4.2) is a mirror: no value for a point light.
    wi, wo = sph(30.0, 0.0), sph(30.0, 180.0)
    p = {"base_color": 1.0, "anisotropy": 0.0, "rotation": 0.0}
    for roughness, form, lit in ((0.0037, "4_5", False), (0.004, "4_5", True), (0.02, "4_2", False),
                                 (0.0275, "4_2", True)):
        f = value("blender_glossy", {**p, "roughness": roughness}, wi, wo, {"distribution": "ggx", "blender": form})
        assert (f[0] > 0) == lit, (roughness, form)


def test_f82_tint_scales_schlick_at_82_degrees():
    f0 = np.array([0.04, 0.5, 0.95])
    tint = np.array([0.0, 0.3, 1.0])
    c = np.full(3, 1 / 7)
    schlick = f0 + (1 - f0) * (1 - c) ** 5
    got = evaluate(lambda cos, f0, tint: f82(cos, f0, f82_b_from_tint(f0, tint)), cos=c, f0=f0, tint=tint)
    np.testing.assert_allclose(got, schlick * tint, rtol=1e-12, atol=1e-15)
    cos = np.linspace(0.0, 1.0, 11)
    white = evaluate(lambda cos, f0, tint: f82(cos, f0, f82_b_from_tint(f0, tint)), cos=cos,
                     f0=np.full(11, 0.3), tint=np.ones(11))
    np.testing.assert_allclose(white, 0.3 + 0.7 * (1 - cos) ** 5, rtol=1e-12)


def fresnel_complex(cos_i, eta):
    """Unpolarised Fresnel reflectance of a complex index eta under vacuum (Born and Wolf)."""
    cos_t = np.sqrt(1 - (1 - cos_i**2) / eta**2 + 0j)
    r_s = (cos_i - eta * cos_t) / (cos_i + eta * cos_t)
    r_p = (eta * cos_i - cos_t) / (eta * cos_i + cos_t)
    return (np.abs(r_s) ** 2 + np.abs(r_p) ** 2) / 2


def test_conductor_fresnel_is_the_complex_fresnel_equations():
    rng = np.random.default_rng(4)
    n, k, cos = rng.uniform(0.1, 5.0, 500), rng.uniform(0.0, 6.0, 500), rng.uniform(0.0, 1.0, 500)
    got = evaluate(lambda cos, n, k: conductor(cos, n, k), cos=cos, n=n, k=k)
    np.testing.assert_allclose(got, fresnel_complex(cos, n + 1j * k), rtol=1e-10)
    approx = evaluate(lambda cos, n, k: conductor_4_5(cos, n, k), cos=cos, n=n, k=k)
    normal = evaluate(lambda cos, n, k: conductor_4_5(cos, n, k), cos=np.ones(500), n=n, k=k)
    np.testing.assert_allclose(normal, fresnel_complex(np.ones(500), n + 1j * k), rtol=1e-12)
    assert np.max(np.abs(approx - got)) > 1e-2  # 4.5's approximation is not the exact curve


# ---------------------------------------------------------------------------------------------
# Versions


def test_forms_follow_the_release():
    assert versions.form("blender_diffuse", (4, 2, 23)) == "4_2"
    assert versions.form("blender_diffuse", (4, 5, 18)) == "4_5"
    assert versions.form("blender_diffuse", (5, 0, 1)) == "4_5"
    assert versions.form("blender_diffuse", (5, 3, 1)) == "5_3"
    assert versions.form("blender_glossy", (4, 2, 0)) == "4_2"
    assert versions.form("blender_glossy", (5, 0, 1)) == "4_5"
    assert versions.form("blender_glossy", (5, 3, 0)) == "5_3"  # the sqrt(cos) albedo table
    assert versions.form("blender_metallic_conductor", (4, 5, 18)) == "4_5"
    assert versions.form("blender_metallic_conductor", (5, 0, 1)) == "5_0"
    assert versions.form("blender_metallic_conductor", (5, 3, 1)) == "5_3"
    assert versions.options_for("blender_metallic_f82", (5, 0)) == {"blender": "4_5"}
    # The Principled's 5.0 is 4.5's closure with 5.0's thin film.
    assert [versions.form("blender_principled", v) for v in ((4, 2, 23), (4, 5, 18), (5, 0, 1), (5, 3, 1))] == [
        "4_2", "4_5", "5_0", "5_3"]
    with pytest.raises(ValueError):
        versions.form("blender_metallic_f82", (4, 2, 23))


# ---------------------------------------------------------------------------------------------
# Multiscatter GGX


@pytest.mark.parametrize("lobe,params", [
    ("blender_glossy", {"base_color": 0.8, "roughness": 0.6, "anisotropy": 0.4, "rotation": 0.2}),
    ("blender_metallic_f82", {"base_color": 0.7, "edge_tint": 0.4, "roughness": 0.5, "anisotropy": 0.3, "rotation": 0.1}),
    ("blender_metallic_conductor", {"ior": 0.3, "extinction": 3.1, "roughness": 0.5, "anisotropy": 0.0, "rotation": 0.0}),
])
@pytest.mark.parametrize("distribution", ["ggx", "beckmann"])
def test_single_scattering_closures_are_reciprocal(lobe, params, distribution):
    # The lobes are flagged non-reciprocal for Multiscatter GGX; their other distributions are.
    rng = np.random.default_rng(2)
    a, b = (sph(rng.uniform(0, 85, 200), rng.uniform(0, 360, 200)) for _ in range(2))
    np.testing.assert_allclose(value(lobe, params, a, b, {"distribution": distribution}),
                               value(lobe, params, b, a, {"distribution": distribution}), rtol=1e-12, atol=1e-300)


def single_scattering_albedo(roughness, mu):
    """Albedo of isotropic GGX with height-correlated masking (no Fresnel) seen at cos mu, by
    quadrature over the light in (cos theta, phi), dense near the mirror direction."""
    t = np.linspace(0.0, 1.0, 4001)[1:]
    cos_t = np.concatenate([t**4, 1 - (1 - t) ** 4])  # dense at both ends
    cos_t = np.unique(np.clip(cos_t, 1e-6, 1.0))
    phi = np.linspace(0.0, 2 * np.pi, 721)[:-1] + np.pi / 720
    cc, pp = np.meshgrid(cos_t, phi, indexing="ij")
    s = np.sqrt(1 - cc**2)
    light = np.stack([s * np.cos(pp), s * np.sin(pp), cc], axis=-1).reshape(-1, 3)
    view = np.array([np.sqrt(1 - mu**2), 0.0, mu])
    f = value("blender_glossy", {"base_color": 1.0, "roughness": roughness, "anisotropy": 0.0, "rotation": 0.0},
              light, view, {"distribution": "ggx"}).reshape(cc.shape)
    # trapezoid in cos theta, midpoint in phi
    inner = np.sum(f * cc, axis=1) * (2 * np.pi / len(phi))
    return float(np.sum(0.5 * (inner[1:] + inner[:-1]) * np.diff(cos_t)))


@pytest.mark.parametrize("roughness,mu", [(0.5, 0.5), (1.0, 0.2), (0.3, 0.9), (0.8, 0.05)])
def test_the_measured_albedo_table_is_the_single_scattering_albedo(roughness, mu):
    # The tables are measured from Cycles (fitting/lobes/native/tables); at a node (roughness
    # i/31, cos j/31) the white Multiscatter closure is single scattering over E: E must be the
    # albedo our own single-scattering lobe integrates to (Cycles made it by Monte Carlo).
    multi = value("blender_glossy", {"base_color": 1.0, "roughness": roughness, "anisotropy": 0.0, "rotation": 0.0},
                  sph(30.0, 180.0), np.array([np.sqrt(1 - mu**2), 0.0, mu]), {"distribution": "multi_ggx"})
    single = value("blender_glossy", {"base_color": 1.0, "roughness": roughness, "anisotropy": 0.0, "rotation": 0.0},
                   sph(30.0, 180.0), np.array([np.sqrt(1 - mu**2), 0.0, mu]), {"distribution": "ggx"})
    e_table = (single / multi)[0]
    assert e_table == pytest.approx(single_scattering_albedo(roughness, mu), abs=2e-3)


def test_white_multiscatter_keeps_its_energy():
    # 1 / E restores what single scattering loses: the white closure's albedo is 1, to the
    # table's interpolation between its nodes.
    d, w = hemisphere_grid(800, 400)
    for form in ("4_5", "5_3"):
        for roughness in (0.4, 0.9):
            for theta in (10.0, 50.0, 75.0):
                f = value("blender_glossy", {"base_color": 1.0, "roughness": roughness, "anisotropy": 0.0,
                                             "rotation": 0.0}, d, sph(theta, 0.0),
                          {"distribution": "multi_ggx", "blender": form})
                assert np.sum(f * d[:, 2] * w) == pytest.approx(1.0, abs=1e-2), (form, roughness, theta)


# ---------------------------------------------------------------------------------------------
# Sheen


@pytest.mark.parametrize("roughness", [0.3, 0.5, 1.0])  # (at 0.1 the albedo is below 1e-5: dropped)
@pytest.mark.parametrize("theta", [0.0, 40.0, 70.0])
def test_sheen_ltc_integrates_to_its_albedo(roughness, theta):
    # A linearly transformed clamped cosine with M = [[a, 0, b], [0, a, 0], [0, 0, 1]] keeps
    # the upper hemisphere and integrates to 1 there (the Jacobian of M's inverse carries
    # a^2 / |M^-1 w|^3 ... = a^2 / Q^2 with the cosine), so the closure's albedo is C A.
    from fitting.lobes.native.sheen import albedo

    view = sph(theta + 1e-3, 0.0)
    d, w = hemisphere_grid(1500, 600)
    f = value("blender_sheen", {"base_color": 0.7, "roughness": roughness}, d, view)
    (a,) = Program([albedo(expr.var("mu"), expr.var("r"))])({"mu": np.array([view[2]]), "r": np.array([roughness])})
    assert np.sum(f * d[:, 2] * w) == pytest.approx(0.7 * float(np.asarray(a).ravel()[0]), rel=2e-3)


# ---------------------------------------------------------------------------------------------
# Principled


def principled(**over):
    from fitting import lobes

    return {**lobes.get("blender_principled").defaults(), **over}


PAIRS = (sph(np.array([10.0, 40.0, 70.0, 85.0, 30.0]), np.array([0.0, 50.0, 100.0, 200.0, 300.0])),
         sph(np.array([60.0, 20.0, 45.0, 80.0, 5.0]), np.array([170.0, 210.0, 10.0, 90.0, 120.0])))


@pytest.mark.parametrize("distribution", ["ggx", "multi_ggx"])
def test_a_fully_metallic_principled_is_the_metallic_bsdf(distribution):
    # Metallic 1, no coat or sheen: the metallic layer alone, F82 Tint with the Specular Tint as
    # edge tint, the same GGX (and compensation) as the Metallic BSDF.
    wi, wo = PAIRS
    p = principled(metallic=1.0, base_color=0.7, specular_tint=0.4, roughness=0.45, anisotropic=0.3,
                   anisotropic_rotation=0.2)
    got = value("blender_principled", p, wi, wo, {"distribution": distribution})
    metal = value("blender_metallic_f82", {"base_color": 0.7, "edge_tint": 0.4, "roughness": 0.45, "anisotropy": 0.3,
                                           "rotation": 0.2}, wi, wo, {"distribution": distribution})
    np.testing.assert_allclose(got, metal, rtol=1e-12)


def test_a_principled_without_specular_is_the_diffuse_bsdf():
    # IOR Level 0 makes F0 0 and the specular IOR 1: no specular layer, nothing weighs the diffuse.
    wi, wo = PAIRS
    p = principled(metallic=0.0, ior_level=0.0, base_color=0.6, diffuse_roughness=0.7)
    got = value("blender_principled", p, wi, wo)
    np.testing.assert_allclose(got, value("blender_diffuse", {"base_color": 0.6, "roughness": 0.7}, wi, wo),
                               rtol=1e-12)


@pytest.mark.parametrize("distribution", ["ggx", "multi_ggx"])
def test_the_4_2_principled_coat_is_plain_ggx_over_lambert(distribution):
    # 4.2: no specular (IOR Level 0), a coat of weight w: f = w F(h.wi) GGX + (1 - w F(cos_o)) C / pi,
    # the coat single-scattering GGX (the Glossy BSDF's, no compensation), its estimate the
    # exact dielectric Fresnel at the view (Walter et al. 2007, eq. 22), the diffuse Lambert
    # whatever Diffuse Roughness says (4.2's node has no such socket).
    wi, wo = PAIRS
    w, n, c = 0.7, 1.8, 0.6

    def fresnel(cos):
        g = np.sqrt(n * n - 1.0 + cos * cos)
        return 0.5 * ((g - cos) / (g + cos)) ** 2 * (1.0 + ((cos * (g + cos) - 1.0) / (cos * (g - cos) + 1.0)) ** 2)

    p = principled(metallic=0.0, ior_level=0.0, base_color=c, diffuse_roughness=0.7, coat_weight=w,
                   coat_roughness=0.4, coat_ior=n)
    got = value("blender_principled", p, wi, wo, {"distribution": distribution, "blender": "4_2"})
    ggx = value("blender_glossy", {"base_color": 1.0, "roughness": 0.4, "anisotropy": 0.0, "rotation": 0.0}, wi, wo,
                {"distribution": "ggx", "blender": "4_2"})
    h = (wi + wo) / np.linalg.norm(wi + wo, axis=-1, keepdims=True)
    expected = w * fresnel(np.sum(h * wi, axis=-1)) * ggx + (1.0 - w * fresnel(wo[..., 2])) * c / math.pi
    np.testing.assert_allclose(got, expected, rtol=1e-12)


def test_principled_layers_weigh_what_lies_below():
    # A coat takes energy from the layers under it (never adds), more towards grazing views, and
    # a black Coat Tint under a full coat leaves only the coat.
    wi, wo = PAIRS
    base = value("blender_principled", principled(), wi, wo)
    coated = value("blender_principled", principled(coat_weight=1.0, coat_roughness=0.8), wi, wo)
    coat_only = value("blender_principled", principled(coat_weight=1.0, coat_roughness=0.8, coat_tint=0.0), wi, wo)
    assert np.all(coat_only < coated)
    below = coated - coat_only
    assert np.all(below < base) and np.all(below > 0)


def test_channel_maxima_leave_out_channels_a_full_coat_blacks_out():
    from fitting.lobes.native.principled import channel_maxima

    out = channel_maxima(np.array([[0.2, 0.9, 0.5]]), np.array([[0.3, 0.1, 0.7]]), np.array([1.0]),
                         np.array([[1.0, 0.0, 0.5]]))
    assert out["specular_tint_max"][0] == 0.5 and out["sheen_tint_max"][0] == 0.7
    assert out["specular_tint_max_all"][0] == 0.9  # 4.5's test for a Fresnel of 0 sees every channel
    out = channel_maxima(np.array([[0.2, 0.9, 0.5]]), np.array([[0.3, 0.1, 0.7]]), np.array([0.5]),
                         np.array([[1.0, 0.0, 0.5]]))
    assert out["specular_tint_max"][0] == 0.9


# ---------------------------------------------------------------------------------------------
# Thin films (fitting/lobes/native/thin_film.py): limits the Airy sum must reach exactly


@pytest.mark.parametrize("form", ["5_0", "4_2"])
@pytest.mark.parametrize("thickness", [100.0, 350.0, 800.0])
@pytest.mark.parametrize("channel", [0.0, 1.0, 2.0])
def test_thin_film_limits(thickness, channel, form):
    from fitting.lobes.native import thin_film
    from fitting.lobes.native.cycles import conductor

    cos = np.linspace(0.02, 1.0, 50)

    def film(fn, ior, *args):
        p = {"thin_film_thickness": expr.var("d"), "thin_film_ior": expr.var("n"), "channel": expr.var("c")}
        return evaluate(lambda c, d, n, ch: fn({**p, "thin_film_thickness": d, "thin_film_ior": n, "channel": ch}, c,
                                               *args), c=cos, d=np.full_like(cos, thickness), n=np.full_like(cos, ior),
                        ch=np.full_like(cos, channel))

    def bare(eta):  # Fresnel of one dielectric interface from air (Born and Wolf 1.5.3)
        cos_t = np.sqrt(1.0 - (1.0 - cos**2) / eta**2)
        r_s = (cos - eta * cos_t) / (cos + eta * cos_t)
        r_p = (eta * cos - cos_t) / (eta * cos + cos_t)
        return 0.5 * (r_s**2 + r_p**2)

    # A film of the base's own index is no second interface: the top one's Fresnel alone (in
    # 4.2's form: in XYZ, taken to RGB by a matrix that keeps the white point's grey).
    np.testing.assert_allclose(film(thin_film.dielectric, 1.5, 1.5, form), bare(1.5), rtol=1e-12)
    # A film of air's index is no first interface: the base's Fresnel, dielectric or conductor.
    np.testing.assert_allclose(film(thin_film.dielectric, 1.0, 2.0, form), bare(2.0), rtol=1e-12)
    if form == "4_2":
        return  # 4.2 to 4.5 have films on dielectric bases only
    metal = evaluate(lambda c: conductor(c, 0.2, 3.0), c=cos)
    np.testing.assert_allclose(film(thin_film.conductor, 1.0, 0.2, 3.0), metal, rtol=1e-9)


def test_no_film_is_the_lobe_without_one():
    # Thin Film Thickness 0 (or the 0.1 nm cutoff): the film's IOR and the channel do not enter.
    rng = np.random.default_rng(4)
    wi, wo = (sph(rng.uniform(0, 85, 300), rng.uniform(0, 360, 300)) for _ in range(2))
    for lobe in ("blender_metallic_f82", "blender_metallic_conductor", "blender_principled"):
        base = value(lobe, {}, wi, wo)
        for thickness, ior, channel in ((0.0, 2.5, 2.0), (0.1, 1.0, 1.0)):
            other = value(lobe, {"thin_film_thickness": thickness, "thin_film_ior": ior, "channel": channel}, wi, wo)
            np.testing.assert_array_equal(other, base)
        assert not np.allclose(value(lobe, {"thin_film_thickness": 350.0}, wi, wo), base)
