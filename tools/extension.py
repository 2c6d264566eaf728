"""Build the extension: one zip per platform, from an explicit list of what the extension is.

The extension is the files that :data:`CONTENTS` names (the Python packages, the OSL and GLSL
sources, the presets) plus the wheels the manifest lists; nothing else in the checkout enters
a zip, whatever lies beside them (a zip once packed a user's 109 MB of files from the root).
Blender's builder takes an explicit list (``[build] paths``) of files only (a folder in it packs
as an empty folder), and with ``paths`` set its ``--split-platforms`` mistakes packages files
for wheels (bpy 5.3.1: an assertion in ``build_paths_filter_wheels_by_platform``, because the
wheels are appended after the listed paths but looked for right after the manifest). So this
script stages exactly these files, the manifest's wheels and the manifest without its
``[build]`` table in ``build/extension/``, and runs the builder there with
``--split-platforms``: one ``<id>-<version>-<platform>.zip`` per manifest platform, each with
only the wheels whose tags fit that platform.

Usage: ``python tools/extension.py BLENDER_EXT_SCRIPT OUTPUT_DIR`` (``make extension``);
``python tools/extension.py --list`` prints the extension's files (the Makefile's dependencies).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MANIFEST = "blender_manifest.toml"

#: What the extension is: (folder, file patterns) under the repository root, searched
#: recursively. Test data, benchmarks, docs and build tooling are not in it.
CONTENTS: tuple[tuple[str, tuple[str, ...]], ...] = (
    (".", ("__init__.py",)),
    ("brdf_addon", ("*.py",)),
    ("fitting", ("*.py",)),
    ("fitting/presets", ("*.json", "*.npz")),
    ("fitting/gallery", ("*.fit", "*.json", "LICENSE", "README.md")),
    # Cycles' precomputed albedo tables the native lobes read (docs/native.md).
    ("fitting/lobes/native/tables", ("*.json",)),
    # make gallery's asset library, when it was built (ignored by git): the .blend, its
    # catalogs and the panel's thumbnails, not the contact sheet (docs only).
    ("gallery", ("*.blend", "blender_assets.cats.txt", "thumbnails/*.png")),
    ("osl", ("*.osl", "*.h")),
    ("glsl", ("*.glsl", "*.json")),
)


def extension_files(root: Path = ROOT) -> list[str]:
    """The repository-relative paths (``/``-separated, sorted) of the extension's own files."""
    found = set()
    for folder, patterns in CONTENTS:
        base = root / folder
        for pattern in patterns:
            matches = base.glob(pattern) if folder == "." else base.rglob(pattern)
            found.update(p.relative_to(root).as_posix() for p in matches
                         if p.is_file() and "__pycache__" not in p.parts)
    return sorted(found)


def _place(source: Path, target: Path) -> None:
    """``target`` as a hard link to ``source`` (wheels are large), a copy across file systems."""
    target.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.link(source, target)
    except OSError:
        shutil.copy2(source, target)


def stage(stage_dir: Path, root: Path = ROOT) -> list[str]:
    """Fill ``stage_dir`` (emptied first) with the extension's files, the wheels the manifest
    names and the manifest less its ``[build]`` table; return the files' paths."""
    manifest_text = (root / MANIFEST).read_text()
    manifest = tomllib.loads(manifest_text)
    wheels = [w.removeprefix("./") for w in manifest.get("wheels", [])]
    missing = [w for w in wheels if not (root / w).is_file()]
    if missing:
        raise SystemExit(f"wheels named in {MANIFEST} are missing: {', '.join(missing)} (make extension fetches them)")
    head = manifest_text.split("\n[build]", 1)[0].rstrip() + "\n"
    if {k: v for k, v in tomllib.loads(head).items()} != {k: v for k, v in manifest.items() if k != "build"}:
        raise SystemExit(f"{MANIFEST}: [build] must be its last table")
    if stage_dir.exists():
        shutil.rmtree(stage_dir)
    files = extension_files(root)
    for rel in [*files, *wheels]:
        _place(root / rel, stage_dir / rel)
    (stage_dir / MANIFEST).write_text(head)
    return files


def main(argv: list[str]) -> int:
    if argv[1:] == ["--list"]:
        print(*extension_files())
        return 0
    blender_ext, out_dir = Path(argv[1]), Path(argv[2]).resolve()
    stage_dir = ROOT / "build" / "extension"
    stage(stage_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    command = [sys.executable, str(blender_ext), "build", "--source-dir", str(stage_dir),
               "--output-dir", str(out_dir), "--split-platforms"]
    return subprocess.run(command, check=False).returncode


if __name__ == "__main__":
    sys.exit(main(sys.argv))
