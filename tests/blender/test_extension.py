"""The extension as a user gets it: built by bpy's builder, installed and enabled by bpy.

Installation runs in a fresh interpreter whose Blender user folder is a temporary
directory, so no real user configuration is read or written.
"""

import json
import os
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

REPORT_PREFIX = "EXTENSION-REPORT "

INSTALL_SCRIPT = r"""
import importlib
import json
import sys
from pathlib import Path

import bpy
import addon_utils  # on sys.path once bpy is imported

zip_path, module, report_prefix = sys.argv[1:]
preferences = bpy.context.preferences
report = {}


def state(when):
    report[f"enabled_{when}"] = module in preferences.addons and addon_utils.check(module)[1]
    report[f"panel_{when}"] = hasattr(bpy.types, "BRDFWB_PT_material")


result = bpy.ops.extensions.package_install_files(
    filepath=zip_path, repo="user_default", enable_on_install=True
)
report["install_result"] = sorted(result)
state("after_install")
report["installed_file"] = importlib.import_module(module).__file__
try:
    report["fitting_file"] = importlib.import_module(f"{module}.fitting").__file__
except ImportError as error:
    report["fitting_file"] = None
    report["fitting_error"] = repr(error)
site_packages = (
    Path(bpy.utils.user_resource("EXTENSIONS")) / ".local" / "lib"
    / f"python{sys.version_info.major}.{sys.version_info.minor}" / "site-packages"
)
report["wheel_dists"] = sorted(p.name.removesuffix(".dist-info") for p in site_packages.glob("*.dist-info"))

bpy.ops.preferences.addon_disable(module=module)
state("after_disable")
print(report_prefix + json.dumps(report))
"""


def validate(blender_ext: Path, path: Path) -> None:
    run = subprocess.run(
        [sys.executable, str(blender_ext), "validate", str(path)],
        check=False,
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stdout + run.stderr


def test_manifest_validates(blender_ext: Path, repo_root: Path) -> None:
    validate(blender_ext, repo_root / "build" / "extension")  # the staged manifest the zips are built from


def test_zip_validates(blender_ext: Path, extension_zip: Path) -> None:
    validate(blender_ext, extension_zip)


#: Which CPython each platform's Blender runs: 4.2-5.0 have 3.11, 5.1 on 3.13; Intel Macs end at 4.5.
PYTHONS = {"linux-x64": {"311", "313"}, "windows-x64": {"311", "313"}, "macos-arm64": {"311", "313"},
           "macos-x64": {"311"}}
#: The packages every platform's zip carries, compiled per CPython; pySCATMECH is built for Linux
#: only (no wheels on PyPI).
PACKAGES = {"scipy", "nlopt", "openexr", "matplotlib", "contourpy", "kiwisolver", "pillow"}
EXTRA_PACKAGES = {"linux-x64": {"pyscatmech"}}
#: Pure-Python wheels (matplotlib's dependencies, threadpoolctl): one file serves every platform
#: and CPython.
PURE_PACKAGES = {"cycler", "fonttools", "packaging", "pyparsing", "python_dateutil", "tzdata", "threadpoolctl"}


def _wheel_fits(platform: str, tag: str) -> bool:
    """Whether one wheel platform tag (PEP 425) runs on the manifest platform ``platform``."""
    system, machine = platform.split("-")
    arch = {"x64": ("x86_64", "amd64"), "arm64": ("arm64", "aarch64")}[machine]
    if system == "linux":
        return tag.startswith(("manylinux", "linux_")) and tag.endswith(arch)
    if system == "windows":
        return tag == f"win_{arch[1]}"
    return tag.startswith("macosx_") and tag.endswith((*arch, "_universal2"))


def test_each_platform_zip_holds_the_extension_and_exactly_its_wheels(extension_zip: Path, manifest: dict) -> None:
    """One zip per manifest platform; each holds the extension's own files, listed by
    tools/extension.py and nothing else of the checkout, and one wheel per package and
    CPython of that platform, every one of whose tags fits the platform."""
    from tools.extension import extension_files

    assert set(manifest["platforms"]) == set(PYTHONS)
    own = set(extension_files()) | {"blender_manifest.toml"}
    assert {"__init__.py", "brdf_addon/__init__.py", "brdf_addon/compat.py", "fitting/__init__.py",
            "osl/brdf_environment.osl", "glsl/brdf_lobes.glsl", "fitting/presets/lambert_lafortune.json"} <= own
    assert not [name for name in own if name.startswith(("tests/", "bench/", "docs/", "tools/", "build/"))]
    listed = {wheel.removeprefix("./") for wheel in manifest["wheels"]}
    packed = set()
    for platform in manifest["platforms"]:
        path = extension_zip.with_name(f"{manifest['id']}-{manifest['version']}-{platform.replace('-', '_')}.zip")
        with zipfile.ZipFile(path) as archive:
            names = set(archive.namelist())
            generated = tomllib.loads(archive.read("blender_manifest.toml").decode())["build"]["generated"]
        wheels = {name for name in names if name.endswith(".whl")}
        assert names - wheels == own, (platform, sorted((names - wheels) ^ own))
        assert generated["platforms"] == [platform]
        assert {w.removeprefix("./") for w in generated["wheels"]} == wheels
        found = {}
        for wheel in wheels:
            package, _, python, abi, tags = Path(wheel).name.removesuffix(".whl").split("-")
            if (abi, tags) == ("none", "any"):
                assert "py3" in python.split("."), (platform, wheel)
                found.setdefault((package.lower(), "any"), []).append(wheel)
                continue
            assert python == abi and python.removeprefix("cp") in PYTHONS[platform], (platform, wheel)
            assert all(_wheel_fits(platform, tag) for tag in tags.split(".")), (platform, wheel)
            found.setdefault((package.lower(), python.removeprefix("cp")), []).append(wheel)
        expected = {(p, v) for p in PACKAGES | EXTRA_PACKAGES.get(platform, set()) for v in PYTHONS[platform]}
        expected |= {(p, "any") for p in PURE_PACKAGES}
        assert set(found) == expected, (platform, sorted(set(found) ^ expected))
        assert all(len(w) == 1 for w in found.values()), (platform, found)
        packed |= wheels
    assert packed == listed  # every wheel the manifest names is in some zip


def test_install_enable_disable_in_a_throw_away_user_folder(
    extension_zip: Path, manifest: dict, tmp_path: Path
) -> None:
    user_resources = tmp_path / "blender"
    env = {
        key: value
        for key, value in os.environ.items()
        if not key.startswith("BLENDER_USER_") and key != "XDG_CONFIG_HOME"
    }
    env.update(HOME=str(tmp_path / "home"), BLENDER_USER_RESOURCES=str(user_resources))
    module = f"bl_ext.user_default.{manifest['id']}"
    run = subprocess.run(
        [sys.executable, "-c", INSTALL_SCRIPT, str(extension_zip), module, REPORT_PREFIX],
        check=False,
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        timeout=300,
    )
    assert run.returncode == 0, run.stdout + run.stderr
    (line,) = [line for line in run.stdout.splitlines() if line.startswith(REPORT_PREFIX)]
    report = json.loads(line.removeprefix(REPORT_PREFIX))

    assert report["install_result"] == ["FINISHED"]
    assert report["enabled_after_install"]
    assert report["panel_after_install"]
    assert Path(report["installed_file"]).is_relative_to(user_resources)
    assert report["fitting_file"], report.get("fitting_error", "fitting/ has no __init__.py")
    python_tag = f"-cp{sys.version_info.major}{sys.version_info.minor}-"
    with zipfile.ZipFile(extension_zip) as archive:
        wheels = [name for name in archive.namelist()
                  if name.endswith(".whl") and (python_tag in name or name.endswith("-none-any.whl"))]
    expected_dists = sorted("-".join(Path(wheel).name.split("-")[:2]) for wheel in wheels)
    assert report["wheel_dists"] == expected_dists
    assert not report["enabled_after_disable"]
    assert not report["panel_after_disable"]
