"""`python -m fitting`: end to end through subprocesses (started together, since each costs about
half a second), and the refusals of bad input through `fitting.cli.main.main` in this process."""

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from fitting import lobes, stackfile
from fitting.albedo import direction
from fitting.cli import main
from fitting.stack import Lobe, Stack
from tests.helpers import REPO_ROOT, run_fitting_commands

LOBE_IDS = ["lambert", "blinn_phong", "ward", "lafortune", "ashikhmin_shirley", "ashikhmin_shirley_diffuse",
            "cook_torrance", "ward_duer", "ashikhmin_shirley_dielectric", "cook_torrance_1982",
            "cook_torrance_1982_schlick", "low_microfacet", "low_smooth",
            "blender_diffuse", "blender_glossy", "blender_metallic_f82", "blender_metallic_conductor",
            "blender_sheen", "blender_principled"]
#: Blender's microfacet closures (their Multiscatter GGX compensation reads the view alone)
#: and its sheen (an LTC in the view's frame) and Principled (layers weighted by the view).
NOT_RECIPROCAL = ("blender_glossy", "blender_metallic_f82", "blender_metallic_conductor", "blender_sheen",
                  "blender_principled")
WI, WO = (40.0, 20.0), (35.0, 195.0)  # degrees; near the mirror direction (40, 200)

#: One stack per lobe type, away from the defaults; cook_torrance has a channel per distribution.
LOBE_STACKS = {
    "lambert": Stack.linear([Lobe.make("lambert", [0.5, 0.25])]),
    "blinn_phong": Stack.linear([Lobe.make("blinn_phong", [1.0, 0.5], n=40.0)]),
    "ward": Stack.linear([Lobe.make("ward", [1.0, 0.5], alpha_x=0.3, alpha_y=0.15)]),
    "lafortune": Stack.linear([Lobe.make("lafortune", [1.0, 0.5], cx=-0.9, cy=-0.7, cz=0.8, n=12.0)]),
    "ashikhmin_shirley": Stack.linear([Lobe.make("ashikhmin_shirley", [1.0, 0.5], nu=50.0, nv=200.0, rs=0.1)]),
    "ashikhmin_shirley_diffuse": Stack.linear([Lobe.make("ashikhmin_shirley_diffuse", [1.0, 0.5], rs=0.2)]),
    "cook_torrance": Stack.linear([
        Lobe.make("cook_torrance", [1.0, 0.0], options={"distribution": "ggx"}, alpha_x=0.3, alpha_y=0.2, f0=0.5),
        Lobe.make("cook_torrance", [0.0, 1.0], options={"distribution": "beckmann"},
                  alpha_x=0.3, alpha_y=0.2, f0=0.5),
    ], channel_names=("ggx", "beckmann")),
    "ward_duer": Stack.linear([Lobe.make("ward_duer", [1.0, 0.5], alpha_x=0.3, alpha_y=0.15)]),
    "ashikhmin_shirley_dielectric": Stack.linear([
        Lobe.make("ashikhmin_shirley_dielectric", [1.0, 0.5], nu=50.0, nv=200.0, eta=1.6)]),
    "cook_torrance_1982": Stack.linear([Lobe.make("cook_torrance_1982", [1.0, 0.5], alpha_x=0.3, alpha_y=0.2, eta=2.0)]),
    "cook_torrance_1982_schlick": Stack.linear([
        Lobe.make("cook_torrance_1982_schlick", [1.0, 0.5], alpha_x=0.3, alpha_y=0.2, f0=0.3)]),
    "low_microfacet": Stack.linear([Lobe.make("low_microfacet", [1.0, 0.5], b=40.0, c=1.2, eta=1.6)]),
    "low_smooth": Stack.linear([Lobe.make("low_smooth", [1.0, 0.5], b=40.0, c=1.2, eta=1.6)]),
    "blender_diffuse": Stack.linear([Lobe.make("blender_diffuse", [1.0, 0.5], base_color=0.7, roughness=0.6)]),
    "blender_glossy": Stack.linear([Lobe.make("blender_glossy", [1.0, 0.5], base_color=1.0, roughness=0.5,
                                              anisotropy=0.3, rotation=0.1)]),
    "blender_metallic_f82": Stack.linear([Lobe.make("blender_metallic_f82", [1.0, 0.5], base_color=0.9, edge_tint=0.6,
                                                    roughness=0.4)]),
    "blender_metallic_conductor": Stack.linear([Lobe.make("blender_metallic_conductor", [1.0, 0.5], ior=0.2,
                                                          extinction=3.5, roughness=0.4)]),
    "blender_sheen": Stack.linear([Lobe.make("blender_sheen", [1.0, 0.5], base_color=0.8, roughness=0.4)]),
    "blender_principled": Stack.linear([Lobe.make("blender_principled", [1.0, 0.5], metallic=0.4, coat_weight=0.5,
                                                  sheen_weight=0.3)]),
}

#: Every lobe above in a channel of its own, so that one process evaluates them all.
EVERY_LOBE = Stack.fixed(
    [[lobe.with_scale([max(lobe.scale)])] for stack in LOBE_STACKS.values() for lobe in stack.lobes],
    channel_names=tuple("/".join([lobe.type, *lobe.options.values()])
                        for stack in LOBE_STACKS.values() for lobe in stack.lobes),
)


def _angles(pair: tuple[float, float]) -> str:
    return f"{pair[0]:g},{pair[1]:g}"


def _values(stdout: str) -> list[float]:
    return [float(line.rsplit(maxsplit=1)[1]) for line in stdout.splitlines()]


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict:
    """Every subprocess run of this module, started at once; name -> CompletedProcess-like."""
    tmp = tmp_path_factory.mktemp("cli")
    commands = {"lobes": ["lobes"]}
    stackfile.save(EVERY_LOBE, tmp / "every_lobe.json")
    commands["eval_every_lobe"] = ["eval", str(tmp / "every_lobe.json"), "--wi", _angles(WI), "--wo", _angles(WO)]

    rng = np.random.default_rng(7)
    dirs = rng.normal(size=(1000, 6))
    dirs[:, :3] /= np.linalg.norm(dirs[:, :3], axis=1, keepdims=True)
    dirs[:, 3:] /= np.linalg.norm(dirs[:, 3:], axis=1, keepdims=True)
    dirs[:, [2, 5]] = np.abs(dirs[:, [2, 5]])
    dirs[:10, 5] *= -1  # a few below the horizon
    np.save(tmp / "dirs.npy", dirs.astype(np.float32))
    stackfile.save(LOBE_STACKS["cook_torrance"], tmp / "table.json")
    commands["eval_dirs"] = ["eval", str(tmp / "table.json"), "--dirs", str(tmp / "dirs.npy"),
                             "--out", str(tmp / "values.npy")]

    stackfile.save(Stack.linear([Lobe.make("lambert", [0.8, 1.5])]), tmp / "lambert.json")
    commands["albedo"] = ["albedo", str(tmp / "lambert.json"), "--normalize", "-o", str(tmp / "normalized.json")]

    bad = stackfile.dumps(LOBE_STACKS["lafortune"]).replace('"n": 12.0', '"n": 1e7')
    (tmp / "stack.json").write_text(bad)
    commands["bad_field"] = ["eval", str(tmp / "stack.json"), "--wi", "0,0", "--wo", "0,0"]

    results = run_fitting_commands(commands, timeout=120)
    results["tmp"] = tmp
    results["dirs"] = dirs
    return results


def _ok(result) -> str:
    assert result.returncode == 0, result.stderr
    assert result.stderr == ""
    return result.stdout


def test_lobes_lists_every_lobe(runs, capsys):
    text = _ok(runs["lobes"])
    listed = re.findall(r"^(\w+): ", text, flags=re.MULTILINE)
    assert listed == LOBE_IDS == list(lobes.LOBES)
    assert "n   default 20      range [0.01, 1e+06]" in text
    assert "option distribution = ggx | beckmann (default ggx)" in text
    for lt in lobes.LOBES.values():
        assert lt.reference in text and lt.energy in text and lt.title in text

    assert main.main(["lobes", "--json"]) == 0
    records = json.loads(capsys.readouterr().out)["lobes"]
    assert [r["id"] for r in records] == LOBE_IDS
    by_id = {r["id"]: r for r in records}
    assert by_id["lafortune"]["params"][3] == {"name": "n", "default": 20.0, "min": 0.01, "max": 1e6,
                                               "meaning": "exponent; larger is sharper"}
    assert by_id["cook_torrance"]["options"] == {"distribution": {"values": ["ggx", "beckmann"], "default": "ggx"}}
    assert by_id["lambert"]["isotropic"] == "always" and by_id["ward"]["isotropic"] == "depends"
    assert all(r["reciprocal"] is True for r in records if r["id"] not in NOT_RECIPROCAL)
    assert all(by_id[i]["reciprocal"] is False for i in NOT_RECIPROCAL)
    # Blender's closures with a rotation socket turn the lobe about the normal.
    assert [r["id"] for r in records if not r["mirror_symmetric"]] == [
        "blender_glossy", "blender_metallic_f82", "blender_metallic_conductor", "blender_principled"]
    assert "lafortune: Lafortune" in text and "reciprocal: yes; mirror symmetric: yes" in text


def test_eval_every_lobe_in_one_process(runs):
    lines = _ok(runs["eval_every_lobe"]).splitlines()
    assert [line.split()[0] for line in lines] == list(EVERY_LOBE.channel_names)
    assert "cook_torrance/beckmann" in EVERY_LOBE.channel_names
    expected = [float(Stack.linear([lobe]).eval(direction(*WI), direction(*WO))[0])
                for _, lobe in EVERY_LOBE.all_lobes()]
    assert _values("\n".join(lines)) == expected  # printed with repr: exact
    assert all(v > 0 for v in expected)


@pytest.mark.parametrize("type_id", LOBE_IDS)
def test_eval_each_lobe_file(type_id, tmp_path, capsys):
    stack = LOBE_STACKS[type_id]
    stackfile.save(stack, tmp_path / f"{type_id}.json")
    assert main.main(["eval", str(tmp_path / f"{type_id}.json"), "--wi", _angles(WI), "--wo", _angles(WO)]) == 0
    printed = _values(capsys.readouterr().out)
    assert printed == [float(v) for v in stack.eval(direction(*WI), direction(*WO))]


def test_eval_against_hand_derived_values(runs):
    printed = dict(zip(EVERY_LOBE.channel_names, _values(_ok(runs["eval_every_lobe"]))))
    assert printed["lambert"] == pytest.approx(0.5 / math.pi, rel=1e-15)  # scale 0.5

    def unit(theta_deg, phi_deg):
        t, p = theta_deg * math.pi / 180, phi_deg * math.pi / 180
        return math.sin(t) * math.cos(p), math.sin(t) * math.sin(p), math.cos(t)

    (ix, iy, iz), (ox, oy, oz) = unit(*WI), unit(*WO)
    f = max(-0.9 * ix * ox - 0.7 * iy * oy + 0.8 * iz * oz, 0.0) ** 12
    assert printed["lafortune"] == pytest.approx(f, rel=1e-12)


def test_eval_preset_by_name(capsys):
    # At the mirror direction the Lafortune lobe is 1^30: f = lambert scale / pi + lafortune scale.
    assert main.main(["eval", "preset:lambert_lafortune", "--wi", "30,0", "--wo", "30,180"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == ["red", "green", "blue"]
    demo = stackfile.load(stackfile.preset_path("lambert_lafortune"))
    hand = [d / math.pi + s for d, s in zip(demo.lobes[0].scale, demo.lobes[1].scale)]
    assert _values("\n".join(lines)) == pytest.approx(hand, rel=1e-12)


def test_eval_dirs_round_trip(runs):
    _ok(runs["eval_dirs"])
    values = np.load(runs["tmp"] / "values.npy")
    dirs = runs["dirs"].astype(np.float32).astype(np.float64)
    assert values.dtype == np.float64 and values.shape == (1000, 2)
    np.testing.assert_array_equal(values, LOBE_STACKS["cook_torrance"].eval(dirs[:, :3], dirs[:, 3:]))
    assert (values[:10] == 0).all() and (values[10:] > 0).any()


def test_albedo_and_normalize(runs):
    text = _ok(runs["albedo"])
    assert re.search(r"^channel 0 +0\.8000 ", text, flags=re.MULTILINE), text
    assert re.search(r"^channel 1 +1\.5000 ", text, flags=re.MULTILINE), text
    assert "energy conserved: no" in text and "scales reduced" in text
    normalized = stackfile.load(runs["tmp"] / "normalized.json")
    assert normalized.lobes[0].scale == pytest.approx((0.8, 1.0), abs=1e-9)


def test_albedo_of_named_channels(capsys, tmp_path):
    stackfile.save(Stack.linear([Lobe.make("lambert", [0.8, 0.5])], channel_names=("warm", "cool")),
                   tmp_path / "named.json")
    assert main.main(["albedo", str(tmp_path / "named.json"), "--normalize", "-o", str(tmp_path / "n.json")]) == 0
    text = capsys.readouterr().out
    assert re.search(r"^warm +0\.8000 ", text, flags=re.MULTILINE) and "energy conserved: yes" in text
    assert "unchanged: already at most 1" in text
    assert stackfile.load(tmp_path / "n.json").channel_names == ("warm", "cool")


def test_bad_input_exits_2_with_one_line(runs):
    result = runs["bad_field"]
    assert result.returncode == 2 and result.stdout == ""
    assert result.stderr.startswith("error: ") and result.stderr.count("\n") == 1, result.stderr
    assert "stack.json: lobes[0].params.n: 10000000.0 is outside [0.01, 1e+06]" in result.stderr


# -- refusals in process ----------------------------------------------------------------------


def _fail(capsys, *argv) -> str:
    assert main.main(list(argv)) == 2
    captured = capsys.readouterr()
    assert captured.err.startswith("error: ") and captured.err.count("\n") == 1, captured.err
    assert "Traceback" not in captured.err
    return captured.err


def _usage_error(capsys, *argv) -> str:
    with pytest.raises(SystemExit) as info:
        main.main(list(argv))
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1, err
    return err


@pytest.fixture()
def stack_file(tmp_path) -> Path:
    path = tmp_path / "stack.json"
    stackfile.save(LOBE_STACKS["ward"], path)
    return path


def _npy(tmp_path, array, name="in.npy") -> str:
    np.save(tmp_path / name, array, allow_pickle=True)
    return str(tmp_path / name)


def test_dirs_refusals(capsys, tmp_path, stack_file):
    unit = np.tile([0.0, 0.0, 1.0, 0.0, 0.0, 1.0], (5, 1))
    out = tmp_path / "out.npy"

    def refuse(array_or_path, expected):
        path = array_or_path if isinstance(array_or_path, str) else _npy(tmp_path, array_or_path)
        assert expected in _fail(capsys, "eval", str(stack_file), "--dirs", path, "--out", str(out))
        assert not out.exists()

    refuse(unit[:, :5], "expected shape (N, 6) (wi.xyz, wo.xyz per row), got (5, 5)")
    refuse(unit.ravel(), "got (30,)")
    refuse(unit.astype(int), "expected a float array, got dtype int64")
    refuse(np.array([[object()] * 6], dtype=object), "not a readable .npy array")
    nan = unit.copy()
    nan[3, 4] = np.nan
    refuse(nan, "in.npy: row 3 is not finite")
    long = unit.copy()
    long[2, :3] = [0.0, 0.0, 1.01]
    long[4, :3] = [0.0, 0.0, 2.0]
    refuse(long, "in.npy: row 2: wi has length 1.01, not 1 (tolerance 0.001) (and 1 more rows)")
    short = unit.copy()
    short[1, 3:] = [0.0, 0.6, 0.6]
    refuse(short, "row 1: wo has length 0.848528")
    (tmp_path / "text.npy").write_text("not an array")
    refuse(str(tmp_path / "text.npy"), "text.npy: not a readable .npy array")
    refuse(str(tmp_path / "absent.npy"), "absent.npy: No such file or directory")

    slightly = unit.copy()
    slightly[0, :3] = [0.0, 0.0, 1.0005]  # within the tolerance: evaluated as given
    assert main.main(["eval", str(stack_file), "--dirs", _npy(tmp_path, slightly), "--out", str(out)]) == 0
    assert np.load(out).shape == (5, 2)


def test_argument_refusals(capsys, tmp_path, stack_file):
    s = str(stack_file)
    assert "give either --wi and --wo, or --dirs and --out" in _fail(capsys, "eval", s)
    assert "--wi and --wo go together" in _fail(capsys, "eval", s, "--wi", "0,0")
    assert "missing.json: file not found" in _fail(capsys, "albedo", str(tmp_path / "missing.json"))
    assert "give either" in _fail(capsys, "eval", s, "--wi", "0,0", "--wo", "0,0", "--dirs", "x.npy")
    assert "--dirs and --out go together" in _fail(capsys, "eval", s, "--dirs", "x.npy")
    assert "--normalize and -o/--output go together" in _fail(capsys, "albedo", s, "--normalize")
    assert "--normalize and -o/--output go together" in _fail(capsys, "albedo", s, "-o", "x.json")
    assert "x.txt: unknown kind of source (known: *.json, or preset:NAME" in _fail(
        capsys, "eval", "x.txt", "--wi", "0,0", "--wo", "0,0")
    assert "preset:nope: unknown preset; known: brushed_metal" in _fail(
        capsys, "albedo", "preset:nope")
    assert "argument --wi: theta must be in [0, 180] degrees, got 200" in _usage_error(
        capsys, "eval", s, "--wi", "200,0", "--wo", "0,0")
    assert "argument --wo: expected THETA,PHI in degrees (two numbers), got '1,2,3'" in _usage_error(
        capsys, "eval", s, "--wi", "0,0", "--wo", "1,2,3")
    assert "argument --wo: angles must be finite, got 'nan,0'" in _usage_error(
        capsys, "eval", s, "--wi", "0,0", "--wo", "nan,0")
    assert "invalid choice: 'evaluate'" in _usage_error(capsys, "evaluate", s)
    assert "required: COMMAND" in _usage_error(capsys)
    broken = tmp_path / "broken.json"
    broken.write_text('{"format": "brdf-workbench/stack",\n "version": 1,,}')
    assert "broken.json: invalid JSON at line 2, column 15" in _fail(capsys, "albedo", str(broken))
    assert f"{tmp_path / 'nowhere' / 'n.json'}: No such file or directory" in _fail(
        capsys, "albedo", s, "--normalize", "-o", str(tmp_path / "nowhere" / "n.json"))


def test_eval_below_the_horizon_is_zero(capsys, stack_file):
    assert main.main(["eval", str(stack_file), "--wi", "120,0", "--wo", "10,0"]) == 0
    assert _values(capsys.readouterr().out) == [0.0, 0.0]


def test_docs_lobe_reference_is_generated_from_the_registry():
    doc = (REPO_ROOT / "docs" / "stack-format.md").read_text()
    assert main.lobes_markdown() in doc, "regenerate with: python -m fitting lobes --markdown"


def test_docs_examples_load():
    doc = (REPO_ROOT / "docs" / "stack-format.md").read_text()
    examples = re.findall(r"```json\n(.*?)```", doc, flags=re.DOTALL)
    assert len(examples) >= 2
    representations = {stackfile.loads(text, name="docs/stack-format.md").representation for text in examples}
    assert representations == {"linear", "fixed"}
