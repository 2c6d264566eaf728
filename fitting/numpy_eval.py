"""numpy backend: evaluate expression graphs vectorised over arrays of inputs.

A :class:`Program` is a flat schedule of a graph's nodes, made once per graph structure and
run many times, with one numpy ufunc per node. A run has two phases:

1. Every node that does not vary along the first axis of the inputs' broadcast shape is
   computed once, as it is: scalars (a lobe's normalisation from its parameters) and, when
   inputs broadcast against each other, whatever depends only on the inputs that do not
   extend along that axis (in an albedo integral, the sample grid).
2. The varying nodes run block by block along the first axis, each block about
   :data:`BLOCK` elements, so that a graph of hundreds of nodes keeps its temporaries in the
   CPU's caches instead of streaming a full-size array through memory per node. Every
   temporary lives in a buffer allocated once per run and reused as soon as its last
   consumer has run (``out=``); outputs are written in place.

The register allocation of phase 2 is worked out once per input layout (which inputs are
arrays, their dtypes and shapes, the types of the scalars) and cached; the dtypes it needs
come from running the graph on empty arrays, so numpy's own promotion rules decide them,
exactly as in an unblocked run.
Elementwise ufuncs give the same value per element whatever the block, so blocking changes no
result.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass

import numpy as np

from .expr import TABLES, Expr, topological

#: Elements per block: 32k float64 (256 KiB) per temporary; measured best between 16k and 64k.
BLOCK = 1 << 15
#: Elements per block in this thread when not BLOCK (:func:`blocks`).
_THREAD_BLOCK: ContextVar[int | None] = ContextVar("numpy_eval_block", default=None)


@contextmanager
def blocks(elements: int) -> Iterator[None]:
    """Programs run in this thread in blocks of ``elements``. Threads evaluating at once want
    larger blocks than BLOCK: each ufunc call takes the GIL back, and two threads handing it
    to each other every 32k elements ran a Cook-Torrance lobe barely faster than one thread
    (bench/README.md)."""
    token = _THREAD_BLOCK.set(elements)
    try:
        yield
    finally:
        _THREAD_BLOCK.reset(token)


def _select(cond, a, b, out):
    # np.where has no out=: fill with b, then copy a where cond holds.
    np.copyto(out, b)
    np.copyto(out, a, where=cond)
    return out


_UFUNCS = {
    "neg": np.negative,
    "sqrt": np.sqrt,
    "exp": np.exp,
    "log": np.log,
    "sin": np.sin,
    "cos": np.cos,
    "floor": np.floor,
    "add": np.add,
    "sub": np.subtract,
    "mul": np.multiply,
    "div": np.divide,
    "pow": np.power,
    "max": np.maximum,
    "min": np.minimum,
    "gt": np.greater,
    "land": np.logical_and,
}
#: Phase 1 evaluates as numpy would, phase 2 writes into buffers.
_EVAL = {**_UFUNCS, "select": np.where}
_INTO = {**_UFUNCS, "select": _select}


def _texel(name: str):
    """Reads of table ``name`` at integer-valued float indices, x first (``expr.texel``)."""
    table = TABLES[name]

    def read(*indices, out=None):
        index = tuple(np.asarray(i).astype(np.intp) for i in reversed(indices))
        values = table[index]
        if out is None:
            return values
        np.copyto(out, values, casting="unsafe")
        return out

    return read


def _function(op: str, into: bool):
    """The function a step runs: a ufunc, select, or a table's reads (``texel:<name>``)."""
    if op.startswith("texel:"):
        return _texel(op.removeprefix("texel:"))
    return (_INTO if into else _EVAL)[op]

Step = tuple[int, str, tuple[int, ...]]  # (slot, op, argument slots)


@dataclass(frozen=True)
class _Layout:
    """Which steps vary along the first axis, given which inputs do."""

    fixed_steps: list[Step]
    varying_steps: list[Step]
    #: Slots computed in phase 1 or given that phase 2 reads.
    boundary: list[int]


class _Plan:
    """Phase 2 for one input layout: registers for every value the varying steps touch."""

    def __init__(
        self,
        steps: list[Step],
        probe: Mapping[int, object],
        sliced: Sequence[int],
        out_slots: Sequence[int],
        row_elements: int,
    ):
        #: Elements per row (per index of the first axis): a block is BLOCK elements, not rows.
        self.row_elements = row_elements
        self.n_regs = 0
        reg: dict[int, int] = {}
        varying = {i for i, _, _ in steps}
        self.inputs = [(self._new(reg, j), j) for j in sliced]  # sliced every block
        self.outputs = [
            (self._new(reg, j), j, probe[j].dtype, probe[j].shape[1:])
            for j in dict.fromkeys(out_slots)
            if j in varying
        ]
        outs = {j for _, j, _, _ in self.outputs}
        self.fixed: list[tuple[int, int]] = []  # (register, slot) of phase-1 values
        self.buffers: list[tuple[int, np.dtype, tuple]] = []
        free: dict[tuple, list[int]] = defaultdict(list)  # (dtype, trailing shape) -> free registers
        pooled: dict[int, tuple] = {}  # slot -> its buffer's pool key
        last_use = {j: s for s, (_, _, args) in enumerate(steps) for j in args}
        self.steps = []
        for s, (i, op, args) in enumerate(steps):
            for j in args:
                if j not in reg:
                    self.fixed.append((self._new(reg, j), j))
            dying = [j for j in dict.fromkeys(args) if j in pooled and last_use[j] == s]
            if op != "select":  # a ufunc may write over an argument it reads; select may not
                for j in dying:
                    free[pooled[j]].append(reg[j])
            if i not in outs:
                pooled[i] = key = (probe[i].dtype, probe[i].shape[1:])
                if free[key]:
                    reg[i] = free[key].pop()
                else:
                    self.buffers.append((self._new(reg, i), *key))
            if op == "select":
                for j in dying:
                    free[pooled[j]].append(reg[j])
            self.steps.append((_function(op, True), tuple(reg[j] for j in args), reg[i]))

    def _new(self, reg: dict[int, int], slot: int) -> int:
        reg[slot] = self.n_regs
        self.n_regs += 1
        return reg[slot]

    def run(self, known: Mapping[int, object], sliced: Mapping[int, np.ndarray], rows: int) -> dict:
        """The output arrays by slot, ``rows`` long along the first axis."""
        regs: list = [None] * self.n_regs
        for r, j in self.fixed:
            regs[r] = known[j]
        block = max(1, min((_THREAD_BLOCK.get() or BLOCK) // self.row_elements, rows))
        buffers = [(r, np.empty((block, *tail), dtype)) for r, dtype, tail in self.buffers]
        for r, buf in buffers:
            regs[r] = buf
        outputs = {j: np.empty((rows, *tail), dtype) for _, j, dtype, tail in self.outputs}
        per_block = [(r, sliced[j]) for r, j in self.inputs] + [
            (r, outputs[j]) for r, j, _, _ in self.outputs
        ]
        for lo in range(0, rows, block):
            hi = min(lo + block, rows)
            for r, a in per_block:
                regs[r] = a[lo:hi]
            if hi - lo < block:  # the last block is shorter
                for r, buf in buffers:
                    regs[r] = buf[: hi - lo]
            for fn, arg_regs, out in self.steps:
                fn(*[regs[r] for r in arg_regs], out=regs[out])
        return outputs


def _kind(value) -> object:
    """What decides numpy's result dtype for this operand: dtype and shape of an array; for a
    scalar its type and its smallest type, which NumPy 1.x's value-based casting reads."""
    if np.ndim(value) > 0:
        return value.dtype, value.shape
    return type(value), np.min_scalar_type(value)


class Program:
    """A compiled schedule for evaluating ``outputs`` with numpy."""

    def __init__(self, outputs: Sequence[Expr]):
        self.outputs = list(outputs)
        order = topological(self.outputs)
        slot = {id(n): i for i, n in enumerate(order)}
        self.inputs = [n.value for n in order if n.op == "var"]
        self._constants = {slot[id(n)]: n.value for n in order if n.op in ("const", "bconst")}
        self._vars = [(slot[id(n)], n.value) for n in order if n.op == "var"]
        self._steps: list[Step] = [
            (i, f"texel:{n.value}" if n.op == "texel" else n.op, tuple(slot[id(a)] for a in n.args))
            for i, n in enumerate(order)
            if n.op not in ("var", "const", "bconst")
        ]
        self._out_slots = [slot[id(n)] for n in self.outputs]
        self.n_ops = len(self._steps)
        self._layouts: dict[frozenset[int], _Layout] = {}
        self._plans: dict[tuple, _Plan] = {}

    def __call__(self, env: Mapping[str, object]) -> list:
        """Values of the outputs. ``env`` maps every input name to a scalar or an array.

        Outputs that depend on array inputs have their broadcast shape (leading axes of
        length 1 where only lower-dimensional inputs reach them); the others are scalars."""
        values: dict[int, object] = dict(self._constants)
        for i, name in self._vars:
            try:
                values[i] = env[name]
            except KeyError:
                raise KeyError(f"missing input {name!r}; the program needs {self.inputs}") from None
        arrays = {i: np.asarray(v) for i, v in values.items() if np.ndim(v) > 0}
        shape = np.broadcast_shapes(*(a.shape for a in arrays.values()))
        # Inputs that extend along the full first axis are cut into blocks; all get the same rank.
        known = {
            **values,
            **{i: a.reshape((1,) * (len(shape) - a.ndim) + a.shape) for i, a in arrays.items()},
        }
        sliced = {i: a for i, a in known.items() if i in arrays and a.shape[0] != 1}

        layout = self._layouts.get(frozenset(sliced)) or self._layout(sliced)
        for i, op, args in layout.fixed_steps:
            known[i] = _function(op, False)(*[known[j] for j in args])
        outputs = {}
        if layout.varying_steps:
            outputs = self._plan(layout, known, sliced, shape).run(known, sliced, shape[0])
        return [
            values[j] if j in values else outputs[j] if j in outputs else known[j] for j in self._out_slots
        ]

    def _layout(self, sliced: Mapping[int, np.ndarray]) -> _Layout:
        varying = set(sliced)
        fixed_steps, varying_steps = [], []
        for i, op, args in self._steps:
            if any(j in varying for j in args):
                varying.add(i)
                varying_steps.append((i, op, args))
            else:
                fixed_steps.append((i, op, args))
        boundary = sorted({j for _, _, args in varying_steps for j in args} - varying)
        layout = self._layouts[frozenset(sliced)] = _Layout(fixed_steps, varying_steps, boundary)
        return layout

    def _plan(
        self,
        layout: _Layout,
        known: Mapping[int, object],
        sliced: Mapping[int, np.ndarray],
        shape: tuple[int, ...],
    ) -> _Plan:
        key = (
            frozenset(sliced),
            tuple((a.dtype, a.shape[1:]) for a in sliced.values()),
            tuple(_kind(known[j]) for j in layout.boundary if j not in self._constants),
        )
        plan = self._plans.get(key)
        if plan is None:
            # Running the varying steps on empty slices costs nothing and gives their dtypes.
            probe = {**{j: known[j] for j in layout.boundary}, **{j: a[:0] for j, a in sliced.items()}}
            for i, op, args in layout.varying_steps:
                probe[i] = _function(op, False)(*[probe[j] for j in args])
            plan = self._plans[key] = _Plan(layout.varying_steps, probe, list(sliced), self._out_slots,
                                            max(1, int(np.prod(shape[1:]))))
        return plan
