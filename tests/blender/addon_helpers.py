"""What the add-on operator tests share: a material in context, stacks compared at Blender's
float32 precision, small source files written from first principles, and panels drawn into a
stand-in layout."""

from __future__ import annotations

import json
import math
from contextlib import contextmanager
from pathlib import Path
from types import SimpleNamespace

import bpy

from tests.blender import bpy_harness

#: Blender stores float properties in single precision.
FLOAT32_REL = 2.0**-23


def addon(name: str):
    """A module of the installed extension's ``brdf_addon`` package."""
    return bpy_harness.extension_module(f"brdf_addon.{name}")


def fitting(name: str):
    """A module of the installed extension's ``fitting`` package."""
    return bpy_harness.extension_module(f"fitting.{name}")


@contextmanager
def on(material: bpy.types.Material):
    """Run operators as if the Properties editor showed ``material``."""
    with bpy.context.temp_override(material=material):
        yield


def close(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=4 * FLOAT32_REL, abs_tol=1e-30)


def assert_stacks_match(got, want) -> None:
    """Same structure, names and options; every number equal to float32 precision."""
    assert (got.representation, got.channels, got.channel_names) == \
        (want.representation, want.channels, want.channel_names)
    got_lobes, want_lobes = list(got.all_lobes()), list(want.all_lobes())
    assert len(got_lobes) == len(want_lobes)
    for (got_path, g), (want_path, w) in zip(got_lobes, want_lobes):
        assert (got_path, g.type) == (want_path, w.type)
        assert {**g.lobe_type.default_options(), **g.options} == {**w.lobe_type.default_options(), **w.options}
        assert set(g.params) == set(w.params)
        for name in w.params:
            assert close(g.params[name], w.params[name]), (g.type, name, g.params[name], w.params[name])
        assert len(g.scale) == len(w.scale)
        assert all(close(a, b) for a, b in zip(g.scale, w.scale)), (g.scale, w.scale)


def material_state(material: bpy.types.Material) -> str:
    """Everything the workbench keeps on a material, as text (to check "unchanged"), but for
    what reports on it: the fit and native status lines and the energy readout."""
    state = _plain(material.brdf_workbench)
    for key in ("fit_status", "native_status", "max_albedo"):
        del state[key]
    return json.dumps(state, sort_keys=True)


def _plain(value):
    if value is None or isinstance(value, (int, float, str, bool)):
        return value
    if hasattr(value, "bl_rna"):
        return {p.identifier: _plain(getattr(value, p.identifier))
                for p in value.bl_rna.properties if p.identifier != "rna_type"}
    return [_plain(v) for v in value]


def preset_path(name: str = "lambert_lafortune") -> Path:
    return fitting("stackfile").preset_path(name)


def garbage_file(folder: Path, name: str) -> Path:
    """A file of the given name whose bytes no reader accepts."""
    path = folder / name
    path.write_bytes(b"\x00\x01not a brdf\xff" * 7)
    return path


class Layout:
    """A UILayout stand-in that checks what a panel draws exists: properties, operators, lists."""

    def __init__(self, drawn: list):
        self.drawn = drawn

    def row(self, **_):
        return Layout(self.drawn)

    column = box = row

    def separator(self):
        pass

    def label(self, text: str = "", **_):
        self.drawn.append(("label", text))

    def prop(self, data, name: str, **_):
        assert name in data.bl_rna.properties, name
        self.drawn.append(("prop", name))

    def operator(self, idname: str, **_):
        category, name = idname.split(".")
        assert name in dir(getattr(bpy.ops, category)), idname
        self.drawn.append(("operator", idname))
        return SimpleNamespace()

    def template_list(self, list_type, list_id, data, name, active_data, active_name, **_):
        assert hasattr(bpy.types, list_type) and name in data.bl_rna.properties
        assert active_name in active_data.bl_rna.properties
        self.drawn.append(("list", name))

    def template_icon(self, icon_value: int, **_):
        self.drawn.append(("icon", icon_value))

    def icon(self, image) -> int:
        return 1


def draw_panel(panel: str, material, scene=None) -> list:
    """What ``panel`` draws for ``material`` (in ``scene``, default the context's): (kind, name) pairs."""
    drawn = []
    context = SimpleNamespace(material=material, scene=scene or bpy.context.scene)
    getattr(bpy.types, panel).draw(SimpleNamespace(layout=Layout(drawn)), context)
    return drawn
