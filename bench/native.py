"""EEVEE's shader compilation and render time: a native material (Blender's own BSDF nodes)
against the exact emission network of the same BRDF and a plain Principled BSDF.

The scene is a comparison scene (default: the sphere-on-plinth under the point light and the
bundled sky, 64 px, 16 samples, as issue 14 measured). Each material is timed in a Blender
process of its own, so that none reuses another's compiled shaders: EEVEE is started first on
the scene with a plain emission material (its own engine shaders and the world's compile
then), and the material is rendered four times: the first render includes compiling its
shader (EEVEE waits for it in a final render: the images are alike), the next reuse it and the
fastest of them is reported (the load of a shared machine varies). Where EEVEE logs that it
failed to link one of the material's shaders, the table says so; an exact network that the
builder refuses (too large for the GPU, :mod:`brdf_addon.eevee.limits`) is reported as such.
The native material is a Diffuse plus a Multiscatter GGX Glossy BSDF
(``brdf_addon.lab.native_nodes.diffuse_glossy``), its exact network the same native lobes
through the EEVEE exact material; ``--stack`` times any stack's native material
(``api.make_native``, through ``native_for``). Prints a table, writes
``native_bench.json``; the issue's target is native within 1.2x of Principled.

    .venv/bin/python bench/native.py
    .venv/bin/python bench/native.py --size 128 --samples 64 --lighting point
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import argparse
import importlib
import json
import subprocess
import time

from brdf_addon.__main__ import PACKAGE, import_repository

#: The issue's target: the native material's render time within this factor of Principled's.
TARGET = 1.2
MATERIALS = ("principled", "native", "exact")
#: Renders after the first, the fastest of which is reported (a shared machine's load varies).
NEXT_RENDERS = 3
#: What EEVEE logs when a material's shader does not link.
LINK_ERROR = "Linking"


def _arguments(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--size", type=int, default=64)
    parser.add_argument("--samples", type=int, default=16, help="EEVEE samples per pixel (default 16)")
    parser.add_argument("--shape", default="plinth", help="sphere, plinth or plane (default plinth)")
    parser.add_argument("--lighting", default="both", help="point, hdri, both, sun, spot or area (default both)")
    parser.add_argument("--stack", type=Path, help="a stack file whose native material to time (needs make_native "
                                                   "unless it is made of native lobes)")
    parser.add_argument("--out", type=Path, default=Path("out/native_bench"))
    parser.add_argument("--material", choices=MATERIALS, help="time this one material in this process")
    return parser.parse_args(argv)


def main(argv: list[str]) -> int:
    args = _arguments(argv)
    if args.material:
        return _time_one(args)
    out = args.out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    results = {}
    for material in MATERIALS:
        run = subprocess.run([sys.executable, __file__, *argv, "--material", material], check=False,
                             capture_output=True, text=True)
        if run.returncode != 0:
            print(run.stdout[-2000:], run.stderr[-4000:], file=sys.stderr)
            return run.returncode
        results[material] = json.loads((out / f"{material}.json").read_text())
        r = results[material]
        if "refused" in r:
            print(f"{material:<12} refused: {r['refused']}", flush=True)
            continue
        r["linked"] = LINK_ERROR not in run.stdout + run.stderr
        print(f"{material:<12} first {r['first_s']:7.2f} s   next {r['next_s']:7.2f} s   set-up {r['setup_s']:6.2f} s"
              f"{'' if r['linked'] else '   (EEVEE logged a shader link error)'}", flush=True)
    ratio = {k: results["native"][k] / results["principled"][k] for k in ("first_s", "next_s")}
    print(f"\nnative / principled: first {ratio['first_s']:.2f}x, next {ratio['next_s']:.2f}x (target {TARGET}x)")
    report = {"size": args.size, "samples": args.samples, "shape": args.shape, "lighting": args.lighting,
              "blender": results["native"]["blender"], "results": results, "native_over_principled": ratio}
    (out / "native_bench.json").write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {out / 'native_bench.json'}")
    return 0


def _time_one(args: argparse.Namespace) -> int:
    """Time ``args.material`` in this process (module docs), written to ``<material>.json``."""
    import bpy

    import_repository()
    lab = f"{PACKAGE}.brdf_addon.lab"
    render_scene = importlib.import_module(f"{lab}.render_scene")
    native_nodes = importlib.import_module(f"{lab}.native_nodes")
    eevee_material = importlib.import_module(f"{PACKAGE}.brdf_addon.eevee.material")
    assets = importlib.import_module(f"{PACKAGE}.fitting.render.assets")
    stackfile = importlib.import_module(f"{PACKAGE}.fitting.stackfile")

    # A factory-fresh Blender with Cycles and the checkout registered: api.make_native (the
    # native material, as an artist makes it) needs the add-on's material properties.
    importlib.import_module(f"{PACKAGE}.brdf_addon.lab.demo").register_checkout()
    out = args.out.resolve()
    scene = bpy.context.scene
    objects = render_scene.comparison_scene(scene, args.shape, args.lighting, args.size,
                                            assets.write_sky(out / "sky.exr"), antialiasing=True)
    render_scene.use_eevee(scene, args.samples)
    stack = stackfile.load(args.stack) if args.stack else native_nodes.diffuse_glossy()

    def renders(name: str) -> list[float]:
        seconds = []
        for k in range(1 + NEXT_RENDERS):
            start = time.perf_counter()
            render_scene.render(scene, out / f"{name}_{k}.exr", out / f"{name}_{k}.png")
            seconds.append(time.perf_counter() - start)
        return seconds

    render_scene.assign(objects, _emission(bpy))
    renders("warm_up")
    start = time.perf_counter()
    if args.material == "principled":
        material = _principled(bpy)
    elif args.material == "native":
        material = native_nodes.native_for(stack)
    else:
        limits = importlib.import_module(f"{PACKAGE}.brdf_addon.eevee.limits")
        try:
            material = eevee_material.build_material(scene, stack, cache_dir=out / "cache")
        except limits.ShaderLimitError as e:  # the exact network does not fit the GPU: nothing to time
            (out / f"{args.material}.json").write_text(json.dumps(
                {"refused": str(e), "blender": bpy.app.version_string}) + "\n")
            return 0
    setup = time.perf_counter() - start
    render_scene.assign(objects, material)
    first, *following = renders(args.material)
    (out / f"{args.material}.json").write_text(json.dumps(
        {"first_s": first, "next_s": min(following), "setup_s": setup, "blender": bpy.app.version_string}) + "\n")
    return 0


def _emission(bpy):
    """A plain emission material (not the Principled BSDF a new material holds from 5.0 on)."""
    material = bpy.data.materials.new("warm-up emission")
    if material.node_tree is None:
        material.use_nodes = True
    tree = material.node_tree
    tree.nodes.clear()
    tree.links.new(tree.nodes.new("ShaderNodeEmission").outputs[0],
                   tree.nodes.new("ShaderNodeOutputMaterial").inputs["Surface"])
    return material


def _principled(bpy):
    """Blender's default Principled BSDF, the colours and roughness of the native material's."""
    material = bpy.data.materials.new("principled")
    if material.node_tree is None:
        material.use_nodes = True
    tree = material.node_tree
    tree.nodes.clear()
    bsdf = tree.nodes.new("ShaderNodeBsdfPrincipled")
    bsdf.inputs["Base Color"].default_value = (0.5, 0.35, 0.2, 1.0)
    bsdf.inputs["Roughness"].default_value = 0.35
    tree.links.new(bsdf.outputs[0], tree.nodes.new("ShaderNodeOutputMaterial").inputs["Surface"])
    return material


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
