"""Measure Cycles' GGX albedo tables (``ggx_E``, ``ggx_Eavg``) or its sheen LTC table (``a``, ``b``,
``albedo``) from the running Blender and write them where the native lobes read them
(``fitting/lobes/native/tables/<set>.json``, see ``fitting/lobes/native/tables.py``). Run inside
the bpy whose tables you want:

    .venv/bin/python bench/native_tables.py --set ggx_4_2          # 4.2, 4.5, 5.0
    /work/venvs/bpy531/bin/python bench/native_tables.py --set ggx_5_3 --sqrt-mu
    .venv/bin/python bench/native_tables.py --sheen --set sheen_4_2
    .venv/bin/python bench/native_tables.py --dielectric 16 --set gen_schlick_4_5
    /work/venvs/bpy531/bin/python bench/native_tables.py --dielectric 32 --sqrt-mu --set gen_schlick_5_3

Without ``--set`` it only prints how far the measurement is from the stored set of that name.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import argparse
import importlib
import json

from brdf_addon.__main__ import PACKAGE, REPO_ROOT, import_repository


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--set", help="table set to write (ggx_4_2, ggx_5_3)")
    parser.add_argument("--compare", help="table set to compare the measurement with")
    parser.add_argument("--sqrt-mu", action="store_true", help="the release indexes ggx_E by sqrt(cos) (5.3)")
    parser.add_argument("--sheen", action="store_true", help="the sheen LTC table instead of the GGX ones")
    parser.add_argument("--dielectric", type=int, metavar="SIZE",
                        help="the Principled's dielectric albedo table (ggx_gen_schlick_ior_s) of SIZE^3 entries")
    parser.add_argument("--out", type=Path, default=Path("out/native_tables"))
    args = parser.parse_args(argv)

    import bpy
    import numpy as np

    addon_utils = importlib.import_module("addon_utils")
    import_repository()
    harness = importlib.import_module(f"{PACKAGE}.brdf_addon.lab.native_closures")
    bpy.ops.wm.read_factory_settings(use_empty=True)
    addon_utils.enable("cycles", default_set=True)
    if args.sheen:
        tables = harness.measure_sheen_table(bpy.context.scene, args.out.resolve())
    elif args.dielectric:
        tables = harness.measure_dielectric_albedo_table(bpy.context.scene, args.dielectric, args.sqrt_mu,
                                                         args.out.resolve())
    else:
        tables = harness.measure_ggx_tables(bpy.context.scene, args.sqrt_mu, args.out.resolve())
    directory = REPO_ROOT / "fitting" / "lobes" / "native" / "tables"
    if args.compare:
        stored = json.loads((directory / f"{args.compare}.json").read_text())
        for key, value in tables.items():
            print(f"{key}: largest difference from {args.compare}: {np.max(np.abs(value - np.array(stored[key]))):.2e}")
    if args.set:
        record = {"measured_in": bpy.app.version_string, **({"sqrt_mu": args.sqrt_mu} if not args.sheen else {}),
                  **{key: value.tolist() for key, value in tables.items()}}
        path = directory / f"{args.set}.json"
        path.write_text(json.dumps(record) + "\n")
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
