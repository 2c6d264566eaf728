"""Cycles' precomputed tables that native lobes read, registered with the math interface on
first use (:func:`fitting.expr.register_table`) from ``tables/<set>.json``.

The entries are Blender's own, *measured* from the running Cycles by rendering its nodes
(``brdf_addon.lab.native_closures.measure_ggx_tables``, run by ``bench/native_tables.py``): at a
table node a closure's value is a known function of the entry, exact in float32; Cycles keeps
the tables to six decimals, which the measurement recovers. Nothing is copied from Blender's
sources. Sets are named by the earliest measured release that has them:

- ``ggx_4_2``: 4.2.23, 4.5.18 and 5.0.1 hold the same ``ggx_E`` (32 x 32, indexed by roughness
  and the view cosine) and ``ggx_Eavg`` (32, by roughness);
- ``ggx_5_3``: 5.3.1 indexes ``ggx_E`` by the square root of the view cosine;
- ``gen_schlick_4_5``: ``ggx_gen_schlick_ior_s`` (16^3 over roughness, the view cosine and
  sqrt((IOR - 1) / (IOR + 1))), the Principled BSDF's estimate of its dielectric layers' albedo
  in 4.5 and 5.0 (measured there) and of its specular layer's in 4.2 (4.2.23 holds the same
  entries: measured within 2e-6 of them);
- ``gen_schlick_5_3``: 5.3.1's, 32^3 and indexed by the square root of the view cosine;
- ``sheen_4_2``: the Sheen BSDF's LTC, ``a``, ``b`` and ``albedo`` (32 x 32, rows over roughness,
  columns over the view cosine), the same in every measured release.
"""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path

from ... import expr

DIR = Path(__file__).resolve().parent / "tables"
#: A lobe's ``blender`` form -> the GGX table set its release holds.
GGX_SET = {"4_2": "ggx_4_2", "4_5": "ggx_4_2", "5_0": "ggx_4_2", "5_3": "ggx_5_3"}
#: A Principled form -> the dielectric albedo-estimate set (``ggx_gen_schlick_ior_s``) its
#: release holds.
DIELECTRIC_SET = {"4_2": "gen_schlick_4_5", "4_5": "gen_schlick_4_5", "5_3": "gen_schlick_5_3"}
#: Sets indexed by sqrt(cos theta_o) rather than cos theta_o (``mu_to_y_index``, 5.3).
SQRT_MU = {"ggx_5_3", "gen_schlick_5_3"}
#: The sheen LTC set: 4.2.23 to 5.3.1 hold the same (measured: within 6e-5 of each other,
#: the measurement's own noise near the nodes where Cycles drops the closure).
SHEEN = "sheen_4_2"


@cache
def _load(set_name: str) -> dict:
    return json.loads((DIR / f"{set_name}.json").read_text())


def table(set_name: str, key: str) -> str:
    """The registered name of table ``key`` (``ggx_E``, ``ggx_Eavg``) of set ``set_name``."""
    name = f"{set_name}_{key}"
    if name not in expr.TABLES:
        expr.register_table(name, _load(set_name)[key])
    return name


def lookup(set_name: str, key: str, *coords: expr.ExprLike) -> expr.Expr:
    """Table ``key`` of set ``set_name`` read as Cycles reads it (``lookup_table_read_2D``)."""
    return expr.lookup(table(set_name, key), *coords)


def view_index(set_name: str, cos_o: expr.ExprLike) -> expr.Expr:
    """The coordinate set ``set_name`` is indexed by for the view cosine ``cos_o``: itself, or
    its square root for the sets of :data:`SQRT_MU` (``mu_to_y_index``)."""
    return expr.safe_sqrt(cos_o) if set_name in SQRT_MU else expr.lift(cos_o)
