"""Native materials: stacks of Blender's own closures (:mod:`fitting.lobes.native`) that are a
node tree of Blender BSDF nodes, and fits whose model is one.

A stack is **native** when every lobe is a native lobe and the stack is what nodes compute:

- *Linear*: every lobe linear in its Color (:func:`~fitting.lobes.native.colour_linear_holds`:
  Glossy BSDF with GGX or Beckmann, the Lambertian Diffuse BSDF, the Sheen BSDF), base colour 1,
  the scale its Color, one node per lobe summed by Add Shaders;
- *Fixed*: every channel the same lobes with the same options, the values of a colour or vector
  socket per channel (:attr:`~fitting.lobes.native.NodeSpec.colour`), every other value equal
  in all channels, scale 1 (or, for a lobe linear in its colour, the channel's factor of it):
  one node per lobe with RGB sockets.

:func:`node_settings` turns such a stack into the nodes (plain data, no bpy), and refuses any
other stack with a :class:`NativeError` that names the lobe and value.

**Native models** are model strings over the nodes' short names: ``principled`` (add ``+coat``
and ``+sheen`` to free those layers), ``metallic`` (F82 Tint; ``conductor`` the physical
one), and sums of ``diffuse``, ``glossy:ggx`` or ``glossy:beckmann`` and ``sheen``, with the
lobes' own options (``metallic:multi_ggx``) and ``N*`` repeats (``diffuse+2*glossy:ggx``).
:func:`native_model` reads one into a template and the :class:`~fitting.fit.model.Constraints`
that keep every fitted stack native: colour values free per channel, one shared value (a tie
group) for every other socket of the node, scales held at 1 in a Fixed stack, the layers and
values a model does not name held (:data:`HELD`), anisotropy held at 0 for an isotropic source.
:func:`fit_native` fits a source to one with the ordinary fitter.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np

from ..lobes import native
from ..lobes.native import principled, versions
from ..sources.base import Source
from ..stack import Lobe, Stack
from .model import Constraints, FitError, parse_model
from .run import DEFAULT_STARTS, FitResult, fit

#: Short names of the native nodes in a native model string.
SHORT_NAMES = {"diffuse": "blender_diffuse", "glossy": "blender_glossy", "sheen": "blender_sheen",
               "metallic": "blender_metallic_f82", "conductor": "blender_metallic_conductor",
               "principled": "blender_principled"}
#: Principled layers a native model can free: ``principled+coat``, ``principled+sheen``.
LAYERS = {"coat": ("coat_weight", "coat_roughness"), "sheen": ("sheen_weight", "sheen_roughness")}
#: A native model's thin film: none (a film's colours come from every channel's sensitivity,
#: beyond what a per-channel fit can tie), and each channel's lobe its own ``channel``.
NO_FILM = {"thin_film_thickness": 0.0, "thin_film_ior": 1.33}
#: Lobe id -> parameters a native model holds at these values unless a layer frees them: the
#: Principled's IOR (its IOR Level scales the same F0), its tints (their largest channels enter
#: every channel, beyond what a per-channel fit can tie) and its layers off; thin films off.
HELD: dict[str, dict[str, float]] = {
    "blender_principled": {"ior": 1.5, "specular_tint": 1.0, "specular_tint_max": 1.0, "specular_tint_max_all": 1.0,
                           "coat_tint": 1.0, "coat_ior": 1.5, "sheen_tint": 1.0, "sheen_tint_max": 1.0,
                           "coat_weight": 0.0, "coat_roughness": 0.03, "sheen_weight": 0.0, "sheen_roughness": 0.5,
                           "specular_tint_0": 1.0, "specular_tint_1": 1.0, "specular_tint_2": 1.0, **NO_FILM},
    "blender_metallic_f82": NO_FILM,
    "blender_metallic_conductor": NO_FILM,
}
#: The parameter naming a lobe's colour channel (held: channel c's lobe is channel c).
CHANNEL = "channel"
#: Where a native model's fit starts, for values whose closure switches a layer or branch off
#: at the default (a Principled with Metallic 0 has no metallic layer to move, a Diffuse
#: Roughness of 0 is Lambert's branch): a value inside the range, whose derivative is there.
START: dict[str, dict[str, float]] = {
    "blender_principled": {"metallic": 0.5, "diffuse_roughness": 0.2, "coat_weight": 0.5, "sheen_weight": 0.5},
}
#: The rotation sockets: held at 0 (a fit's tangent is the data's).
ROTATIONS = ("rotation", "anisotropic_rotation")
#: The anisotropy sockets: held at 0 for an isotropic source; an anisotropic one starts at
#: +-ANISOTROPY_START (both are fitted, the Glossy BSDF's isotropic band |a| <= 1e-4 has no
#: derivative), or at +ANISOTROPY_START with the tangent a quarter turned (the Metallic and
#: Principled BSDFs take anisotropy in [0, 1]).
ANISOTROPY = ("anisotropy", "anisotropic")
ANISOTROPY_START = 0.3
#: Weight parameter of the closures that are linear in their colour.
WEIGHT = "base_color"
#: Relative difference below which two channels' values of one socket count as equal.
SAME = 1e-6


class NativeError(ValueError):
    """A stack that is not a node tree of Blender BSDF nodes, or a native model string that
    names none; the message names the lobe and the value."""


@dataclass(frozen=True)
class NodeSetting:
    """One BSDF node of a native material: its type, properties and every input's value."""

    lobe: str
    node: str
    properties: Mapping[str, str]
    #: Socket name -> a float, or (r, g, b) for a colour or vector socket.
    inputs: Mapping[str, float | tuple[float, float, float]]


@dataclass(frozen=True)
class NativeModel:
    """A native model read for one Blender release: the template to fit and its constraints."""

    name: str
    version: tuple[int, int]
    template: Stack
    constraints: Constraints


def release(version: Sequence[int]) -> tuple[int, int]:
    return int(version[0]), int(version[1])


def version_text(version: Sequence[int]) -> str:
    return f"{version[0]}.{version[1]}"


def parse_version(text: str) -> tuple[int, int]:
    """``"5.0"`` (or ``"5.0.1"``) -> (5, 0); ValueError naming the text otherwise."""
    parts = text.strip().split(".")
    try:
        if len(parts) < 2:
            raise ValueError
        return int(parts[0]), int(parts[1])
    except ValueError:
        raise ValueError(f"Blender version {text!r}: write MAJOR.MINOR, e.g. 5.0") from None


# -- what a native stack is -------------------------------------------------------------------


def is_native(stack: Stack, version: Sequence[int] | None = None) -> bool:
    try:
        node_settings(stack, version)
    except NativeError:
        return False
    return True


def node_settings(stack: Stack, version: Sequence[int] | None = None) -> list[NodeSetting]:
    """The nodes a native stack is (one per lobe, in stack order; a 1-channel stack is grey),
    checked for ``version`` (the form each closure takes there) when given; NativeError for a
    stack that no node tree computes."""
    if stack.channels not in (1, 3):
        raise NativeError(f"a native material has 1 or 3 channels (colour); this stack has {stack.channels}")
    columns = _columns(stack)
    return [_node(lobes, scales, version) for lobes, scales in columns]


def _columns(stack: Stack) -> list[tuple[list[Lobe], list[float]]]:
    """Per node: its lobe in every colour channel and that channel's scale."""
    if stack.representation == "linear":
        return [([lobe] * 3, list(lobe.scale) * 3 if stack.channels == 1 else list(lobe.scale))
                for lobe in stack.lobes]
    per_channel = list(stack.lobes) * 3 if stack.channels == 1 else list(stack.lobes)
    counts = {len(channel) for channel in per_channel}
    if len(counts) != 1:
        raise NativeError("a Fixed native stack has the same lobes in every channel; these channels have "
                          f"{', '.join(str(len(c)) for c in per_channel)}")
    return [([channel[j] for channel in per_channel], [channel[j].scale[0] for channel in per_channel])
            for j in range(counts.pop())]


def _node(lobes: list[Lobe], scales: list[float], version: Sequence[int] | None) -> NodeSetting:
    first = lobes[0]
    where = f"lobe {first.type!r}"
    if first.type not in native.NODES:
        raise NativeError(f"{where}: not a Blender closure (native lobes: {', '.join(native.NODES)})")
    if any(lobe.type != first.type or lobe.options_key != first.options_key for lobe in lobes):
        raise NativeError(f"{where}: the channels' lobes differ in type or options")
    options = {**first.lobe_type.default_options(), **first.options}
    if version is not None:
        if not native.available(first.type, version):
            raise NativeError(f"{where}: Blender {version_text(version)} has no such node")
        wanted = versions.options_for(first.type, version).get(versions.OPTION)
        if wanted is not None and options[versions.OPTION] != wanted:
            raise NativeError(f"{where}: made for the form {options[versions.OPTION]!r} of its closure; Blender "
                              f"{version_text(version)} computes {wanted!r}: make the native material again")
    spec = native.NODES[first.type]
    holds = native.colour_linear_holds(first.type, options)
    linear = holds is not None and all(lobe.params[k] == v for lobe in lobes for k, v in holds.items())
    inputs: dict[str, float | tuple[float, float, float]] = {}
    for name, socket in spec.sockets_for(options).items():
        values = [lobe.params[name] for lobe in lobes]
        if name in spec.since and all(v == first.lobe_type.defaults()[name] for v in values):
            continue  # a socket newer than some releases, at its default: left alone
        if version is not None and not spec.has_socket(name, version):
            raise NativeError(f"{where}: Blender {version_text(version)}'s node has no {socket} the lobe follows "
                              f"(docs/native.md); {name} must stay at its default")
        if name in spec.colour:
            if name == WEIGHT and linear:
                values = [v * s for v, s in zip(values, scales)]
            inputs[socket] = tuple(float(v) for v in values)
        elif max(values) - min(values) > SAME * max(abs(max(values)), 1.0):
            raise NativeError(f"{where}: {name} differs between channels ({', '.join(f'{v:g}' for v in values)}); "
                              f"the node's {socket} socket is one value")
        else:
            inputs[socket] = float(values[0])
    if not linear and any(abs(s - 1.0) > SAME for s in scales):
        raise NativeError(f"{where}: scale {', '.join(f'{s:g}' for s in scales)} on a closure that is not linear "
                          "in its colour (a node has no scale)")
    if first.type == principled.LOBE.id:
        _check_maxima(lobes, inputs)
    return NodeSetting(first.type, spec.node, spec.properties(options), inputs)


def _check_maxima(lobes: list[Lobe], inputs: Mapping) -> None:
    """The Principled lobes' largest tint channels are what its sockets give."""
    expected = principled.channel_maxima(np.array(inputs["Specular Tint"]), np.array(inputs["Sheen Tint"]),
                                         inputs["Coat Weight"], np.array(inputs["Coat Tint"]),
                                         lobes[0].options[versions.OPTION])
    for name, value in expected.items():
        if any(abs(lobe.params[name] - float(value)) > SAME for lobe in lobes):
            raise NativeError(f"lobe 'blender_principled': {name} {lobes[0].params[name]:g} is not the largest "
                              f"channel of its socket ({float(value):g})")


# -- native models ------------------------------------------------------------------------------


def is_native_model(model: str) -> bool:
    """Whether ``model`` names native nodes (its first lobe a short name or a native lobe id)."""
    if not isinstance(model, str) or not model.strip():
        return False
    first = model.split("+")[0].strip().rpartition("*")[2].split(":")[0].strip()
    return first in SHORT_NAMES or first in native.NODES


def native_model(model: str, channels: int, version: Sequence[int], isotropic: bool) -> NativeModel:
    """``model`` (a native model string) for Blender ``version``: the template (the running
    form of each closure, defaults as the node's) and the constraints that keep it native;
    FitError for a model no node tree of that release is."""
    version = release(version)
    if channels not in (1, 3):
        raise FitError(f"native model {model!r}: a native material has 1 or 3 channels (colour); the data have "
                       f"{channels}")
    parts = [p.strip() for p in model.split("+")]
    layers: set[str] = set()
    lobe_parts = []
    for part in parts:
        if part in LAYERS and lobe_parts and lobe_parts[-1].split(":")[0] in ("principled", principled.LOBE.id):
            layers.add(part)
        else:
            lobe_parts.append(part)
    translated = []
    for part in lobe_parts:
        count, star, rest = part.rpartition("*")
        name, colon, options = rest.partition(":")
        name = name.strip()
        if name not in SHORT_NAMES and name not in native.NODES:
            raise FitError(f"native model {model!r}: {name!r} is not a Blender node (names: {', '.join(SHORT_NAMES)}"
                           f"{', and the layers ' + ', '.join(LAYERS) + ' after principled' if 'principled' in model else ''})")
        translated.append(f"{count}{star}{SHORT_NAMES.get(name, name)}{colon}{options}")
    parsed = parse_model("+".join(translated), 1, "linear")
    free_layers = {name for layer in layers for name in LAYERS[layer]}
    lobes_ = []
    for lobe in parsed.lobes:
        if not native.available(lobe.type, version):
            raise FitError(f"native model {model!r}: Blender {version_text(version)} has no {lobe.lobe_type.title}")
        wanted = versions.options_for(lobe.type, version)
        given = lobe.options.get(versions.OPTION)
        if given is not None and given != wanted.get(versions.OPTION):
            raise FitError(f"native model {model!r}: {lobe.type} takes the form Blender {version_text(version)} "
                           f"computes ({wanted.get(versions.OPTION)}); leave out blender={given}")
        options = {**lobe.options, **wanted}
        held = {k: v for k, v in HELD.get(lobe.type, {}).items() if k not in free_layers}
        held |= {k: lobe.lobe_type.defaults()[k] for k in native.NODES[lobe.type].absent_for(options)}
        start = {k: v for k, v in START.get(lobe.type, {}).items() if k not in held}
        params = {**lobe.params, **held, **start}
        lobes_.append(replace(lobe, params=params, options=options))
    holds = [native.colour_linear_holds(lobe.type, lobe.options) for lobe in lobes_]
    if all(h is not None for h in holds):
        template = Stack.linear([lobe.with_params(**{WEIGHT: 1.0}, **h).with_scale([1.0] * channels)
                                 for lobe, h in zip(lobes_, holds)], channels=channels)
    elif len(lobes_) == 1:
        template = Stack.fixed([[_in_channel(lobes_[0], c)] for c in range(channels)])
    else:
        names = ", ".join(lobe.lobe_type.title for lobe, h in zip(lobes_, holds) if h is None)
        raise FitError(f"native model {model!r}: {names} is not linear in its colour, so it fits alone (one node, "
                       "its colours per channel); for a sum with a diffuse base use principled")
    return NativeModel(model.strip(), version, template, native_constraints(template, isotropic, layers))


def _in_channel(lobe: Lobe, channel: int) -> Lobe:
    """``lobe`` as colour channel ``channel``'s (where it has a ``channel`` parameter)."""
    return lobe.with_params(**{CHANNEL: float(channel)}) if CHANNEL in lobe.params else lobe


def native_constraints(stack: Stack, isotropic: bool, layers: set[str] | frozenset[str] = frozenset()) -> Constraints:
    """What keeps a fit of the native ``stack`` native (see the module docs): in a Linear stack
    the weight and the parameters its colour linearity needs held; in a Fixed one the colour
    values free per channel, every other value tied across the channels and every scale held;
    rotations, :data:`HELD` values (but for ``layers``) and, for an ``isotropic`` source, the
    anisotropy held."""
    held: set[tuple[str, str]] = set()
    ties = []
    free_layers = {name for layer in layers for name in LAYERS[layer]}
    if stack.representation == "linear":
        for k, lobe in enumerate(stack.lobes):
            fixed = [WEIGHT, *native.colour_linear_holds(lobe.type, lobe.options), *_held_names(isotropic),
                     *native.NODES[lobe.type].absent_for(lobe.options)]
            held |= {(f"lobes[{k}]", name) for name in fixed if name in lobe.params}
        return Constraints(held=frozenset(held))
    for j, lobe in enumerate(stack.lobes[0]):
        paths = [f"lobes[{c}][{j}]" for c in range(stack.channels)]
        colour = native.NODES[lobe.type].colour
        fixed = (set(_held_names(isotropic)) | set(HELD.get(lobe.type, {})) - free_layers | {CHANNEL}
                 | set(native.NODES[lobe.type].absent_for(lobe.options)))
        for name in lobe.lobe_type.param_names:
            if name in fixed:
                held |= {(path, name) for path in paths}
            elif name not in colour and len(paths) > 1:
                ties.append(tuple((path, name) for path in paths))
    paths = {path for path, _ in stack.all_lobes()}
    return Constraints(tuple(ties), frozenset(held), frozenset(paths))


def _held_names(isotropic: bool) -> list[str]:
    return [*ROTATIONS, *(ANISOTROPY if isotropic else ())]


def fit_native(source: Source, model: str, version: Sequence[int] = versions.DEFAULT, **options) -> FitResult:
    """Fit ``source`` directly to the native ``model`` for Blender ``version``: the fitter of
    :func:`fitting.fit.fit` with ``options`` (but ``representation``, which the model decides),
    screened starts by default. An anisotropic source fitted with a Metallic or Principled node
    (anisotropy in [0, 1]: rougher along the tangent) is fitted with the tangent and with it
    turned a quarter, and the better fit is kept."""
    options.pop("representation", None)
    nm = native_model(model, source.channels, version, source.isotropic)
    starts = options.pop("starts", None) or DEFAULT_STARTS
    best = None
    for template in [nm.template] if source.isotropic else anisotropic_starts(nm.template):
        result = fit(source, template, starts=starts, constraints=nm.constraints, **options)
        if best is None or _error(result) < _error(best) or result.stop_reason == "cancelled":
            best = result
        if result.stop_reason == "cancelled":
            break
    best.settings.update(model=nm.name, native=version_text(nm.version))
    return best


def anisotropic_starts(stack: Stack) -> list[Stack]:
    """Two starts of a native stack for an anisotropic source (:data:`ANISOTROPY`): every
    anisotropy at +-ANISOTROPY_START, or at +ANISOTROPY_START with the rotation a quarter turn."""

    def start(lobe: Lobe, second: bool) -> Lobe:
        values = {}
        for name in ANISOTROPY:
            if name in lobe.params:
                lo = lobe.lobe_type.params[lobe.lobe_type.param_names.index(name)].lo
                values[name] = -ANISOTROPY_START if second and lo < 0 else ANISOTROPY_START
                if lo >= 0 and second:
                    values.update({r: 0.25 for r in ROTATIONS if r in lobe.params})
        return lobe.with_params(**values)

    def each(second: bool) -> Stack:
        if stack.representation == "linear":
            return replace(stack, lobes=tuple(start(lobe, second) for lobe in stack.lobes))
        return replace(stack, lobes=tuple(tuple(start(lobe, second) for lobe in channel) for channel in stack.lobes))

    return [each(False), each(True)]


def _error(result: FitResult) -> float:
    return result.errors[result.metric]
