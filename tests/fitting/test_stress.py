"""Stress: every lobe, at the ends of its parameter box and at degenerate direction pairs,
in float64 and float32, gives finite values >= 0, finite derivatives and pdfs, and no numpy
warning at all; float32 agrees with float64 where the problem is well conditioned."""

from __future__ import annotations

import itertools
import math
import warnings

import numpy as np
import pytest

from fitting import lobes
from fitting.evaluate import Directions, lobe_pdf, lobe_value, lobe_value_and_grad
from tests.helpers import LOBE_CASES, case_id, sph, upper_hemisphere

EXTREMES = {
    "n": [0.0, 1e-3, 0.5, 1.0, 100.0, 1e4, 1e6],
    "alpha_x": [1e-4, 1e-2, 0.5, 1.0, 2.5],
    "alpha_y": [1e-4, 1e-2, 0.5, 1.0, 2.5],
    "cx": [-1.0, 0.0, 1.0],
    "cy": [-1.0, 0.0, 1.0],
    "cz": [-1.0, -0.3, 0.0, 1.0],
    "nu": [0.0, 1.0, 1e4, 1e6],
    "nv": [0.0, 1.0, 1e4, 1e6],
    "rs": [0.0, 0.5, 1.0],
    "f0": [0.0, 0.5, 1.0],
    "eta": [1.0, 1.5, 10.0, 100.0],
    "b": [1.0, 100.0, 1e4, 1e7],
    "c": [0.01, 0.5, 1.0, 3.0],
    # Blender's sockets (the native lobes): the switches between forms and the sharpest lobes.
    "base_color": [0.0, 0.5, 1.0],
    "edge_tint": [0.0, 1.0],
    "roughness": [0.0, 1e-6, 0.004, 0.02, 0.5, 1.0],
    "anisotropy": [-1.0, -0.99, 0.0, 1e-4, 0.5, 1.0],
    "rotation": [0.0, 0.3, 1.0],
    "ior": [0.01, 0.2, 1.5, 20.0],
    "extinction": [0.0, 3.0, 20.0],
    "metallic": [0.0, 1e-5, 1.0],
    "ior_level": [0.0, 0.5, 1.0],
    "specular_tint": [0.0, 1.0],
    "specular_tint_max": [0.0, 1.0],
    "specular_tint_max_all": [0.0, 1.0],
    "anisotropic": [0.0, 1.0],
    "anisotropic_rotation": [0.0, 1.0],
    "coat_weight": [0.0, 1.0],
    "coat_roughness": [0.0, 1.0],
    "coat_ior": [1.0, 4.0],
    "coat_tint": [0.0, 1.0],
    "sheen_weight": [0.0, 1.0],
    "sheen_roughness": [0.0, 1.0],
    "sheen_tint": [0.0, 1.0],
    "sheen_tint_max": [0.0, 1.0],
    "diffuse_roughness": [0.0, 1.0],
    "thin_film_thickness": [0.0, 0.5, 350.0, 100000.0],
    "thin_film_ior": [1.0, 1.33, 1000.0],
    "channel": [0.0, 1.0, 2.0],
    "specular_tint_0": [-1.0, 0.0, 1.0],
    "specular_tint_1": [-1.0, 0.0, 1.0],
    "specular_tint_2": [-1.0, 0.0, 1.0],
}


#: Most combinations of extremes a lobe is stressed with: beyond it (the Principled BSDF has 18
#: parameters, millions of combinations) a seeded draw of that many, with the all-lowest and
#: all-highest ones.
MAX_COMBINATIONS = 2048


def extreme_params(lt: lobes.LobeType) -> list[dict[str, float]]:
    """Every combination of each parameter's extremes, clipped to its range (or a draw of
    MAX_COMBINATIONS of them)."""
    values = [[min(max(v, p.lo), p.hi) for v in EXTREMES[p.name]] for p in lt.params]
    if math.prod(len(v) for v in values) <= MAX_COMBINATIONS:
        return [dict(zip(lt.param_names, combo)) for combo in itertools.product(*values)]
    rng = np.random.default_rng(len(values))
    combos = [[v[0] for v in values], [v[-1] for v in values]]
    combos += [[v[rng.integers(len(v))] for v in values] for _ in range(MAX_COMBINATIONS - 2)]
    return [dict(zip(lt.param_names, combo)) for combo in combos]


def test_extremes_cover_every_parameter():
    for lt in lobes.LOBES.values():
        for p in lt.params:
            assert p.name in EXTREMES, (lt.id, p.name)
            assert min(EXTREMES[p.name]) <= p.lo and max(EXTREMES[p.name]) >= p.hi, (lt.id, p.name)


def degenerate_pairs() -> tuple[np.ndarray, np.ndarray]:
    """(wi, wo) pairs at grazing angles, coincident, mirrored, opposite, on and below the horizon."""
    pairs = []
    for theta, phi in itertools.product([0.0, 30.0, 60.0, 85.0, 89.9, 89.99, 89.999], [0.0, 37.0, 90.0]):
        wi = sph(theta, phi)
        mirror = wi * [-1, -1, 1]
        pairs += [
            (wi, wi),                       # wi == wo
            (wi, mirror),                   # the specular direction
            (wi, -wi),                      # straight through: below the horizon
            (wi * [1, 1, -1], mirror * [1, 1, -1]),  # both below
            (wi, sph(89.999, phi + 90.0)),  # wo grazing, across
            (sph(89.999, phi + 180.0), wi),
            (wi, sph(0.0)),
            (wi, sph(89.999, phi + 180.0)),  # grazing near the mirror
        ]
    horizon = np.array([1.0, 0.0, 0.0])
    pairs += [(horizon, horizon), (horizon, -horizon), (horizon, sph(45.0)), (sph(45.0), horizon),
              (sph(89.999), sph(89.999, 180.0)), (sph(89.999), sph(89.999))]
    wi, wo = (np.array(v) for v in zip(*pairs))
    return wi, wo


@pytest.mark.parametrize("dtype", [np.float64, np.float32], ids=["f64", "f32"])
@pytest.mark.parametrize("case", LOBE_CASES, ids=case_id)
def test_extremes_are_finite_and_quiet(case, dtype):
    lobe_id, options = case
    lt = lobes.LOBES[lobe_id]
    wi, wo = degenerate_pairs()
    combos = extreme_params(lt) or [{}]
    # Every pair with every parameter combination, as one batch of per-point parameters.
    n_pairs = len(wi)
    wi_all = np.tile(wi, (len(combos), 1))
    wo_all = np.tile(wo, (len(combos), 1))
    params = {name: np.repeat([c[name] for c in combos], n_pairs) for name in lt.param_names}
    dirs = Directions(wi_all, wo_all, dtype)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        f = lobe_value(lobe_id, params, dirs, options)
        f2, grads = lobe_value_and_grad(lobe_id, params, dirs, options)
        pdf = lobe_pdf(lobe_id, params, dirs, options)
        # Scalar parameters take another path through the programs (numpy scalars).
        for c in combos[:: max(1, len(combos) // 8)]:
            one = lobe_value(lobe_id, c, Directions(wi, wo, dtype), options)
            assert np.all(np.isfinite(one)) and np.all(one >= 0)
    assert f.dtype == dtype and f2.dtype == dtype and pdf.dtype == dtype
    assert all(g.dtype == dtype for g in grads.values())
    np.testing.assert_array_equal(f, f2)
    assert np.all(np.isfinite(f)) and np.all(f >= 0.0)
    for name, g in grads.items():
        assert np.all(np.isfinite(g)), name
    assert np.all(np.isfinite(pdf)) and np.all(pdf >= 0.0)
    below = (wi_all[:, 2] <= 0) | (wo_all[:, 2] <= 0)
    assert np.all(f[below] == 0.0)
    assert np.any(f[~below] > 0.0)


MODERATE = {
    "n": (1.0, 100.0),
    "alpha_x": (0.1, 1.0),
    "alpha_y": (0.1, 1.0),
    "cx": (-1.0, 1.0),
    "cy": (-1.0, 1.0),
    "cz": (0.2, 1.0),  # mostly a lit lobe: negative cz is 0 over much of the hemisphere
    "nu": (0.0, 100.0),
    "nv": (0.0, 100.0),
    "rs": (0.0, 1.0),
    "f0": (0.0, 1.0),
    "eta": (1.1, 10.0),
    "b": (1.0, 300.0),
    "c": (0.3, 2.5),
    "base_color": (0.0, 1.0),
    "edge_tint": (0.0, 1.0),
    "roughness": (0.3, 1.0),
    "anisotropy": (-0.5, 0.5),
    "rotation": (0.0, 1.0),
    "ior": (0.2, 5.0),
    "extinction": (0.0, 5.0),
    "metallic": (0.0, 1.0),
    "ior_level": (0.0, 1.0),
    "specular_tint": (0.0, 1.0),
    "specular_tint_max": (1.0, 1.0),
    "specular_tint_max_all": (1.0, 1.0),
    "anisotropic": (0.0, 0.5),
    "anisotropic_rotation": (0.0, 1.0),
    "coat_weight": (0.0, 1.0),
    "coat_roughness": (0.3, 1.0),
    "coat_ior": (1.2, 2.5),
    "coat_tint": (0.3, 1.0),
    "sheen_weight": (0.0, 1.0),
    "sheen_roughness": (0.3, 1.0),
    "sheen_tint": (0.0, 1.0),
    "sheen_tint_max": (1.0, 1.0),
    "diffuse_roughness": (0.0, 1.0),
    "thin_film_thickness": (0.0, 1000.0),
    "thin_film_ior": (1.0, 3.0),
    "channel": (0.0, 2.0),
    "specular_tint_0": (0.0, 1.0),
    "specular_tint_1": (0.0, 1.0),
    "specular_tint_2": (0.0, 1.0),
}


@pytest.mark.parametrize("case", LOBE_CASES, ids=case_id)
def test_float32_agrees_with_float64(case):
    lobe_id, options = case
    lt = lobes.LOBES[lobe_id]
    rng = np.random.default_rng(99)
    n = 4000
    params = {p.name: rng.uniform(*MODERATE[p.name], n) for p in lt.params}
    # The same float32 inputs for both, so only the arithmetic differs.
    wi = upper_hemisphere(rng, n, 0.05).astype(np.float32)
    wo = upper_hemisphere(rng, n, 0.05).astype(np.float32)
    wo[::3] = wi[::3] * np.float32([-1, -1, 1]) + rng.normal(0, 0.05, (len(wo[::3]), 3)).astype(np.float32)
    wo[::3] /= np.linalg.norm(wo[::3], axis=-1, keepdims=True)
    wo[:, 2] = np.maximum(wo[:, 2], 0.05)
    p32 = {k: v.astype(np.float32) for k, v in params.items()}
    p64 = {k: v.astype(np.float32).astype(np.float64) for k, v in params.items()}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        f32 = lobe_value(lobe_id, p32, Directions(wi, wo, np.float32), options)
        f64 = lobe_value(lobe_id, p64, Directions(wi.astype(np.float64), wo.astype(np.float64), np.float64), options)
    assert f32.dtype == np.float32
    big = f64 > 1e-6
    assert big.mean() > 0.1
    np.testing.assert_allclose(f32[big], f64[big], rtol=1e-4)
