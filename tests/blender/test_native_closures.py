"""The native lobes are what Blender's own nodes compute (issue 14, "Native lobes"): every
native node set-up the running Blender has, 10,000 direction pairs each (grazing angles,
rough and smooth extremes, the thresholds where Cycles switches form, parameters per pixel),
rendered by Cycles in one scene in which every pixel is one pair
(``brdf_addon/lab/native_closures.py``), f recovered per pixel and compared with the lobe in
numpy float64.

Asserted, per set-up: where Cycles resolves f to 1 % (its own float32 rounding, estimated by
``cycles_rounding``, under 1 % of the value), numpy is within 1 % of it; at most 15 % of the
values above 1e-4 /sr are unresolved (the sharpest lobes near their peak); and every value,
resolved or not, is within twice 1 % + that rounding estimate. For the Principled BSDF, whose
forms differ most, every other release's form is more than 5 % off on the same pixels. The harness's own tables (GGX
albedos, the sheen LTC, the Principled's dielectric estimate) were measured from Cycles by the
same harness (bench/native_tables.py); these renders are independent of that measurement. EEVEE renders the same pixels;
its difference from Cycles is printed (EEVEE approximates), not asserted.

The pixels themselves are checked first: every ray hits its own triangle where the layout put
it (a Cycles position render), and a Lambertian surface gives back 1 / pi to 1e-5.

Runtime, 2 loaded cores: about 18 s after the extension is installed on bpy 5.0.1 (13 set-ups,
130,000 pairs, render in one Cycles and one EEVEE frame; 16 s on 4.5.18, 18 s on 5.3.1 with 13,
13 s on 4.2.23 with 7).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from fitting import lobes
from fitting.lobes.native import setup_name, setups
from tests.blender import bpy_harness

N_PAIRS = 10_000
#: (set-up, engine) -> the numbers the summary prints.
MEASURED: dict[tuple[str, str], dict[str, float]] = {}


def harness():
    return bpy_harness.extension_module("brdf_addon.lab.native_closures")


@pytest.fixture(scope="module")
def measured(workbench, tmp_path_factory) -> dict:
    import bpy

    bpy_harness.reset_blender()
    h = harness()
    rng = np.random.default_rng(14)
    cases = [(v, *h.draw_cases(v, N_PAIRS, rng)) for v in h.variants(bpy.app.version)]
    return h.measure(bpy.context.scene, ["CYCLES", "EEVEE"], cases, tmp_path_factory.mktemp("native"))


def test_every_pixel_sees_its_own_pair(workbench, tmp_path) -> None:
    import bpy

    bpy_harness.reset_blender()
    h = harness()
    options = bpy_harness.extension_module("fitting.lobes.native.versions").options_for
    variant = h.Variant("blender_diffuse", options("blender_diffuse", bpy.app.version))
    wi, wo, params = h.draw_cases(variant, 2_000, np.random.default_rng(3))
    params = {**params, "base_color": np.ones((len(wi), 3), np.float32), "roughness": np.zeros(len(wi), np.float32)}
    (m,) = h.measure(bpy.context.scene, ["CYCLES"], [(variant, wi, wo, params)], tmp_path, width=50)["CYCLES"]
    # The pairs recomputed from the hit points are the pairs asked for, to the float32
    # geometry (a triangle's corners hold its normal to about 1e-4 rad).
    np.testing.assert_allclose(m.wo, wo, atol=1e-3)
    np.testing.assert_allclose(m.wi, wi, atol=1e-3)
    # Lambert: f = 1 / pi wherever the light is above the horizon (to 1e-5 from 1 degree up;
    # closer to the horizon float32's cos_i is relatively coarser), 0 below.
    np.testing.assert_allclose(m.f[m.wi[:, 2] > 0.02], 1.0 / np.pi, rtol=1e-5)
    np.testing.assert_allclose(m.f[m.wi[:, 2] > 0.0], 1.0 / np.pi, rtol=2e-3)
    assert np.all(m.f[m.wi[:, 2] < 0] == 0.0)


def _setups() -> list[str]:
    import bpy

    return [setup_name(*s) for s in setups(bpy.app.version)]


@pytest.mark.parametrize("setup", _setups())
def test_native_lobe_is_the_node(setup: str, measured) -> None:
    h = harness()
    (m,) = [m for m in measured["CYCLES"] if m.variant.name == setup]
    row = h.agreement(m, h.reference(m))
    MEASURED[(setup, "CYCLES")] = row
    (eevee,) = [e for e in measured["EEVEE"] if e.variant.name == setup]
    MEASURED[(setup, "EEVEE")] = h.deviation(eevee, m)
    assert row["max_rel"] <= 0.01, row
    assert row["unresolved_share"] <= 0.15, row
    assert row["max_ratio"] <= 2.0, row


def _principled_setups() -> list[str]:
    import bpy

    return [setup_name(*s) for s in setups(bpy.app.version) if s[0] == "blender_principled"]


@pytest.mark.parametrize("setup", _principled_setups())
def test_principled_keeps_the_specular_estimate_of_a_coat_blacked_channel(setup: str, workbench, tmp_path) -> None:
    """A Coat Weight of 1 with Coat Tint (0, 1, 1) blacks out red, the only channel with
    Specular Tint, at an IOR of 4.5 to 8, whose dielectric Fresnel dips below its F0 at views
    up to 65 to 83 degrees: there 4.5 and 5.0 still see red's F0 at the view, keep the specular
    layer's estimate and darken green and blue below it (5.3 always keeps it). 2,000 of the
    harness's pairs, the other sockets drawn as it draws them but Metallic 0, Specular IOR
    Level 0.5 and no thin film (under a film the estimate is each channel's own Fresnel, not
    this one; 4.2 and 4.5 have films too); asserted as the random set-ups are, and the case is met: with the estimate
    dropped the lobe would be more than 1 % off in green or blue on over 50 pixels (85 with
    ``multi_ggx`` in 5.0.1)."""
    import bpy

    bpy_harness.reset_blender()
    h = harness()
    principled = bpy_harness.extension_module("fitting.lobes.native.principled")
    option = bpy_harness.extension_module("fitting.lobes.native.versions").OPTION
    (variant,) = [v for v in h.variants(bpy.app.version) if v.name == setup]
    rng = np.random.default_rng(21)
    n = 2_000
    wi, wo, params = h.draw_cases(variant, n, rng)
    params["metallic"] = np.zeros(n, np.float32)
    params["ior_level"] = np.full(n, 0.5, np.float32)
    params["thin_film_thickness"] = np.zeros(n, np.float32)
    params["ior"] = rng.uniform(4.5, 8.0, n).astype(np.float32)
    params["specular_tint"] = np.zeros((n, 3), np.float32)
    params["specular_tint"][:, 0] = rng.uniform(0.3, 1.0, n)
    params["coat_weight"] = np.ones(n, np.float32)
    params["coat_tint"] = np.tile(np.float32([0.0, 1.0, 1.0]), (n, 1))
    params.update({name: np.asarray(v, np.float32) for name, v in principled.channel_maxima(
        params["specular_tint"], params["sheen_tint"], params["coat_weight"], params["coat_tint"],
        variant.options[option]).items()})
    (m,) = h.measure(bpy.context.scene, ["CYCLES"], [(variant, wi, wo, params)], tmp_path)["CYCLES"]
    row = h.agreement(m, h.reference(m))
    assert row["max_rel"] <= 0.01, row
    assert row["unresolved_share"] <= 0.15, row
    assert row["max_ratio"] <= 2.0, row
    if variant.options[option] != "5_3":
        dropped = h.Measured(m.variant, m.wi, m.wo, {**m.params, "specular_tint_max_all": m.params["specular_tint_max"]},
                             m.f)
        off = np.abs(h.reference(dropped) - m.f)[:, 1:] > 0.01 * np.maximum(m.f[:, 1:], h.TINY_F)
        assert np.any(off, axis=-1).sum() > 50, off.sum()


@pytest.mark.parametrize("setup", [s for s in _setups() if s.startswith("blender_principled")])
def test_the_principled_of_another_release_is_not_the_node(setup, measured) -> None:
    """The Principled's forms differ where the harness looks: on this release's pixels every
    other form is far outside the 1 % its own keeps, so the test above tells the releases'
    closures apart (4.2's coat and diffuse from 4.5's, 4.5's layering from 5.3's)."""
    h = harness()
    (m,) = [m for m in measured["CYCLES"] if m.variant.name == setup]
    own = m.variant.options["blender"]
    for form in lobes.get("blender_principled").options["blender"]:
        if form != own:
            other = replace(m, variant=h.Variant(m.variant.lobe, {**m.variant.options, "blender": form}))
            assert h.agreement(other, h.reference(other))["max_rel"] > 0.05, form
