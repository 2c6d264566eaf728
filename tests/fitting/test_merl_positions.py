"""Where a MERL entry sits in its cell: detected from the data's mirror symmetry, and honoured by
lookups, samples, the writer and fits (fitting.sources.merl, "Entry positions").

The tables are written from a symmetric BRDF (Lambert + GGX 0.1, isotropic) with entries at the
cell corners and at the cell centres, with and without 3 % noise; an asymmetric table and a
Lambertian one (which cannot tell) must stay undecided.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from fitting import stackfile
from fitting.cli import main
from fitting.coords import half_diff_to_dirs
from fitting.fit import fit, metrics
from fitting.sources import StackSource, merl
from fitting.sources.merl import ENTRIES, MerlSource, detect_positions
from fitting.stack import Lobe, Stack

ALPHA = 0.1
TRUTH = Stack.linear([Lobe.make("lambert", [0.3, 0.2, 0.1]),
                      Lobe.make("cook_torrance", [0.4, 0.4, 0.4], alpha_x=ALPHA, alpha_y=ALPHA, f0=1.0,
                                options={"distribution": "ggx"})])
POSITIONS = ("corners", "centres")


def _entry_angles(positions: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Entry positions written here from the conventions' definitions, not from fitting.coords."""
    offset = {"corners": 0.0, "centres": 0.5}[positions]
    i, j, k = np.meshgrid(np.arange(90.0), np.arange(90.0), np.arange(180.0), indexing="ij")
    return (((i + offset) / 90.0) ** 2 * (math.pi / 2)).ravel(), ((j + offset) / 90.0 * (math.pi / 2)).ravel(), \
        ((k + offset) / 180.0 * math.pi).ravel()


def _table(positions: str, noise: float = 0.0, seed: int = 0) -> np.ndarray:
    """TRUTH at the entry positions of ``positions`` (1458000, 3), NaN below the horizon."""
    theta_h, theta_d, phi_d = _entry_angles(positions)
    wi, wo = half_diff_to_dirs(theta_h, 0.0, theta_d, phi_d)
    values = TRUTH.eval(wi, wo)
    values[(wi[:, 2] <= 0) | (wo[:, 2] <= 0)] = np.nan
    if noise:
        values *= 1.0 + noise * np.random.default_rng(seed).standard_normal(values.shape)
    return values


@pytest.fixture(scope="module")
def tables():
    return {(p, noise): _table(p, noise) for p in POSITIONS for noise in (0.0, 0.03)}


@pytest.mark.parametrize("noise", [0.0, 0.03])
@pytest.mark.parametrize("written", POSITIONS)
def test_the_data_tells_where_its_entries_sit(tables, written, noise):
    source = MerlSource(tables[written, noise])  # positions="auto"
    assert source.detection.supported == written
    assert source.positions == written
    other = "centres" if written == "corners" else "corners"
    assert source.detection.residuals[written] < source.detection.residuals[other]
    assert source.reference()["positions"] == written and source.reference()["positions_from"] == "data"


@pytest.mark.parametrize("positions", ["corners", "centres"])
def test_detection_pairs_the_entries_the_mirror_map_pairs(positions):
    """detect_positions reads the phi_d pairs as two runs of entries; they are every pair of
    merl.mirror_phi_d, 180 - k at corners and 179 - k at centres, and no other."""
    lower, upper = merl._mirror_runs(positions)
    k = np.arange(merl.MERL_RES_PHI_D)
    runs = set(zip(k[lower].tolist(), k[upper].tolist()))
    partner = merl.mirror_phi_d(positions)
    assert runs == {(int(a), int(b)) for a, b in zip(k, partner) if b > a}
    assert runs == {(a, (180 if positions == "corners" else 179) - a) for a in range(1 if positions == "corners" else 0, 90)}


def test_a_table_without_the_symmetry_is_undecided():
    # f grows with phi_d: no mirror symmetry under either convention.
    _, _, phi_d = _entry_angles("corners")
    values = np.repeat((1.0 + 0.5 * phi_d / math.pi)[:, None], 3, axis=1)
    detection = detect_positions(values, np.ones(ENTRIES, bool))
    assert detection.supported == "undecided"
    source = MerlSource(values)
    assert source.positions == "corners"  # the documented convention
    assert source.reference()["positions_from"] == "documented (data undecided)"


def test_random_and_lambertian_tables_are_undecided():
    rng = np.random.default_rng(3)
    assert detect_positions(rng.uniform(0.1, 1.0, (ENTRIES, 3)), np.ones(ENTRIES, bool)).supported == "undecided"
    flat = np.full((ENTRIES, 3), 0.25)
    assert detect_positions(flat, np.ones(ENTRIES, bool)).supported == "undecided"


@pytest.mark.parametrize("written", POSITIONS)
def test_linear_lookups_return_entries_at_their_positions(tables, written):
    values = tables[written, 0.0]
    source = MerlSource(values, positions=written)
    theta_h, theta_d, phi_d = _entry_angles(written)
    pick = np.arange(0, ENTRIES, 7919)
    wi, wo = half_diff_to_dirs(theta_h[pick], 0.0, theta_d[pick], phi_d[pick])
    got, want = source.eval(wi, wo), values[pick].astype(np.float32)
    ok = np.isfinite(want).all(axis=1) & np.isfinite(got).all(axis=1)
    assert ok.sum() > 100
    np.testing.assert_allclose(got[ok], want[ok], rtol=1e-5)


@pytest.mark.parametrize("positions", POSITIONS)
def test_sample_weights_cover_both_hemispheres(positions):
    source = MerlSource(np.full((ENTRIES, 3), 1.0 / math.pi), positions=positions)
    samples = source.samples()
    assert samples.weights.sum() == pytest.approx(4.0 * math.pi**2, rel=1e-3)
    # Integral of cos_i cos_o over both hemispheres is pi^2.
    assert np.sum(samples.weights * samples.wi[:, 2] * samples.wo[:, 2]) == pytest.approx(math.pi**2, rel=3e-4)
    theta_h, theta_d, phi_d = _entry_angles(positions)
    wi, wo = half_diff_to_dirs(theta_h, 0.0, theta_d, phi_d)
    above = (wi[:, 2] > 0) & (wo[:, 2] > 0)
    np.testing.assert_allclose(samples.wi, wi[above], atol=1e-12)


@pytest.mark.parametrize("positions", POSITIONS)
def test_the_writer_evaluates_at_the_chosen_positions(tmp_path, tables, positions):
    path = tmp_path / f"{positions}.binary"
    merl.save(StackSource(TRUTH), path, positions=positions)
    source = merl.load(path)
    assert source.positions == positions
    want = tables[positions, 0.0]
    got = source.values()
    finite = np.isfinite(want).all(axis=1) & np.isfinite(got).all(axis=1)
    np.testing.assert_allclose(got[finite], want[finite].astype(np.float32), rtol=1e-6)
    with pytest.raises(merl.SourceError, match="entry positions must be one of"):
        merl.save(StackSource(TRUTH), path, positions="auto")


def _fit(source: MerlSource) -> tuple[dict[str, float], float]:
    """(errors of a Lambert + GGX fit on all samples, its alpha)."""
    result = fit(source, "lambert+cook_torrance:ggx", samples=20000)
    return result.errors, result.stack.lobes[1].params["alpha_x"]


@pytest.mark.parametrize(("noise", "wrong_at_least"), [(0.0, 1e4), (0.03, 1.02)])
@pytest.mark.parametrize("written", POSITIONS)
def test_fits_reach_the_noise_floor_when_read_as_written(tables, written, noise, wrong_at_least):
    """The truth's own error on the data is the floor (float32 rounding without noise, the noise
    with it): the fit on the detected convention reaches it with the roughness right; read with
    the other convention the peak is half a cell off and the fit cannot."""
    right = MerlSource(tables[written, noise])
    floor = metrics.all_errors_of(right.samples(), TRUTH.eval)["ngan"]
    errors, alpha = _fit(right)
    assert errors["ngan"] < 1.002 * floor
    assert alpha == pytest.approx(ALPHA, rel=1e-3)
    other = "centres" if written == "corners" else "corners"
    wrong_errors, wrong_alpha = _fit(MerlSource(tables[written, noise], positions=other))
    assert wrong_errors["ngan"] > wrong_at_least * floor
    assert abs(wrong_alpha / ALPHA - 1.0) > 0.02


# -- the command line -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def files(tmp_path_factory, tables) -> dict[str, object]:
    """The noisy tables written as they were made (centres and corners), and an undecided one."""
    tmp = tmp_path_factory.mktemp("positions")
    paths = {}
    for written in POSITIONS:
        paths[written] = tmp / f"{written}.binary"
        merl.save(MerlSource(tables[written, 0.03], positions=written), paths[written], positions=written)
    _, _, phi_d = _entry_angles("corners")
    paths["undecided"] = tmp / "undecided.binary"
    merl.save(MerlSource(np.repeat((1.0 + 0.5 * phi_d / math.pi)[:, None], 3, axis=1), positions="corners"),
              paths["undecided"])
    return {"tmp": tmp, **paths}


def _run(capsys, *argv) -> str:
    assert main.main([str(a) for a in argv]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""
    return captured.out


@pytest.mark.parametrize("written", [*POSITIONS, "undecided"])
def test_info_reports_the_convention_the_data_supports_with_both_residuals(files, written, capsys):
    text = _run(capsys, "info", files[written])
    detected = merl.detect_positions(merl.load(files[written], positions="corners")._table,
                                     merl.load(files[written], positions="corners").valid_entries)
    lines = text.splitlines()
    start = lines.index("positions_detected:")
    block = "\n".join(lines[start:start + 5])
    assert f"  supported: {written}" in block
    for name in POSITIONS:
        assert f"    {name}: {float(f'{detected.residuals[name]:.4g}')}" in block
    read_with = written if written != "undecided" else "corners"
    assert f"positions: {read_with}\n" in text
    assert f"positions_from: {'data' if written != 'undecided' else 'documented (data undecided)'}" in text
    doc = json.loads(_run(capsys, "info", files[written], "--json"))
    assert doc["positions_detected"]["supported"] == written
    assert set(doc["positions_detected"]["mirror_symmetry_residuals"]) == set(POSITIONS)


def test_every_command_reads_a_table_with_the_positions_given(files, capsys):
    path = files["centres"]
    pair = ["--wi", "30,0", "--wo", "33,180"]
    values = {p: [float(line.split()[1]) for line in _run(capsys, "eval", path, *pair, "--merl-positions", p)
                  .splitlines()] for p in ("auto", *POSITIONS)}
    direct = {p: merl.load(path, positions=p).eval(
        np.array([math.sin(math.radians(30)), 0.0, math.cos(math.radians(30))]),
        np.array([-math.sin(math.radians(33)), 0.0, math.cos(math.radians(33))])).tolist() for p in POSITIONS}
    assert values["auto"] == values["centres"] == pytest.approx(direct["centres"], rel=1e-12)
    assert values["corners"] == pytest.approx(direct["corners"], rel=1e-12)
    assert values["corners"] != pytest.approx(values["centres"], rel=1e-4)
    assert "positions: corners" in _run(capsys, "info", path, "--merl-positions", "corners")
    assert "energy conserved" in _run(capsys, "albedo", path, "--merl-positions", "centres")


def test_convert_writes_a_table_at_the_positions_asked_for(files, tables, capsys):
    clean, out = files["tmp"] / "clean-corners.binary", files["tmp"] / "recentred.binary"
    merl.save(MerlSource(tables["corners", 0.0], positions="corners"), clean)
    text = _run(capsys, "convert", clean, "-o", out, "--output-positions", "centres")
    assert "entries at the cells' centres" in text
    converted = merl.load(out)
    assert converted.detection.supported == "centres" and converted.positions == "centres"
    # Resampled at the centres, the table holds the corners table's trilinear lookups there.
    theta_h, theta_d, phi_d = _entry_angles("centres")
    pick = np.arange(0, ENTRIES, 4999)
    wi, wo = half_diff_to_dirs(theta_h[pick], 0.0, theta_d[pick], phi_d[pick])
    want = merl.load(clean).eval(wi, wo)
    got = converted.values()[pick]
    ok = np.isfinite(want).all(axis=1) & np.isfinite(got).all(axis=1)
    np.testing.assert_allclose(got[ok], want[ok], rtol=1e-6)
    assert main.main(["convert", str(files["corners"]), "-o", str(files["tmp"] / "x.npz"),
                      "--output-positions", "centres"]) == 2
    assert "--output-positions applies to *.binary output only" in capsys.readouterr().err


def test_the_fit_report_and_stack_file_record_the_positions(files, capsys):
    out, report = files["tmp"] / "fit.json", files["tmp"] / "report.json"
    _run(capsys, "fit", files["centres"], "--model", "lambert+cook_torrance:ggx", "--samples", "5000",
         "-o", out, "--report", report)
    doc = json.loads(report.read_text())
    assert doc["source"]["positions"] == "centres" and doc["source"]["positions_from"] == "data"
    assert stackfile.load(out).source["positions"] == "centres"
    _run(capsys, "fit", files["centres"], "--model", "lambert+cook_torrance:ggx", "--samples", "5000",
         "-o", out, "--report", report, "--merl-positions", "corners")
    doc = json.loads(report.read_text())
    assert doc["source"]["positions"] == "corners" and doc["source"]["positions_from"] == "given"


def test_a_table_read_again_is_not_examined_again(files, monkeypatch):
    """The detection is made once per file (by its sha256), and sources of one file share their
    samples while one of them holds them; another file's are its own."""
    monkeypatch.setattr(merl, "_DETECTIONS", {})  # as in a fresh process
    first = merl.load(files["centres"])
    held = first.samples()
    calls = []
    monkeypatch.setattr(merl, "detect_positions", lambda *a: calls.append(a) or detect_positions(*a))
    again = merl.load(files["centres"])
    assert calls == [] and again.detection == first.detection and again.positions == "centres"
    assert again.samples() is held
    other = merl.load(files["corners"])
    assert len(calls) == 1 and other.positions == "corners"
    assert other.samples() is not held and not np.array_equal(other.samples().wi, held.wi)
