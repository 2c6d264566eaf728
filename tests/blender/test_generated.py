"""The generated OSL and GLSL, and "skip what a scene doesn't need" counted in lines and nodes.

- ``osl/brdf_lobes.h`` and ``glsl/brdf_lobes.glsl`` are what the code generates now.
- The OSL library compiles with the compiler Blender ships (``_cycles.osl_compile``), both
  included and pasted as the text of a shader; the GLSL library compiles and runs in a
  moderngl compute shader. Each test shader calls every function of the library, so none is
  skipped as unused.
- Constants fold, a zero scale or an unused channel emits nothing, and a stack emits only its
  own lobes, each shared subexpression once: counted in the lines of the generated per-stack
  functions and in the nodes of the lowered node graphs and of the Blender node groups.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fitting import expr, lobes
from fitting.backends import generated, glsl, nodes, osl
from fitting.backends.variants import lobe_variants, variant_name
from fitting.stack import Lobe, Stack
from fitting.stack_graph import stack_graph


def test_checked_in_files_are_current(repo_root: Path) -> None:
    assert generated.stale(repo_root) == [], "regenerate: fitting.backends.generated.write(repo root)"


# ---------------------------------------------------------------------------------------------
# The libraries compile and every function in them runs


def _every_call() -> list[tuple[str, str]]:
    """(kind, call) of every brdf_, sample_ and pdf_ function, parameters at their defaults."""
    calls = []
    for type_id, options in lobe_variants():
        name = variant_name(type_id, options)
        params = "".join(f", {p.default!r}" for p in lobes.LOBES[type_id].params)
        calls += [("float", f"brdf_{name}(wi, wo{params})"),
                  ("vector", f"sample_{name}(wi, 0.3, 0.7{params})"),
                  ("float", f"pdf_{name}(wi, wo{params})")]
    return calls


def osl_test_shader(prelude: str) -> str:
    """``prelude`` (an #include or the library's text) and a shader summing every function."""
    lines = [prelude, "", "shader every_function(vector wi = vector(0.3, 0.2, 0.9),",
             "    vector wo = vector(-0.2, -0.1, 0.95), output float Sum = 0)", "{"]
    for kind, call in _every_call():
        lines.append(f"    Sum += dot({call}, vector(1, 1, 1));" if kind == "vector" else f"    Sum += {call};")
    return "\n".join(lines + ["}", ""])


COMPILE_SCRIPT = r"""
import json, sys
import bpy, _cycles  # _cycles is importable once bpy is
print("RESULT " + json.dumps([bool(_cycles.osl_compile(src, src[:-4] + ".oso")) for src in sys.argv[1:]]))
"""


def test_osl_library_compiles_with_blenders_compiler(repo_root: Path, tmp_path: Path) -> None:
    """Included from osl/ and pasted whole into the shader text (as a Script node in INTERNAL
    mode holds it). In a fresh interpreter: Blender 5.0's compiler crashes on some input (it
    did on ``#pragma once`` in a main file), and a crash must fail this test, not the run."""
    (tmp_path / "brdf_lobes.h").write_text((repo_root / "osl" / "brdf_lobes.h").read_text())
    included = tmp_path / "included.osl"
    included.write_text(osl_test_shader('#include "brdf_lobes.h"'))
    pasted = tmp_path / "pasted.osl"
    pasted.write_text(osl_test_shader(osl.library()))
    run = subprocess.run([sys.executable, "-c", COMPILE_SCRIPT, str(included), str(pasted)],
                         capture_output=True, text=True, timeout=120, cwd=tmp_path, check=False)
    assert run.returncode == 0, f"the OSL compiler died ({run.returncode}):\n{run.stdout}{run.stderr}"
    (line,) = [line for line in run.stdout.splitlines() if line.startswith("RESULT ")]
    assert json.loads(line.removeprefix("RESULT ")) == [True, True], run.stdout + run.stderr
    assert (tmp_path / "included.oso").stat().st_size > 0


def test_glsl_library_compiles_and_runs_in_moderngl(repo_root: Path) -> None:
    """Every function of glsl/brdf_lobes.glsl in one compute shader, on 64 direction pairs."""
    from tests.blender import bpy_harness

    calls = " + ".join(f"{call}.x" if kind == "vector" else call for kind, call in _every_call())
    rng = np.random.default_rng(3)
    wi = rng.normal(size=(64, 3))
    wi[:, 2] = np.abs(wi[:, 2])
    wi /= np.linalg.norm(wi, axis=1, keepdims=True)
    cases = bpy_harness.Cases(wi.astype(np.float32), wi[:, [1, 0, 2]].astype(np.float32), {})
    library = (repo_root / "glsl" / "brdf_lobes.glsl").read_text()
    values = bpy_harness.glsl_eval(library, f"f[0] = {calls};", cases, [], 1, glsl.storage_buffers())
    assert np.all(np.isfinite(values))


#: The tables the GLSL library reads from storage buffers (fitting/lobes/native/tables/<set>.json:
#: the Principled BSDF's dielectric albedo estimates, measured from Blender, and the thin film's
#: sensitivity, computed from the CIE observer): array -> (set, key, shape).
BUFFER_TABLES = {
    "texel_gen_schlick_4_5_ggx_gen_schlick_ior_s_data": ("gen_schlick_4_5", "ggx_gen_schlick_ior_s", (16, 16, 16)),
    "texel_gen_schlick_5_3_ggx_gen_schlick_ior_s_data": ("gen_schlick_5_3", "ggx_gen_schlick_ior_s", (32, 32, 32)),
    "texel_thin_film_5_0_re_data": ("thin_film_5_0", "re", (3, 512)),
    "texel_thin_film_5_0_im_data": ("thin_film_5_0", "im", (3, 512)),
}


def _measured(set_name: str, key: str = "ggx_gen_schlick_ior_s") -> np.ndarray:
    path = Path(__file__).resolve().parents[2] / "fitting" / "lobes" / "native" / "tables" / f"{set_name}.json"
    return np.array(json.loads(path.read_text())[key], np.float64)


def test_glsl_buffer_file_holds_the_measured_tables(repo_root: Path) -> None:
    """glsl/brdf_lobes_buffers.json: each buffer the library's header names, with the table
    files' entries in float32, x fastest."""
    buffers = json.loads((repo_root / "glsl" / "brdf_lobes_buffers.json").read_text())["buffers"]
    header = (repo_root / "glsl" / "brdf_lobes.glsl").read_text()
    assert sorted(b["array"] for b in buffers) == sorted(BUFFER_TABLES)
    for b in buffers:
        set_name, key, shape = BUFFER_TABLES[b["array"]]
        assert tuple(b["shape"]) == shape
        data = np.array(b["data"], np.float32)
        assert np.array_equal(data, _measured(set_name, key).astype(np.float32).ravel())
        assert f"//   binding {b['binding']} ({b['macro']}): {b['array']}, {data.size} floats" in header
        assert f"#define {b['macro']} {b['binding']}\n" in header


def test_glsl_stack_function_reads_the_librarys_buffers(repo_root: Path) -> None:
    """A per-stack function of the 5.3 Principled BSDF, pasted after the library (the two
    declare its table's buffer under one include guard), reads the buffer bound where the
    library's list says, and gives numpy's values to float32."""
    from tests.blender import bpy_harness

    lobe = Lobe.make("blender_principled", [0.7, 0.5, 0.2], {"blender": "5_3", "distribution": "multi_ggx"},
                     roughness=0.4, coat_weight=0.5, coat_roughness=0.2, ior=1.6)
    stack = Stack.linear([lobe])
    source = (repo_root / "glsl" / "brdf_lobes.glsl").read_text() + "\n" + glsl.stack_function(stack, "p")
    assert "buffer texel_gen_schlick_5_3_ggx_gen_schlick_ior_s_buffer" in glsl.stack_function(stack, "p")
    rng = np.random.default_rng(11)
    wi, wo = rng.normal(size=(2, 256, 3))
    wi[:, 2], wo[:, 2] = np.abs(wi[:, 2]), np.abs(wo[:, 2])
    wi, wo = (v / np.linalg.norm(v, axis=1, keepdims=True) for v in (wi, wo))
    cases = bpy_harness.Cases(wi.astype(np.float32), wo.astype(np.float32), {})
    values = bpy_harness.glsl_eval(source, "brdf_stack_p(wi, wo, f);", cases, [], 3, glsl.storage_buffers())
    want = stack.eval(cases.wi.astype(np.float64), cases.wo.astype(np.float64))
    np.testing.assert_allclose(values, want, rtol=1e-4, atol=1e-6)


def test_glsl_buffer_moves_with_its_macro(repo_root: Path) -> None:
    """With each buffer's binding macro defined before the library, its texel function reads the
    buffer bound there, and nothing bound at the default bindings (-1 everywhere) reaches it."""
    from tests.blender import bpy_harness

    library = (repo_root / "glsl" / "brdf_lobes.glsl").read_text()
    buffers = json.loads((repo_root / "glsl" / "brdf_lobes_buffers.json").read_text())["buffers"]
    rng = np.random.default_rng(5)
    n = 64
    index = {axis: rng.integers(0, 16, n).astype(np.float32) for axis in "ijk"}
    cases = bpy_harness.Cases(np.zeros((n, 3), np.float32), np.zeros((n, 3), np.float32), index)
    defines, calls, bound, expected = [], [], {}, []
    for moved, b in zip((3, 2), buffers):
        set_name = b["array"].removeprefix("texel_").removesuffix("_ggx_gen_schlick_ior_s_data")
        table = _measured(set_name)
        defines.append(f"#define {b['macro']} {moved}")
        calls.append(f"{b['array'].removesuffix('_data')}(input(0), input(1), input(2))")
        bound[moved] = (set_name, table.astype(np.float32).ravel())
        bound[b["binding"]] = (set_name, np.full(table.size, -1.0, np.float32))
        expected.append(table[index["k"].astype(int), index["j"].astype(int), index["i"].astype(int)])
    call = " ".join(f"f[{c}] = {read};" for c, read in enumerate(calls))
    values = bpy_harness.glsl_eval("\n".join([*defines, library]), call, cases, ["i", "j", "k"], len(calls), bound)
    assert np.array_equal(values, np.float32(expected).T)


# ---------------------------------------------------------------------------------------------
# Skip what a scene doesn't need: lines


def lines(text: str) -> list[str]:
    return text.splitlines()


def locals_(text: str) -> list[str]:
    """The statements of the stack function (the first function of ``text``; OSL adds an RGB
    wrapper for three channels) that compute something: not the signature, outputs or braces."""
    function = lines(text)[: lines(text).index("}")]
    return [line for line in function if line.startswith("    ") and not line.lstrip().startswith("f[")]


THREE = [
    Lobe.make("lambert", [0.2, 0.3, 0.1]),
    Lobe.make("lafortune", [0.5, 0.4, 0.3], cx=-0.9, cy=-0.8, cz=0.9, n=20.0),
    Lobe.make("cook_torrance", [0.3, 0.2, 0.1], {"distribution": "beckmann"}, alpha_x=0.3, alpha_y=0.1),
]


@pytest.mark.parametrize("backend", [osl, glsl], ids=["osl", "glsl"])
def test_zero_scale_lobe_emits_no_line(backend) -> None:
    with_zero = Stack.linear([*THREE, Lobe.make("ward", [0.0, 0.0, 0.0], alpha_x=0.2, alpha_y=0.3)])
    assert backend.stack_function(with_zero, "s") == backend.stack_function(Stack.linear(THREE), "s")
    assert "exp(" in backend.stack_function(Stack.linear([Lobe.make("ward", [1.0, 1.0, 1.0])]), "s")


@pytest.mark.parametrize("backend", [osl, glsl], ids=["osl", "glsl"])
def test_unused_channel_emits_no_line(backend) -> None:
    """Channel 1 with every scale 0 is the constant 0, and the other channels need exactly the
    lines they need in a two-channel stack."""
    rgb = Stack.linear([lobe.with_scale([lobe.scale[0], 0.0, lobe.scale[2]]) for lobe in THREE])
    two = Stack.linear([lobe.with_scale([lobe.scale[0], lobe.scale[2]]) for lobe in THREE])
    text = backend.stack_function(rgb, "s")
    assert "    f[1] = 0.0;" in lines(text)
    assert locals_(text) == locals_(backend.stack_function(two, "s"))
    fixed = Stack.fixed([[THREE[1].with_scale([0.5])], [], [THREE[0].with_scale([0.3])]])
    assert "    f[1] = 0.0;" in lines(backend.stack_function(fixed, "s"))


@pytest.mark.parametrize("backend", [osl, glsl], ids=["osl", "glsl"])
def test_stack_emits_only_its_lobes(backend) -> None:
    lambert = backend.stack_function(Stack.linear([Lobe.make("lambert", [0.5])]), "s")
    assert not any(call in lambert for call in ("pow(", "exp(", "sqrt(")), lambert
    assert len(locals_(lambert)) <= 1, lambert  # at most the horizon mask
    # Lambert + Lafortune: a pow, none of the microfacet lobes' exp or sqrt, and no function calls
    # into the library: the stack function stands alone.
    text = backend.stack_function(Stack.linear(THREE[:2]), "s")
    assert "pow(" in text and "exp(" not in text and "sqrt(" not in text
    assert "brdf_" not in text.replace("brdf_stack_s", "")


@pytest.mark.parametrize("backend", [osl, glsl], ids=["osl", "glsl"])
def test_constants_fold(backend) -> None:
    """The Blinn-Phong normalisation (n + 2)(n + 4) / (8 pi (2^(-n/2) + n)) is one number in a
    folded stack, and computed at run time only where n is a variable."""
    stack = Stack.linear([Lobe.make("blinn_phong", [1.0], n=30.0)])
    folded = backend.stack_function(stack, "s")
    assert "pow(2.0" not in folded and folded.count("pow(") == 1, folded  # only (n . h)^n is left
    numbers = [float(x) for x in re.findall(r"\d+\.\d+(?:e[-+]?\d+)?", folded)]
    c = 32.0 * 34.0 / (8.0 * math.pi * (2.0**-15 + 30.0))
    assert any(math.isclose(x, c, rel_tol=1e-15) for x in numbers), f"{c!r} is not in\n{folded}"
    assert "pow(2.0" in backend.stack_function(stack, "s", "variables")


# ---------------------------------------------------------------------------------------------
# Skip what a scene doesn't need: nodes


def node_count(outputs) -> int:
    return len(nodes.lower(list(outputs)).nodes)


def lobe_graph(type_id: str, options=None, **params):
    """A lobe's value with constant parameters (scale 1)."""
    lobe = Lobe.make(type_id, [1.0], options, **params)
    p = {name: expr.const(v) for name, v in lobe.params.items()}
    return lobe.lobe_type.value(expr.direction_vars("wi"), expr.direction_vars("wo"), p, dict(lobe.options_key))


def shared_nodes(a, b) -> list:
    """Expression nodes (operations, not inputs or constants) that both graphs compute."""
    ops_a = {id(n): n for n in expr.topological([a]) if n.op not in ("var", "const", "bconst")}
    return [n for n in expr.topological([b]) if id(n) in ops_a]


def test_zero_scale_lobe_emits_no_node() -> None:
    with_zero = Stack.linear([*THREE, Lobe.make("ward", [0.0, 0.0, 0.0])])
    assert node_count(stack_graph(with_zero).channels) == node_count(stack_graph(Stack.linear(THREE)).channels)
    # With the variables binding the lobe stays: its scale is a socket that must be able to move.
    variables = node_count(stack_graph(with_zero, "variables").channels)
    assert variables > node_count(stack_graph(Stack.linear(THREE), "variables").channels)


@pytest.mark.parametrize("pair", [("blinn_phong", "ward"), ("lambert", "lafortune")], ids="+".join)
def test_stack_nodes_are_its_lobes_with_shared_nodes_once(pair) -> None:
    """nodes(stack) = nodes(lobe 1) + nodes(lobe 2) - nodes(shared subexpressions) + 3
    (the two scale multiplies and their sum), for two lobes that share their half vector
    (Blinn-Phong and Ward) or only the horizon mask (Lambert and Lafortune)."""
    first, second = (Lobe.make(t, [s]) for t, s in zip(pair, (0.5, 0.25)))
    stack = Stack.linear([first, second])
    a, b = (lobe_graph(lobe.type, **lobe.params) for lobe in (first, second))
    shared = shared_nodes(a, b)
    assert shared, "the two lobes share at least the horizon mask"
    expected = node_count([a]) + node_count([b]) - node_count(shared) + 3
    assert node_count(stack_graph(stack).channels) == expected


def test_unused_channel_emits_no_node() -> None:
    rgb = Stack.linear([lobe.with_scale([lobe.scale[0], 0.0, lobe.scale[2]]) for lobe in THREE])
    two = Stack.linear([lobe.with_scale([lobe.scale[0], lobe.scale[2]]) for lobe in THREE])
    graph = nodes.lower(list(stack_graph(rgb).channels))
    assert graph.outputs[1] == nodes.Ref.const(0.0)
    assert len(graph.nodes) == node_count(stack_graph(two).channels)


def test_blender_node_groups_hold_exactly_the_lowered_nodes(wb) -> None:
    """In the installed extension: a shader and a geometry node group for the 3-lobe stack and a
    Fixed stack have one Math node per lowered node, whatever the binding folded."""
    from tests.blender import bpy_harness

    node_groups = bpy_harness.extension_module("brdf_addon.nodes.node_groups")
    stack_mod = bpy_harness.extension_module("fitting.stack")
    backend_nodes = bpy_harness.extension_module("fitting.backends.nodes")
    graph_of = bpy_harness.extension_module("fitting.stack_graph").stack_graph
    L = stack_mod.Lobe
    stacks = {
        "linear": stack_mod.Stack.linear([L(lobe.type, dict(lobe.params), lobe.scale, dict(lobe.options))
                                          for lobe in THREE]),
        "fixed": stack_mod.Stack.fixed([[L.make("ward", 0.3)], [], [L.make("lambert", 0.5), L.make("lafortune", 0.0)]]),
    }
    for name, stack in stacks.items():
        expected = len(backend_nodes.lower(list(graph_of(stack, "variables").channels)).nodes)
        for tree_type in (node_groups.SHADER, node_groups.GEOMETRY):
            group = node_groups.build_function_group(stack, f"{name} {tree_type}", tree_type)
            assert node_groups.math_node_count(group) == expected, (name, tree_type)
