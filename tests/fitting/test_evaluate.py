"""Directions that keep what lobes compute from them alone (fitting.evaluate.keep_invariants):
every lobe, with and without derivatives, gives the same values to the bit as a fresh
evaluation, on the whole set and on its parts, and the stored values are what it reads."""

from __future__ import annotations

import zlib

import numpy as np
import pytest

from fitting import evaluate, lobes
from fitting.evaluate import Directions, keep_invariants, lobe_value, lobe_value_and_grad
from tests.fitting.test_lobes import draw_params
from tests.helpers import LOBE_CASES, case_id, upper_hemisphere

N = 2000


def points(case) -> tuple[np.ndarray, np.ndarray, dict[str, float]]:
    """Directions over the whole sphere's upper half and a quarter below the horizon (where the
    hemisphere tests decide), and one parameter set inside the ranges."""
    lobe_id, _ = case
    rng = np.random.default_rng(zlib.crc32(case_id(case).encode()))
    wi, wo = upper_hemisphere(rng, N), upper_hemisphere(rng, N)
    wo[::4, 2] *= -1.0
    params = {name: float(v[0]) for name, v in draw_params(lobes.LOBES[lobe_id], rng, 1).items()}
    return wi, wo, params


@pytest.mark.parametrize("case", LOBE_CASES, ids=case_id)
def test_kept_invariants_give_the_same_values_to_the_bit(case):
    lobe_id, options = case
    wi, wo, params = points(case)
    fresh, kept = Directions(wi, wo, np.float64), Directions(wi, wo, np.float64)
    keep_invariants(kept, lobe_id, options)
    for dirs in (kept, kept.part(slice(3, 1500))):
        index = slice(None) if dirs is kept else slice(3, 1500)
        np.testing.assert_array_equal(lobe_value(lobe_id, params, dirs, options),
                                      lobe_value(lobe_id, params, fresh, options)[index])
        value, grads = lobe_value_and_grad(lobe_id, params, dirs, options)
        value0, grads0 = lobe_value_and_grad(lobe_id, params, fresh, options)
        np.testing.assert_array_equal(value, value0[index])
        assert grads.keys() == grads0.keys()
        for name in grads:
            np.testing.assert_array_equal(grads[name], grads0[name][index])


def stored(dirs: Directions) -> list[str]:
    return [name for name in dirs.env if not name.startswith(("wi_", "wo_"))]


def test_the_stored_values_are_read():
    """Cook-Torrance's values with one stored array changed are not its values: the split
    program reads what was stored, and computes less than the whole."""
    key = evaluate.options_key(lobes.get("cook_torrance"), None)
    split = evaluate.split_program("cook_torrance", key, False)
    assert split.back.n_ops < split.full.n_ops - 30
    wi, wo, params = points(("cook_torrance", {}))
    dirs = Directions(wi, wo, np.float64)
    before = lobe_value("cook_torrance", params, dirs)
    keep_invariants(dirs, "cook_torrance", derivatives=(False,))
    assert sorted(stored(dirs)) == sorted(split.names)
    floats = [name for name in split.names if dirs.env[name].dtype == np.float64]
    assert floats
    with pytest.raises(ValueError):  # stored read-only: no evaluation can change them
        dirs.env[floats[0]][0] = 1.0
    tampered = Directions._made({**dirs.env, floats[0]: dirs.env[floats[0]] * 1.5}, dirs.dtype)
    assert not np.allclose(lobe_value("cook_torrance", params, tampered), before)
    # Without all of them the whole program runs.
    partial = Directions._made({k: v for k, v in dirs.env.items() if k != floats[0]}, dirs.dtype)
    np.testing.assert_array_equal(lobe_value("cook_torrance", params, partial), before)


def test_lobes_that_share_nodes_share_stored_values_and_keeping_twice_adds_nothing():
    wi, wo, _ = points(("lafortune", {}))
    dirs = Directions(wi, wo, np.float64)
    keep_invariants(dirs, "cook_torrance")
    names = stored(dirs)
    kept = {name: dirs.env[name] for name in names}
    keep_invariants(dirs, "cook_torrance")
    assert stored(dirs) == names and all(dirs.env[n] is kept[n] for n in names)
    keep_invariants(dirs, "ward")
    ward = evaluate.split_program("ward", evaluate.options_key(lobes.get("ward"), None), True).names
    ct = evaluate.split_program("cook_torrance", evaluate.options_key(lobes.get("cook_torrance"), None), True).names
    # Both read n.h or the cosines; those are one node, stored once.
    assert ward & ct
    assert len(stored(dirs)) == len(set(names) | ward | evaluate.split_program(
        "ward", evaluate.options_key(lobes.get("ward"), None), False).names)


def test_a_lobe_without_parameters_stores_its_value():
    wi, wo, _ = points(("lambert", {}))
    dirs = Directions(wi, wo, np.float64)
    before = lobe_value("lambert", {}, dirs)
    keep_invariants(dirs, "lambert")
    (name,) = stored(dirs)  # the value itself (its hemisphere test): nothing is left to compute
    split = evaluate.split_program("lambert", (), False)
    assert split.back.n_ops == 0 and split.names == {name}
    np.testing.assert_array_equal(lobe_value("lambert", {}, dirs), before)
