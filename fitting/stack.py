"""Lobe stacks: the paper's Linear and Fixed representations (section 4), any channel count.

- *Linear*: N lobes shared by all C channels, f_c = sum_k s_kc lobe_k (each lobe has a scale
  per channel).
- *Fixed*: every channel has its own lobe list; each lobe has one scalar scale.

A :class:`Stack` validates itself on construction (known lobe types, parameters finite and in
range, scales finite and non-negative, lengths matching the channel count) and names the
offending field in the error, so nothing invalid reaches a backend, a fit or a file.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from . import lobes
from .evaluate import Directions, lobe_value, lobe_value_and_grad, options_key

REPRESENTATIONS = ("linear", "fixed")


class StackError(ValueError):
    """An invalid stack; the message starts with the path of the offending field."""


@dataclass(frozen=True)
class Lobe:
    """One lobe of a stack: its type id, parameters, options and scale(s)."""

    type: str
    params: Mapping[str, float]
    scale: tuple[float, ...]
    options: Mapping[str, str] = field(default_factory=dict)

    @classmethod
    def make(cls, type_id: str, scale: float | Sequence[float] = 1.0, options=None, **params: float) -> Lobe:
        """A lobe with default parameters overridden by ``params`` (convenient in scripts)."""
        lt = lobes.get(type_id)
        merged = {**lt.defaults(), **params}
        scale = (float(scale),) if np.ndim(scale) == 0 else tuple(float(s) for s in scale)
        return cls(type_id, merged, scale, dict(options or {}))

    @property
    def lobe_type(self) -> lobes.LobeType:
        return lobes.get(self.type)

    @property
    def options_key(self) -> tuple[tuple[str, str], ...]:
        return options_key(self.lobe_type, self.options)

    def with_scale(self, scale: Sequence[float]) -> Lobe:
        return replace(self, scale=tuple(float(s) for s in scale))

    def with_params(self, **params: float) -> Lobe:
        return replace(self, params={**self.params, **params})

    def validate(self, where: str, n_scales: int) -> None:
        if not isinstance(self.type, str):
            raise StackError(f"{where}.type: must be a lobe type name, got {self.type!r}")
        try:
            lt = lobes.get(self.type)
        except lobes.UnknownLobeError as e:
            raise StackError(f"{where}.type: {e}") from None
        for name in self.params:
            if name not in lt.param_names:
                raise StackError(f"{where}.params.{name}: lobe {self.type!r} has no such parameter "
                                 f"(it has {', '.join(lt.param_names) or 'none'})")
        for p in lt.params:
            if p.name not in self.params:
                raise StackError(f"{where}.params.{p.name}: missing (range [{p.lo:g}, {p.hi:g}])")
            value = self.params[p.name]
            if not _is_real(value) or not math.isfinite(value):
                raise StackError(f"{where}.params.{p.name}: must be a finite number, got {value!r}")
            if not p.lo <= value <= p.hi:
                raise StackError(f"{where}.params.{p.name}: {value!r} is outside [{p.lo:g}, {p.hi:g}] ({p.doc})")
        try:
            options_key(lt, self.options)
        except ValueError as e:
            raise StackError(f"{where}.options: {e}") from None
        if len(self.scale) != n_scales:
            raise StackError(f"{where}.scale: needs {n_scales} value(s), got {len(self.scale)}")
        for c, s in enumerate(self.scale):
            if not _is_real(s) or not math.isfinite(s) or s < 0:
                raise StackError(f"{where}.scale[{c}]: must be a finite number >= 0, got {s!r}")


def _is_real(x: object) -> bool:
    """A finite-representable real number (not a bool, not an int too large for a float)."""
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, float, np.floating, np.integer)):
        return False
    try:
        float(x)
    except OverflowError:
        return False
    return True


@dataclass(frozen=True)
class Term:
    """One lobe's contribution: ``weights[c] * lobe(wi, wo)`` to every channel c."""

    path: str
    lobe: Lobe
    weights: tuple[float, ...]
    #: Fixed stacks: the one channel the lobe belongs to; None for linear stacks.
    channel: int | None = None


@dataclass(frozen=True)
class Stack:
    """A BRDF as a stack of lobes. Build with :meth:`linear` or :meth:`fixed`."""

    representation: str
    channels: int
    #: Linear: the shared lobes (scale has one value per channel).
    #: Fixed: one tuple of lobes per channel (scale has one value).
    lobes: tuple
    channel_names: tuple[str, ...] | None = None
    #: Reference to the data this stack was fitted to (docs/stack-format.md, "source").
    source: Mapping | None = None
    #: Every fit made of this stack, oldest first (fit records, docs/stack-format.md).
    fits: tuple = ()

    def __post_init__(self):
        self.validate()

    @classmethod
    def linear(cls, lobes_: Sequence[Lobe], channels: int | None = None, **kw) -> Stack:
        lobes_ = tuple(lobes_)
        if channels is None:
            channels = len(lobes_[0].scale) if lobes_ else 1
        return cls("linear", channels, lobes_, **kw)

    @classmethod
    def fixed(cls, per_channel: Sequence[Sequence[Lobe]], **kw) -> Stack:
        return cls("fixed", len(per_channel), tuple(tuple(ch) for ch in per_channel), **kw)

    def validate(self) -> None:
        if self.representation not in REPRESENTATIONS:
            raise StackError(f"representation: must be one of {REPRESENTATIONS}, got {self.representation!r}")
        if isinstance(self.channels, bool) or not isinstance(self.channels, int) or self.channels < 1:
            raise StackError(f"channels: must be an integer >= 1, got {self.channels!r}")
        if self.channel_names is not None:
            if len(self.channel_names) != self.channels:
                raise StackError(f"channel_names: needs {self.channels} names, got {len(self.channel_names)}")
            if not all(isinstance(n, str) and n for n in self.channel_names):
                raise StackError("channel_names: every name must be a non-empty string")
        if self.representation == "linear":
            for k, lobe in enumerate(self.lobes):
                _check_lobe(lobe, f"lobes[{k}]")
                lobe.validate(f"lobes[{k}]", self.channels)
        else:
            if len(self.lobes) != self.channels:
                raise StackError(f"lobes: a fixed stack needs one lobe list per channel "
                                 f"({self.channels}), got {len(self.lobes)}")
            for c, channel in enumerate(self.lobes):
                for k, lobe in enumerate(channel):
                    _check_lobe(lobe, f"lobes[{c}][{k}]")
                    lobe.validate(f"lobes[{c}][{k}]", 1)

    # -- structure ------------------------------------------------------------------------

    def terms(self, include_zero: bool = False) -> Iterator[Term]:
        """Every lobe with its per-channel weights; zero-weight lobes are skipped unless asked."""
        if self.representation == "linear":
            for k, lobe in enumerate(self.lobes):
                if include_zero or any(lobe.scale):
                    yield Term(f"lobes[{k}]", lobe, lobe.scale)
        else:
            for c, channel in enumerate(self.lobes):
                for k, lobe in enumerate(channel):
                    if include_zero or lobe.scale[0]:
                        weights = tuple(lobe.scale[0] if j == c else 0.0 for j in range(self.channels))
                        yield Term(f"lobes[{c}][{k}]", lobe, weights, c)

    def all_lobes(self) -> Iterator[tuple[str, Lobe]]:
        yield from ((t.path, t.lobe) for t in self.terms(include_zero=True))

    @property
    def structure(self) -> tuple:
        """What depends on the stack's shape but not on its values: representation, channel count
        and every lobe's path, type and options. Node trees are rebuilt, and a fit history carries
        on into another stack, only where this is the same."""
        return (self.representation, self.channels,
                tuple((path, lobe.type, lobe.options_key) for path, lobe in self.all_lobes()))

    @property
    def isotropic(self) -> bool:
        return all(lobe.lobe_type.isotropic_when(lobe.params) for _, lobe in self.all_lobes())

    @property
    def mirror_symmetric(self) -> bool:
        """f(wi, wo) == f(M wo, M wi) for M the mirror y -> -y, as every lobe is reciprocal and
        mirror symmetric (``LobeType.mirror_symmetric``)."""
        return all(lobe.lobe_type.reciprocal and lobe.lobe_type.mirror_symmetric for _, lobe in self.all_lobes())

    def scaled(self, factors: Sequence[float]) -> Stack:
        """The stack with channel c's scales multiplied by ``factors[c]``."""
        factors = [float(f) for f in factors]
        if self.representation == "linear":
            new = tuple(lobe.with_scale([s * f for s, f in zip(lobe.scale, factors)]) for lobe in self.lobes)
        else:
            new = tuple(tuple(lobe.with_scale([lobe.scale[0] * factors[c]]) for lobe in channel)
                        for c, channel in enumerate(self.lobes))
        return replace(self, lobes=new)

    # -- evaluation -----------------------------------------------------------------------

    def eval(self, wi: np.ndarray | Directions, wo: np.ndarray | None = None, dtype=np.float64) -> np.ndarray:
        """f_c(wi, wo) for unit vectors (..., 3): shape (..., C); or f for ``wi`` a
        :class:`~fitting.evaluate.Directions` (then ``wo`` is not given)."""
        dirs = wi if isinstance(wi, Directions) else Directions(wi, wo, dtype)
        out = np.zeros(dirs.shape + (self.channels,), dirs.dtype)
        for term in self.terms():
            value = lobe_value(term.lobe.type, term.lobe.params, dirs, term.lobe.options)
            _accumulate(out, value, term.weights)
        return out

    def eval_and_jacobian(self, wi: np.ndarray, wo: np.ndarray, dtype=np.float64
                          ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """f (..., C) and exact d f / d q (..., C) for every parameter and scale q, keyed by
        path (``lobes[0].n``, ``lobes[0].scale[2]``; fixed: ``lobes[1][0].alpha_x``)."""
        dirs = wi if isinstance(wi, Directions) else Directions(wi, wo, dtype)
        out = np.zeros(dirs.shape + (self.channels,), dirs.dtype)
        jac: dict[str, np.ndarray] = {}
        for term in self.terms(include_zero=True):
            lobe = term.lobe
            value, grads = lobe_value_and_grad(lobe.type, lobe.params, dirs, lobe.options)
            _accumulate(out, value, term.weights)
            for name, g in grads.items():
                jac[f"{term.path}.{name}"] = _outer(g, term.weights, self.channels)
            for c in range(len(lobe.scale)):
                unit = [0.0] * self.channels
                unit[c if term.channel is None else term.channel] = 1.0
                jac[f"{term.path}.scale[{c}]"] = _outer(value, unit, self.channels)
        return out, jac


def _check_lobe(lobe: object, where: str) -> None:
    if not isinstance(lobe, Lobe):
        raise StackError(f"{where}: expected a Lobe, got {type(lobe).__name__}")


def _accumulate(out: np.ndarray, value: np.ndarray, weights: Sequence[float]) -> None:
    for c, w in enumerate(weights):
        if w:
            out[..., c] += w * value


def _outer(value: np.ndarray, weights: Sequence[float], channels: int) -> np.ndarray:
    out = np.zeros(value.shape + (channels,), value.dtype)
    _accumulate(out, value, weights)
    return out
