"""Native lobes: exactly what Blender's own BSDF nodes compute in Cycles, one colour channel each.

A native lobe's parameters are the node's sockets in snake case (``SOCKETS`` in each module
maps them back), its options the node's enums and, where the closure changed between releases,
``blender`` (:mod:`.versions` gives its value for a Blender version). Every formula restates
Cycles' kernel; docs/native.md lists them with the file and releases each follows and the
agreement measured by rendering the real node (``bench/native_closures.py``).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping, Sequence

from . import diffuse, glossy, metallic, principled, sheen, versions
from .cycles import glossy_alphas, metallic_alphas
from .nodes import NodeSpec

LOBES = (diffuse.LOBE, glossy.LOBE, metallic.F82, metallic.CONDUCTOR, sheen.LOBE, principled.LOBE)
#: lobe id -> the node that computes it.
NODES: dict[str, NodeSpec] = {
    diffuse.LOBE.id: diffuse.NODE,
    glossy.LOBE.id: glossy.NODE,
    metallic.F82.id: metallic.NODE_F82,
    metallic.CONDUCTOR.id: metallic.NODE_CONDUCTOR,
    sheen.LOBE.id: sheen.NODE,
    principled.LOBE.id: principled.NODE,
}

#: Microfacet lobe id -> (roughness, anisotropy) -> (alpha_x, alpha_y), as its node maps them.
ALPHAS: dict[str, Callable] = {
    glossy.LOBE.id: glossy_alphas,
    metallic.F82.id: metallic_alphas,
    metallic.CONDUCTOR.id: metallic_alphas,
}

#: Lobe id -> the first release whose Cycles has its node (the Metallic BSDF is new in 4.3).
FIRST_RELEASE = {metallic.F82.id: (4, 3), metallic.CONDUCTOR.id: (4, 3)}


def available(lobe_id: str, version: Sequence[int]) -> bool:
    """Whether Blender ``version`` has the node of native lobe ``lobe_id`` (the lobes write
    every read release's form of their closure, :mod:`.versions`)."""
    return FIRST_RELEASE.get(lobe_id, (0, 0)) <= tuple(version[:2])


def colour_linear_holds(lobe_id: str, options: Mapping[str, str]) -> dict[str, float] | None:
    """The parameter values under which the lobe with ``options`` is linear in its Color,
    f(base_color = c) = c f(base_color = 1), so that an RGB node is one lobe with the colour as
    its per-channel scale (a Linear stack); None where it never is ({} where it always is).

    Glossy BSDF: the colour is the closure's weight, but for Multiscatter GGX also its Fresnel
    F_ss. Diffuse BSDF: Oren-Nayar's multiple-scattering term (4.5 and later) reads the albedo,
    so only the Lambertian (roughness 0) is linear there; 4.2's Oren-Nayar is linear. Sheen:
    the weight. Metallic and Principled: the colours are Fresnel parameters."""
    if lobe_id == glossy.LOBE.id:
        return {} if options.get("distribution") != "multi_ggx" else None
    if lobe_id == diffuse.LOBE.id:
        return {} if options.get(versions.OPTION) == "4_2" else {"roughness": 0.0}
    if lobe_id == sheen.LOBE.id:
        return {}
    return None


def setups(version: Sequence[int]) -> list[tuple[str, dict[str, str]]]:
    """Every native node set-up Blender ``version`` has and a lobe writes: (lobe id, options)
    for each lobe and every combination of its options, ``blender`` set to the form that release
    computes."""
    out = []
    for lt in LOBES:
        if not available(lt.id, version):
            continue
        free = {name: values for name, values in lt.options.items() if name != versions.OPTION}
        for combo in itertools.product(*free.values()):
            out.append((lt.id, {**dict(zip(free, combo)), **versions.options_for(lt.id, version)}))
    return out


def setup_name(lobe_id: str, options: dict[str, str]) -> str:
    """``blender_glossy_ggx_4_5``: the lobe and its option values."""
    return "_".join([lobe_id, *options.values()])


__all__ = ["ALPHAS", "FIRST_RELEASE", "LOBES", "NODES", "NodeSpec", "available",
           "colour_linear_holds", "setup_name", "setups"]
