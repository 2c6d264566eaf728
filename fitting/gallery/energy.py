"""Energy of the gallery's presets: the maximum directional albedo of every channel, kept in a
table beside the fits (``max_albedo.json``) because computing it for all of them takes minutes.

:func:`fitting.albedo.max_albedo` of one preset takes about 0.4 s (a 2-core machine loaded by
other jobs; 0.16 s for a Lafortune fit, 0.9 s for a sharp Cook-Torrance one), and the 1,116
presets took 6 min 15 s on two processes there: too long for a listing, so ``python -m fitting
gallery --update-energy`` computes the table once and tests/fitting/test_gallery.py checks that
it covers every preset and agrees with a fresh computation of a sample of them. A preset whose
maximum albedo exceeds 1 (beyond the quadrature's tolerance) in some channel does not conserve
energy; it is marked, never rescaled.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterable
from functools import cache
from pathlib import Path

from .. import albedo
from ..files import write_atomic
from . import GalleryError, Preset, find, presets

TABLE = Path(__file__).resolve().parent / "max_albedo.json"
FORMAT = "brdf-workbench/gallery-max-albedo"
#: Digits kept in the table: the quadrature is good to about 1e-3.
DIGITS = 6


def compute(preset: Preset) -> albedo.MaxAlbedo:
    return albedo.max_albedo(preset.stack)


def exceeds(result: albedo.MaxAlbedo) -> list[int]:
    """The channels whose maximum albedo is above 1 (beyond the quadrature's tolerance)."""
    return [c for c, v in enumerate(result.values) if v > 1.0 + albedo.ENERGY_TOLERANCE]


def _record(name: str) -> tuple[str, dict]:
    result = compute(find(name))
    return name, {"max_albedo": [float(f"{v:.{DIGITS}g}") for v in result.values],
                  "theta_deg": [round(t, 2) for t in result.theta_deg]}


def update(path: Path = TABLE, workers: int | None = None,
           progress: Callable[[int, int], None] | None = None) -> int:
    """Compute every available preset's maximum albedo and write the table; the number written."""
    # Imported here: multiprocessing's import is a tenth of a second of every command's start
    # (the CLI loads this module), and only this recomputation needs it.
    from concurrent.futures import ProcessPoolExecutor

    names = [p.name for p in presets() if p.available]
    workers = workers or max(1, min(4, os.cpu_count() or 1))
    records = {}
    with ProcessPoolExecutor(workers) as pool:
        for name, record in pool.map(_record, names, chunksize=8):
            records[name] = record
            if progress:
                progress(len(records), len(names))
    text = dumps(records)
    write_atomic(path, lambda f: f.write(text.encode("ascii")))
    return len(records)


def dumps(records: dict[str, dict]) -> str:
    """The table's text: JSON with one preset per line (diffs show which presets changed)."""
    head = json.dumps({"format": FORMAT, "version": 1,
                       "about": "maximum directional albedo per channel (red, green, blue) of every gallery "
                                "preset, fitting.albedo.max_albedo; written by python -m fitting gallery "
                                "--update-energy"})
    body = ",\n".join(f"  {json.dumps(name)}: {json.dumps(record)}" for name, record in records.items())
    return head[:-1] + ', "presets": {\n' + body + "\n}}\n"


@cache
def _table(path: Path = TABLE) -> dict[str, albedo.MaxAlbedo]:
    try:
        document = json.loads(path.read_text())
    except FileNotFoundError:
        raise GalleryError(f"{path.name}: missing; write it with python -m fitting gallery --update-energy") from None
    if document.get("format") != FORMAT:
        raise GalleryError(f"{path.name}: not a {FORMAT} table")
    return {name: albedo.MaxAlbedo(tuple(r["max_albedo"]), tuple(r["theta_deg"]), (0.0,) * len(r["theta_deg"]))
            for name, r in document["presets"].items()}


def max_albedo(preset: Preset) -> albedo.MaxAlbedo:
    """The preset's maximum albedo per channel from the table (every gallery preset is isotropic,
    so the azimuth is 0); :class:`GalleryError` for a preset without lobes or a stale table."""
    if not preset.available:
        raise GalleryError(f"{preset.name}: {preset.model.name} is not in the lobe library")
    try:
        return _table()[preset.name]
    except KeyError:
        raise GalleryError(f"{preset.name}: not in {TABLE.name}; update it with "
                           f"python -m fitting gallery --update-energy") from None


def table_names() -> Iterable[str]:
    return _table().keys()


__all__ = ["TABLE", "compute", "exceeds", "max_albedo", "table_names", "update"]
