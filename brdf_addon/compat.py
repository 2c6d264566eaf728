"""Every difference between the Blender versions the extension supports, in one module.

Supported: Blender 4.2 LTS, 4.5 LTS, 5.0 and the current release 5.3 (the manifest's
``blender_version_min`` is 4.2.0). Each entry names the versions it covers, as measured with
the ``bpy`` wheels from PyPI: 4.2.23, 4.5.18, 5.0.1 and 5.3.1 by ``tests/compat`` (``make
test-compat``), 5.1.2 and 5.2.4 by hand. Where the running Blender can be asked (an engine id,
an attribute), the answer is read from it rather than from its version number, so releases
between the measured ones answer for themselves. Nothing outside this module tests
``bpy.app.version`` or probes for such a difference: code that meets one calls a function
here. docs/blender-versions.md tables them all, with the differences the add-on avoids
instead of handling (a crash in OSL's ``gettextureinfo``, closures that changed).
"""

from __future__ import annotations

import glob
import importlib.util
import os
import sys

import bpy

_ENGINES = {item.identifier for item in bpy.types.RenderSettings.bl_rna.properties["engine"].enum_items}

#: The EEVEE render engine id. 4.2 replaced EEVEE by "EEVEE Next", id ``BLENDER_EEVEE_NEXT``
#: (measured 4.2.23, 4.5.18); 5.0 gave it back the id ``BLENDER_EEVEE`` (measured 5.0.1 to 5.3.1).
#: Read from the engine list, where each of these versions has exactly one of the two.
EEVEE: str = "BLENDER_EEVEE_NEXT" if "BLENDER_EEVEE_NEXT" in _ENGINES else "BLENDER_EEVEE"


def material_tree(material: bpy.types.Material) -> bpy.types.NodeTree:
    """The material's shader node tree. Up to 4.5 a new material has none until ``use_nodes``
    is set; from 5.0 every material has its tree (and ``use_nodes`` is deprecated)."""
    if material.node_tree is None:
        material.use_nodes = True
    return material.node_tree


def script_nodes_need_oslquery() -> bool:
    """Whether Cycles declares a Script node's sockets through the Python ``oslquery`` package
    that Blender bundles (measured 4.5.18, 5.0.1, 5.1.2, 5.2.4, 5.3.1) rather than in C++ through
    ``_cycles.osl_update_node`` (4.2.23, whose bpy wheel has no ``oslquery`` and needs none).
    Asked of Cycles itself, so the releases between, not measured, answer for themselves."""
    import _cycles  # built into Blender, importable before the Cycles add-on is enabled

    return not hasattr(_cycles, "osl_update_node")


def modifier_inputs_are_rna(modifier: bpy.types.NodesModifier) -> bool:
    """Whether a geometry-nodes modifier's inputs are RNA properties under
    ``modifier.properties.inputs`` (``getattr(inputs, identifier).value``, ``.type``,
    ``.attribute_name``) rather than ID properties on the modifier (``modifier[identifier]``,
    ``modifier[identifier + "_use_attribute"]``). ID properties up to 5.1 (measured 4.2.23,
    4.5.18, 5.0.1, 5.1.2, where ``modifier.properties`` is None); RNA from 5.2 (measured 5.2.4,
    5.3.1, where ``modifier[...]`` raises "TypeError: this type doesn't support IDProperties").
    A .blend keeps its values across the change (``tests/compat``)."""
    return getattr(getattr(modifier, "properties", None), "inputs", None) is not None


def _modifier_input(modifier: bpy.types.NodesModifier, identifier: str):
    """The RNA accessor of one input (5.2 on): ``value``, ``type`` and ``attribute_name``."""
    return getattr(modifier.properties.inputs, identifier)


def modifier_input(modifier: bpy.types.NodesModifier, identifier: str):
    """The value of the geometry-nodes modifier input ``identifier`` (the interface socket's
    identifier, e.g. ``Socket_2``); None where the modifier has no value for it yet."""
    if modifier_inputs_are_rna(modifier):
        return _modifier_input(modifier, identifier).value
    return modifier.get(identifier)


def set_modifier_input(modifier: bpy.types.NodesModifier, identifier: str, value) -> None:
    """Write the modifier input ``identifier`` (a number, vector, bool or ID such as an object)."""
    if modifier_inputs_are_rna(modifier):
        _modifier_input(modifier, identifier).value = value
    else:
        modifier[identifier] = value


def set_modifier_attribute(modifier: bpy.types.NodesModifier, identifier: str, attribute: str) -> None:
    """Make the field input ``identifier`` read the geometry's attribute ``attribute``."""
    if modifier_inputs_are_rna(modifier):
        accessor = _modifier_input(modifier, identifier)
        accessor.type = "ATTRIBUTE"
        accessor.attribute_name = attribute
    else:
        modifier[identifier + "_use_attribute"] = True
        modifier[identifier + "_attribute_name"] = attribute


def ensure_oslquery() -> None:
    """Make Cycles able to declare Script-node sockets (see :func:`script_nodes_need_oslquery`).

    Where Cycles reads OSL parameters through ``oslquery``: Blender's own Python has it on its
    path; the bpy module keeps it in its bundled site-packages, which is not, so that folder is
    added. Raises RuntimeError saying what is missing where neither finds it."""
    if not script_nodes_need_oslquery() or importlib.util.find_spec("oslquery") is not None:
        return
    bpy_dir = importlib.util.find_spec("bpy").submodule_search_locations[0]
    for site in glob.glob(os.path.join(bpy_dir, "*", "python", "lib", "python3*", "site-packages")):
        if os.path.isdir(os.path.join(site, "oslquery")):
            sys.path.append(site)
            return
    raise RuntimeError(f"Blender {bpy.app.version_string} has no oslquery package, which Cycles needs "
                       "to set up OSL Script nodes; the Cycles reference is unavailable in this build")


def osl_texture_t_from_bottom() -> bool:
    """Whether OSL's ``texture(name, s, t)`` in Cycles counts ``t`` from the image's bottom row.
    From the top (OIIO's convention) up to 5.1 (measured 4.2.23, 4.5.18, 5.0.1, 5.1.2); from
    the bottom from 5.2 (measured 5.2.4, 5.3.1: t = 1/8 of a 4-row image reads the bottom row).
    Nothing short of a render shows it, so this one goes by the version number."""
    return tuple(bpy.app.version[:2]) >= (5, 2)


def osl_defines() -> str:
    """Preprocessor lines to put before the add-on's OSL shader text: the conventions of this
    Blender that ``osl/brdf_texture.h`` reads."""
    return "#define BRDF_TEXTURE_T_FROM_BOTTOM 1\n" if osl_texture_t_from_bottom() else ""
