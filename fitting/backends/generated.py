"""The generated files checked in under ``osl/`` and ``glsl/``, and the check that they are
current (a test fails when a lobe changes and nobody regenerated them)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from ..files import write_atomic
from . import glsl, osl

#: Path relative to the repository root -> function producing its text.
FILES: dict[str, Callable[[], str]] = {
    "osl/brdf_lobes.h": osl.library,
    "glsl/brdf_lobes.glsl": glsl.library,
    "glsl/brdf_lobes_buffers.json": glsl.buffers_json,
}


def stale(root: Path) -> list[str]:
    """Generated files under ``root`` that are missing or differ from what the code produces."""
    return [rel for rel, make in FILES.items()
            if not (root / rel).is_file() or (root / rel).read_text(encoding="utf-8") != make()]


def write(root: Path) -> list[str]:
    """Regenerate every file under ``root``; returns the ones that changed."""
    changed = stale(root)
    for rel in changed:
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        text = FILES[rel]().encode("utf-8")
        write_atomic(path, lambda f, text=text: f.write(text))
    return changed
