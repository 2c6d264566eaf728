"""Lobe values and exact derivatives against independent derivations.

- Derivatives: ``lobe_value_and_grad`` against central differences for every lobe and
  parameter at 1,000 random points each.
- Reciprocity of every lobe flagged reciprocal; the metadata ``constant`` and
  ``anisotropy_pairs`` against the lobes' values and formulas.
- Values at fixed direction pairs against the papers' formulas written out here in angle
  form (Ward 1992 eq. 5, Ashikhmin-Shirley 2000 eqs. 4-5, Walter et al. 2007 with the exact
  Smith G1, Schlick's Fresnel), and exactly 0 below the horizon.
- The erfc fit Cook-Torrance's Beckmann masking is built on, against scipy.
"""

from __future__ import annotations

import math
import zlib

import numpy as np
import pytest
from scipy import special

from fitting import expr, lobes
from fitting.evaluate import Directions, lobe_sample, lobe_value, lobe_value_and_grad
from fitting.lobes import native
from fitting.lobes.cook_torrance import erfc
from fitting.numpy_eval import Program
from tests.helpers import LOBE_CASES, case_id, mirror, sph, upper_hemisphere

N_POINTS = 1000


def value(lobe_id, params, wi, wo, options=None) -> float:
    """f of one lobe at one direction pair, as a Python float."""
    dirs = Directions(np.asarray(wi, float)[None], np.asarray(wo, float)[None], np.float64)
    return float(lobe_value(lobe_id, params, dirs, options)[0])


# ---------------------------------------------------------------------------------------------
# Derivatives


def draw_params(lt: lobes.LobeType, rng: np.random.Generator, n: int) -> dict[str, np.ndarray]:
    """Per-point parameters inside each Param's range, 2 % of the range away from its ends;
    exponent-like ranges (wider than 2) are drawn log-uniformly over [0.1, hi / 2]."""
    out = {}
    for p in lt.params:
        if p.hi - p.lo <= 2.0:
            margin = 0.02 * (p.hi - p.lo)
            out[p.name] = rng.uniform(p.lo + margin, p.hi - margin, n)
        else:
            lo = max(p.lo, 0.1)
            out[p.name] = np.exp(rng.uniform(np.log(lo), np.log(0.5 * p.hi), n))
        assert np.all((out[p.name] > p.lo) & (out[p.name] < p.hi))
    return out


def fd_points(lobe_id, options, seed):
    """1,000 (wi, wo, params): wi uniform over z >= 0.05; wo uniform for half of the points and
    drawn from the lobe's own sampler for the other half, so sharp lobes are seen where they
    are not negligible."""
    lt = lobes.LOBES[lobe_id]
    rng = np.random.default_rng(seed)
    params = draw_params(lt, rng, N_POINTS)
    if "thin_film_thickness" in params:
        # Films as made (the sockets' ranges reach far beyond: 100 um, index 1000), none on
        # every other point, where the parameters only the film's absence reads matter.
        params["thin_film_thickness"] = np.where(np.arange(N_POINTS) % 2 == 0, rng.uniform(20.0, 1500.0, N_POINTS), 0.0)
        params["thin_film_ior"] = rng.uniform(1.05, 3.0, N_POINTS)
    wi = upper_hemisphere(rng, N_POINTS, 0.05)
    wo = upper_hemisphere(rng, N_POINTS, 0.05)
    sampled = lobe_sample(lobe_id, params, wi, rng.uniform(size=(N_POINTS, 2)), options)
    use = (np.arange(N_POINTS) % 2 == 0) & (sampled[:, 2] > 0.05)
    wo[use] = sampled[use]
    return wi, wo, params


def lafortune_base(wi, wo, params):
    return (params["cx"] * wi[..., 0] * wo[..., 0] + params["cy"] * wi[..., 1] * wo[..., 1]
            + params["cz"] * wi[..., 2] * wo[..., 2])


#: Parameters felt on fewer points than most: the Principled's channel and its Specular Tint
#: channels enter only under a film (half the points), each tint channel only where its
#: channel's estimate is the largest of three. 4.2 and 4.5's film lies on the specular layer
#: alone (no metallic film), its channel felt on about half as many points.
FELT_SHARE = {"channel": 0.1, "specular_tint_0": 0.05, "specular_tint_1": 0.05, "specular_tint_2": 0.05}
FELT_SHARE_SPECULAR_FILM = {**FELT_SHARE, "channel": 0.05}


@pytest.mark.parametrize("case", LOBE_CASES, ids=case_id)
def test_gradient_matches_central_differences(case):
    lobe_id, options = case
    lt = lobes.LOBES[lobe_id]
    if not lt.params:
        assert lobe_id == "lambert"
        _, grads = lobe_value_and_grad(lobe_id, {}, Directions(sph(30.0)[None], sph(10.0)[None]))
        assert grads == {}
        return
    wi, wo, params = fd_points(lobe_id, options, seed=zlib.crc32(case_id(case).encode()))
    # The only kink that moves with a parameter: Lafortune's max(base, 0). Keep points away.
    keep = np.abs(lafortune_base(wi, wo, params)) > 0.02 if lobe_id == "lafortune" else np.ones(N_POINTS, bool)
    assert keep.sum() > 0.9 * N_POINTS
    dirs = Directions(wi, wo, np.float64)
    f, grads = lobe_value_and_grad(lobe_id, params, dirs, options)
    assert set(grads) == set(lt.param_names)
    traced = lt.value(expr.direction_vars("wi"), expr.direction_vars("wo"),
                      {n: expr.var(n) for n in lt.param_names}, {**lt.default_options(), **options})
    reads_table = any(n.op == "texel" for n in expr.topological([traced]))
    assert np.mean(f > 0) > 0.25, "too few points where the lobe is not 0: the check would be empty"
    # A native lobe's parameter whose socket its release's node lacks (4.2's Principled has no
    # Diffuse Roughness) is not read: its derivative is exactly 0.
    absent = native.NODES[lobe_id].absent_for(options) if lobe_id in native.NODES else ()
    for name in lt.param_names:
        if name in absent:
            assert not np.any(grads[name]), name
            continue
        q = params[name]
        h = 1e-5 * np.maximum(np.abs(q), 1e-2)

        def shifted(k, name=name, q=q, h=h):
            return lobe_value(lobe_id, {**params, name: q + k * h}, dirs, options)

        f4, f2, f1, fm1, fm2, fm4 = shifted(4), shifted(2), shifted(1), shifted(-1), shifted(-2), shifted(-4)
        # Fourth-order central differences with steps h and 2h; their difference (about 15 times
        # the truncation error of the first, once h is small enough) covers lobes so steep that
        # the step itself misleads (Beckmann's exp(-E) with E in the hundreds, f ~ 1e-200).
        fd = (-f2 + 8.0 * f1 - 8.0 * fm1 + fm2) / (12.0 * h)
        fd_2h = (-f4 + 8.0 * f2 - 8.0 * fm2 + fm4) / (24.0 * h)
        scale = np.max(np.abs([f4, f2, f1, f, fm1, fm2, fm4]), axis=0)
        err = np.abs(grads[name] - fd)
        ok = err <= 1e-5 * np.abs(fd) + np.abs(fd - fd_2h) + 1e-10 * scale / h + 1e-250  # floor: subnormals
        # A lobe that reads a table (linear between its entries) changes slope at the entries:
        # where a kink lies within the step, one-sided second-order slopes disagree.
        kink = np.zeros(N_POINTS, bool)
        if reads_table:
            left = (3.0 * f - 4.0 * fm1 + fm2) / (2.0 * h)
            right = (-3.0 * f + 4.0 * f1 - f2) / (2.0 * h)
            # (A slope change as small as the tolerance below can move fd by that much.)
            kink = np.abs(right - left) > 1e-5 * np.abs(fd) + 1e-10 * scale / h
            assert kink.mean() < 0.05, f"d f / d {name}: {kink.mean():.1%} of the points at kinks"
        bad = keep & ~kink & ~ok
        assert not bad.any(), (
            f"d f / d {name}: {bad.sum()} of {keep.sum()} points off, worst at "
            f"{np.argmax(np.where(keep, err / (np.abs(fd) + 1e-300), 0))}: "
            f"grad {grads[name][bad][:3]} vs fd {fd[bad][:3]}"
        )
        if name in lt.switches:
            # Inside a branch (the draws stay 2 % of the range from its ends) f does not move
            # but for the evaluation's last bits (the floor of ``ok``).
            assert np.all(grads[name] == 0.0) and np.all(np.abs(fd) <= 1e-10 * scale / h), f"d f / d {name} is not 0"
            continue
        # The check is not empty: enough points have a derivative above the floor.
        # (1e-7: d ln f / d ln q > 0.01, which an F82 edge tint, felt only near grazing, passes.)
        felt = FELT_SHARE_SPECULAR_FILM if options.get("blender") in ("4_2", "4_5") else FELT_SHARE
        assert np.mean(np.abs(fd) > 1e-7 * scale / h) > felt.get(name, 0.2)


# ---------------------------------------------------------------------------------------------
# Reciprocity

RECIPROCAL = [c for c in LOBE_CASES if lobes.LOBES[c[0]].reciprocal]


def test_reciprocal_lobes_exist():
    assert RECIPROCAL, "no lobe declares reciprocity: the test below would check nothing"


def symmetry_points(lobe_id, options, seed):
    """N_POINTS (params, a, b) for a symmetry check: parameters drawn in their ranges, a uniform
    over z >= 0.01, b uniform for half of the points and drawn from the lobe's own sampler for
    the other half, so sharp lobes are seen where they are not negligible."""
    rng = np.random.default_rng(seed)
    params = draw_params(lobes.LOBES[lobe_id], rng, N_POINTS)
    a, b = upper_hemisphere(rng, N_POINTS, 0.01), upper_hemisphere(rng, N_POINTS, 0.01)
    sampled = lobe_sample(lobe_id, params, a, rng.uniform(size=(N_POINTS, 2)), options)
    return params, a, np.where((sampled[:, 2:] > 0.01) & (np.arange(N_POINTS)[:, None] % 2 == 0), sampled, b)


@pytest.mark.parametrize("case", RECIPROCAL, ids=case_id)
def test_reciprocity(case):
    lobe_id, options = case
    params, a, b = symmetry_points(lobe_id, options, 7)
    fab = lobe_value(lobe_id, params, Directions(a, b, np.float64), options)
    fba = lobe_value(lobe_id, params, Directions(b, a, np.float64), options)
    assert np.mean(fab > 0) > 0.25
    np.testing.assert_allclose(fab, fba, rtol=1e-12, atol=0)


MIRROR = np.array([1.0, -1.0, 1.0])  # the mirror y -> -y
MIRROR_SYMMETRIC = [c for c in LOBE_CASES if lobes.LOBES[c[0]].mirror_symmetric]


def test_mirror_symmetric_lobes_exist():
    assert MIRROR_SYMMETRIC and len(MIRROR_SYMMETRIC) < len(LOBE_CASES)


@pytest.mark.parametrize("case", MIRROR_SYMMETRIC, ids=case_id)
def test_mirror_symmetry(case):
    """f(M a, M b) == f(a, b) for the lobes that declare it, anisotropic parameters included:
    with reciprocity it lets the error report evaluate a MERL table's model at one entry of
    each phi_d pair (fitting.fit.metrics)."""
    lobe_id, options = case
    params, a, b = symmetry_points(lobe_id, options, 17)
    f = lobe_value(lobe_id, params, Directions(a, b, np.float64), options)
    mirrored = lobe_value(lobe_id, params, Directions(a * MIRROR, b * MIRROR, np.float64), options)
    assert np.mean(f > 0) > 0.25
    np.testing.assert_allclose(mirrored, f, rtol=1e-12, atol=0)


def test_a_turned_lobe_is_not_mirror_symmetric():
    """The flag is not merely cautious where it is off: Blender's Glossy BSDF with its tangent
    turned by 1/8 turn differs from its mirror image."""
    lt = lobes.LOBES["blender_glossy"]
    params = {**lt.defaults(), "roughness": 0.3, "anisotropy": 0.8, "rotation": 0.125}
    wi, wo = sph(np.array([40.0]), np.array([30.0])), sph(np.array([35.0]), np.array([200.0]))
    f = lobe_value("blender_glossy", params, Directions(wi, wo, np.float64))
    mirrored = lobe_value("blender_glossy", params, Directions(wi * MIRROR, wo * MIRROR, np.float64))
    assert not lt.mirror_symmetric and abs(f[0] - mirrored[0]) > 1e-3 * f[0]


# ---------------------------------------------------------------------------------------------
# Metadata the renderers and the fitter rely on


@pytest.mark.parametrize("case", LOBE_CASES, ids=case_id)
def test_constant_lobes_are_exactly_those_whose_value_never_changes(case):
    lobe_id, options = case
    lt = lobes.LOBES[lobe_id]
    rng = np.random.default_rng(11)
    params = draw_params(lt, rng, N_POINTS)
    f = lobe_value(lobe_id, params, Directions(upper_hemisphere(rng, N_POINTS, 0.01),
                                               upper_hemisphere(rng, N_POINTS, 0.01), np.float64), options)
    assert lt.constant == bool(np.all(f == f[0]))


def test_anisotropy_pairs_are_the_tangent_pairs_of_each_lobe():
    """Read off each lobe's formula: the two parameters along the tangent and the bitangent."""
    expected = {"ward": (("alpha_x", "alpha_y"),), "lafortune": (("cx", "cy"),),
                "ashikhmin_shirley": (("nu", "nv"),), "cook_torrance": (("alpha_x", "alpha_y"),),
                "ward_duer": (("alpha_x", "alpha_y"),), "cook_torrance_1982": (("alpha_x", "alpha_y"),),
                "cook_torrance_1982_schlick": (("alpha_x", "alpha_y"),),
                "ashikhmin_shirley_dielectric": (("nu", "nv"),)}
    assert {k: lt.anisotropy_pairs for k, lt in lobes.LOBES.items() if lt.anisotropy_pairs} == expected


# ---------------------------------------------------------------------------------------------
# Values at fixed points, derived by hand from the papers

NORMAL = np.array([0.0, 0.0, 1.0])


def test_lambert_is_one_over_pi():
    for wi, wo in ((sph(0.0), sph(0.0)), (sph(70.0, 10.0), sph(35.0, 250.0)), (sph(89.0), sph(1.0, 90.0))):
        assert value("lambert", {}, wi, wo) == pytest.approx(1.0 / math.pi, rel=1e-15)


def test_blinn_phong_values():
    # Giesen's normalisation C(n) = (n + 2)(n + 4) / (8 pi (2^(-n/2) + n)); at wi = wo = normal
    # h = n, so f = C(10).
    c10 = (12 * 14) / (8 * math.pi * (2**-5 + 10))
    assert value("blinn_phong", {"n": 10.0}, NORMAL, NORMAL) == pytest.approx(c10, rel=1e-13)
    # wi at 60 degrees, wo the normal: h halfway, at 30 degrees from the normal.
    expected = c10 * math.cos(math.radians(30.0)) ** 10
    assert value("blinn_phong", {"n": 10.0}, sph(60.0, 123.0), NORMAL) == pytest.approx(expected, rel=1e-13)
    # n = 0: C(0) = 2 * 4 / (8 pi (1 + 0)) = 1 / pi, Lambert.
    assert value("blinn_phong", {"n": 0.0}, sph(50.0, 10.0), sph(20.0, 200.0)) == pytest.approx(1 / math.pi)
    # n = 1e4: C = 10002 * 10004 / (8 pi (2^-5000 + 1e4)) = 10002 * 10004 / (8 pi 1e4).
    assert value("blinn_phong", {"n": 1e4}, sph(40.0), sph(40.0, 180.0)) == pytest.approx(
        10002 * 10004 / (8 * math.pi * 1e4), rel=1e-11)  # hz = 1 - 1e-16 to the 1e4


def ward_angle_form(ax, ay, theta_h, phi_h, cos_i, cos_o):
    """Ward 1992 eq. 5 in its angle form (radians)."""
    t2 = math.tan(theta_h) ** 2
    return math.exp(-t2 * (math.cos(phi_h) ** 2 / ax**2 + math.sin(phi_h) ** 2 / ay**2)) / (
        4 * math.pi * ax * ay * math.sqrt(cos_i * cos_o))


def pair_from_half_vector(theta_i, phi_i, theta_h, phi_h):
    """wi from its angles and wo its mirror image about the half vector h (angles in degrees)."""
    wi, h = sph(theta_i, phi_i), sph(theta_h, phi_h)
    wo = mirror(wi, h)
    assert wo[2] > 0.05 and wi @ h > 0
    return wi, wo


def test_ward_values():
    ax, ay = 0.15, 0.4
    # wi = wo = normal: h = normal (tan 0 = 0), cos_i = cos_o = 1.
    assert value("ward", {"alpha_x": ax, "alpha_y": ay}, NORMAL, NORMAL) == pytest.approx(
        1 / (4 * math.pi * 0.15 * 0.4), rel=1e-13)
    # Off-specular: h at theta_h = 12 deg, phi_h = 40 deg; wi at (50 deg, 160 deg).
    wi, wo = pair_from_half_vector(50.0, 160.0, 12.0, 40.0)
    expected = ward_angle_form(ax, ay, math.radians(12.0), math.radians(40.0), math.cos(math.radians(50.0)), wo[2])
    got = value("ward", {"alpha_x": ax, "alpha_y": ay}, wi, wo)
    assert got == pytest.approx(expected, rel=1e-12)
    # Swapping the roughnesses changes the value: the test sees the anisotropy's orientation.
    swapped = value("ward", {"alpha_x": ay, "alpha_y": ax}, wi, wo)
    assert abs(swapped - got) > 0.1 * got


def test_lafortune_values():
    wi, wo = np.array([0.6, 0.0, 0.8]), np.array([-0.48, 0.6, 0.64])
    p = {"cx": -0.8, "cy": -0.5, "cz": 0.9, "n": 3.5}
    # base = cx wi.x wo.x + cy wi.y wo.y + cz wi.z wo.z = 0.2304 + 0 + 0.4608
    base = (-0.8) * 0.6 * (-0.48) + (-0.5) * 0.0 * 0.6 + 0.9 * 0.8 * 0.64
    assert base == pytest.approx(0.6912)
    assert value("lafortune", p, wi, wo) == pytest.approx(0.6912**3.5, rel=1e-13)
    # wo2 = (0.36, 0.48, 0.8): base = -0.8*0.6*0.36 + 0 + 0.9*0.8*0.8 = -0.1728 + 0.576 = 0.4032
    wo2 = np.array([0.36, 0.48, 0.8])
    assert value("lafortune", {**p, "cy": 0.7}, wi, wo2) == pytest.approx(0.4032**3.5, rel=1e-13)
    # Negative base: cz = -0.9 gives -0.1728 - 0.576 < 0, so f = 0.
    assert value("lafortune", {**p, "cz": -0.9}, wi, wo2) == 0.0


def schlick(f0, cos):
    return f0 + (1 - f0) * (1 - cos) ** 5


def test_ashikhmin_shirley_specular_values():
    nu, nv, rs = 30.0, 200.0, 0.1
    params = {"nu": nu, "nv": nv, "rs": rs}
    for theta_i, phi_i, theta_h, phi_h in ((40.0, 200.0, 8.0, 25.0), (75.0, 10.0, 5.0, 120.0), (20.0, 0.0, 0.0, 0.0)):
        wi, wo = pair_from_half_vector(theta_i, phi_i, theta_h, phi_h)
        th, ph = math.radians(theta_h), math.radians(phi_h)
        cos_kh = float(wi @ sph(theta_h, phi_h))  # k . h, equal for both directions
        # eq. 4: sqrt((nu+1)(nv+1)) / (8 pi) cos(theta_h)^(nu cos^2 phi_h + nv sin^2 phi_h)
        #        / (k.h max(cos_i, cos_o)) F(k.h)
        expected = (math.sqrt((nu + 1) * (nv + 1)) / (8 * math.pi)
                    * math.cos(th) ** (nu * math.cos(ph) ** 2 + nv * math.sin(ph) ** 2)
                    / (cos_kh * max(math.cos(math.radians(theta_i)), wo[2])) * schlick(rs, cos_kh))
        assert value("ashikhmin_shirley", params, wi, wo) == pytest.approx(expected, rel=1e-11)


def test_ashikhmin_shirley_diffuse_values():
    rs = 0.3
    for theta_i, theta_o in ((0.0, 0.0), (30.0, 60.0), (85.0, 10.0)):
        ci, co = math.cos(math.radians(theta_i)), math.cos(math.radians(theta_o))
        # eq. 5 without rd: 28 / (23 pi) (1 - rs) (1 - (1 - cos_i / 2)^5) (1 - (1 - cos_o / 2)^5)
        expected = 28 / (23 * math.pi) * (1 - rs) * (1 - (1 - ci / 2) ** 5) * (1 - (1 - co / 2) ** 5)
        got = value("ashikhmin_shirley_diffuse", {"rs": rs}, sph(theta_i, 33.0), sph(theta_o, 300.0))
        assert got == pytest.approx(expected, rel=1e-13)
    # Normal incidence and exit: 28/(23 pi) (0.7) (1 - 1/32)^2.
    assert value("ashikhmin_shirley_diffuse", {"rs": rs}, NORMAL, NORMAL) == pytest.approx(
        28 / (23 * math.pi) * 0.7 * (31 / 32) ** 2, rel=1e-13)


def alpha_along(ax, ay, phi):
    """Roughness seen along azimuth phi: sqrt(cos^2 phi ax^2 + sin^2 phi ay^2) (Heitz 2014)."""
    return math.sqrt(math.cos(phi) ** 2 * ax**2 + math.sin(phi) ** 2 * ay**2)


def angles(v):
    return math.acos(v[2]), math.atan2(v[1], v[0])


def ggx_d(ax, ay, th, ph):
    return 1 / (math.pi * ax * ay * math.cos(th) ** 4
                * (1 + math.tan(th) ** 2 * (math.cos(ph) ** 2 / ax**2 + math.sin(ph) ** 2 / ay**2)) ** 2)


def ggx_g1(ax, ay, v):
    th, ph = angles(v)
    return 2 / (1 + math.sqrt(1 + alpha_along(ax, ay, ph) ** 2 * math.tan(th) ** 2))


def beckmann_d(ax, ay, th, ph):
    return math.exp(-math.tan(th) ** 2 * (math.cos(ph) ** 2 / ax**2 + math.sin(ph) ** 2 / ay**2)) / (
        math.pi * ax * ay * math.cos(th) ** 4)


def beckmann_g1(ax, ay, v):
    th, ph = angles(v)
    if th == 0.0:
        return 1.0
    a = 1 / (alpha_along(ax, ay, ph) * math.tan(th))
    lam = (special.erf(a) - 1) / 2 + math.exp(-a * a) / (2 * a * math.sqrt(math.pi))
    return 1 / (1 + lam)


@pytest.mark.parametrize("dist", ["ggx", "beckmann"])
def test_cook_torrance_values(dist):
    d, g1 = (ggx_d, ggx_g1) if dist == "ggx" else (beckmann_d, beckmann_g1)
    # Beckmann's masking goes through the erfc fit (relative error 1.2e-7).
    rel = 1e-12 if dist == "ggx" else 1e-6
    opt = {"distribution": dist}
    # Normal incidence and exit: D(n) = 1 / (pi ax ay), G1 = 1, F(1) = f0: f = f0 / (4 pi ax ay).
    p = {"alpha_x": 0.3, "alpha_y": 0.1, "f0": 0.25}
    assert value("cook_torrance", p, NORMAL, NORMAL, opt) == pytest.approx(0.25 / (4 * math.pi * 0.3 * 0.1), rel=rel)
    pairs = [(35.0, 200.0, 10.0, 30.0), (70.0, 45.0, 20.0, 100.0), (82.0, 300.0, 6.0, 250.0)]
    for (theta_i, phi_i, theta_h, phi_h), (ax, ay, f0) in zip(pairs, [(0.3, 0.3, 1.0), (0.2, 0.6, 0.04), (0.5, 0.1, 0.5)]):
        wi, wo = pair_from_half_vector(theta_i, phi_i, theta_h, phi_h)
        th, ph = math.radians(theta_h), math.radians(phi_h)
        cos_d = float(wi @ sph(theta_h, phi_h))
        # f = D(h) G1(wi) G1(wo) F(wi . h) / (4 cos_i cos_o)
        expected = d(ax, ay, th, ph) * g1(ax, ay, wi) * g1(ax, ay, wo) * schlick(f0, cos_d) / (
            4 * math.cos(math.radians(theta_i)) * wo[2])
        got = value("cook_torrance", {"alpha_x": ax, "alpha_y": ay, "f0": f0}, wi, wo, opt)
        assert got == pytest.approx(expected, rel=rel), (theta_i, phi_i, theta_h, phi_h)


def test_beckmann_masking_is_not_ggx_masking():
    """The two distributions differ where the G1s differ most, so the checks above tell them apart."""
    wi, wo = pair_from_half_vector(80.0, 0.0, 3.0, 0.0)
    p = {"alpha_x": 0.5, "alpha_y": 0.5, "f0": 1.0}
    assert beckmann_g1(0.5, 0.5, wi) / ggx_g1(0.5, 0.5, wi) > 1.05
    ggx = value("cook_torrance", p, wi, wo, {"distribution": "ggx"})
    beck = value("cook_torrance", p, wi, wo, {"distribution": "beckmann"})
    assert abs(ggx - beck) > 0.05 * beck


@pytest.mark.parametrize("case", LOBE_CASES, ids=case_id)
def test_zero_at_and_below_horizon(case):
    lobe_id, options = case
    lt = lobes.LOBES[lobe_id]
    rng = np.random.default_rng(3)
    n = 400
    params = draw_params(lt, rng, n)
    up, down = upper_hemisphere(rng, n, 0.0), upper_hemisphere(rng, n, 0.0) * [1, 1, -1]
    flat = up * [1, 1, 0]
    flat /= np.linalg.norm(flat, axis=-1, keepdims=True)
    for wi, wo in ((up, down), (down, up), (down, down), (flat, up), (up, flat), (-up, up * [-1, -1, 1])):
        f, grads = lobe_value_and_grad(lobe_id, params, Directions(wi, wo, np.float64), options)
        assert np.all(f == 0.0)
        for g in grads.values():
            assert np.all(g == 0.0)
    # The same parameters give non-zero values above the horizon (the mask is what zeroes).
    assert np.any(lobe_value(lobe_id, params, Directions(up, mirror(up, NORMAL), np.float64), options) > 0)


# ---------------------------------------------------------------------------------------------
# erfc


def test_erfc_fit_accuracy():
    z = np.linspace(0.0, 10.0, 200_001)
    (got,) = Program([erfc(expr.var("z"))])({"z": z})
    rel = np.abs(got - special.erfc(z)) / special.erfc(z)
    assert rel.max() < 1.2e-7
    # At z = 10 erfc is 2.09e-45: the fit keeps its relative accuracy in the far tail.
    assert got[-1] == pytest.approx(2.0884875837625446e-45, rel=1.2e-7)
