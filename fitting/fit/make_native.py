"""Any stack as a native material (:func:`make_native`), and what a native material could not
express of what it approximates (:func:`unexpressed`).

Lobes that are Blender closures map onto their nodes (:func:`map_native`):

- ``lambert`` with scale s: the Diffuse BSDF of Roughness 0 and Color s, exactly;
- ``cook_torrance`` with f0 = 1: the Glossy BSDF of the same distribution, Roughness
  (alpha_x alpha_y)^(1/4) and the Anisotropy that gives the alphas' ratio, Color the scale.
  Not exact: our Cook-Torrance masks with the separable Smith G1(wi) G1(wo), Cycles with the
  height-correlated 1 / (1 + Lambda(wi) + Lambda(wo)), and for Beckmann Cycles' Lambda is
  Walter's rational fit where ours is exact (docs/native.md measures both);
- ``cook_torrance`` with f0 < 1 and scale 1 in every channel: the Metallic BSDF (F82 Tint) of
  Base Color f0 and Edge Tint 1, which is Schlick's Fresnel exactly (the same masking note);
- a native lobe: itself, in the form of its closure that the release computes.

Every other stack is **refitted** onto native models on its own samples
(:class:`~fitting.sources.stack_source.StackSource`): the Principled BSDF where the release
has it written, and Diffuse plus one or two Glossy BSDFs; the lowest Ngan error wins, an
earlier (simpler) model within :data:`PREFERENCE` of it. A mapping that is not exact is
refitted from itself as well, and the better of the two kept. Every error is on all of the
stack's samples.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from .. import lobes
from ..coords import dirs_to_half_diff
from ..evaluate import Directions, lobe_value
from ..lobes import native
from ..lobes.native import versions
from ..sources.base import SampleSet, Source
from ..sources.stack_source import StackSource
from ..stack import Lobe, Stack
from ..stackfile import dump
from . import metrics
from .native import (
    SAME,
    NativeError,
    fit_native,
    is_native,
    native_constraints,
    node_settings,
    release,
    version_text,
)
from .problem import Progress
from .run import FitResult, fit

#: A later native model must be this much better (in Ngan error) than an earlier one to win.
PREFERENCE = 1.02
#: Samples each refit runs on (errors are on all).
SAMPLES = 20_000
#: A mapped stack whose Ngan error is below this share of the stack's own (the zero BRDF's
#: error) is exact, and not refitted.
EXACT = 1e-9


@dataclass
class Conversion:
    """A stack made native: the native stack (its source the stack, its history the making)
    and how it was made, with its error against the stack on every metric."""

    native: Stack
    #: ``native`` (the stack was one), ``mapped`` (lobe by lobe) or ``refitted``.
    method: str
    #: The native model refitted onto (``mapped`` for a mapping).
    model: str
    version: tuple[int, int]
    errors: dict[str, float]
    notes: list[str] = field(default_factory=list)
    #: Every model tried: {"model", "errors", "time_s", "stop_reason"}.
    candidates: list[dict] = field(default_factory=list)
    unexpressed: dict = field(default_factory=dict)
    cancelled: bool = False

    def report(self) -> dict:
        return {"method": self.method, "model": self.model, "blender": version_text(self.version),
                "errors": dict(self.errors), "notes": list(self.notes), "candidates": list(self.candidates),
                "unexpressed": self.unexpressed, "cancelled": self.cancelled,
                "nodes": [{"node": n.node, "properties": dict(n.properties), "inputs": dict(n.inputs)}
                          for n in node_settings(self.native)]}


# -- the mapping ---------------------------------------------------------------------------

MASKING = ("Smith masking: separable G1(wi) G1(wo) in cook_torrance, height-correlated "
           "1 / (1 + Lambda(wi) + Lambda(wo)) in Cycles")
BECKMANN_LAMBDA = "Beckmann's Lambda: exact (erfc) in cook_torrance, Walter's rational fit in Cycles"
SCHLICK = "Schlick's Fresnel of f0 is the Metallic BSDF's F82 Tint of Base Color f0 and Edge Tint 1"


def counterpart(lobe: Lobe, scales: Sequence[float], version: Sequence[int]) -> tuple[Lobe, list[str]] | None:
    """The native lobe a lobe of channel weights ``scales`` maps onto in Blender ``version``
    (same scale, or scale 1 where a Metallic BSDF takes it), and the differences between the
    two; None where there is none (see the module docs)."""
    if lobe.type in native.NODES:
        form = versions.options_for(lobe.type, version)
        notes = [] if lobe.options.get(versions.OPTION) == form.get(versions.OPTION) else [
            f"{lobe.type}: the form {form[versions.OPTION]} of the closure, for Blender {version_text(version)}"]
        return replace(lobe, options={**lobe.options, **form}), notes
    if lobe.type == "lambert":
        return Lobe("blender_diffuse", {"base_color": 1.0, "roughness": 0.0}, lobe.scale,
                    versions.options_for("blender_diffuse", version)), []
    if lobe.type != "cook_torrance":
        return None
    distribution = lobe.options.get("distribution", "ggx")
    ax, ay, f0 = lobe.params["alpha_x"], lobe.params["alpha_y"], lobe.params["f0"]
    notes = [MASKING] + ([BECKMANN_LAMBDA] if distribution == "beckmann" else [])
    alpha = math.sqrt(ax * ay)
    if f0 >= 1.0:
        if not native.available("blender_glossy", version):
            return None
        # glossy_alphas: alpha (1 - a), alpha / (1 - a) for a > 0; alpha / (1 + a), alpha (1 + a) below.
        anisotropy = 1.0 - math.sqrt(ax / ay) if ax <= ay else math.sqrt(ay / ax) - 1.0
        options = {"distribution": distribution, **versions.options_for("blender_glossy", version)}
        mapped = Lobe("blender_glossy", {"base_color": 1.0, "roughness": math.sqrt(alpha), "anisotropy": anisotropy,
                                         "rotation": 0.0}, lobe.scale, options)
        return (mapped, notes) if abs(anisotropy) <= 0.99 and _seen(mapped) else None
    if any(abs(s - 1.0) > SAME for s in scales) or not native.available("blender_metallic_f82", version):
        return None
    # metallic_alphas: alpha / s along the tangent, alpha s across, s^2 = 1 - 0.9 anisotropy,
    # x the rougher; the tangent a quarter turned where y is.
    ratio, rotation = (ay / ax, 0.0) if ax >= ay else (ax / ay, 0.25)
    anisotropy = (1.0 - ratio) / 0.9
    options = {"distribution": distribution, **versions.options_for("blender_metallic_f82", version)}
    params = {**lobes.get("blender_metallic_f82").defaults(), "base_color": f0, "edge_tint": 1.0,
              "roughness": math.sqrt(alpha), "anisotropy": anisotropy, "rotation": rotation}
    mapped = Lobe("blender_metallic_f82", params, (1.0,), options)
    return (mapped, [SCHLICK, *notes]) if anisotropy <= 1.0 and _seen(mapped) else None


def _seen(lobe: Lobe) -> bool:
    """Whether a point light sees the microfacet closure: above Cycles' mirror threshold."""
    wi = np.array([[0.0, 0.0, 1.0]])
    return bool(lobe_value(lobe.type, lobe.params, Directions(wi, wi, np.float64), lobe.options)[0] > 0)


def map_native(stack: Stack, version: Sequence[int]) -> tuple[Stack, list[str]] | None:
    """The stack with every lobe replaced by its native counterpart (:func:`counterpart`), as a
    native stack for ``version`` (Linear where every counterpart is linear in its colour, else
    Fixed with the Linear scales as colours), and the differences; None where a lobe has no
    counterpart or the result is no node tree."""
    version = release(version)
    notes: list[str] = []
    if stack.representation == "linear":
        mapped = []
        for lobe in stack.lobes:
            found = counterpart(lobe, lobe.scale, version)
            if found is None:
                return None
            mapped.append(found[0])
            notes += found[1]
        if all(_linear(lobe) for lobe in mapped):
            candidate = replace(stack, lobes=tuple(mapped), fits=())
        else:
            candidate = Stack.fixed([[lobe.with_scale([lobe.scale[c]]) if _linear(lobe) else lobe
                                      for lobe in mapped] for c in range(stack.channels)],
                                    channel_names=stack.channel_names)
    else:
        per_channel = []
        for channel in stack.lobes:
            row = []
            for lobe in channel:
                found = counterpart(lobe, lobe.scale, version)
                if found is None:
                    return None
                row.append(found[0].with_scale(lobe.scale) if _linear(found[0]) else found[0])
                notes += found[1]
            per_channel.append(row)
        candidate = Stack.fixed(per_channel, channel_names=stack.channel_names)
    return (candidate, list(dict.fromkeys(notes))) if is_native(candidate, version) else None


def _linear(lobe: Lobe) -> bool:
    holds = native.colour_linear_holds(lobe.type, lobe.options)
    return holds is not None and all(lobe.params.get(k) == v for k, v in holds.items())


# -- the conversion --------------------------------------------------------------------------


def default_models(version: Sequence[int]) -> list[str]:
    """The native models a stack is refitted onto in Blender ``version``, simplest first."""
    models = ["principled"] if native.available("blender_principled", version) else []
    return [*models, "diffuse+glossy:ggx", "diffuse+2*glossy:ggx"]


def make_native(stack: Stack, version: Sequence[int] = versions.DEFAULT, models: Sequence[str] | None = None,
                samples: int | None = SAMPLES, seed: int = 0, progress: Progress | None = None,
                should_stop: Callable[[], bool] | None = None) -> Conversion:
    """``stack`` as a native material for Blender ``version``: itself if it is one, its lobes
    mapped if they all have counterparts, else refitted onto ``models`` (default
    :func:`default_models`; given, only they are tried), each fit on ``samples`` of the stack's
    own samples with the fitter's screened starts; ``progress`` and ``should_stop`` as in
    :func:`fitting.fit.fit` (a cancel keeps the best native stack so far)."""
    version = release(version)
    if stack.channels not in (1, 3):
        raise NativeError(f"a native material has 1 or 3 channels (colour); this stack has {stack.channels}")
    source = StackSource(replace(stack, fits=(), source=None), name="stack")
    everything = source.samples(None, seed)
    options = {"samples": samples, "seed": seed, "progress": progress, "should_stop": should_stop}
    tried: list[_Candidate] = []

    def add(native_stack: Stack, model: str, result: FitResult | None) -> None:
        tried.append(_Candidate(native_stack, model, result, metrics.all_errors_of(
            everything, native_stack.eval, symmetric=native_stack.mirror_symmetric)))

    notes: list[str] = []
    mapped = map_native(stack, version) if models is None else None
    if models is None and is_native(stack, version):
        add(stack, "native", None)
    elif mapped is not None:
        notes = mapped[1]
        add(mapped[0], "mapped", None)
        if tried[0].errors["ngan"] > EXACT * _zero_error(everything):
            add(*_refit(source, mapped[0], options))
    else:
        for model in models or default_models(version):
            result = fit_native(source, model, version, **options)
            add(result.stack, model, result)
            if result.stop_reason == "cancelled":
                break
    best = min(c.errors["ngan"] for c in tried)
    chosen = next(c for c in tried if c.errors["ngan"] <= PREFERENCE * best)
    method = chosen.model if chosen.model in ("native", "mapped") else "refitted"
    record = chosen.result.history_entry() if chosen.result is not None else {
        "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "settings": {"model": chosen.model},
        "errors": dict(chosen.errors),
        "stack": {k: v for k, v in dump(chosen.stack).items() if k not in ("fits", "source")}}
    record["settings"].update(method=method, native=version_text(version))
    native_stack = replace(chosen.stack, source=source.reference(), fits=(record,))
    return Conversion(native_stack, method, chosen.model, version, dict(chosen.errors), notes,
                      [c.summary() for c in tried], unexpressed(everything, native_stack, stack, version),
                      cancelled=any(c.result is not None and c.result.stop_reason == "cancelled" for c in tried))


@dataclass(frozen=True)
class _Candidate:
    stack: Stack
    model: str
    result: FitResult | None
    #: On all samples.
    errors: dict[str, float]

    def summary(self) -> dict:
        return {"model": self.model, "errors": dict(self.errors),
                "time_s": self.result.wall_time_s if self.result is not None else 0.0,
                "stop_reason": self.result.stop_reason if self.result is not None else self.model}


def _refit(source: Source, mapped: Stack, options: dict) -> tuple[Stack, str, FitResult]:
    """The mapped stack refitted from itself, its values kept native."""
    result = fit(source, mapped, constraints=native_constraints(mapped, source.isotropic), **options)
    return result.stack, "mapped, refitted", result


def _zero_error(samples: SampleSet) -> float:
    return metrics.all_errors(samples, np.zeros_like(samples.values))["ngan"]


# -- what a native material cannot express --------------------------------------------------

#: Regions of the (wi, wo) domain the error is shared over, in order (a sample belongs to the
#: first that holds it): the specular peak (theta_h below 10 degrees), back-scatter (light and
#: view within 30 degrees of each other, theta_d below 15), grazing (either beyond 60 degrees),
#: and the rest.
REGIONS = ("specular", "back-scatter", "grazing", "elsewhere")


def region_of(samples: SampleSet) -> np.ndarray:
    """The index into :data:`REGIONS` of every sample."""
    theta_h, _, theta_d, _ = dirs_to_half_diff(samples.wi, samples.wo)
    grazing = np.minimum(samples.wi[:, 2], samples.wo[:, 2]) < math.cos(math.radians(60.0))
    return np.select([theta_h < math.radians(10.0), theta_d < math.radians(15.0), grazing], [0, 1, 2], 3)


def error_regions(samples: SampleSet, model: np.ndarray) -> list[dict]:
    """Per region: its share of the squared Ngan error of ``model`` (N, C) and its share of the
    Ngan weight (solid angle times cos^2, within 80 degrees), so that an error share well above
    the weight share shows what the model misses there."""
    w = metrics.weighting("ngan", samples).weights
    squared = w * np.sum((samples.values - model) ** 2, axis=-1)
    region = region_of(samples)
    total_e, total_w = max(float(squared.sum()), 1e-300), max(float(w.sum()), 1e-300)
    return [{"region": name, "error_share": float(squared[region == r].sum() / total_e),
             "weight_share": float(w[region == r].sum() / total_w)} for r, name in enumerate(REGIONS)]


def unexpressed(samples: SampleSet, native_stack: Stack, stack: Stack | None = None,
                version: Sequence[int] = versions.DEFAULT) -> dict:
    """What the native material does not express of the samples' BRDF: the error by region
    (:func:`error_regions`) and, for a stack, each lobe with its native counterpart (None:
    none, refitted) and its share of the stack's reflected radiance (the Ngan weight, so the
    share of what the error is measured on)."""
    out = {"regions": error_regions(samples, native_stack.eval(samples.directions))}
    if stack is None:
        return out
    w = metrics.weighting("ngan", samples).weights
    dirs = samples.directions
    total = max(float(np.sum(w[:, None] * stack.eval(dirs))), 1e-300)
    lobes = []
    for term in stack.terms():
        found = counterpart(term.lobe, term.weights if term.channel is None else term.lobe.scale, version)
        share = float(np.sum(w[:, None] * _term_value(term, dirs))) / total
        lobes.append({"path": term.path, "type": term.lobe.type, "share": share,
                      "counterpart": None if found is None else found[0].type,
                      "differences": [] if found is None else found[1]})
    out["lobes"] = lobes
    return out


def _term_value(term, dirs) -> np.ndarray:
    value = lobe_value(term.lobe.type, term.lobe.params, dirs, term.lobe.options)
    return value[:, None] * np.asarray(term.weights)[None, :]
