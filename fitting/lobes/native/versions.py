"""Which form of a closure a Blender release computes: the value of a native lobe's ``blender``
option for a version, without importing bpy (callers pass ``bpy.app.version``).

Read from the Cycles kernel sources bpy ships for 4.2.23, 4.5.18, 5.0.1 and 5.3.1 (docs/native.md).
A form is named by the earliest of those releases that has it; releases between two read ones
(4.3, 4.4, 5.1, 5.2) take the form of the read release before them, which is an assumption
until someone runs the closure harness there (``bench/native_closures.py``).
"""

from __future__ import annotations

from collections.abc import Sequence

#: Releases whose sources were read, oldest first.
READ = ((4, 2), (4, 5), (5, 0), (5, 3))
#: The release a native material is made for where no Blender runs (``python -m fitting``).
DEFAULT = (5, 0)

#: lobe id -> (first release of a form, option value), oldest first. Lobes whose closure is
#: the same in every read release have no ``blender`` option and are not listed.
FORMS: dict[str, tuple[tuple[tuple[int, int], str], ...]] = {
    # 4.2: Oren-Nayar as Cycles had it since 2.6x; 4.5: Fujii's improved form with OpenPBR's
    # multiple-scattering term in albedo^2; 5.3: the same term in albedo (the closure weight
    # already carries one factor of the colour).
    "blender_diffuse": (((4, 2), "4_2"), ((4, 5), "4_5"), ((5, 3), "5_3")),
    # 4.2: a microfacet closure is a mirror (unseen by point lights) up to alpha_x alpha_y = 5e-7,
    # 4.5 and later up to 2e-10.
    # 5.3: Multiscatter GGX's albedo table indexed by sqrt(cos) (fitting/lobes/native/tables.py).
    "blender_glossy": (((4, 2), "4_2"), ((4, 5), "4_5"), ((5, 3), "5_3")),
    # 4.5: the approximate conductor Fresnel; 5.0: the exact one (Born and Wolf). The node is
    # new in 4.3.
    "blender_metallic_conductor": (((4, 3), "4_5"), ((5, 0), "5_0"), ((5, 3), "5_3")),
    "blender_metallic_f82": (((4, 3), "4_5"), ((5, 3), "5_3")),
    # 4.2: no Diffuse Roughness socket (Lambert), a coat without energy compensation whose
    # albedo estimate is its Fresnel at the view; 4.5: Oren-Nayar diffuse, the coat compensated
    # and estimated from the dielectric table. 5.3: the coat weighs the layers below by its
    # estimate alone (OpenPBR's coat), the specular layer by its own channel's Multiscatter
    # darkening times the largest estimate; the estimate table 32^3 by sqrt(cos). Thin films:
    # 4.2 and 4.5 on the specular layer, a Gaussian fit of the CIE functions in XYZ; 5.0 (4.5's
    # closure otherwise) on the metallic layer too, the CIE table in the working space.
    "blender_principled": (((4, 2), "4_2"), ((4, 5), "4_5"), ((5, 0), "5_0"), ((5, 3), "5_3")),
}

OPTION = "blender"


def form(lobe_id: str, version: Sequence[int]) -> str:
    """The ``blender`` option value of ``lobe_id`` for Blender ``version`` (e.g. (5, 0, 1))."""
    release = tuple(version[:2])
    forms = FORMS[lobe_id]
    if release < forms[0][0]:
        raise ValueError(f"{lobe_id}: Blender {release[0]}.{release[1]} is older than the oldest "
                         f"supported release {forms[0][0][0]}.{forms[0][0][1]}")
    return [value for first, value in forms if first <= release][-1]


def options_for(lobe_id: str, version: Sequence[int]) -> dict[str, str]:
    """The options a native lobe needs to follow Blender ``version`` ({} where it has none)."""
    return {OPTION: form(lobe_id, version)} if lobe_id in FORMS else {}
