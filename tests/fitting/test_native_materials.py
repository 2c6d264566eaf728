"""Native materials (fitting.fit.native, fitting.fit.make_native): stacks of Blender's closures
as nodes, native models fitted with ties across channels, the exact mapping of native lobes
with its differences measured against formulas written here, refits onto native models, and
what a native material does not express.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fitting import stackfile
from fitting.evaluate import Directions, lobe_value
from fitting.fit import FitError, metrics
from fitting.fit.make_native import MASKING, SCHLICK, default_models, make_native, map_native, unexpressed
from fitting.fit.native import (
    NativeError,
    fit_native,
    is_native,
    is_native_model,
    native_model,
    node_settings,
    parse_version,
)
from fitting.lobes import native
from fitting.sources.stack_source import StackSource
from fitting.stack import Lobe, Stack
from tests.helpers import LOBE_CASES, upper_hemisphere

L = Lobe.make
GRID = (24, 24, 48)
GRID_4D = (12, 12, 24, 24)
V50 = (5, 0)


def _pairs(n: int = 4000, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return upper_hemisphere(rng, n, 0.02), upper_hemisphere(rng, n, 0.02)


# -- colour linearity and nodes ---------------------------------------------------------------


@pytest.mark.parametrize(("lobe_id", "options"), [c for c in LOBE_CASES if c[0] in native.NODES],
                         ids=lambda c: c if isinstance(c, str) else "-".join(c.values()))
def test_colour_linearity_is_what_the_lobe_computes(lobe_id, options):
    """f(base_color = c) = c f(base_color = 1) exactly where colour_linear_holds says so (under
    its holds), and not at the defaults where it says never."""
    holds = native.colour_linear_holds(lobe_id, options)
    lt = native.NODES[lobe_id]
    if "base_color" not in lt.sockets:
        assert holds is None
        return
    wi, wo = _pairs(2000)
    dirs = Directions(wi, wo, np.float64)
    params = {**L(lobe_id).params, "roughness": 0.6, **(holds or {})}
    white = lobe_value(lobe_id, {**params, "base_color": 1.0}, dirs, options)
    tinted = lobe_value(lobe_id, {**params, "base_color": 0.3}, dirs, options)
    if holds is not None:
        np.testing.assert_allclose(tinted, 0.3 * white, rtol=1e-12, atol=1e-300)
    else:
        assert np.max(np.abs(tinted - 0.3 * white) / np.maximum(white, 1e-12)) > 1e-3


def test_a_linear_native_stack_is_nodes_with_its_scales_as_colours():
    stack = Stack.linear([L("blender_diffuse", (0.2, 0.3, 0.4), {"blender": "4_5"}, base_color=1.0, roughness=0.0),
                          L("blender_glossy", (0.5, 0.6, 0.7), {"distribution": "ggx", "blender": "4_5"},
                            base_color=1.0, roughness=0.3)])
    diffuse, glossy = node_settings(stack, V50)
    assert diffuse.node == "ShaderNodeBsdfDiffuse" and diffuse.inputs == {"Color": (0.2, 0.3, 0.4), "Roughness": 0.0}
    assert glossy.node == "ShaderNodeBsdfAnisotropic" and glossy.properties == {"distribution": "GGX"}
    assert glossy.inputs["Color"] == (0.5, 0.6, 0.7) and glossy.inputs["Roughness"] == 0.3


def test_a_fixed_native_stack_is_one_node_with_rgb_sockets():
    per_channel = [[L("blender_metallic_f82", 1.0, {"blender": "4_5"}, base_color=b, edge_tint=t, roughness=0.2)]
                   for b, t in ((0.9, 0.5), (0.6, 0.7), (0.3, 0.9))]
    (node,) = node_settings(Stack.fixed(per_channel), V50)
    assert node.properties == {"fresnel_type": "F82", "distribution": "GGX"}
    assert node.inputs["Base Color"] == (0.9, 0.6, 0.3) and node.inputs["Edge Tint"] == (0.5, 0.7, 0.9)
    assert node.inputs["Roughness"] == 0.2


@pytest.mark.parametrize(("stack", "message"), [
    (Stack.linear([L("lambert", (0.5, 0.5, 0.5))]), "not a Blender closure"),
    (Stack.fixed([[L("blender_metallic_f82", 0.8, {"blender": "4_5"})] for _ in range(3)]), "no scale"),
    (Stack.fixed([[L("blender_metallic_f82", 1.0, {"blender": "4_5"}, roughness=r)] for r in (0.2, 0.2, 0.3)]),
     "roughness differs between channels"),
    (Stack.linear([L("blender_glossy", (0.5, 0.5, 0.5), {"distribution": "multi_ggx", "blender": "4_5"})]),
     "no scale"),
    (Stack.linear([L("blender_diffuse", (0.5, 0.5, 0.5), {"blender": "4_2"})]), "form '4_2'"),
    (Stack.linear([L("blender_diffuse", (0.5, 0.5))]), "1 or 3 channels"),
])
def test_stacks_no_node_tree_computes_are_refused(stack, message):
    with pytest.raises(NativeError, match=message):
        node_settings(stack, V50)
    assert not is_native(stack, V50)


# -- native models ------------------------------------------------------------------------------


def test_native_model_strings():
    assert is_native_model("principled") and is_native_model("diffuse+2*glossy:ggx")
    assert is_native_model("blender_glossy:beckmann") and not is_native_model("lambert+cook_torrance")
    nm = native_model("diffuse+glossy:beckmann", 3, V50, isotropic=True)
    assert nm.template.representation == "linear"
    assert [lobe.options for lobe in nm.template.lobes] == [{"blender": "4_5"},
                                                            {"distribution": "beckmann", "blender": "4_5"}]
    held = nm.constraints.held
    assert {("lobes[0]", "base_color"), ("lobes[0]", "roughness"), ("lobes[1]", "base_color"),
            ("lobes[1]", "anisotropy"), ("lobes[1]", "rotation")} == held
    nm = native_model("principled+coat", 3, (4, 5), isotropic=False)
    assert nm.template.representation == "fixed"
    free = {name for group in nm.constraints.ties for _, name in group}
    assert {"metallic", "roughness", "ior_level", "coat_weight", "coat_roughness", "anisotropic"} <= free
    assert ("lobes[0][0]", "sheen_weight") in nm.constraints.held
    assert parse_version("5.0.1") == (5, 0)


def test_the_4_2_principled_has_no_diffuse_roughness():
    """4.2's Principled BSDF has no Diffuse Roughness socket (new in 4.3): its model holds the
    parameter at 0 (Lambert, what the 4.2 form computes) and its node has no such input."""
    nm = native_model("principled+coat", 3, (4, 2), isotropic=True)
    lobe = nm.template.lobes[0][0]
    assert lobe.options["blender"] == "4_2" and lobe.params["diffuse_roughness"] == 0.0
    assert ("lobes[0][0]", "diffuse_roughness") in nm.constraints.held
    (node,) = node_settings(nm.template, (4, 2))
    assert "Diffuse Roughness" not in node.inputs and "Coat Weight" in node.inputs
    assert "Diffuse Roughness" in node_settings(native_model("principled", 3, (4, 5), True).template)[0].inputs


@pytest.mark.parametrize(("model", "version", "message"), [
    ("metallic", (4, 2), "has no Blender Metallic BSDF"),
    ("diffuse+metallic", V50, "not linear in its colour"),
    ("wood", V50, "not a Blender node"),
    ("glossy:blender=4_2", V50, "leave out blender=4_2"),
])
def test_native_models_no_release_has_are_refused(model, version, message):
    with pytest.raises(FitError, match=message):
        native_model(model, 3, version, isotropic=True)


def _principled(version=V50, **values) -> Stack:
    nm = native_model("principled", 3, version, isotropic=True)
    colour = values.pop("base_color", (0.8, 0.5, 0.2))
    return Stack.fixed([[nm.template.lobes[c][0].with_params(base_color=colour[c], **values)] for c in range(3)])


@pytest.mark.parametrize(("model", "truth"), [
    ("principled", _principled(metallic=0.0, roughness=0.15, ior_level=0.7, diffuse_roughness=0.5)),
    ("principled", _principled(metallic=1.0, roughness=0.35, base_color=(0.95, 0.7, 0.4))),
    ("metallic", Stack.fixed([[L("blender_metallic_f82", 1.0, {"blender": "4_5"}, base_color=b, edge_tint=t,
                                 roughness=0.3)] for b, t in ((0.9, 0.5), (0.6, 0.7), (0.3, 0.9))])),
    ("diffuse+glossy:ggx", Stack.linear([L("blender_diffuse", (0.3, 0.2, 0.1), {"blender": "4_5"}, base_color=1.0),
                                         L("blender_glossy", (0.4, 0.5, 0.6), {"distribution": "ggx", "blender": "4_5"},
                                           base_color=1.0, roughness=0.12)])),
])
def test_a_native_fit_recovers_a_native_material(model, truth):
    """From the model's defaults, screened starts: every value back to the fit's precision, the
    colours per channel and one roughness for all three."""
    source = StackSource(truth, sampling=GRID)
    result = fit_native(source, model, V50, samples=8000)
    data = source.samples()
    assert result.errors["ngan"] < 1e-9 * metrics.all_errors(data, np.zeros_like(data.values))["ngan"]
    assert is_native(result.stack, V50)
    assert result.settings["model"] == model and result.settings["native"] == "5.0"
    got = dict(zip([n.lobe for n in node_settings(result.stack)], node_settings(result.stack)))
    for node in node_settings(truth):
        for socket, value in node.inputs.items():
            if socket in ("Specular IOR Level", "Diffuse Roughness") and node.inputs.get("Metallic") == 1.0:
                continue  # a full metal has no dielectric or diffuse layer to tell them
            np.testing.assert_allclose(got[node.lobe].inputs[socket], value, rtol=1e-5, atol=1e-7, err_msg=socket)


@pytest.mark.parametrize("model", ["principled", "diffuse+glossy:ggx"])
def test_a_native_fit_of_noisy_data_reaches_the_noise_floor(model):
    """y = f (1 + sigma eps) of a native material: the fit's error is the truth's own on the
    data (the floor), not above it, with one roughness for all three channels."""
    from tests.fitting.test_fit import NoisySource

    truth = _principled(metallic=0.0, roughness=0.25, ior_level=0.6, diffuse_roughness=0.3) \
        if model == "principled" else Stack.linear([
            L("blender_diffuse", (0.3, 0.2, 0.1), {"blender": "4_5"}, base_color=1.0),
            L("blender_glossy", (0.4, 0.5, 0.6), {"distribution": "ggx", "blender": "4_5"}, base_color=1.0,
              roughness=0.2)])
    source = NoisySource(StackSource(truth, sampling=GRID), 0.01)
    data = source.samples()
    floor = metrics.error("ngan", data, truth.eval(data.wi, data.wo))
    result = fit_native(source, model, V50)
    assert floor * 0.99 < result.errors["ngan"] <= floor * (1 + 1e-6)
    roughness = {lobe.params["roughness"] for _, lobe in result.stack.all_lobes() if "metallic" in lobe.params
                 or lobe.type == "blender_glossy"}
    assert len(roughness) == 1 and roughness.pop() == pytest.approx(0.25 if model == "principled" else 0.2, rel=0.02)


def test_an_anisotropic_native_fit_finds_the_direction():
    """The Glossy BSDF rougher along x (negative anisotropy) and the Principled rougher along y
    (its tangent a quarter turned): both starts are fitted and the right one wins."""
    glossy = Stack.linear([L("blender_glossy", (0.6, 0.5, 0.4), {"distribution": "ggx", "blender": "4_5"},
                             base_color=1.0, roughness=0.3, anisotropy=-0.5)])
    result = fit_native(StackSource(glossy, sampling=GRID_4D), "glossy:ggx", V50, samples=8000)
    assert result.stack.lobes[0].params["anisotropy"] == pytest.approx(-0.5, rel=1e-5)
    metal = _principled(metallic=1.0, roughness=0.3, anisotropic=0.6, anisotropic_rotation=0.25)
    result = fit_native(StackSource(metal, sampling=GRID_4D), "principled", V50, samples=8000)
    lobe = result.stack.lobes[0][0]
    assert (lobe.params["anisotropic"], lobe.params["anisotropic_rotation"]) == (pytest.approx(0.6, rel=1e-4), 0.25)


# -- the mapping -------------------------------------------------------------------------------


def _lambda_ggx(v: np.ndarray, ax: float, ay: float) -> np.ndarray:
    """Heitz 2014, eq. 86: Lambda = (-1 + sqrt(1 + (ax^2 vx^2 + ay^2 vy^2) / vz^2)) / 2."""
    return 0.5 * (np.sqrt(1.0 + (ax**2 * v[:, 0] ** 2 + ay**2 * v[:, 1] ** 2) / v[:, 2] ** 2) - 1.0)


def _lambda_beckmann(v: np.ndarray, ax: float, ay: float) -> np.ndarray:
    """Walter et al. 2007, eq. 27, with a = vz / sqrt(ax^2 vx^2 + ay^2 vy^2)."""
    from scipy.special import erf

    a = v[:, 2] / np.sqrt(ax**2 * v[:, 0] ** 2 + ay**2 * v[:, 1] ** 2)
    return 0.5 * (erf(a) - 1.0) + np.exp(-a * a) / (2.0 * a * math.sqrt(math.pi))


def _height_correlated_over_separable(wi, wo, ax, ay, lam) -> np.ndarray:
    li, lo = lam(wi, ax, ay), lam(wo, ax, ay)
    return (1.0 + li) * (1.0 + lo) / (1.0 + li + lo)


def test_lambert_maps_to_the_diffuse_bsdf_exactly():
    stack = Stack.linear([L("lambert", (0.2, 0.4, 0.6))])
    mapped, notes = map_native(stack, V50)
    wi, wo = _pairs()
    np.testing.assert_array_equal(mapped.eval(wi, wo), stack.eval(wi, wo))
    assert notes == [] and node_settings(mapped)[0].inputs == {"Color": (0.2, 0.4, 0.6), "Roughness": 0.0}


@pytest.mark.parametrize(("ax", "ay"), [(0.2, 0.2), (0.1, 0.3), (0.4, 0.15)])
def test_ggx_cook_torrance_with_f0_1_maps_to_the_glossy_bsdf_but_for_its_masking(ax, ay):
    """Glossy = Cook-Torrance x (1 + L_i)(1 + L_o) / (1 + L_i + L_o): the same D, Cycles'
    height-correlated Smith in place of the separable one, nothing else."""
    stack = Stack.linear([L("cook_torrance", (0.5, 0.6, 0.7), alpha_x=ax, alpha_y=ay, f0=1.0)])
    mapped, notes = map_native(stack, V50)
    assert notes == [MASKING]
    wi, wo = _pairs()
    ratio = _height_correlated_over_separable(wi, wo, ax, ay, _lambda_ggx)
    np.testing.assert_allclose(mapped.eval(wi, wo), stack.eval(wi, wo) * ratio[:, None], rtol=1e-10)
    # What that costs: up to 4 % at 60 degrees both ways, more towards grazing.
    assert 1.0 <= ratio.min() and ratio.max() > 1.05


def test_beckmann_cook_torrance_maps_with_cycles_rational_lambda():
    stack = Stack.linear([L("cook_torrance", (0.5, 0.5, 0.5), {"distribution": "beckmann"}, alpha_x=0.3,
                            alpha_y=0.3, f0=1.0)])
    mapped, notes = map_native(stack, V50)
    assert len(notes) == 2
    wi, wo = _pairs()
    ratio = _height_correlated_over_separable(wi, wo, 0.3, 0.3, _lambda_beckmann)
    # Walter's rational Lambda moves f by up to 0.6 % (measured) from the exact one's.
    np.testing.assert_allclose(mapped.eval(wi, wo), stack.eval(wi, wo) * ratio[:, None], rtol=1e-2)


def test_schlick_cook_torrance_of_unit_scale_maps_to_the_metallic_bsdf():
    stack = Stack.linear([L("lambert", (0.1, 0.2, 0.3)),
                          L("cook_torrance", (1.0, 1.0, 1.0), alpha_x=0.3, alpha_y=0.15, f0=0.6)])
    mapped, notes = map_native(stack, V50)
    assert notes == [SCHLICK, MASKING]
    assert mapped.representation == "fixed"
    diffuse, metal = node_settings(mapped, V50)
    assert diffuse.inputs["Color"] == (0.1, 0.2, 0.3)
    assert metal.inputs["Base Color"] == (0.6, 0.6, 0.6) and metal.inputs["Edge Tint"] == (1.0, 1.0, 1.0)
    wi, wo = _pairs()
    ratio = _height_correlated_over_separable(wi, wo, 0.3, 0.15, _lambda_ggx)
    lambert = 0.1 / math.pi
    np.testing.assert_allclose(mapped.eval(wi, wo)[:, 0] - lambert, (stack.eval(wi, wo)[:, 0] - lambert) * ratio,
                               rtol=1e-10, atol=1e-14)


def test_lobes_without_counterpart_do_not_map():
    assert map_native(stackfile.load(stackfile.preset_path("lambert_lafortune")), V50) is None
    tinted_metal = Stack.linear([L("cook_torrance", (0.9, 0.8, 0.7), alpha_x=0.2, alpha_y=0.2, f0=0.6)])
    assert map_native(tinted_metal, V50) is None


# -- make_native -------------------------------------------------------------------------------


def test_a_native_stack_stays_and_a_lambertian_one_maps_exactly():
    truth = _principled(metallic=0.2, roughness=0.4)
    conversion = make_native(truth, V50)
    assert conversion.method == "native" and conversion.errors["ngan"] == 0.0
    conversion = make_native(Stack.linear([L("lambert", (0.2, 0.4, 0.6))]), V50)
    assert conversion.method == "mapped" and conversion.errors["ngan"] == 0.0
    assert [c["model"] for c in conversion.candidates] == ["mapped"]
    assert conversion.native.source["kind"] == "stack" and conversion.native.fits[0]["settings"]["method"] == "mapped"


def test_an_inexact_mapping_is_refitted_and_the_better_kept():
    stack = Stack.linear([L("lambert", (0.2, 0.3, 0.4)),
                          L("cook_torrance", (0.5, 0.5, 0.5), alpha_x=0.2, alpha_y=0.2, f0=1.0)])
    conversion = make_native(stack, V50, samples=8000)
    mapped, refitted = conversion.candidates
    assert (mapped["model"], refitted["model"]) == ("mapped", "mapped, refitted")
    assert refitted["errors"]["ngan"] < mapped["errors"]["ngan"]
    assert conversion.model == "mapped, refitted" and conversion.method == "refitted"
    assert conversion.notes == [MASKING]


def test_a_stack_without_native_lobes_is_refitted_onto_native_models():
    stack = stackfile.load(stackfile.preset_path("lambert_lafortune"))
    conversion = make_native(stack, V50, samples=8000)
    assert [c["model"] for c in conversion.candidates] == default_models(V50)
    errors = {c["model"]: c["errors"]["ngan"] for c in conversion.candidates}
    assert conversion.errors["ngan"] <= 1.02 * min(errors.values())
    assert conversion.method == "refitted" and is_native(conversion.native, V50)
    report = conversion.report()
    assert report["blender"] == "5.0" and report["nodes"][0]["node"].startswith("ShaderNodeBsdf")
    lobes = {lobe["type"]: lobe for lobe in report["unexpressed"]["lobes"]}
    assert lobes["lafortune"]["counterpart"] is None and lobes["lambert"]["counterpart"] == "blender_diffuse"
    assert lobes["lambert"]["share"] + lobes["lafortune"]["share"] == pytest.approx(1.0)


def test_the_release_chooses_the_models():
    assert default_models((4, 2))[0] == "principled" and default_models(V50)[0] == "principled"
    assert native_model(default_models((4, 2))[0], 3, (4, 2), True).template.lobes[0][0].options["blender"] == "4_2"
    conversion = make_native(Stack.linear([L("lambert", (0.5, 0.5, 0.5))]), (4, 2))
    assert conversion.native.lobes[0].options == {"blender": "4_2"}


def test_retro_reflection_shows_in_the_back_scatter_region():
    """A Lafortune lobe towards the light (cx = cy = cz = 1): no native closure reflects back,
    so the refit's error sits where light and view meet, far beyond that region's weight."""
    stack = Stack.linear([L("lambert", (0.2, 0.2, 0.2)), L("lafortune", (0.8, 0.8, 0.8), cx=1.0, cy=1.0, cz=1.0, n=20.0)])
    conversion = make_native(stack, V50, models=["diffuse+glossy:ggx"], samples=8000)
    regions = {r["region"]: r for r in conversion.unexpressed["regions"]}
    back = regions["back-scatter"]
    assert back["error_share"] > 3.0 * back["weight_share"] and back["error_share"] > 0.4
    assert sum(r["error_share"] for r in regions.values()) == pytest.approx(1.0)
    assert sum(r["weight_share"] for r in regions.values()) == pytest.approx(1.0)


def test_regions_of_a_perfect_model_share_nothing_and_data_have_no_lobes():
    truth = _principled(roughness=0.4)
    samples = StackSource(truth, sampling=GRID).samples()
    out = unexpressed(samples, truth)
    assert "lobes" not in out and all(r["error_share"] == 0.0 for r in out["regions"])
