"""Importance samplers: the pdf is a density over the whole sphere (integrates to 1), the
sampler draws from it (chi-square on binned samples), and samples are finite unit vectors.

Quadrature and bins use spherical coordinates (theta', phi') about the axis -wi. Every
sampler that mirrors wi about a drawn normal h has a pdf with an integrable 1 / angle
singularity at wo = -wi (all h perpendicular to wi mirror wi there); polar coordinates about
that point cancel it, and the panels are refined around the lobe's peak.
"""

from __future__ import annotations

import itertools
import warnings
import zlib

import numpy as np
import pytest
from scipy import special, stats

from fitting import lobes
from fitting.evaluate import Directions, lobe_pdf, lobe_sample, lobe_value
from tests.helpers import LOBE_CASES, frame, gauss_panels, sph

PARAM_SETS = [
    ("lambert", {}, {}),
    ("blinn_phong", {}, {"n": 0.0}),
    ("blinn_phong", {}, {"n": 1.0}),
    ("blinn_phong", {}, {"n": 20.0}),
    ("blinn_phong", {}, {"n": 100.0}),
    ("ward", {}, {"alpha_x": 0.3, "alpha_y": 0.3}),
    ("ward", {}, {"alpha_x": 0.15, "alpha_y": 0.4}),
    ("lafortune", {}, {"cx": -1.0, "cy": -1.0, "cz": 1.0, "n": 20.0}),
    ("lafortune", {}, {"cx": -0.6, "cy": -0.9, "cz": 0.7, "n": 5.0}),
    ("lafortune", {}, {"cx": 0.8, "cy": 0.8, "cz": 0.6, "n": 10.0}),
    ("lafortune", {}, {"cx": -0.5, "cy": -0.5, "cz": -0.8, "n": 3.0}),
    ("ashikhmin_shirley", {}, {"nu": 10.0, "nv": 10.0, "rs": 0.1}),
    ("ashikhmin_shirley", {}, {"nu": 5.0, "nv": 60.0, "rs": 0.1}),
    ("ashikhmin_shirley", {}, {"nu": 100.0, "nv": 30.0, "rs": 0.1}),
    ("ashikhmin_shirley_diffuse", {}, {"rs": 0.2}),
    ("cook_torrance", {"distribution": "ggx"}, {"alpha_x": 0.3, "alpha_y": 0.3, "f0": 1.0}),
    ("cook_torrance", {"distribution": "ggx"}, {"alpha_x": 0.15, "alpha_y": 0.5, "f0": 1.0}),
    ("cook_torrance", {"distribution": "beckmann"}, {"alpha_x": 0.3, "alpha_y": 0.3, "f0": 1.0}),
    ("cook_torrance", {"distribution": "beckmann"}, {"alpha_x": 0.2, "alpha_y": 0.5, "f0": 1.0}),
    ("ward_duer", {}, {"alpha_x": 0.3, "alpha_y": 0.3}),
    ("ward_duer", {}, {"alpha_x": 0.15, "alpha_y": 0.4}),
    ("ashikhmin_shirley_dielectric", {}, {"nu": 20.0, "nv": 20.0, "eta": 1.5}),
    ("ashikhmin_shirley_dielectric", {}, {"nu": 5.0, "nv": 60.0, "eta": 3.0}),
    ("cook_torrance_1982", {}, {"alpha_x": 0.3, "alpha_y": 0.3, "eta": 1.5}),
    ("cook_torrance_1982_schlick", {}, {"alpha_x": 0.2, "alpha_y": 0.5, "f0": 0.3}),
    ("low_microfacet", {}, {"b": 50.0, "c": 1.5, "eta": 1.6}),
    ("low_microfacet", {}, {"b": 500.0, "c": 0.7, "eta": 5.0}),
    ("low_smooth", {}, {"b": 50.0, "c": 1.5, "eta": 1.6}),
    ("low_smooth", {}, {"b": 500.0, "c": 0.7, "eta": 5.0}),
    ("blender_diffuse", {}, {"base_color": 0.8, "roughness": 0.5}),
    ("blender_glossy", {"distribution": "ggx"}, {"base_color": 1.0, "roughness": 0.5, "anisotropy": 0.0, "rotation": 0.0}),
    ("blender_glossy", {"distribution": "ggx"}, {"base_color": 1.0, "roughness": 0.4, "anisotropy": 0.6, "rotation": 0.1}),
    ("blender_glossy", {"distribution": "beckmann"}, {"base_color": 1.0, "roughness": 0.5, "anisotropy": -0.5,
                                                      "rotation": 0.3}),
    ("blender_metallic_f82", {"distribution": "ggx"}, {"base_color": 0.9, "edge_tint": 0.5, "roughness": 0.5,
                                                       "anisotropy": 0.7, "rotation": 0.2, "thin_film_thickness": 0.0,
                                                       "thin_film_ior": 1.33, "channel": 0.0}),
    ("blender_metallic_conductor", {"distribution": "beckmann"}, {"ior": 0.2, "extinction": 3.0, "roughness": 0.5,
                                                                  "anisotropy": 0.0, "rotation": 0.0,
                                                                  "thin_film_thickness": 0.0, "thin_film_ior": 1.33,
                                                                  "channel": 0.0}),
    ("blender_sheen", {}, {"base_color": 0.8, "roughness": 0.4}),
    ("blender_principled", {}, {"base_color": 0.8, "metallic": 0.3, "roughness": 0.4, "ior": 1.5, "ior_level": 0.5,
                                "specular_tint": 1.0, "specular_tint_max": 1.0, "specular_tint_max_all": 1.0,
                                "anisotropic": 0.3, "anisotropic_rotation": 0.1, "coat_weight": 0.5, "coat_roughness": 0.1,
                                "coat_ior": 1.5, "coat_tint": 0.8, "sheen_weight": 0.5, "sheen_roughness": 0.5,
                                "sheen_tint": 1.0, "sheen_tint_max": 1.0, "diffuse_roughness": 0.5, "thin_film_thickness": 350.0, "thin_film_ior": 1.8, "channel": 1.0,
                                "specular_tint_0": 1.0, "specular_tint_1": 1.0, "specular_tint_2": 1.0}),
]
THETAS_I = [0.0, 45.0, 80.0]
CASES = [(lid, opt, p, t) for lid, opt, p in PARAM_SETS for t in THETAS_I]


def case_name(case) -> str:
    lid, opt, p, t = case
    return "-".join([lid, *opt.values(), *(f"{v:g}" for v in p.values()), f"{t:g}deg"])


def test_every_lobe_is_sampled():
    assert {c[0] for c in PARAM_SETS} == set(lobes.LOBES)
    assert {c[1].get("distribution") for c in PARAM_SETS if c[0] == "cook_torrance"} == {"ggx", "beckmann"}


def peak(lobe_id: str, p: dict, wi: np.ndarray) -> np.ndarray:
    """Where the lobe's sampled directions concentrate, by hand: the normal for the diffuse
    lobes, Lafortune's axis (cx wi.x, cy wi.y, cz wi.z), else wi mirrored about the normal."""
    if lobe_id in ("lambert", "ashikhmin_shirley_diffuse", "blender_diffuse", "blender_sheen", "blender_principled"):
        return np.array([0.0, 0.0, 1.0])
    if lobe_id == "lafortune":
        d = np.array([p["cx"] * wi[0], p["cy"] * wi[1], p["cz"] * wi[2]])
        return d / np.linalg.norm(d)
    return np.array([-wi[0], -wi[1], wi[2]])


class PolarGrid:
    """Spherical coordinates (theta', phi') about ``axis`` = -wi."""

    def __init__(self, wi: np.ndarray):
        self.axis = -wi
        self.t, self.s = frame(self.axis)

    def to_dirs(self, theta: np.ndarray, phi: np.ndarray) -> np.ndarray:
        st = np.sin(theta)[..., None]
        return st * (np.cos(phi)[..., None] * self.t + np.sin(phi)[..., None] * self.s) + np.cos(theta)[..., None] * self.axis

    def angles(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        theta = np.arccos(np.clip(w @ self.axis, -1.0, 1.0))
        phi = np.mod(np.arctan2(w @ self.s, w @ self.t), 2 * np.pi)
        return theta, phi

    def theta_edges(self, peak_dir: np.ndarray, widths=(0.03, 0.1, 0.25, 0.5)) -> np.ndarray:
        (pk,), _ = self.angles(peak_dir[None])
        edges = set(np.linspace(0.0, np.pi, 13)) | {np.pi / 2}
        edges |= {pk + s * w for w in widths for s in (-1, 1)} | {pk}
        return np.array(sorted(e for e in edges if 0.0 <= e <= np.pi))


def pdf_at(lobe_id, opt, p, wi, w):
    return lobe_pdf(lobe_id, p, Directions(np.broadcast_to(wi, w.shape), w, np.float64), opt)


def marginals(lobe_id, opt, p, wi, grid: PolarGrid, n_phi=512, nodes=24):
    """theta' nodes and weights, phi' nodes, and pdf sin(theta') on the tensor grid."""
    theta, wt = gauss_panels(grid.theta_edges(peak(lobe_id, p, wi)), nodes)
    phi = (np.arange(n_phi) + 0.5) * (2 * np.pi / n_phi)
    tt, pp = np.meshgrid(theta, phi, indexing="ij")
    dens = pdf_at(lobe_id, opt, p, wi, grid.to_dirs(tt, pp)) * np.sin(tt)
    return theta, wt, phi, dens


@pytest.mark.parametrize("case", CASES, ids=case_name)
def test_pdf_integrates_to_one_over_the_sphere(case):
    lobe_id, opt, p, theta_i = case
    wi = sph(theta_i, 30.0)
    grid = PolarGrid(wi)
    _, wt, phi, dens = marginals(lobe_id, opt, p, wi, grid)
    total = np.sum(wt[:, None] * dens) * (2 * np.pi / len(phi))
    assert total == pytest.approx(1.0, abs=1e-3)


def quantile_edges(x: np.ndarray, mass: np.ndarray, lo: float, hi: float, n: int) -> np.ndarray:
    cdf = np.cumsum(mass) / mass.sum()
    inner = np.interp(np.linspace(0, 1, n + 1)[1:-1], cdf, x)
    return np.unique(np.concatenate([[lo], inner, [hi]]))


def subpanels(edges: np.ndarray, width: float) -> tuple[np.ndarray, np.ndarray]:
    """Edges splitting every interval of ``edges`` into equal pieces at most ``width`` wide,
    and the index of the interval each piece belongs to."""
    sub, owner = [edges[0]], []
    for i, (a, b) in enumerate(itertools.pairwise(edges)):
        k = max(1, int(np.ceil((b - a) / width)))
        sub.extend(a + (b - a) * np.arange(1, k + 1) / k)
        owner.extend([i] * k)
    return np.array(sub), np.array(owner)


N_SAMPLES = 100_000


@pytest.mark.parametrize("case", CASES, ids=case_name)
def test_samples_follow_the_pdf(case):
    lobe_id, opt, p, theta_i = case
    wi = sph(theta_i, 30.0)
    grid = PolarGrid(wi)
    theta, wt, phi, dens = marginals(lobe_id, opt, p, wi, grid, n_phi=256, nodes=12)
    # Bins: quantiles of the two marginals, so that most bins expect a few hundred samples.
    t_edges = quantile_edges(theta, wt * dens.sum(axis=1), 0.0, np.pi, 20)
    p_edges = quantile_edges(phi, (wt[:, None] * dens).sum(axis=0), 0.0, 2 * np.pi, 16)
    # Expected probabilities: Gauss-Legendre on sub-panels of every bin, at most 0.05 rad wide.
    t_sub, t_of = subpanels(t_edges, 0.05)
    p_sub, p_of = subpanels(p_edges, 0.05)
    tq, tw = gauss_panels(t_sub, 5)
    pq, pw = gauss_panels(p_sub, 5)
    tt, pp = np.meshgrid(tq, pq, indexing="ij")
    cell = pdf_at(lobe_id, opt, p, wi, grid.to_dirs(tt, pp)) * np.sin(tt) * tw[:, None] * pw[None, :]
    expected = np.zeros((len(t_edges) - 1, len(p_edges) - 1))
    np.add.at(expected, (np.repeat(t_of, 5)[:, None], np.repeat(p_of, 5)[None, :]), cell)

    rng = np.random.default_rng(zlib.crc32(case_name(case).encode()))
    wo = lobe_sample(lobe_id, p, wi, rng.uniform(size=(N_SAMPLES, 2)), opt)
    assert np.all(pdf_at(lobe_id, opt, p, wi, wo) > 0.0), "a sample where the pdf says none can be"
    st, sp = grid.angles(wo)
    observed, _, _ = np.histogram2d(st, sp, bins=[t_edges, p_edges])
    assert observed.sum() == N_SAMPLES

    expected = expected.ravel() * (N_SAMPLES / expected.sum())
    observed = observed.ravel()
    # Pool bins expecting fewer than 5 samples into one.
    small = expected < 5.0
    exp_b = np.append(expected[~small], expected[small].sum())
    obs_b = np.append(observed[~small], observed[small].sum())
    if exp_b[-1] < 5.0:  # too little to stand alone: fold into the largest bin
        j = np.argmax(exp_b[:-1])
        exp_b[j] += exp_b[-1]
        obs_b[j] += obs_b[-1]
        exp_b, obs_b = exp_b[:-1], obs_b[:-1]
    assert len(exp_b) > 50, "the histogram has too few bins to tell distributions apart"
    chi2 = np.sum((obs_b - exp_b) ** 2 / exp_b)
    p_value = stats.chi2.sf(chi2, len(exp_b) - 1)
    assert p_value > 1e-3, f"chi2 {chi2:.1f} on {len(exp_b) - 1} dof"


EXTREME_PARAMS = {
    "lambert": [{}],
    "blinn_phong": [{"n": 0.0}, {"n": 1e4}],
    "ward": [{"alpha_x": 1e-4, "alpha_y": 1e-4}, {"alpha_x": 1.0, "alpha_y": 1e-4}, {"alpha_x": 1.0, "alpha_y": 1.0}],
    "lafortune": [{"cx": -1.0, "cy": -1.0, "cz": 1.0, "n": 1e4}, {"cx": 1.0, "cy": -1.0, "cz": -1.0, "n": 0.01},
                  {"cx": 0.0, "cy": 0.0, "cz": 0.0, "n": 5.0}, {"cx": -1.0, "cy": -1.0, "cz": 1.0, "n": 1e6}],
    "ashikhmin_shirley": [{"nu": 0.0, "nv": 0.0, "rs": 0.0}, {"nu": 1e4, "nv": 0.0, "rs": 1.0},
                          {"nu": 1e4, "nv": 1e4, "rs": 0.5}, {"nu": 1e6, "nv": 1e6, "rs": 0.5}],
    "ashikhmin_shirley_diffuse": [{"rs": 0.0}, {"rs": 1.0}],
    "cook_torrance": [{"alpha_x": 1e-4, "alpha_y": 1e-4, "f0": 0.0}, {"alpha_x": 1.0, "alpha_y": 1e-4, "f0": 1.0},
                      {"alpha_x": 1.0, "alpha_y": 1.0, "f0": 0.5}],
    "ward_duer": [{"alpha_x": 1e-4, "alpha_y": 1e-4}, {"alpha_x": 1.0, "alpha_y": 1e-4}],
    "ashikhmin_shirley_dielectric": [{"nu": 0.0, "nv": 0.0, "eta": 1.0}, {"nu": 1e6, "nv": 1e6, "eta": 100.0}],
    "cook_torrance_1982": [{"alpha_x": 1e-4, "alpha_y": 1e-4, "eta": 1.0}, {"alpha_x": 2.5, "alpha_y": 2.5, "eta": 100.0}],
    "cook_torrance_1982_schlick": [{"alpha_x": 1e-4, "alpha_y": 2.5, "f0": 0.0},
                                   {"alpha_x": 2.5, "alpha_y": 2.5, "f0": 1.0}],
    "low_microfacet": [{"b": 1.0, "c": 0.01, "eta": 1.0}, {"b": 1e7, "c": 3.0, "eta": 100.0},
                       {"b": 1e3, "c": 1.0, "eta": 2.0}],
    "low_smooth": [{"b": 1.0, "c": 0.01, "eta": 1.0}, {"b": 1e7, "c": 3.0, "eta": 100.0}, {"b": 1e3, "c": 1.0, "eta": 2.0}],
    "blender_diffuse": [{"base_color": 0.0, "roughness": 0.0}, {"base_color": 1.0, "roughness": 1.0}],
    "blender_glossy": [{"base_color": 1.0, "roughness": 0.0, "anisotropy": 0.0, "rotation": 0.0},
                       {"base_color": 1.0, "roughness": 0.004, "anisotropy": -1.0, "rotation": 1.0},
                       {"base_color": 0.0, "roughness": 1.0, "anisotropy": 1.0, "rotation": 0.5}],
    "blender_metallic_f82": [{"base_color": 0.0, "edge_tint": 0.0, "roughness": 0.0, "anisotropy": 1.0, "rotation": 0.0,
                              "thin_film_thickness": 0.0, "thin_film_ior": 1.0, "channel": 0.0},
                             {"base_color": 1.0, "edge_tint": 1.0, "roughness": 1.0, "anisotropy": 0.0, "rotation": 1.0,
                              "thin_film_thickness": 100000.0, "thin_film_ior": 1000.0, "channel": 2.0}],
    "blender_metallic_conductor": [{"ior": 0.01, "extinction": 0.0, "roughness": 0.004, "anisotropy": 1.0, "rotation": 0.3,
                                    "thin_film_thickness": 0.0, "thin_film_ior": 1.0, "channel": 0.0},
                                   {"ior": 20.0, "extinction": 20.0, "roughness": 1.0, "anisotropy": 0.0, "rotation": 0.0,
                                    "thin_film_thickness": 100000.0, "thin_film_ior": 1000.0, "channel": 2.0}],
    "blender_sheen": [{"base_color": 0.0, "roughness": 0.0}, {"base_color": 1.0, "roughness": 1.0}],
    "blender_principled": [{p.name: p.lo for p in lobes.get("blender_principled").params},
                           {p.name: p.hi for p in lobes.get("blender_principled").params}],
}


def test_extreme_params_cover_every_lobe():
    assert set(EXTREME_PARAMS) == set(lobes.LOBES)


@pytest.mark.parametrize("lobe_id", list(EXTREME_PARAMS))
def test_samples_are_finite_unit_vectors(lobe_id):
    rng = np.random.default_rng(5)
    thetas = np.concatenate([[0.0, 45.0, 80.0, 89.0, 89.9, 89.999], rng.uniform(0, 90, 200)])
    wi = sph(thetas, rng.uniform(0, 360, len(thetas)))
    u = rng.uniform(size=(len(thetas), 2))
    edges = np.array([[0.0, 0.0], [0.0, 1 - 2**-53], [1 - 2**-53, 0.0], [1 - 2**-53, 1 - 2**-53], [0.5, 0.0]])
    u[: len(edges)] = edges  # the ends of [0, 1) for the first incident directions
    u[len(edges): 2 * len(edges)] = edges
    for opt in [opt for lid, opt in LOBE_CASES if lid == lobe_id]:
        for p in EXTREME_PARAMS[lobe_id]:
            with warnings.catch_warnings():
                warnings.simplefilter("error")
                wo = lobe_sample(lobe_id, p, wi, u, opt)
                pdfs = [lobe_pdf(lobe_id, p, Directions(wi, wo, dtype), opt) for dtype in (np.float64, np.float32)]
            assert np.all(np.isfinite(wo)), (p, opt)
            np.testing.assert_allclose(np.linalg.norm(wo, axis=-1), 1.0, atol=1e-9, err_msg=str((p, opt)))
            for pdf in pdfs:
                assert np.all(np.isfinite(pdf)) and np.all(pdf >= 0.0), (p, opt)


def sampling_weight(lobe_id, opt, p, wi, wo):
    """f cos(theta_o) / pdf at sampled wo, from each sampler's derivation (written out here):
    the pdf divides the BRDF's own factors, which leaves a short closed form."""
    ci, co = wi[..., 2], wo[..., 2]
    h = wi + wo
    h /= np.linalg.norm(h, axis=-1, keepdims=True)
    hz, kh = h[..., 2], np.sum(wo * h, axis=-1)
    if lobe_id == "lambert":  # (1/pi) co / (co / pi)
        return np.ones_like(co)
    if lobe_id == "ashikhmin_shirley_diffuse":  # pi f
        return 28 / 23 * (1 - p["rs"]) * (1 - (1 - ci / 2) ** 5) * (1 - (1 - co / 2) ** 5)
    if lobe_id == "blinn_phong":  # C hz^n co 4 (wo.h) / ((n + 1) / (2 pi) hz^n)
        n = p["n"]
        c = (n + 2) * (n + 4) / (8 * np.pi * (2 ** (-n / 2) + n))
        return c * 8 * np.pi * kh * co / (n + 1)
    if lobe_id == "lafortune":  # (d . wo)^n co / ((n + 1) / (2 pi) (d^ . wo)^n) = 2 pi |d|^n co / (n + 1)
        d = np.array([p["cx"] * wi[0], p["cy"] * wi[1], p["cz"] * wi[2]])
        return 2 * np.pi * np.linalg.norm(d) ** p["n"] * co / (p["n"] + 1)
    if lobe_id == "ward":  # e / (4 pi ax ay sqrt(ci co)) co 4 (wo.h) / (e hz / (pi ax ay hz^4))
        return kh * hz**3 * np.sqrt(co / ci)
    if lobe_id == "ashikhmin_shirley":  # the normalisations and (n.h)^e cancel: F co / max(ci, co)
        return schlick(p["rs"], kh) * co / np.maximum(ci, co)
    if lobe_id == "ashikhmin_shirley_dielectric":
        return dielectric_fresnel(p["eta"], kh) * co / np.maximum(ci, co)
    if lobe_id == "ward_duer":  # e / (4 pi ax ay ci co) co 4 (wo.h) / (e hz / (pi ax ay hz^4))
        return kh * hz**3 / ci
    if lobe_id in ("cook_torrance_1982", "cook_torrance_1982_schlick"):
        # D G F / (4 ci co) co 4 (wo.h) / (D hz): G F (wo.h) / (ci hz), G the V-groove term
        g = np.minimum(1.0, np.minimum(2 * hz * ci / kh, 2 * hz * co / kh))
        f = dielectric_fresnel(p["eta"], kh) if "eta" in p else schlick(p["f0"], kh)
        return g * f * kh / (ci * hz)
    if lobe_id in ("low_microfacet", "low_smooth"):
        return low_weight(lobe_id, p, ci, co, hz, kh, wi, wo)
    if lobe_id in ("blender_diffuse", "blender_sheen", "blender_principled"):  # cosine-sampled: pi f
        return np.pi * lobe_value(lobe_id, p, Directions(np.broadcast_to(wi, wo.shape), wo, np.float64), opt)
    if lobe_id.startswith("blender_"):
        return blender_microfacet_weight(lobe_id, opt, p, wi, wo, kh)
    fresnel = schlick(p["f0"], kh)
    g1 = g1_ggx if opt["distribution"] == "ggx" else g1_beckmann
    ax, ay = p["alpha_x"], p["alpha_y"]
    if opt["distribution"] == "ggx":  # visible normals: G1(wi) (wi.h) D / ci cancels to G1(wo) F
        return g1(ax, ay, wo) * fresnel
    # Beckmann, h with density D hz: G1(wi) G1(wo) F (wo.h) / (ci hz)
    return g1(ax, ay, wi) * g1(ax, ay, wo) * fresnel * kh / (ci * hz)


def blender_microfacet_weight(lobe_id, opt, p, wi, wo, kh):
    """Blender's microfacet closures (height-correlated masking, Cycles' alpha mapping written out
    here from svm/closure.h): visible normals (GGX) leave F (1 + Lambda_i) / (1 + Lambda_i +
    Lambda_o); D hz sampling (Beckmann) F (wo.h) / (ci hz (1 + Lambda_i + Lambda_o))."""
    alpha = min(max(p["roughness"], 0.0), 1.0) ** 2
    if lobe_id == "blender_glossy":
        a = min(max(p["anisotropy"], -0.99), 0.99)
        ax, ay = (alpha * (1 - a), alpha / (1 - a)) if a > 0 else (alpha / (1 + a), alpha * (1 + a))
        if abs(a) <= 1e-4:
            ax = ay = alpha
        fresnel = p["base_color"]
    else:
        aspect = np.sqrt(1 - 0.9 * p["anisotropy"])
        ax, ay = alpha / aspect, alpha * aspect
        if lobe_id == "blender_metallic_f82":
            s = 1 - kh
            b = (p["base_color"] + (1 - p["base_color"]) * (6 / 7) ** 5) * 7 / (6 / 7) ** 6 * (1 - p["edge_tint"])
            fresnel = np.clip(p["base_color"] + (1 - p["base_color"]) * s**5 - b * kh * s**6, 0, 1)
        else:  # Born and Wolf, complex index n + ik, unpolarised (|r_s|^2 + |r_p|^2) / 2
            eta = p["ior"] + 1j * p["extinction"]
            ct = np.sqrt(1 - (1 - kh**2) / eta**2 + 0j)
            r_s = (kh - eta * ct) / (kh + eta * ct)
            r_p = (eta * kh - ct) / (eta * kh + ct)
            fresnel = (abs(r_s) ** 2 + abs(r_p) ** 2) / 2
    ax, ay = min(ax, 1.0), min(ay, 1.0)
    turn = 2 * np.pi * p["rotation"]
    c, s_ = np.cos(turn), np.sin(turn)

    def local(v):  # the frame of the tangent turned by `rotation` turns
        return np.stack([c * v[..., 0] + s_ * v[..., 1], c * v[..., 1] - s_ * v[..., 0], v[..., 2]], axis=-1)

    def lam(v):
        t2 = tan2_along(ax, ay, local(v))
        if opt["distribution"] == "ggx":
            return (np.sqrt(1 + t2) - 1) / 2
        a_ = 1 / np.sqrt(np.maximum(t2, 1e-300))  # Walter et al. 2007, below eq. 27, as Cycles has it
        return np.where(t2 < 0.39, 0.0, (1 - 1.259 * a_ + 0.396 * a_**2) / (3.535 * a_ + 2.181 * a_**2))

    ci = wi[..., 2]
    h = wi + wo
    hz = h[..., 2] / np.linalg.norm(h, axis=-1)
    li, lo = lam(wi), lam(wo)
    if opt["distribution"] == "ggx":
        return fresnel * (1 + li) / (1 + li + lo)
    return fresnel * kh / (ci * hz * (1 + li + lo))


def schlick(f0, c):
    return f0 + (1 - f0) * (1 - c) ** 5


def dielectric_fresnel(eta, c):
    """Cook and Torrance's (1982) unpolarised dielectric Fresnel reflectance."""
    g = np.sqrt(eta**2 + c**2 - 1)
    return 0.5 * (g - c) ** 2 / (g + c) ** 2 * (1 + (c * (g + c) - 1) ** 2 / (c * (g - c) + 1) ** 2)


def low_weight(lobe_id, p, ci, co, hz, kh, wi, wo):
    """Both Löw samplers draw x in [0, 1] with density beta s (1 + beta x)^(-c) / ((1 + beta)^s - 1),
    s = 1 - c (these cases keep c away from 1): x = 1 - hz with d omega_h = dx dphi for the
    microfacet lobe, x = sin^2 theta_h with d omega_h = dx dphi / (2 hz) for the smooth one."""
    b, c, s = p["b"], p["c"], 1 - p["c"]
    if lobe_id == "low_microfacet":  # f = (1 + b x)^(-c) G F / (ci co): (1 + b x)^(-c) cancels
        g = np.minimum(1.0, np.minimum(2 * hz * ci / kh, 2 * hz * co / kh))
        pdf_h_over_s = b * s / ((1 + b) ** s - 1) / (2 * np.pi)
        return g * dielectric_fresnel(p["eta"], kh) * 4 * kh / (ci * pdf_h_over_s)
    # f = (1 + b |d_p|^2)^(-c) F(cos theta_d), |d_p|^2 = 4 kh^2 x for wo mirrored about h
    beta = np.maximum(4 * b * ci**2, 1.0)
    x = 1 - hz**2
    pdf_h = beta * s * (1 + beta * x) ** -c / ((1 + beta) ** s - 1) * hz / np.pi
    d = (wi - wo)[..., :2]
    cos_d = np.sqrt(1 - np.sum(d * d, axis=-1) / 4)
    return (1 + 4 * b * kh**2 * x) ** -c * dielectric_fresnel(p["eta"], cos_d) * co * 4 * kh / pdf_h


def tan2_along(ax, ay, v):
    """alpha(phi_v)^2 tan^2(theta_v) with alpha(phi)^2 = cos^2 phi ax^2 + sin^2 phi ay^2."""
    theta, phi = np.arccos(v[..., 2]), np.arctan2(v[..., 1], v[..., 0])
    return (np.cos(phi) ** 2 * ax**2 + np.sin(phi) ** 2 * ay**2) * np.tan(theta) ** 2


def g1_ggx(ax, ay, v):
    return 2 / (1 + np.sqrt(1 + tan2_along(ax, ay, v)))


def g1_beckmann(ax, ay, v):
    a = 1 / np.sqrt(tan2_along(ax, ay, v))
    lam = (special.erf(a) - 1) / 2 + np.exp(-a * a) / (2 * a * np.sqrt(np.pi))
    return 1 / (1 + lam)


@pytest.mark.parametrize("case", CASES, ids=case_name)
def test_sampling_weights_match_their_derivation(case):
    lobe_id, opt, p, theta_i = case
    wi = sph(max(theta_i, 1.0), 30.0)  # off the normal: the tangent-plane angles are defined
    rng = np.random.default_rng(3)
    wo = lobe_sample(lobe_id, p, wi, rng.uniform(size=(4000, 2)), opt)
    wo = wo[wo[:, 2] > 1e-3]
    assert len(wo) > 200 or peak(lobe_id, p, wi)[2] < 0  # a lobe aimed into the surface is dark
    dirs = Directions(np.broadcast_to(wi, wo.shape), wo, np.float64)
    got = lobe_value(lobe_id, p, dirs, opt) * wo[:, 2] / lobe_pdf(lobe_id, p, dirs, opt)
    rtol = 1e-6 if opt.get("distribution") == "beckmann" else 1e-9  # erfc fit: 1.2e-7
    np.testing.assert_allclose(got, sampling_weight(lobe_id, opt, p, wi, wo), rtol=rtol)
