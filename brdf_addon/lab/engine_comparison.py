"""EEVEE against the Cycles reference, the Cycles reference against Cycles' own closures, and
fits against the measured data they came from, rendered directly: renders, comparison sheets
(reference, test and their signed difference with its colour bar and numbers,
:mod:`fitting.display.sheets`) and numbers for ``bench/compare_engines.py`` and the render tests.

Metrics, over the pixels either image covers (RGB, float):
- ``rmse``: root mean square difference;
- ``rel_rmse``: rmse over the reference's root mean square, the number the tolerances bound;
- ``rel_mse``: mean of (test - reference)^2 / (reference^2 + 0.01), per pixel and channel
  (the relative MSE of the rendering literature, which weighs dark pixels as much as bright).
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import bpy
import numpy as np

from ...fitting.display import figures, sheets
from ...fitting.render import area_light
from ...fitting.sources.base import Source
from ...fitting.stack import Stack
from .. import compat
from ..cycles import reference as cycles_reference
from ..eevee import material as eevee_material
from ..nodes import builder
from . import render_scene

#: Denominator offset of rel_mse.
REL_MSE_EPSILON = 0.01
#: What each render of a comparison is, as the sheets name it.
RENDER_NAMES = {"eevee": "EEVEE", "cycles": "Cycles (OSL)", "source": "source table (Cycles)",
                "fit_cycles": "fit (Cycles)", "fit_eevee": "fit (EEVEE)", "native": "Cycles closure"}


@dataclass(frozen=True)
class Settings:
    """Render settings of a comparison. ``env_samples``: Cycles reference environment samples
    per strategy and pixel. ``antialiasing``: Blackman-Harris 1.5 px with ``aa_samples`` per
    pixel in both engines instead of one sample at each pixel centre (Cycles' box filter of
    the minimum width still spreads several samples over the pixel, measured, so exact pixel
    comparisons use one Cycles sample and take every sample inside the integrator)."""

    size: int = 48
    env_samples: int = 256
    antialiasing: bool = False
    aa_samples: int = 16
    cache_dir: Path | None = None
    #: Shadows and occlusion in both engines: shadow rays in the Cycles reference, the shadow
    #: probe and the environment's cones in EEVEE. Without them both integrate the unoccluded
    #: lighting, which measures EEVEE's prefiltering alone.
    shadows: bool = True
    #: Area lights are evaluated at area_grid x area_grid points (fitting/render/area_light.py).
    area_grid: int = area_light.DEFAULT_GRID


@dataclass
class Result:
    case: str
    test: str
    reference: str
    rmse: float
    rel_rmse: float
    rel_mse: float
    seconds: dict = field(default_factory=dict)
    images: dict = field(default_factory=dict)


def metrics(test: np.ndarray, reference: np.ndarray) -> dict[str, float]:
    """:data:`rmse`, ``rel_rmse`` and ``rel_mse`` of RGBA images (see module docs)."""
    mask = sheets.covered(test, reference)
    t = test[mask][:, :3].astype(np.float64)
    r = reference[mask][:, :3].astype(np.float64)
    rmse = float(np.sqrt(np.mean((t - r) ** 2))) if len(r) else 0.0
    rms = float(np.sqrt(np.mean(r**2))) if len(r) else 0.0
    rel_mse = float(np.mean((t - r) ** 2 / (r**2 + REL_MSE_EPSILON))) if len(r) else 0.0
    return {"rmse": rmse, "rel_rmse": rmse / rms if rms > 0 else 0.0, "rel_mse": rel_mse}


def comparison(result: Result, test: np.ndarray, reference: np.ndarray, label: str = "") -> sheets.Comparison:
    """A sheet's row: the result's renders, names and numbers."""
    return sheets.Comparison(reference, test, RENDER_NAMES.get(result.reference, result.reference),
                             RENDER_NAMES.get(result.test, result.test), result.rel_rmse, result.rel_mse, label)


def write_sheet(results: Sequence[Result], out_dir: Path, path: Path, title: str) -> Path:
    """A sheet of several results (a row each, labelled by case), their renders read back from
    the EXR files beside their PNGs in ``out_dir``."""
    rows = []
    for r in results:
        renders = (render_scene.load_render(Path(out_dir) / Path(r.images[name]).with_suffix(".exr"))
                   for name in (r.test, r.reference))
        rows.append(comparison(r, *renders, label=r.case))
    return figures.write_png(path, sheets.sheet(rows, title))


def _render(scene, engine: str, settings: Settings, osl: bool, path: Path):
    if engine == "CYCLES":
        render_scene.use_cycles(scene, settings.aa_samples if settings.antialiasing else 1, osl)
    else:
        render_scene.use_eevee(scene, settings.aa_samples if settings.antialiasing else 1)
    return render_scene.render(scene, path.with_suffix(".exr"), path.with_suffix(".png"))


def _result(case: str, names: tuple[str, str], renders, seconds: dict, out_dir: Path) -> Result:
    """The numbers of one pair of renders, and its sheet ``<case>_<test>_vs_<reference>.png``."""
    test, reference = renders
    images = {names[0]: f"{case}_{names[0]}.png", names[1]: f"{case}_{names[1]}.png",
              "sheet": f"{case}_{names[0]}_vs_{names[1]}.png"}
    seconds = {**seconds, f"{names[0]}_render": test.seconds, f"{names[1]}_render": reference.seconds}
    result = Result(case, names[0], names[1], **metrics(test.pixels, reference.pixels), seconds=seconds, images=images)
    size = test.pixels.shape[1]
    title = f"{case}: {RENDER_NAMES.get(names[0], names[0])} against {RENDER_NAMES.get(names[1], names[1])}, {size} px"
    figures.write_png(out_dir / images["sheet"], sheets.sheet([comparison(result, test.pixels, reference.pixels)], title))
    return result


def _set_up(name: str, shape: str, lighting: str, out_dir: Path, settings: Settings, hdri: Path | None):
    """The output folder, the case name, and the scene with its objects for one comparison."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    scene = bpy.context.scene
    objects = render_scene.comparison_scene(scene, shape, lighting, settings.size, hdri, settings.antialiasing)
    return out_dir, f"{name}_{shape}_{lighting}", scene, objects


def compare_engines(stack: Stack, shape: str, lighting: str, out_dir: Path, settings: Settings = Settings(),
                    hdri: Path | None = None, name: str = "stack") -> Result:
    """Render ``stack`` on ``shape`` under ``lighting`` in EEVEE and in the Cycles reference."""
    out_dir, case, scene, objects = _set_up(name, shape, lighting, out_dir, settings, hdri)
    start = time.perf_counter()
    material = eevee_material.build_material(scene, stack, shadows=settings.shadows, cache_dir=settings.cache_dir,
                                             area_grid=settings.area_grid)
    seconds = {"eevee_setup": time.perf_counter() - start}  # prefiltering included
    start = time.perf_counter()
    # The grid EEVEE's uniform block held (eevee_material.build_material), so both sum the same points.
    reference = cycles_reference.stack_material(scene, stack, samples=settings.env_samples, shadows=settings.shadows,
                                                cache_dir=settings.cache_dir,
                                                area_grid=material[eevee_material.AREA_GRID_PROPERTY])
    seconds["cycles_setup"] = time.perf_counter() - start
    render_scene.assign(objects, reference)
    cycles = _render(scene, "CYCLES", settings, True, out_dir / f"{case}_cycles")
    render_scene.assign(objects, material)
    eevee = _render(scene, "EEVEE", settings, False, out_dir / f"{case}_eevee")
    return _result(case, ("eevee", "cycles"), (eevee, cycles), seconds, out_dir)


def compare_source(source: Source, stack: Stack, shape: str, lighting: str, out_dir: Path,
                   settings: Settings = Settings(), hdri: Path | None = None, name: str = "source") -> list[Result]:
    """A measured or simulated ``source`` rendered directly in Cycles (its half/difference
    table), beside its fit ``stack`` in Cycles and in EEVEE: the fit in each engine against the
    source."""
    out_dir, case, scene, objects = _set_up(name, shape, lighting, out_dir, settings, hdri)
    start = time.perf_counter()
    measured = cycles_reference.source_material(scene, source, samples=settings.env_samples,
                                                cache_dir=settings.cache_dir)
    seconds = {"source_setup": time.perf_counter() - start}
    render_scene.assign(objects, measured)
    renders = {"source": _render(scene, "CYCLES", settings, True, out_dir / f"{case}_source")}
    render_scene.assign(objects, cycles_reference.stack_material(scene, stack, samples=settings.env_samples,
                                                                 cache_dir=settings.cache_dir))
    renders["fit_cycles"] = _render(scene, "CYCLES", settings, True, out_dir / f"{case}_fit_cycles")
    render_scene.assign(objects, eevee_material.build_material(scene, stack, cache_dir=settings.cache_dir))
    renders["fit_eevee"] = _render(scene, "EEVEE", settings, False, out_dir / f"{case}_fit_eevee")
    return [_result(case, (test, "source"), (renders[test], renders["source"]), seconds, out_dir)
            for test in ("fit_cycles", "fit_eevee")]


def native_material(kind: str, colour=(0.8, 0.8, 0.8), alpha: float = 0.2) -> bpy.types.Material:
    """Cycles' own closure: ``"diffuse"`` (Diffuse BSDF) or ``"ggx"`` (Glossy BSDF, GGX,
    roughness sqrt(alpha) since Cycles squares it, white, so no Fresnel)."""
    material = bpy.data.materials.new(f"native {kind}")
    tree = builder.cleared(compat.material_tree(material))
    if kind == "diffuse":
        bsdf = tree.nodes.new("ShaderNodeBsdfDiffuse")
        bsdf.inputs["Color"].default_value = (*colour, 1.0)
    elif kind == "ggx":
        bsdf = tree.nodes.new("ShaderNodeBsdfAnisotropic")
        bsdf.distribution = "GGX"
        bsdf.inputs["Color"].default_value = (*colour, 1.0)
        bsdf.inputs["Roughness"].default_value = alpha**0.5
    else:
        raise ValueError(f"native closure must be 'diffuse' or 'ggx', got {kind!r}")
    output = tree.nodes.new("ShaderNodeOutputMaterial")
    tree.links.new(bsdf.outputs["BSDF"], output.inputs["Surface"])
    return material


def compare_native(stack: Stack, native: bpy.types.Material, shape: str, out_dir: Path,
                   settings: Settings = Settings(), name: str = "native", material_header: str | None = None,
                   lighting: str = "point") -> Result:
    """The Cycles reference of ``stack`` (or of ``material_header``, a hand-written
    ``brdf_material.h``) against Cycles rendering ``native`` under one light of
    :data:`render_scene.LIGHTS`."""
    out_dir, case, scene, objects = _set_up(name, shape, lighting, out_dir, settings, None)
    render_scene.assign(objects, native)
    closure = _render(scene, "CYCLES", settings, False, out_dir / f"{case}_native")
    if material_header is None:
        reference = cycles_reference.stack_material(scene, stack, name=f"{name} reference", area_grid=settings.area_grid,
                                                    shadows=settings.shadows)
    else:
        reference = cycles_reference.build_material(scene, f"{name} reference", material_header, False,
                                                    area_grid=settings.area_grid, shadows=settings.shadows)
    render_scene.assign(objects, reference)
    cycles = _render(scene, "CYCLES", settings, True, out_dir / f"{case}_cycles")
    return _result(case, ("cycles", "native"), (cycles, closure), {}, out_dir)


def compare_native_material(stack: Stack, native: bpy.types.Material, shape: str, lighting: str, out_dir: Path,
                            settings: Settings = Settings(), hdri: Path | None = None,
                            name: str = "native") -> list[Result]:
    """A native material (Blender's own BSDF nodes, fitted to ``stack`` or computing it) rendered
    by Cycles against the Cycles reference of ``stack`` (the approximation's error), and by EEVEE
    against Cycles (EEVEE's own error), on ``shape`` under ``lighting``. Cycles renders the
    native material with its own lights and world, direct light only, like the reference."""
    out_dir, case, scene, objects = _set_up(name, shape, lighting, out_dir, settings, hdri)
    start = time.perf_counter()
    reference = cycles_reference.stack_material(scene, stack, name=f"{name} reference", samples=settings.env_samples,
                                                shadows=settings.shadows, cache_dir=settings.cache_dir,
                                                area_grid=settings.area_grid)
    seconds = {"reference_setup": time.perf_counter() - start}
    render_scene.assign(objects, reference)
    renders = {"reference": _render(scene, "CYCLES", settings, True, out_dir / f"{case}_reference")}
    render_scene.assign(objects, native)
    renders["native_cycles"] = _render(scene, "CYCLES", settings, False, out_dir / f"{case}_native_cycles")
    renders["native_eevee"] = _render(scene, "EEVEE", settings, False, out_dir / f"{case}_native_eevee")
    return [_result(case, (test, ref), (renders[test], renders[ref]), seconds, out_dir)
            for test, ref in (("native_cycles", "reference"), ("native_eevee", "native_cycles"))]


def write_report(results: list[Result], path: Path, settings: Settings) -> Path:
    """The results and settings as JSON."""
    path = Path(path)
    data = {"settings": {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(settings).items()},
            "results": [asdict(r) for r in results]}
    path.write_text(json.dumps(data, indent=2) + "\n")
    return path


def table(results: list[Result]) -> str:
    """The results as a plain-text table."""
    header = f"{'case':<34} {'test':>13} {'ref':>13} {'rel RMSE':>9} {'rel MSE':>9} {'test s':>7} {'ref s':>7} {'setup s':>8}"
    lines = [header, "-" * len(header)]
    for r in results:
        setup = sum(v for k, v in r.seconds.items() if k.endswith("_setup"))
        lines.append(f"{r.case:<34} {r.test:>13} {r.reference:>13} {r.rel_rmse:>9.4f} {r.rel_mse:>9.2e} "
                     f"{r.seconds.get(r.test + '_render', 0.0):>7.2f} "
                     f"{r.seconds.get(r.reference + '_render', 0.0):>7.2f} {setup:>8.2f}")
    return "\n".join(lines)
