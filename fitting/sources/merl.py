"""MERL BRDF database tables (``.binary``): reading, lookups and writing (docs/sources.md).

W. Matusik, H. Pfister, M. Brand, L. McMillan, "A data-driven reflectance model", SIGGRAPH
2003, and the layout its reference reader ``BRDFRead.cpp`` defines:

- three little-endian int32, the table's dimensions 90, 90, 180 (theta_h, theta_d, phi_d);
- 3 x 1,458,000 little-endian float64: the red plane, then green, then blue, each in table
  order (entry (i, j, k) at flat index k + 180 (j + 90 i)); f in 1/sr is the stored value times
  1/1500, 1.15/1500 and 1.66/1500 for red, green and blue;
- a negative value marks an entry without a measurement. Such an entry is invalid in all
  three channels: :meth:`MerlSource.eval` gives NaN there and :meth:`MerlSource.samples`
  leaves it out, so it never reaches a fit or a plot as data.

Lookups work in Rusinkiewicz half/difference angles (:mod:`fitting.coords`, whose
:func:`~fitting.coords.merl_angles` documents the index convention). ``nearest`` takes the
entry the reference reader takes, with its formulas and their order of operations:
i = floor(sqrt(theta_h / (pi/2) * 90 * 90)), j = floor(theta_d / (pi/2) * 90),
k = floor(phi_d / pi * 180) after phi_d < 0 -> phi_d + pi (reciprocity), each clamped.
``linear`` (the default) interpolates trilinearly in the same index space, between the entries'
positions: theta_h and theta_d clamp at the first and last entry, phi_d wraps (phi_d = pi is
phi_d = 0), and invalid neighbours drop out with the remaining weights renormalised (NaN when no
neighbour with a positive weight is valid).

Entry positions: the reference reader says which cell a direction falls in (``floor``), not where
in its cell the entry was measured. The documented convention puts entry (i, j, k) at the cell's
lower corner, at integer index coordinates; tables are also written with entries at the cell
centres (i + 1/2, j + 1/2, k + 1/2). Read with the wrong convention, a table's specular peak moves
by half a cell and fits go wrong (a Lambert + GGX 0.1 table written at centres and read at corners
fits 139 times the noise floor, its roughness 5 % off). The data can tell: an isotropic BRDF has
f(theta_h, theta_d, phi_d) = f(theta_h, theta_d, pi - phi_d) (reciprocity and mirror symmetry),
which pairs entry k with 180 - k when entries sit at corners and with 179 - k when they sit at
centres (:func:`detect_positions`). Lookups, samples and their weights, and the writer all follow
the table's ``positions``; ``load(..., positions="auto")`` (the default) takes the detected
convention and the documented one when the data cannot decide.

Loading keeps the table as float32 (17.5 MB), refuses anything but the exact layout before
allocating (the header and the file's length are checked first), and refuses NaN and infinite
values; every refusal is a :class:`~fitting.sources.base.SourceError` naming the file.
"""

from __future__ import annotations

import hashlib
import math
import os
import struct
import weakref
from dataclasses import dataclass
from functools import cache, partial

import numpy as np

from ..coords import (
    MERL_POSITIONS,
    MERL_RES_PHI_D,
    MERL_RES_THETA_D,
    MERL_RES_THETA_H,
    dirs_to_half_diff,
    half_diff_trig_to_dirs,
    merl_axes,
    merl_grid,
    merl_offset,
)
from ..files import write_atomic
from .base import SampleSet, Source, SourceError
from .common import FileReference, open_regular
from .sampling import systematic_subset

DIMS = (MERL_RES_THETA_H, MERL_RES_THETA_D, MERL_RES_PHI_D)
ENTRIES = MERL_RES_THETA_H * MERL_RES_THETA_D * MERL_RES_PHI_D
SCALES = (1.0 / 1500.0, 1.15 / 1500.0, 1.66 / 1500.0)
CHANNEL_NAMES = ("red", "green", "blue")
HEADER_BYTES = 12
FILE_BYTES = HEADER_BYTES + 3 * ENTRIES * 8
INTERPOLATIONS = ("linear", "nearest")
#: Stored value the writer uses for an entry without a valid value (any negative value reads so).
INVALID = -1.0
#: Direction pairs looked up per block: bounds the temporaries of a lookup of millions of pairs.
BLOCK = 1 << 17
#: Entries read per block while loading (a sixth of a plane).
READ_BLOCK = ENTRIES // 6
#: What ``positions`` accepts: a convention, or "auto" to take the one the data supports.
POSITIONS = ("auto", *MERL_POSITIONS)
#: The convention MERL documents, taken when the data cannot decide.
DOCUMENTED_POSITIONS = "corners"
#: :func:`detect_positions` decides when the residuals differ by this many standard errors...
DECISIVE_SIGMAS = 10.0
#: ...and the smaller one is within this factor of what the entries' noise alone gives.
NOISE_FACTOR = 2.0

_HALF_PI = math.pi / 2.0
_STRIDE_H = MERL_RES_THETA_D * MERL_RES_PHI_D
_STRIDE_D = MERL_RES_PHI_D


@dataclass(frozen=True)
class PositionsDetection:
    """Which entry positions a table's data supports (:func:`detect_positions`)."""

    #: "corners", "centres", or "undecided" when the data cannot tell them apart.
    supported: str
    #: RMS relative difference of the entries the mirror symmetry pairs, under each convention.
    residuals: dict[str, float]
    #: RMS relative noise of single entries, from second differences along phi_d.
    noise: float
    #: Entry pairs compared (both valid) under each convention.
    pairs: dict[str, int]

    def choice(self) -> str:
        """The convention to read the table with: the supported one, else the documented one."""
        return self.supported if self.supported in MERL_POSITIONS else DOCUMENTED_POSITIONS

    def facts(self) -> dict:
        """What ``info`` prints: the verdict, both residuals and the noise (4 digits: statistics)."""
        return {"supported": self.supported,
                "mirror_symmetry_residuals": {name: float(f"{value:.4g}") for name, value in self.residuals.items()},
                "entry_noise": float(f"{self.noise:.4g}"), "pairs_compared": dict(self.pairs)}


def _relative_pairs(values: np.ndarray, ok: np.ndarray, lower: slice, upper: slice) -> np.ndarray:
    """(a - b) / mean(a, b) over the pairs of phi_d entries ``lower`` and ``upper`` valid in both."""
    a, b = values[:, :, lower], values[:, :, upper]
    mean = 0.5 * (a + b)
    both = ok[:, :, lower] & ok[:, :, upper] & (mean > 0.0)
    return (a - b)[both] / mean[both]


def detect_positions(table: np.ndarray, valid: np.ndarray) -> PositionsDetection:
    """Where the entries of ``table`` (1458000, C) sit in their cells, from the data.

    An isotropic BRDF has f(phi_d) = f(pi - phi_d), which pairs entry k with 180 - k when entries
    sit at corners and with 179 - k when they sit at centres. Under the right pairing the
    relative difference r = (a - b) / mean(a, b) of a pair (f summed over channels) is the
    measurement noise alone; under the wrong one it also holds the change of f over one phi_d
    step, so mean(r^2) is larger by that change squared: noise is common to both, so the two
    means are compared against their standard errors, not against each other. A convention is
    supported when its mean(r^2) is below the other's by more than :data:`DECISIVE_SIGMAS` of
    those errors and within a factor :data:`NOISE_FACTOR` of what noise alone gives (2 sigma^2,
    sigma^2 from second differences along phi_d: mean(s^2) / 6 for s = (f[k-1] - 2 f[k] +
    f[k+1]) / f[k]); otherwise "undecided" (a table without the symmetry, or one that hardly
    changes with phi_d, such as a Lambertian one)."""
    shape = (MERL_RES_THETA_H, MERL_RES_THETA_D, MERL_RES_PHI_D)
    table = np.asarray(table).reshape(*shape, -1)
    ok = np.asarray(valid, bool).reshape(shape)
    conventions = {name: _mirror_runs(name) for name in ("corners", "centres")}
    # Sums of r^2, r^4 and counts per convention, and of s^2 and its count, over blocks of theta_h
    # rows: the temporaries stay small beside the table.
    sums = {name: np.zeros(3) for name in conventions}
    second = np.zeros(2)
    for start in range(0, MERL_RES_THETA_H, 10):
        rows = slice(start, start + 10)
        block_ok = ok[rows]
        values = np.where(block_ok, table[rows].sum(axis=-1, dtype=np.float64), 0.0)
        for name, (lower, upper) in conventions.items():
            r2 = np.square(_relative_pairs(values, block_ok, lower, upper))
            sums[name] += (r2.sum(), np.square(r2).sum(), len(r2))
        centre = values[:, :, 1:-1]
        triple = block_ok[:, :, :-2] & block_ok[:, :, 1:-1] & block_ok[:, :, 2:] & (centre > 0.0)
        s = (values[:, :, :-2] - 2.0 * centre + values[:, :, 2:])[triple] / centre[triple]
        second += (np.square(s).sum(), len(s))
    means, errors, pairs = {}, {}, {}
    for name, (total, total2, n) in sums.items():
        pairs[name] = int(n)
        means[name] = total / n if n else 0.0
        errors[name] = math.sqrt(max(total2 / n - means[name] ** 2, 0.0) / n) if n > 1 else math.inf
    noise2 = second[0] / second[1] / 6.0 if second[1] else 0.0
    best, other = sorted(means, key=means.get)
    margin = means[other] - means[best]
    supported = best if (margin > DECISIVE_SIGMAS * math.hypot(errors[best], errors[other])
                         and means[best] <= NOISE_FACTOR * 2.0 * noise2) else "undecided"
    return PositionsDetection(supported, {name: math.sqrt(m) for name, m in means.items()},
                              math.sqrt(noise2), pairs)


class MerlSource(Source):
    """A MERL table: ``values`` (1458000, 3) or (90, 90, 180, 3), f in 1/sr in table order,
    NaN or negative where an entry has no valid value (all channels of it then count as invalid).
    ``positions``: where the entries sit in their cells, "corners", "centres" or "auto" (see the
    module docs)."""

    def __init__(self, values: np.ndarray, name: str = "merl", interpolation: str = "linear",
                 file: FileReference | None = None, positions: str = "auto"):
        _check_interpolation(name, interpolation)
        _check_positions(name, positions)
        values = np.asarray(values)
        if values.shape not in ((ENTRIES, 3), (*DIMS, 3)):
            raise SourceError(f"{name}: a MERL table has shape ({ENTRIES}, 3) or {(*DIMS, 3)}, got {values.shape}")
        with np.errstate(over="ignore"):
            table = values.reshape(ENTRIES, 3).astype(np.float32)
        if np.isinf(table).any():
            raise SourceError(f"{name}: {_where_bad(np.isinf(table), 'infinite or beyond the float32 range')}")
        valid = np.all(table >= 0.0, axis=1)  # NaN compares false: invalid too
        table[~valid] = 0.0  # so that interpolation weights, not values, drop invalid entries
        self._init(table, valid, name, interpolation, file, *_resolve_positions(table, valid, positions))

    def _init(self, table: np.ndarray, valid: np.ndarray, name: str, interpolation: str,
              file: FileReference | None, positions: str, detection: PositionsDetection | None,
              sha256: str | None = None) -> None:
        self._table, self._valid = table, valid
        #: The sha256 of the bytes the table was read from, None for a table made in memory.
        self._sha256 = sha256
        self.name, self.interpolation, self._file = name, interpolation, file
        #: The convention the table is read with, and the detection it came from (None: given).
        self.positions, self.detection = positions, detection
        self.channel_names = CHANNEL_NAMES
        #: The last set of all samples, while someone holds it (a fit asks for all samples, then
        #: for its subset of them): remade only after it is dropped, never kept alive here.
        self._everything: weakref.ref[SampleSet] | None = None

    def with_interpolation(self, interpolation: str) -> MerlSource:
        """The same table (shared, not copied) looked up with ``interpolation``."""
        _check_interpolation(self.name, interpolation)
        other = object.__new__(MerlSource)
        other._init(self._table, self._valid, self.name, interpolation, self._file, self.positions,
                    self.detection, self._sha256)
        return other

    @property
    def isotropic(self) -> bool:
        return True

    @property
    def valid_entries(self) -> np.ndarray:
        """(1458000,) bool: which entries hold a measurement."""
        return self._valid.copy()

    def values(self) -> np.ndarray:
        """The table (1458000, 3) float32 in table order, NaN where an entry is invalid."""
        out = self._table.copy()
        out[~self._valid] = np.nan
        return out

    # -- lookups ------------------------------------------------------------------------------

    def eval(self, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
        wi, wo = np.broadcast_arrays(np.asarray(wi, dtype=np.float64), np.asarray(wo, dtype=np.float64))
        shape = wi.shape[:-1]
        wi, wo = wi.reshape(-1, 3), wo.reshape(-1, 3)
        out = np.full((len(wi), 3), np.nan)
        lookup = self._nearest if self.interpolation == "nearest" else self._linear
        for start in range(0, len(wi), BLOCK):
            block = slice(start, start + BLOCK)
            a, b = wi[block], wo[block]
            above = (a[:, 2] > 0.0) & (b[:, 2] > 0.0)
            if above.all():
                out[block] = lookup(a, b)
            elif above.any():
                out[start + np.flatnonzero(above)] = lookup(a[above], b[above])
        return out.reshape(*shape, 3)

    def _nearest(self, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
        index = reference_index(*_angles(wi, wo))
        values = self._table.take(index, axis=0).astype(np.float64)
        values[~self._valid.take(index)] = np.nan
        return values

    def _linear(self, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
        theta_h, theta_d, phi_d = _angles(wi, wo)
        offset = merl_offset(self.positions)  # continuous index of the entries' positions
        h0, h1, fh = _clamped_axis(np.sqrt(theta_h / _HALF_PI * MERL_RES_THETA_H * MERL_RES_THETA_H) - offset,
                                   MERL_RES_THETA_H)
        d0, d1, fd = _clamped_axis(theta_d / _HALF_PI * MERL_RES_THETA_D - offset, MERL_RES_THETA_D)
        p0, p1, fp = _periodic_axis(phi_d / math.pi * MERL_RES_PHI_D - offset, MERL_RES_PHI_D)
        # float32 throughout: the table is float32, and take(out=) gathers several times faster.
        n = len(theta_h)
        acc = np.zeros((n, 3), dtype=np.float32)
        gathered = np.empty((n, 3), dtype=np.float32)
        total = np.zeros(n, dtype=np.float32)
        for ih, wh in ((h0 * _STRIDE_H, 1.0 - fh), (h1 * _STRIDE_H, fh)):
            for jd, wd in ((d0 * _STRIDE_D, 1.0 - fd), (d1 * _STRIDE_D, fd)):
                base, w_hd = ih + jd, wh * wd
                for kp, wp in ((p0, 1.0 - fp), (p1, fp)):
                    index = base + kp
                    w = (w_hd * wp).astype(np.float32) * self._valid.take(index)
                    self._table.take(index, axis=0, out=gathered)
                    gathered *= w[:, None]
                    acc += gathered
                    total += w
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(total[:, None] > 0.0, acc.astype(np.float64) / total[:, None], np.nan)

    # -- the rest of the Source interface ---------------------------------------------------------

    def samples(self, count: int | None = None, seed: int = 0) -> SampleSet:
        """The valid entries with both directions above the horizon, at their table positions
        (:func:`fitting.coords.merl_angles` for the table's ``positions``, phi_h = 0). An entry is
        a point sample there; its weight is the measure 4 cos(theta_d) sin(theta_h) sin(theta_d)
        d theta_h d theta_d d phi_d d phi_h of the cell around it, integrated exactly: half-way to
        its neighbours in index space when entries sit at corners (clipped to [0, 90] for
        theta_h and theta_d: theta_h from ((i - 1/2)/90)^2 pi/2 to ((i + 1/2)/90)^2 pi/2, the
        sqrt-warped spacing), the cell [i, i + 1] itself when they sit at centres; phi_d's pi/180
        is doubled (phi_d and phi_d + pi are one entry) and phi_h integrated over 2 pi. The
        weights add up to the measure of the two hemispheres, 4 pi^2, within 0.1 %, and integrate
        cos(theta_i) cos(theta_o) to within 0.02 %."""
        everything = self._everything() if self._everything is not None else None
        if everything is None:
            key = (self._sha256, self.positions) if self._sha256 else None
            everything = _SAMPLE_SETS.get(key) if key else None
            if everything is None:
                everything = self._all_samples()
                if key:
                    _SAMPLE_SETS[key] = everything
            self._everything = weakref.ref(everything)
        return systematic_subset(everything, count, seed)

    def _all_samples(self) -> SampleSet:
        above, weights = _cell_geometry(self.positions)
        index = np.flatnonzero(self._valid & above)
        i, rest = np.divmod(index, _STRIDE_H)
        j, k = np.divmod(rest, _STRIDE_D)
        theta_h, theta_d, phi_d = merl_axes(self.positions)
        wi, wo = half_diff_trig_to_dirs(np.cos(theta_h)[i], np.sin(theta_h)[i], np.cos(theta_d)[j],
                                        np.sin(theta_d)[j], np.cos(phi_d)[k], np.sin(phi_d)[k])
        return SampleSet(wi, wo, self._table[index].astype(np.float64), weights[index],
                         mirror=partial(_mirror_samples, index, k.astype(np.int16), self.positions))

    def reference(self) -> dict:
        reference = self._file.reference() if self._file else {"kind": "merl", "name": self.name}
        return {**reference, "positions": self.positions,
                "positions_from": "given" if self.detection is None else
                ("data" if self.detection.supported in MERL_POSITIONS else "documented (data undecided)")}

    def describe(self) -> dict:
        valid = int(self._valid.sum())
        ranges = {}
        for c, channel in enumerate(self.channel_names):
            column = self._table[self._valid, c]
            ranges[channel] = [float(column.min()), float(column.max())] if valid else None
        return {**super().describe(), "format": "MERL .binary",
                "table": "90 theta_h (sqrt-spaced) x 90 theta_d x 180 phi_d (reciprocity-folded)",
                "valid_entries": valid, "invalid_entries": ENTRIES - valid,
                "interpolation": self.interpolation, "positions": self.positions,
                "positions_from": self.reference()["positions_from"],
                "positions_detected": (self.detection or detect_positions(self._table, self._valid)).facts(),
                "value_range": ranges}


def _check_interpolation(name: str, interpolation: str) -> None:
    if interpolation not in INTERPOLATIONS:
        raise SourceError(f"{name}: unknown interpolation {interpolation!r} (known: {', '.join(INTERPOLATIONS)})")


def _check_positions(name: str, positions: str) -> None:
    if positions not in POSITIONS:
        raise SourceError(f"{name}: unknown entry positions {positions!r} (known: {', '.join(POSITIONS)})")


#: Detections by the sha256 of the file read (the last DETECTIONS_KEPT): a table loaded again in
#: one process (a refit from the panel, a script's loop over fits) is not examined again.
_DETECTIONS: dict[str, PositionsDetection] = {}
DETECTIONS_KEPT = 8
#: Sets of all samples by (sha256, positions) while some source or fit holds them: sources of
#: one file share theirs, and with it what fits derived from it (its memo).
_SAMPLE_SETS: weakref.WeakValueDictionary[tuple[str, str], SampleSet] = weakref.WeakValueDictionary()


def _resolve_positions(table: np.ndarray, valid: np.ndarray, positions: str, sha256: str | None = None
                       ) -> tuple[str, PositionsDetection | None]:
    """(the convention to read with, the detection it came from or None when it was given);
    ``sha256``: the file's, whose detection is made once."""
    if positions != "auto":
        return positions, None
    detection = _DETECTIONS.get(sha256) if sha256 else None
    if detection is None:
        detection = detect_positions(table, valid)
        if sha256:
            if len(_DETECTIONS) >= DETECTIONS_KEPT:
                del _DETECTIONS[next(iter(_DETECTIONS))]
            _DETECTIONS[sha256] = detection
    return detection.choice(), detection


def _angles(wi: np.ndarray, wo: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """theta_h, theta_d and phi_d folded into [0, pi] as the reference reader folds it."""
    theta_h, _, theta_d, phi_d = dirs_to_half_diff(wi, wo)
    return theta_h, theta_d, np.where(phi_d < 0.0, phi_d + math.pi, phi_d)


def reference_index(theta_h: np.ndarray, theta_d: np.ndarray, phi_d: np.ndarray) -> np.ndarray:
    """Flat table index of the entry BRDFRead.cpp looks up (phi_d already folded into [0, pi])."""
    i = np.sqrt(np.maximum(theta_h, 0.0) / _HALF_PI * MERL_RES_THETA_H * MERL_RES_THETA_H)
    j = theta_d / _HALF_PI * MERL_RES_THETA_D
    k = phi_d / math.pi * MERL_RES_PHI_D
    # Truncation is the reference's int(); clipping first keeps huge values from overflowing.
    i = np.clip(i, 0, MERL_RES_THETA_H - 1).astype(np.int64)
    j = np.clip(j, 0, MERL_RES_THETA_D - 1).astype(np.int64)
    k = np.clip(k, 0, MERL_RES_PHI_D - 1).astype(np.int64)
    return k + _STRIDE_D * j + _STRIDE_H * i


def _clamped_axis(u: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Neighbours and weight of the upper one for continuous index u >= 0 on n entries."""
    u = np.clip(u, 0.0, n - 1)
    lower = np.minimum(np.floor(u), n - 2)
    return lower.astype(np.int64), lower.astype(np.int64) + 1, _snapped(u - lower)


def _periodic_axis(u: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    u = np.mod(u, n)  # centres start half an entry in: phi_d = 0 lies between the last and the first
    lower = np.minimum(np.floor(u), n - 1)
    i0 = lower.astype(np.int64)
    return i0, (i0 + 1) % n, _snapped(u - lower)


def mirror_phi_d(positions: str) -> np.ndarray:
    """Per phi_d entry k, the entry at pi - phi_d (180 - k at corners, 179 - k at centres), or -1
    where that is not in the table: k = 0 at corners, whose pi - phi_d is pi, the entry itself
    for the data (phi_d and phi_d + pi are one entry) but the swapped directions (wo, wi)."""
    k = np.arange(MERL_RES_PHI_D)
    if positions == "centres":
        return MERL_RES_PHI_D - 1 - k
    return np.where(k == 0, -1, MERL_RES_PHI_D - k)


def _mirror_runs(positions: str) -> tuple[slice, slice]:
    """The pairs of :func:`mirror_phi_d` as two slices of phi_d entries, the lower entries k of
    the pairs ascending and their partners descending (views, where index arrays would copy a
    table's rows): corners k = 1..89 with 179..91 (0 and 90 have no other partner), centres
    k = 0..89 with 179..90."""
    partner = mirror_phi_d(positions)
    lower = np.flatnonzero(partner > np.arange(MERL_RES_PHI_D))
    upper = partner[lower]
    if not (np.all(np.diff(lower) == 1) and np.all(np.diff(upper) == -1)):
        raise AssertionError(f"the {positions} pairs of phi_d entries are not two runs")
    return (slice(int(lower[0]), int(lower[-1]) + 1),
            slice(int(upper[0]), int(upper[-1]) - 1 if upper[-1] > 0 else None, -1))


def _mirror_samples(index: np.ndarray, k: np.ndarray, positions: str) -> np.ndarray:
    """``SampleSet.mirror`` of the samples at the table entries ``index`` (their phi_d entries
    ``k``): the sample at each one's phi_d -> pi - phi_d, -1 where that entry is not a sample.
    At phi_h = 0 that entry's directions are (M wo, M wi), M the mirror y -> -y
    (fitting.coords.half_diff_trig_to_dirs)."""
    sample = np.full(ENTRIES + 1, -1, np.int32)  # the sample at each entry; the last: "none"
    sample[index] = np.arange(len(index), dtype=np.int32)
    mirrored = mirror_phi_d(positions)[k]
    return sample[np.where(mirrored >= 0, index - k + mirrored, ENTRIES)]


def _snapped(frac: np.ndarray) -> np.ndarray:
    """Fractions within 1e-9 of 0 or 1 made exact: at an entry's own position (which comes back
    from the direction vectors a rounding error away) a neighbour keeps no weight, so an invalid
    entry reads as NaN there rather than as its neighbour's value."""
    return np.where(frac < 1e-9, 0.0, np.where(frac > 1.0 - 1e-9, 1.0, frac))


@cache
def _cell_geometry(positions: str) -> tuple[np.ndarray, np.ndarray]:
    """Per entry: whether its position is above the horizon, and the measure of its cell."""
    index_edges = np.clip(np.arange(MERL_RES_THETA_H + 1) - 0.5 + merl_offset(positions), 0.0, MERL_RES_THETA_H)
    index_edges[-1] = MERL_RES_THETA_H  # the last entry's cell reaches pi/2: nothing lies beyond it
    edges_h = (index_edges / MERL_RES_THETA_H) ** 2 * _HALF_PI
    edges_d = index_edges / MERL_RES_THETA_D * _HALF_PI
    w_h = np.cos(edges_h[:-1]) - np.cos(edges_h[1:])  # integral of sin(theta_h)
    w_d = 0.5 * (np.sin(edges_d[1:]) ** 2 - np.sin(edges_d[:-1]) ** 2)  # of cos(theta_d) sin(theta_d)
    w_p = 2.0 * math.pi / MERL_RES_PHI_D
    weights = np.broadcast_to((4.0 * 2.0 * math.pi * w_p) * w_h[:, None, None] * w_d[None, :, None],
                              DIMS).ravel()
    # The heights of wi and wo at the entries' positions (phi_h = 0: the half-frame rotation of
    # fitting.coords, from per-axis trigonometry, as merl_grid computes them) without the grid.
    theta_h, theta_d, phi_d = merl_axes(positions)
    cos_h, sin_h = np.cos(theta_h)[:, None, None], np.sin(theta_h)[:, None, None]
    z = np.cos(theta_d)[None, :, None] * cos_h
    x = (np.sin(theta_d)[None, :, None] * np.cos(phi_d)[None, None, :]) * sin_h
    return ((z - x > 0.0) & (z + x > 0.0)).ravel(), weights


def _where_bad(bad: np.ndarray, what: str) -> str:
    """'red value at entry (i, j, k) is WHAT (and N more)' for a (1458000, C) or (1458000,) mask."""
    flat = np.flatnonzero(bad)
    entry, channel = divmod(int(flat[0]), bad.shape[1]) if bad.ndim == 2 else (int(flat[0]), None)
    i, rest = divmod(entry, _STRIDE_H)
    j, k = divmod(rest, _STRIDE_D)
    label = f"{CHANNEL_NAMES[channel]} value" if channel is not None else "value"
    more = f" (and {flat.size - 1} more)" if flat.size > 1 else ""
    return f"{label} at table entry (theta_h {i}, theta_d {j}, phi_d {k}) is {what}{more}"


# -- reading ----------------------------------------------------------------------------------


def load(path: str | os.PathLike, interpolation: str = "linear", positions: str = "auto") -> MerlSource:
    """The MERL table in the file at ``path``; :class:`SourceError` naming the file and the problem
    when it is not exactly the reference layout (header, length, finite values). ``positions``:
    where the entries sit in their cells (module docs); "auto" takes what the data supports."""
    name = os.fspath(path)
    _check_interpolation(name, interpolation)
    _check_positions(name, positions)
    with open_regular(path) as (f, size):  # the length is checked against the header before allocating
        header = f.read(HEADER_BYTES)
        if len(header) < HEADER_BYTES:
            raise SourceError(f"{name}: truncated: {size} bytes, shorter than the {HEADER_BYTES}-byte header "
                              f"of a MERL table")
        _check_header(name, struct.unpack("<3i", header), size)
        # The file's hash (its reference in a stack file) from the bytes read here: one pass.
        digest = hashlib.sha256(header)
        table = np.empty((ENTRIES, 3), dtype=np.float32)
        buffer = bytearray(READ_BLOCK * 8)
        block = np.frombuffer(buffer, dtype="<f8")
        for c, scale in enumerate(SCALES):
            for start in range(0, ENTRIES, READ_BLOCK):  # in blocks: no float64 copy of a whole plane
                if f.readinto(buffer) != len(buffer):  # the file shrank while being read
                    raise SourceError(f"{name}: truncated while reading the {CHANNEL_NAMES[c]} plane")
                digest.update(buffer)
                finite = np.isfinite(block)
                if not finite.all():
                    bad = np.zeros((ENTRIES, 3), dtype=bool)
                    bad[start:start + READ_BLOCK, c] = ~finite
                    kind = "NaN" if np.isnan(block).any() else "infinite"
                    raise SourceError(f"{name}: {_where_bad(bad, kind)}")
                np.multiply(block, scale, out=block)
                with np.errstate(over="ignore"):  # beyond float32 becomes inf, refused below
                    table[start:start + READ_BLOCK, c] = block
    if np.isinf(table).any():
        raise SourceError(f"{name}: {_where_bad(np.isinf(table), 'beyond the float32 range')}")
    valid = np.all(table >= 0.0, axis=1)
    table[~valid] = 0.0
    source = object.__new__(MerlSource)
    sha256 = digest.hexdigest()
    source._init(table, valid, os.path.basename(name), interpolation, FileReference("merl", path, sha256),
                 *_resolve_positions(table, valid, positions, sha256), sha256=sha256)
    return source


def _check_header(name: str, dims: tuple[int, int, int], size: int) -> None:
    if dims == DIMS:
        if size < FILE_BYTES:
            raise SourceError(f"{name}: truncated: {size} bytes, a 90 x 90 x 180 MERL table needs {FILE_BYTES} "
                              f"(a 12-byte header and 3 x {ENTRIES} float64)")
        if size > FILE_BYTES:
            raise SourceError(f"{name}: {size - FILE_BYTES} unexpected bytes after the table "
                              f"(a MERL table is exactly {FILE_BYTES} bytes)")
        return
    shown = f"header dimensions ({dims[0]}, {dims[1]}, {dims[2]})"
    if struct.unpack(">3i", struct.pack("<3i", *dims)) == DIMS:
        raise SourceError(f"{name}: {shown} are (90, 90, 180) byte-swapped: a big-endian file; MERL tables "
                          f"are little-endian")
    if min(dims) <= 0:
        raise SourceError(f"{name}: {shown}: dimensions must be positive; a MERL table's are (90, 90, 180)")
    entries = dims[0] * dims[1] * dims[2]  # Python ints: no overflow, whatever the header says
    fits = HEADER_BYTES + 3 * 8 * entries == size
    length = (f"the file's {size} bytes fit that size" if fits
              else f"and the file's {size} bytes do not fit them either")
    if entries == ENTRIES:
        raise SourceError(f"{name}: {shown} hold {ENTRIES} entries in another order; the reference "
                          f"layout is (90, 90, 180) (theta_h, theta_d, phi_d)")
    raise SourceError(f"{name}: {shown} are not a MERL table's (90, 90, 180); {length}")


# -- writing ----------------------------------------------------------------------------------


def tabulate(source: Source, positions: str = DOCUMENTED_POSITIONS) -> np.ndarray:
    """``source`` at every MERL table position (:func:`fitting.coords.merl_grid` for
    ``positions``, phi_h = 0: anisotropic sources are sampled in that one azimuth), (1458000, C),
    NaN where invalid."""
    wi, wo = merl_grid(positions)
    out = np.empty((ENTRIES, source.channels))
    for start in range(0, ENTRIES, BLOCK):
        block = slice(start, start + BLOCK)
        out[block] = source.eval(wi[block], wo[block])
    return out


def save(source: Source, path: str | os.PathLike, positions: str = DOCUMENTED_POSITIONS) -> None:
    """Write ``source`` (three channels, read as red, green, blue) as a MERL ``.binary`` file that
    the reference reader accepts, atomically, evaluated at the entry ``positions`` ("corners", the
    documented convention, or "centres"). Entries where the source has no valid value, or a
    negative one, are written as -1 in all three planes. A MERL source whose table already sits
    at those positions is copied as it is."""
    if positions not in MERL_POSITIONS:
        raise SourceError(f"{os.fspath(path)}: entry positions must be one of {MERL_POSITIONS}, got {positions!r}")
    if isinstance(source, MerlSource) and source.positions == positions:
        values = source.values()
    else:
        if source.channels != 3:
            raise SourceError(f"{os.fspath(path)}: a MERL table holds 3 channels (red, green, blue); "
                              f"{source.name} has {source.channels}")
        values = tabulate(source, positions)
    with np.errstate(invalid="ignore"):
        invalid = ~np.all(values >= 0.0, axis=1)
    values = values.astype(np.float64)  # divided in float32, a float32 table would not read back exactly
    planes = [np.where(invalid, INVALID, values[:, c] / scale).astype("<f8") for c, scale in enumerate(SCALES)]
    header = struct.pack("<3i", *DIMS)

    def write(f) -> None:
        f.write(header)
        for plane in planes:
            f.write(plane.tobytes())

    write_atomic(path, write)


__all__ = [
    "CHANNEL_NAMES",
    "DIMS",
    "ENTRIES",
    "FILE_BYTES",
    "INTERPOLATIONS",
    "POSITIONS",
    "SCALES",
    "MerlSource",
    "PositionsDetection",
    "detect_positions",
    "load",
    "reference_index",
    "save",
    "tabulate",
]
