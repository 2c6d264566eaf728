"""Vectorised evaluation of single lobes: values, exact parameter derivatives, samples, pdfs.

Each (lobe type, options, what) gets one compiled :class:`~fitting.numpy_eval.Program`,
cached for the life of the process, so a fit that evaluates the same lobe a thousand times
traces and schedules it once.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache

import numpy as np

from . import expr, lobes
from .numpy_eval import Program


class Directions:
    """Direction pairs as contiguous component arrays (what the programs read fastest).

    ``wi`` and ``wo`` are (..., 3) arrays of unit vectors in the local frame (z = normal).
    """

    __slots__ = ("dtype", "env", "shape")

    def __init__(self, wi: np.ndarray, wo: np.ndarray, dtype: np.dtype | type | None = None):
        wi, wo = np.asarray(wi), np.asarray(wo)
        if wi.shape[-1:] != (3,) or wo.shape[-1:] != (3,):
            raise ValueError(f"directions must have 3 components, got shapes {wi.shape} and {wo.shape}")
        dtype = np.dtype(dtype or np.result_type(wi.dtype, wo.dtype, np.float32))
        wi, wo = np.broadcast_arrays(wi.astype(dtype, copy=False), wo.astype(dtype, copy=False))
        self.shape = wi.shape[:-1]
        self.dtype = dtype
        self.env = {}
        for prefix, v in (("wi", wi), ("wo", wo)):
            for k, axis in enumerate("xyz"):
                # reshape: ascontiguousarray makes 0-d components 1-d, which breaks shape ().
                self.env[f"{prefix}_{axis}"] = np.ascontiguousarray(v[..., k]).reshape(self.shape)

    def part(self, index: slice) -> Directions:
        """The pairs at ``index``, a slice of the first axis (views: no copy)."""
        return Directions._made({name: v[index] for name, v in self.env.items()}, self.dtype)

    @staticmethod
    def gathered(wi: np.ndarray, wo: np.ndarray, index: np.ndarray) -> Directions:
        """The pairs ``wi[index]``, ``wo[index]`` of (N, 3) float64 arrays, gathered component by
        component (no (N, 3) copies on the way)."""
        env = {f"{prefix}_{axis}": np.take(v[:, k], index) for prefix, v in (("wi", wi), ("wo", wo))
               for k, axis in enumerate("xyz")}
        return Directions._made(env, np.dtype(np.float64))

    @staticmethod
    def _made(env: dict[str, np.ndarray], dtype: np.dtype) -> Directions:
        out = object.__new__(Directions)
        out.dtype = dtype
        out.env = env
        out.shape = next(iter(env.values())).shape
        return out


def options_key(lobe_type: lobes.LobeType, options: Mapping[str, str] | None) -> tuple[tuple[str, str], ...]:
    """Options completed with defaults and checked, as a hashable key."""
    opts = lobe_type.default_options()
    for name, value in (options or {}).items():
        if name not in lobe_type.options:
            raise ValueError(f"lobe {lobe_type.id!r} has no option {name!r}")
        if value not in lobe_type.options[name]:
            raise ValueError(
                f"lobe {lobe_type.id!r} option {name!r} must be one of {lobe_type.options[name]}, got {value!r}"
            )
        opts[name] = value
    return tuple(sorted(opts.items()))


def param_vars(lobe_type: lobes.LobeType, prefix: str = "") -> dict[str, expr.Expr]:
    return {name: expr.var(prefix + name) for name in lobe_type.param_names}


@cache
def value_program(type_id: str, options: tuple[tuple[str, str], ...], derivatives: bool) -> Program:
    """Outputs: f, then df/dp for every parameter p in declaration order if ``derivatives``."""
    lt = lobes.get(type_id)
    p = param_vars(lt)
    f = lt.value(expr.direction_vars("wi"), expr.direction_vars("wo"), p, dict(options))
    outputs = [f]
    if derivatives:
        outputs += [expr.diff(f, name) for name in lt.param_names]
    return Program(outputs)


@dataclass(frozen=True)
class _Split:
    """A value program cut where its direction-only part meets the parameters: ``front``
    computes, from the directions alone, the ``names``d values ``back`` reads in their place.
    Lobes are mostly geometry (half vectors, cosines, hemisphere tests): of Cook-Torrance's
    72 operations per sample 37 depend on the directions only, of Ashikhmin-Shirley's 49, 38."""

    front: Program | None
    names: frozenset[str]
    back: Program
    full: Program


def _invariant_name(node: expr.Expr) -> str:
    # Nodes are hash-consed and never freed (expr._node), so a serial names one node for the
    # life of the process, and programs that share a node share its stored values.
    return f"_dir{node.serial}"


@cache
def split_program(type_id: str, options: tuple[tuple[str, str], ...], derivatives: bool) -> _Split:
    """:func:`value_program` split for directions evaluated many times (:func:`keep_invariants`)."""
    full = value_program(type_id, options, derivatives)
    params = set(lobes.get(type_id).param_names)
    order = expr.topological(full.outputs)
    # Per node: (depends on a parameter, depends on a direction component).
    depends: dict[int, tuple[bool, bool]] = {}
    for n in order:
        if n.op == "var":
            depends[id(n)] = (n.value in params, n.value not in params)
        else:
            args = [depends[id(a)] for a in n.args]
            depends[id(n)] = (any(a[0] for a in args), any(a[1] for a in args))
    # The direction-only nodes that parameter-dependent nodes read, and outputs that are
    # direction-only themselves (Lambert's whole value: its hemisphere test).
    cut = [a for n in order if depends[id(n)][0] for a in n.args] + list(full.outputs)
    front = {id(a): a for a in cut if depends[id(a)] == (False, True) and a.op != "var"}
    if not front:
        return _Split(None, frozenset(), full, full)
    nodes = list(front.values())
    back = expr.substitute(full.outputs, {id(n): expr.var(_invariant_name(n)) for n in nodes})
    return _Split(Program(nodes), frozenset(map(_invariant_name, nodes)), Program(back), full)


def keep_invariants(dirs: Directions, type_id: str, options: Mapping[str, str] | None = None,
                    derivatives: tuple[bool, ...] = (False, True)) -> None:
    """Stores in ``dirs`` what the lobe's programs (values, and values with derivatives, as
    ``derivatives`` asks) compute from the directions alone, so that every later evaluation
    there (:func:`lobe_value`, :func:`lobe_value_and_grad`, of any parameters; on ``dirs.part``
    too) runs only the operations that involve the parameters. For directions a fit or a
    report evaluates many times: each value stored takes 8 bytes per sample (Cook-Torrance
    stores 9, Ashikhmin-Shirley 11, with derivatives). The results are the same to the bit,
    and a lobe already kept (or one sharing every value with a lobe kept) costs nothing."""
    lt = lobes.get(type_id)
    key = options_key(lt, options)
    for d in derivatives:
        split = split_program(type_id, key, d)
        if split.front is None or split.names <= dirs.env.keys():
            continue
        values = split.front(dirs.env)
        # One assignment per complete array: a reader in another thread sees a name only with
        # its values, and uses the stored names only once all of its program's are there.
        for node, v in zip(split.front.outputs, values):
            stored = np.asarray(v).view()
            stored.flags.writeable = False  # shared by every later evaluation
            dirs.env.setdefault(_invariant_name(node), stored)


def _program(type_id: str, key: tuple[tuple[str, str], ...], derivatives: bool, dirs: Directions) -> Program:
    """The program to run at ``dirs``: the split one's second part where ``dirs`` holds its first
    part's values (:func:`keep_invariants`), else the whole."""
    split = split_program(type_id, key, derivatives)
    return split.back if split.names <= dirs.env.keys() else split.full  # back is full without a front


@cache
def sample_program(type_id: str, options: tuple[tuple[str, str], ...]) -> Program:
    """Outputs: wo.x, wo.y, wo.z from inputs wi, u1, u2 and the parameters."""
    lt = lobes.get(type_id)
    wo = lt.sample_dir(expr.direction_vars("wi"), expr.var("u1"), expr.var("u2"), param_vars(lt), dict(options))
    return Program(list(wo))


@cache
def pdf_program(type_id: str, options: tuple[tuple[str, str], ...]) -> Program:
    lt = lobes.get(type_id)
    pdf = lt.pdf_value(expr.direction_vars("wi"), expr.direction_vars("wo"), param_vars(lt), dict(options))
    return Program([pdf])


def _param_env(lt: lobes.LobeType, params: Mapping[str, float], dtype: np.dtype) -> dict[str, object]:
    missing = [n for n in lt.param_names if n not in params]
    if missing:
        raise ValueError(f"lobe {lt.id!r} needs parameters {missing}")
    # numpy scalars of the evaluation dtype keep float32 evaluation in float32.
    return {name: dtype.type(params[name]) if np.ndim(params[name]) == 0 else np.asarray(params[name], dtype)
            for name in lt.param_names}


def _shaped(x, dirs: Directions) -> np.ndarray:
    """A program output as an array of the directions' shape and dtype (an output made only of
    constants, such as Lambert's 1 / pi, would otherwise come back as float64)."""
    return np.broadcast_to(np.asarray(x, dirs.dtype), dirs.shape)


def lobe_value(
    type_id: str,
    params: Mapping[str, float],
    dirs: Directions,
    options: Mapping[str, str] | None = None,
) -> np.ndarray:
    """f(wi, wo) of one lobe with unit scale, shape ``dirs.shape``."""
    lt = lobes.get(type_id)
    program = _program(type_id, options_key(lt, options), False, dirs)
    (f,) = program({**dirs.env, **_param_env(lt, params, dirs.dtype)})
    return _shaped(f, dirs)


def lobe_value_and_grad(
    type_id: str,
    params: Mapping[str, float],
    dirs: Directions,
    options: Mapping[str, str] | None = None,
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """f and the exact df/dp for every parameter (symbolic derivatives, not differences)."""
    lt = lobes.get(type_id)
    program = _program(type_id, options_key(lt, options), True, dirs)
    f, *grads = program({**dirs.env, **_param_env(lt, params, dirs.dtype)})
    return _shaped(f, dirs), {n: _shaped(g, dirs) for n, g in zip(lt.param_names, grads)}


def lobe_sample(
    type_id: str,
    params: Mapping[str, float],
    wi: np.ndarray,
    u: np.ndarray,
    options: Mapping[str, str] | None = None,
) -> np.ndarray:
    """Directions wo (..., 3) drawn by the lobe's sampler for ``wi`` (..., 3) from uniforms ``u`` (..., 2)."""
    lt = lobes.get(type_id)
    wi, u = np.asarray(wi, float), np.asarray(u, float)
    shape = np.broadcast_shapes(wi.shape[:-1], u.shape[:-1])
    env = {f"wi_{a}": wi[..., k] for k, a in enumerate("xyz")}
    env.update(u1=u[..., 0], u2=u[..., 1], **_param_env(lt, params, np.dtype(float)))
    wo = sample_program(type_id, options_key(lt, options))(env)
    return np.stack([np.broadcast_to(c, shape) for c in wo], axis=-1)


def lobe_pdf(
    type_id: str,
    params: Mapping[str, float],
    dirs: Directions,
    options: Mapping[str, str] | None = None,
) -> np.ndarray:
    """Solid-angle density of :func:`lobe_sample` at ``dirs.wo`` given ``dirs.wi``."""
    lt = lobes.get(type_id)
    (pdf,) = pdf_program(type_id, options_key(lt, options))({**dirs.env, **_param_env(lt, params, dirs.dtype)})
    return _shaped(pdf, dirs)
