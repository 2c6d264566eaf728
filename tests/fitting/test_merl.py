"""MERL .binary tables: the reader against the published layout and the reference reader's lookup
(written independently in tests/merl_reference.py), the interpolated lookup, invalid entries,
sample weights, the writer, and the refusals of malformed files."""

import math
import struct
import tracemalloc

import numpy as np
import pytest

from fitting.sources import SourceError, StackSource, merl
from fitting.stack import Lobe, Stack
from tests.merl_reference import (
    ENTRIES,
    SCALES,
    expected_values,
    half_diff,
    pattern,
    reference_index,
    spherical,
    table_position,
    write_table,
)

FILE_BYTES = 12 + 3 * ENTRIES * 8


@pytest.fixture(scope="module")
def raw() -> np.ndarray:
    return pattern()


@pytest.fixture(scope="module")
def table_file(tmp_path_factory, raw):
    return write_table(tmp_path_factory.mktemp("merl") / "pattern.binary", raw)


@pytest.fixture(scope="module")
def table(table_file) -> merl.MerlSource:
    return merl.load(table_file)


def _angles(rng, n):
    """Random (theta_i, phi_i, theta_o, phi_o), uniform in solid angle above the horizon."""
    return (np.arccos(rng.random(n)), rng.uniform(-math.pi, math.pi, n),
            np.arccos(rng.random(n)), rng.uniform(-math.pi, math.pi, n))


def test_load_keeps_the_layout_in_float32(table, raw):
    values = table.values()
    assert values.dtype == np.float32 and values.shape == (ENTRIES, 3)
    np.testing.assert_array_equal(values, expected_values(raw))
    assert table.channel_names == ("red", "green", "blue") and table.isotropic
    assert table.describe()["invalid_entries"] == len(range(0, ENTRIES, 97))
    assert table.reference()["sha256"] and table.reference()["kind"] == "merl"


def test_nearest_is_the_reference_lookup(table, raw):
    nearest = table.with_interpolation("nearest")
    ti, pi, to, po = _angles(np.random.default_rng(1), 50_000)
    index = reference_index(*half_diff(ti, pi, to, po))
    expected = expected_values(raw)[index]
    got = nearest.eval(spherical(ti, pi), spherical(to, po))
    np.testing.assert_array_equal(got, expected)
    assert np.isnan(got).any() and np.isfinite(got).mean() > 0.95


def test_lookups_are_reciprocal(table):
    rng = np.random.default_rng(2)
    ti, pi, to, po = _angles(rng, 20_000)
    wi, wo = spherical(ti, pi), spherical(to, po)
    nearest = table.with_interpolation("nearest")
    np.testing.assert_array_equal(nearest.eval(wi, wo), nearest.eval(wo, wi))
    np.testing.assert_allclose(table.eval(wi, wo), table.eval(wo, wi), rtol=1e-6)


def test_linear_is_trilinear_in_index_space():
    # Entry (i, j, k) sits at integer index coordinates; a table linear along one index is
    # reproduced exactly by trilinear interpolation along it, and so is the half-way value.
    i, j, k = np.meshgrid(np.arange(90.0), np.arange(90.0), np.arange(180.0), indexing="ij")
    for axis, field in enumerate((i, j, k)):
        source = merl.MerlSource(np.repeat((1.0 + field).reshape(-1, 1), 3, axis=1))
        at = [40.0, 30.0, 60.0]
        for offset in (0.0, 0.5, 1.0, 0.25):
            at[axis] = (40.0, 30.0, 60.0)[axis] + offset
            wi, wo = table_position(*at)
            assert source.eval(wi, wo) == pytest.approx([1.0 + at[axis]] * 3, rel=1e-6), (axis, offset)


def test_phi_d_wraps_at_pi():
    k = np.broadcast_to(np.arange(180.0), (90, 90, 180))
    source = merl.MerlSource(np.repeat((1.0 + k).reshape(-1, 1), 3, axis=1))
    wi, wo = table_position(40, 30, 179.5)  # half-way from entry 179 to entry 0 (phi_d = pi)
    assert source.eval(wi, wo)[0] == pytest.approx(0.5 * (180.0 + 1.0), rel=1e-6)


def test_invalid_entries_never_appear_as_data(table, raw):
    invalid = np.flatnonzero(np.any(raw < 0, axis=0))[1000:1020]
    i, rest = np.divmod(invalid, 90 * 180)
    j, k = np.divmod(rest, 180)
    i, j, k = i[j > 0], j[j > 0], k[j > 0]  # at theta_d = 0 every phi_d is the same direction pair
    wi, wo = table_position(i + 0.25, j + 0.25, k + 0.25)  # inside the entries' own cells
    assert np.isnan(table.with_interpolation("nearest").eval(wi, wo)).all()
    assert np.isnan(table.eval(*table_position(i, j, k))).all()  # interpolated, at the entries themselves
    s = table.samples()
    assert np.isfinite(s.values).all() and (s.values > 0).all()
    assert len(s) < int(np.all(raw >= 0, axis=0).sum())


def test_samples_come_from_valid_entries_only():
    values = np.full((90, 90, 180, 3), -1.0)
    values[10] = 0.5  # only theta_h index 10 is valid
    s = merl.MerlSource(values).samples()
    h = (s.wi + s.wo) / np.linalg.norm(s.wi + s.wo, axis=1, keepdims=True)
    np.testing.assert_allclose(np.arccos(np.clip(h[:, 2], -1, 1)), (10 / 90) ** 2 * math.pi / 2, atol=1e-9)
    assert len(s) > 0 and (s.values == 0.5).all()
    wi, wo = table_position(40.5, 30.5, 60.5)  # a cell whose eight corners are all invalid
    assert np.isnan(merl.MerlSource(values).eval(wi, wo)).all()


def test_linear_renormalises_over_valid_neighbours():
    values = np.ones((90, 90, 180, 3))
    values[40, 30, 61] = -1.0  # one invalid corner of the cell (40..41, 30..31, 60..61)
    values[41] *= 3.0
    source = merl.MerlSource(values)
    wi, wo = table_position(40.5, 30.5, 60.5)
    # Corners with weight 1/8 each: three at theta_h index 40 (value 1), four at 41 (value 3).
    assert source.eval(wi, wo) == pytest.approx([(3 * 1 + 4 * 3) / 7] * 3, rel=1e-6)


def test_below_the_horizon_is_nan(table):
    wi, wo = spherical(np.radians([30.0, 100.0]), 0.0), spherical(np.radians([100.0, 30.0]), 0.0)
    assert np.isnan(table.eval(wi, wo)).all()


def test_sample_weights_are_the_cells_measure():
    source = merl.MerlSource(np.full((ENTRIES, 3), 0.25))
    s = source.samples()
    assert s.weights.sum() == pytest.approx(4 * math.pi**2, rel=2e-3)  # both hemispheres
    # f cos cos integrated over both hemispheres: f pi^2 for a constant f.
    integral = np.sum(s.weights * s.values[:, 0] * s.wi[:, 2] * s.wo[:, 2])
    assert integral == pytest.approx(0.25 * math.pi**2, rel=5e-4)
    # One cell by hand: theta_h in [(2.5/90)^2, (3.5/90)^2] pi/2, theta_d in [9.5, 10.5] pi/180.
    a, b = (2.5 / 90) ** 2 * math.pi / 2, (3.5 / 90) ** 2 * math.pi / 2
    c, d = 9.5 * math.pi / 180, 10.5 * math.pi / 180
    cell = (4 * (math.cos(a) - math.cos(b)) * 0.5 * (math.sin(d) ** 2 - math.sin(c) ** 2)
            * (2 * math.pi / 180) * (2 * math.pi))
    wi, wo = table_position(3, 10, 5)
    at = np.flatnonzero(np.all(np.isclose(s.wi, wi, atol=1e-12) & np.isclose(s.wo, wo, atol=1e-12), axis=1))
    assert len(at) == 1 and s.weights[at[0]] == pytest.approx(cell, rel=1e-12)


def test_stratified_subset_keeps_the_measure(table):
    full, part = table.samples(), table.samples(10_000, seed=3)
    assert abs(len(part) - 10_000) <= 1
    assert part.weights.sum() == pytest.approx(full.weights.sum(), rel=1e-12)


def test_all_samples_are_made_once_while_held(table):
    # A fit asks for all samples and then for its subset: the second call reuses the first
    # set while it is held, and the source keeps nothing alive once it is dropped.
    full = table.samples()
    assert table.samples() is full
    part = table.samples(5_000, seed=1)
    index = np.flatnonzero(np.isin(full.wi[:, 0], part.wi[:, 0]))
    assert len(index) >= len(part)
    values = full.values.copy()
    del full, part
    again = table.samples()
    np.testing.assert_array_equal(again.values, values)


def test_writer_output_is_the_reference_layout(tmp_path, table, raw):
    out = tmp_path / "copy.binary"
    merl.save(table, out)
    data = out.read_bytes()
    assert len(data) == FILE_BYTES and struct.unpack("<3i", data[:12]) == (90, 90, 180)
    planes = np.frombuffer(data[12:], dtype="<f8").reshape(3, ENTRIES)
    invalid = np.any(raw < 0, axis=0)
    assert (planes[:, invalid] == -1.0).all()
    for c in range(3):  # raw values come back to float32 precision
        np.testing.assert_allclose(planes[c, ~invalid], raw[c, ~invalid], rtol=2**-23)
    np.testing.assert_array_equal(merl.load(out).values(), table.values())


def test_writer_samples_any_source_at_the_table_positions(tmp_path):
    stack = Stack.linear([Lobe.make("lambert", [0.3, 0.5, 0.7])])
    out = tmp_path / "lambert.binary"
    merl.save(StackSource(stack), out)
    planes = np.frombuffer(out.read_bytes()[12:], dtype="<f8").reshape(3, 90, 90, 180)
    # Entry (10, 20, 30) is above the horizon; entry (89, 89, 0) has wo below it.
    for c, rho in enumerate((0.3, 0.5, 0.7)):
        assert planes[c, 10, 20, 30] * SCALES[c] == pytest.approx(rho / math.pi, rel=1e-12)
    assert (planes[:, 89, 89, 0] == -1.0).all()
    two = Stack.linear([Lobe.make("lambert", [0.3, 0.5])])
    with pytest.raises(SourceError, match="a MERL table holds 3 channels"):
        merl.save(StackSource(two), tmp_path / "two.binary")


def test_load_memory_stays_near_the_table(table_file):
    tracemalloc.start()
    try:
        source = merl.load(table_file)
        current, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert source.values().dtype == np.float32
    table_bytes = ENTRIES * 3 * 4
    assert current < 1.2 * table_bytes and peak < 1.6 * table_bytes


# -- refusals ---------------------------------------------------------------------------------


def _header_file(tmp_path, dims, size=None, name="bad.binary"):
    path = tmp_path / name
    with open(path, "wb") as f:
        f.write(struct.pack("<3i", *dims))
        f.truncate(FILE_BYTES if size is None else size)  # sparse: zeros, nothing written
    return path


@pytest.mark.parametrize("dims, size, message", [
    ((90, 90, 180), FILE_BYTES - 8, "truncated: 34992004 bytes, a 90 x 90 x 180 MERL table needs 34992012"),
    ((90, 90, 180), FILE_BYTES + 3, "3 unexpected bytes after the table"),
    ((90, 90, 180), 7, "truncated: 7 bytes, shorter than the 12-byte header"),
    ((180, 90, 90), None, "hold 1458000 entries in another order"),
    ((90, 90, 181), None, "header dimensions (90, 90, 181) are not a MERL table's (90, 90, 180)"),
    ((-90, -90, 180), None, "dimensions must be positive"),
    ((2**31 - 1, 2**31 - 1, 2**31 - 1), None, "do not fit them either"),
    ((1509949440, 1509949440, -1275068416), None, "byte-swapped: a big-endian file"),
])
def test_malformed_headers_and_lengths(tmp_path, dims, size, message):
    path = _header_file(tmp_path, dims, size)
    tracemalloc.start()
    try:
        with pytest.raises(SourceError) as info:
            merl.load(path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert str(info.value).startswith(f"{path}: ") and message in str(info.value)
    assert peak < 1 << 20  # refused before any table was allocated


def test_dims_consistent_with_the_length_are_still_refused(tmp_path):
    path = _header_file(tmp_path, (10, 10, 10), 12 + 3 * 1000 * 8)
    with pytest.raises(SourceError, match=r"\(10, 10, 10\) are not a MERL table's .*fit that size"):
        merl.load(path)


@pytest.mark.parametrize("bad, what", [(np.nan, "is NaN"), (np.inf, "is infinite"), (-np.inf, "is infinite")])
def test_non_finite_values(tmp_path, raw, bad, what):
    broken = raw.copy()
    broken[1, 5 * 90 * 180 + 7 * 180 + 11] = bad  # green, entry (5, 7, 11)
    path = write_table(tmp_path / "nan.binary", broken)
    with pytest.raises(SourceError, match=rf"nan.binary: green value at table entry \(theta_h 5, theta_d 7, "
                                          rf"phi_d 11\) {what}"):
        merl.load(path)


def test_values_beyond_float32(tmp_path):
    broken = np.ones((3, ENTRIES))
    broken[2, 3] = 1e300
    with pytest.raises(SourceError, match=r"blue value at table entry \(theta_h 0, theta_d 0, phi_d 3\) is beyond"):
        merl.load(write_table(tmp_path / "big.binary", broken))


def test_missing_and_irregular_files(tmp_path):
    with pytest.raises(SourceError, match="nowhere.binary: file not found"):
        merl.load(tmp_path / "nowhere.binary")
    (tmp_path / "folder.binary").mkdir()
    with pytest.raises(SourceError, match="folder.binary: cannot read: Is a directory"):
        merl.load(tmp_path / "folder.binary")
    with pytest.raises(SourceError, match="unknown interpolation 'cubic'"):
        merl.load(tmp_path / "nowhere.binary", interpolation="cubic")


# -- mirror pairs -----------------------------------------------------------------------------


@pytest.mark.parametrize("positions", ["corners", "centres"])
def test_mirror_pairs_are_each_others_mirror_images(positions):
    """``SampleSet.mirror`` against the samples' own directions: every sample whose mirror image
    (M wo, M wi), M the mirror y -> -y, is a sample of the set is paired with it, and no other.
    A few theta_h rows valid, with holes that leave some samples without their partner."""
    values = np.full((90, 90, 180, 3), -1.0)
    rng = np.random.default_rng(3)
    values[20:23] = rng.uniform(0.1, 1.0, (3, 90, 180, 3))
    values[21, 40:50, 100:110] = -1.0  # partners of phi_d 70..79 (or 69..79) gone
    values[:, 0] = -1.0  # at theta_d = 0 every phi_d entry has the same directions
    s = merl.MerlSource(values, positions=positions).samples()
    partner = s.mirror()

    def keys(wi, wo):
        return [tuple(k) for k in np.round(np.concatenate([wi, wo], axis=1), 9)]

    where = {k: n for n, k in enumerate(keys(s.wi, s.wo))}
    mirror = np.array([1.0, -1.0, 1.0])
    expected = np.array([where.get(k, -1) for k in keys(s.wo * mirror, s.wi * mirror)])
    np.testing.assert_array_equal(partner, expected)
    own = np.arange(len(s))
    paired = partner >= 0
    assert np.all(partner[partner[paired]] == own[paired])
    alone = int(np.sum(~paired))
    assert 0.97 * len(s) < np.sum(paired) < len(s) and alone >= 100
    # At corners phi_d = 90 degrees is its own mirror image (reciprocity, then M), centres have none.
    assert np.any(partner == own) == (positions == "corners")


def test_subsets_know_no_mirror_pairs(table):
    s = table.samples()
    assert s.mirror is not None and table.samples(1000).mirror is None
