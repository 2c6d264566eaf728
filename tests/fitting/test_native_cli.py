"""``python -m fitting native`` and ``fit --model principled`` end to end (in process), and the
lit spheres that show a native material beside what it approximates."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from fitting import stackfile
from fitting.cli import main
from fitting.display import spheres
from fitting.display.figures import read_png
from fitting.fit import metrics
from fitting.fit.native import is_native
from fitting.stack import Lobe, Stack

L = Lobe.make


def test_native_command_writes_the_native_stack_its_report_and_spheres(tmp_path, capsys):
    out, report, png = tmp_path / "native.json", tmp_path / "report.json", tmp_path / "spheres.png"
    assert main.main(["native", "preset:lambert_lafortune", "-o", str(out), "--report", str(report),
                      "--spheres", str(png), "--model", "diffuse+glossy:ggx", "--samples", "5000"]) == 0
    text = capsys.readouterr().out
    assert "refitted onto diffuse+glossy:ggx" in text
    assert "not native: lobes[1] lafortune" in text and "error by region: specular" in text
    assert "nodes: Diffuse BSDF (Color " in text and "Glossy BSDF GGX" in text
    native = stackfile.load(out)
    assert is_native(native, (5, 0)) and native.source["kind"] == "stack"
    doc = json.loads(report.read_text())
    assert doc["stack"] == "preset:lambert_lafortune" and doc["method"] == "refitted" and doc["blender"] == "5.0"
    assert set(doc["errors"]) == set(metrics.METRICS)
    assert [n["node"] for n in doc["nodes"]] == ["ShaderNodeBsdfDiffuse", "ShaderNodeBsdfAnisotropic"]
    assert read_png(png).shape == (128, 3 * 128, 4)


def test_native_command_maps_a_lambertian_stack_for_an_older_release(tmp_path, capsys):
    stack = tmp_path / "lambert.json"
    stackfile.save(Stack.linear([L("lambert", (0.2, 0.4, 0.6))]), stack)
    out = tmp_path / "native.json"
    assert main.main(["native", str(stack), "-o", str(out), "--blender", "4.2"]) == 0
    assert "Blender 4.2 from" in capsys.readouterr().out
    (lobe,) = stackfile.load(out).lobes
    assert (lobe.type, lobe.options, lobe.scale) == ("blender_diffuse", {"blender": "4_2"}, (0.2, 0.4, 0.6))


@pytest.mark.parametrize(("args", "message"), [
    (["native", "preset:lambert_lafortune", "--model", "metallic", "--blender", "4.2"], "no Blender Metallic"),
    (["native", "preset:lambert_lafortune", "--blender", "five"], "write MAJOR.MINOR"),
    (["fit", "preset:lambert_lafortune", "--model", "metallic+diffuse"], "not linear in its colour"),
])
def test_bad_native_input_is_one_line_and_exit_code_2(tmp_path, capsys, args, message):
    try:
        code = main.main([*args, "-o", str(tmp_path / "out.json")])
    except SystemExit as e:  # argparse's own errors
        code = e.code
    assert code == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_native_command_takes_stacks_only(tmp_path, capsys):
    data = stackfile.PRESETS_DIR / "scatmech_anodised_titanium.npz"
    assert main.main(["native", str(data), "-o", str(tmp_path / "n.json")]) == 2
    assert "native takes a stack" in capsys.readouterr().err


def test_fit_to_a_native_model_reports_the_best_lobe_stack_beside_it(tmp_path, capsys):
    truth = tmp_path / "truth.json"
    stackfile.save(Stack.linear([L("lambert", (0.1, 0.2, 0.3)),
                                 L("cook_torrance", (0.5, 0.5, 0.5), alpha_x=0.2, alpha_y=0.2, f0=1.0)]), truth)
    out, report = tmp_path / "fit.json", tmp_path / "report.json"
    assert main.main(["fit", str(truth), "--model", "diffuse+glossy:ggx", "--samples", "4000", "-o", str(out),
                      "--report", str(report), "--compare", "lambert+cook_torrance", "--compare",
                      "lambert+blinn_phong"]) == 0
    text = capsys.readouterr().out
    doc = json.loads(report.read_text())
    assert [c["model"] for c in doc["compare"]] == ["lambert+cook_torrance", "lambert+blinn_phong"]
    best = doc["best_stack"]
    assert best["model"] == "lambert+cook_torrance" and best["errors"]["ngan"] < 1e-8
    # The native fit cannot be exact: Cycles' masking is not the separable Smith of the data.
    assert doc["errors"]["ngan"] > 100 * best["errors"]["ngan"]
    assert f"native {doc['errors']['ngan']:.6g}, best lobe stack (lambert+cook_torrance)" in text
    assert doc["model"] == "diffuse+glossy:ggx" and doc["nodes"][1]["properties"] == {"distribution": "GGX"}
    assert {r["region"] for r in doc["unexpressed"]["regions"]} == {"specular", "back-scatter", "grazing",
                                                                    "elsewhere"}
    fitted = stackfile.load(out)
    assert is_native(fitted, (5, 0)) and fitted.fits[0]["settings"]["native"] == "5.0"


# -- spheres -------------------------------------------------------------------------------------


def test_a_white_lambertian_sphere_is_one_over_pi_facing_the_light():
    """Radiance f cos / r^2 x |light|^2 from first principles: where the normal points at the
    light, cos = 1 and r = |light| - 1."""
    size = 256
    white = Stack.linear([L("lambert", (1.0, 1.0, 1.0))])
    inside, radiance = spheres.sphere_radiance(white, size)
    centres = (np.arange(size) + 0.5) / size * 2.0 - 1.0
    v, u = np.meshgrid(-centres, centres, indexing="ij")
    x, z = u[inside], v[inside]
    normal = np.stack([x, -np.sqrt(1.0 - x * x - z * z), z], axis=-1)
    to_light = spheres.LIGHT - normal
    r2 = np.sum(to_light**2, axis=-1)
    cos = np.maximum(np.sum(normal * to_light, axis=-1) / np.sqrt(r2), 0.0)
    expected = cos / math.pi * np.dot(spheres.LIGHT, spheres.LIGHT) / r2
    np.testing.assert_allclose(radiance[:, 0], expected, rtol=1e-12, atol=1e-15)
    facing = np.argmax(np.sum(normal * spheres.LIGHT, axis=-1))
    distance = np.linalg.norm(spheres.LIGHT)
    assert radiance[facing, 0] == pytest.approx(distance**2 / (math.pi * (distance - 1.0) ** 2), rel=1e-3)


def test_the_difference_of_a_brdf_with_itself_is_neutral_and_a_brighter_one_orange():
    stack = Stack.linear([L("lambert", (0.3, 0.3, 0.3)),
                          L("cook_torrance", (0.5, 0.5, 0.5), alpha_x=0.2, alpha_y=0.2, f0=1.0)])
    reference, native, difference = spheres.sphere_views(stack, stack, 64)
    np.testing.assert_array_equal(reference.pixels, native.pixels)
    inside = difference.frame.inside
    neutral = spheres.diverging(np.zeros(1))[0]
    np.testing.assert_allclose(difference.pixels[inside, :3], np.broadcast_to(neutral, (int(inside.sum()), 3)),
                               atol=1e-7)
    brighter = stack.scaled([1.1, 1.1, 1.1])
    _, _, difference = spheres.sphere_views(stack, brighter, 64)
    assert difference.frame.scale in (0.1, 0.2)  # 10 % of the values, at most 10 % of the peak
    lit = difference.pixels[inside]
    assert np.all(lit[:, 0] >= lit[:, 2])  # red over blue: brighter everywhere
