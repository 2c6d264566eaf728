"""EEVEE against the Cycles reference, and the Cycles reference against Cycles' own closures.

Renders the sphere and the bundled sphere-on-plinth with a stack under one point light,
under the bundled sky HDRI and under both, in EEVEE (exact evaluation per light, prefiltered
environment occluded by cones through the scene's distance field) and in the Cycles OSL
reference (shadow rays, multiple importance sampling); for the plinth under the HDRI also
without shadows in either engine, which measures the prefiltering alone. Then a Lambertian
stack against Cycles' Diffuse BSDF and a GGX lobe (f0 = 1) against its GGX Glossy BSDF.
With ``--source``, a measured or simulated BRDF is also rendered directly in Cycles (from its
half/difference table) and compared with the stack, its fit, in both engines. With
``--native``, a native material (Blender's own BSDF nodes) is rendered in Cycles against the
exact stack in the Cycles reference (the approximation's error) and in EEVEE against Cycles
(EEVEE's own error), under the point light, the HDRI and a sun, antialiased with
``--native-samples`` per pixel in every render (Cycles' own world sampling needs them). The
native material is ``api.make_native`` of the stack; without ``--stack`` it is a Diffuse plus a Multiscatter GGX
Glossy BSDF (``brdf_addon.lab.native_nodes``).
Writes every image, a comparison sheet per pair (reference, test, signed difference with its
colour bar and numbers) and ``compare_engines.json``
(RMSE, relative RMSE, relative MSE, render and set-up times) to the output folder and prints
a table. Runs inside the bpy module:

    .venv/bin/python bench/compare_engines.py                      # 48 px, the default preset
    .venv/bin/python bench/compare_engines.py --size 128 --env-samples 1024 --out out/compare
    .venv/bin/python bench/compare_engines.py --stack my.json --shapes sphere --lightings hdri
    .venv/bin/python bench/compare_engines.py --native --shapes plinth --no-closures
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import argparse
import importlib
import re
from dataclasses import replace

from brdf_addon.__main__ import PACKAGE, import_repository


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--stack", type=Path, help="stack file (default: the lambert_lafortune preset)")
    parser.add_argument("--preset", default="lambert_lafortune", help="stack preset when --stack is not given")
    parser.add_argument("--out", type=Path, default=Path("out/compare"), help="output folder")
    parser.add_argument("--size", type=int, default=48, help="image size in pixels (default 48)")
    parser.add_argument("--env-samples", type=int, default=256,
                        help="Cycles environment samples per strategy and pixel (default 256)")
    parser.add_argument("--antialiasing", action="store_true",
                        help="Blackman-Harris 1.5 px film with --aa-samples in both engines")
    parser.add_argument("--aa-samples", type=int, default=16)
    parser.add_argument("--shapes", default="sphere,plinth")
    parser.add_argument("--lightings", help="point, hdri, both (the point light under the HDRI), sun, spot and/or "
                                            "area (default point,hdri,both; none with --native)")
    parser.add_argument("--no-closures", action="store_true", help="skip the Cycles closure checks")
    parser.add_argument("--native", action="store_true",
                        help="compare a native material with the exact stack and across engines (module docs)")
    parser.add_argument("--native-samples", type=int, default=64,
                        help="antialiasing samples per pixel of the --native renders (default 64)")
    parser.add_argument("--source", help="a measured or simulated source (any spec `python -m fitting` opens): "
                                         "rendered directly in Cycles beside the stack, its fit")
    args = parser.parse_args(argv)
    lightings = [x for x in (args.lightings or ("" if args.native else "point,hdri,both")).split(",") if x]

    import bpy  # noqa: F401  (first: Blender's own modules join the path with it)

    import_repository()

    comparison = importlib.import_module(f"{PACKAGE}.brdf_addon.lab.engine_comparison")
    stackfile = importlib.import_module(f"{PACKAGE}.fitting.stackfile")
    assets = importlib.import_module(f"{PACKAGE}.fitting.render.assets")
    stack_mod = importlib.import_module(f"{PACKAGE}.fitting.stack")

    # A factory-fresh Blender with Cycles and the checkout registered: api.make_native (the
    # native material, as an artist makes it) needs the add-on's material properties.
    importlib.import_module(f"{PACKAGE}.brdf_addon.lab.demo").register_checkout()
    out = args.out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    settings = comparison.Settings(size=args.size, env_samples=args.env_samples, antialiasing=args.antialiasing,
                                   aa_samples=args.aa_samples, cache_dir=out / "cache")
    path = args.stack or stackfile.preset_path(args.preset)
    stack = stackfile.load(path)
    sky = assets.write_sky(out / "sky.exr")
    results = []
    if args.native:
        native_nodes = importlib.import_module(f"{PACKAGE}.brdf_addon.lab.native_nodes")
        native_stack = stack if args.stack else native_nodes.diffuse_glossy()
        native = native_nodes.native_for(native_stack)
        # Antialiased renders; the reference's environment samples shared out over them.
        native_settings = replace(settings, antialiasing=True, aa_samples=args.native_samples,
                                  env_samples=max(1, args.env_samples // args.native_samples))
        for shape in args.shapes.split(","):
            for lighting in ("point", "hdri", "sun"):
                for result in comparison.compare_native_material(native_stack, native, shape, lighting, out,
                                                                 native_settings, hdri=sky, name="native"):
                    results.append(result)
                    print(comparison.table([result]).splitlines()[-1], flush=True)
    for shape in args.shapes.split(","):
        for lighting in lightings:
            result = comparison.compare_engines(stack, shape, lighting, out, settings, hdri=sky, name=path.stem)
            results.append(result)
            print(comparison.table([result]).splitlines()[-1], flush=True)
            if shape == "plinth" and lighting == "hdri":  # what the prefiltering itself costs
                result = comparison.compare_engines(stack, shape, lighting, out, replace(settings, shadows=False),
                                                    hdri=sky, name=f"{path.stem}_unoccluded")
                results.append(result)
                print(comparison.table([result]).splitlines()[-1], flush=True)
    if args.source:
        source = importlib.import_module(f"{PACKAGE}.fitting.sources.open").open_source(args.source)
        for shape in args.shapes.split(","):
            for lighting in lightings:
                name = re.sub(r"[^A-Za-z0-9_.-]+", "_", source.name)
                for result in comparison.compare_source(source, stack, shape, lighting, out, settings, hdri=sky,
                                                        name=name):
                    results.append(result)
                    print(comparison.table([result]).splitlines()[-1], flush=True)
    if not args.no_closures:
        Lobe, Stack = stack_mod.Lobe, stack_mod.Stack
        lambert = Stack.linear([Lobe.make("lambert", [0.8, 0.8, 0.8])])
        ggx = Stack.linear([Lobe.make("cook_torrance", [1.0, 1.0, 1.0], options={"distribution": "ggx"},
                                      alpha_x=0.2, alpha_y=0.2, f0=1.0)])
        for name, stack_, native in (("lambert", lambert, comparison.native_material("diffuse")),
                                     ("ggx", ggx, comparison.native_material("ggx", (1.0, 1.0, 1.0), 0.2))):
            result = comparison.compare_native(stack_, native, "plinth", out, settings, name=name)
            results.append(result)
            print(comparison.table([result]).splitlines()[-1], flush=True)
    print()
    print(comparison.table(results))
    report = comparison.write_report(results, out / "compare_engines.json", settings)
    print(f"\nwrote {report} and the images beside it")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
