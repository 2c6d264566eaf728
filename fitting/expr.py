"""Expression graphs: the one representation every lobe is written in.

A lobe is a Python function over the small math interface of this module (``+ - * /``,
:func:`sqrt`, :func:`exp`, :func:`pow`, :func:`max`, :func:`select`, :class:`Vec3`, ...,
and :func:`lookup` into a registered table of numbers).
Calling it with symbolic inputs traces a DAG of :class:`Expr` nodes. Every backend is derived
from that DAG: numpy evaluation (:mod:`fitting.numpy_eval`), exact derivatives (:func:`diff`),
and the OSL, GLSL and node-graph emitters.

Nodes are hash-consed (one node per distinct operation and arguments), so common
subexpressions are shared for free, and constants fold as the graph is built: ``x * 0`` is
``0``, ``x ** 1`` is ``x``, a ``select`` on a constant condition is its branch. That is where
"skip what a scene doesn't need" happens: a zero scale removes its whole lobe.
"""

from __future__ import annotations

import builtins
import math
from collections.abc import Iterable, Sequence

import numpy as np

#: Floor that keeps denominators, logarithms and roots away from zero. Far below any value
#: that matters (the cosine of 89.999 degrees is 1.7e-5), yet a product of two floored values
#: (1e-24) and its reciprocal stay normal float32 numbers, so guarded expressions are finite in
#: both precisions.
TINY = 1e-12

#: Boolean-valued ops: they produce conditions that only `select` and `land` take.
BOOLEAN = ("gt", "land", "bconst")


class Expr:
    """One node of an expression graph. Build them with the functions of this module."""

    __slots__ = ("args", "op", "serial", "value")

    op: str
    args: tuple[Expr, ...]
    value: float | str | bool | None
    serial: int

    # Arithmetic operators make lobe definitions read like formulas.
    def __add__(self, other: ExprLike) -> Expr:
        return add(self, other)

    def __radd__(self, other: ExprLike) -> Expr:
        return add(other, self)

    def __sub__(self, other: ExprLike) -> Expr:
        return sub(self, other)

    def __rsub__(self, other: ExprLike) -> Expr:
        return sub(other, self)

    def __mul__(self, other: ExprLike) -> Expr:
        return mul(self, other)

    def __rmul__(self, other: ExprLike) -> Expr:
        return mul(other, self)

    def __truediv__(self, other: ExprLike) -> Expr:
        return div(self, other)

    def __rtruediv__(self, other: ExprLike) -> Expr:
        return div(other, self)

    def __pow__(self, other: ExprLike) -> Expr:
        return pow(self, other)

    def __rpow__(self, other: ExprLike) -> Expr:
        return pow(other, self)

    def __neg__(self) -> Expr:
        return neg(self)

    def __bool__(self) -> bool:
        raise TypeError("an Expr has no truth value while tracing; use select() and gt()")

    @property
    def is_const(self) -> bool:
        return self.op == "const"

    @property
    def is_bool(self) -> bool:
        return self.op in BOOLEAN

    def __repr__(self) -> str:
        if self.op in ("const", "bconst"):
            return repr(self.value)
        if self.op == "var":
            return str(self.value)
        return f"{self.op}({', '.join(map(repr, self.args))})"


ExprLike = Expr | float | int

_TABLE: dict[tuple, Expr] = {}


def _node(op: str, args: tuple[Expr, ...] = (), value: float | str | bool | None = None) -> Expr:
    key = (op, tuple(id(a) for a in args), value)
    node = _TABLE.get(key)
    if node is None:
        node = Expr.__new__(Expr)
        node.op, node.args, node.value, node.serial = op, args, value, len(_TABLE)
        _TABLE[key] = node
    return node


def const(value: float) -> Expr:
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"constants must be finite, got {value}")
    return _node("const", value=value + 0.0)  # + 0.0 turns -0.0 into 0.0


def var(name: str) -> Expr:
    """A named input: a direction component, a lobe parameter or a scale."""
    return _node("var", value=name)


def lift(x: ExprLike) -> Expr:
    if isinstance(x, Expr):
        return x
    if isinstance(x, (bool, np.bool_)):
        raise TypeError("booleans are not values; use gt() for conditions")
    return const(x)


ZERO = const(0.0)
ONE = const(1.0)
TRUE = _node("bconst", value=True)
FALSE = _node("bconst", value=False)

_FOLD_BINARY = {
    "add": lambda a, b: a + b,
    "sub": lambda a, b: a - b,
    "mul": lambda a, b: a * b,
    "div": lambda a, b: a / b,
    "pow": lambda a, b: a**b,
    "max": builtins.max,
    "min": builtins.min,
}
_FOLD_UNARY = {
    "neg": lambda a: -a,
    "sqrt": math.sqrt,
    "exp": math.exp,
    "log": math.log,
    "sin": math.sin,
    "cos": math.cos,
    "floor": math.floor,
}


def _folded(fn, *values: float) -> Expr | None:
    """The constant ``fn(*values)``, or None where it is not a finite number (left to run time)."""
    try:
        result = fn(*values)
    except (ArithmeticError, ValueError):
        return None
    if isinstance(result, complex) or not math.isfinite(result):
        return None
    return const(result)


def _unary(op: str, a: ExprLike) -> Expr:
    a = lift(a)
    if a.is_bool:
        raise TypeError(f"{op} takes a value, not a condition")
    if a.is_const:
        folded = _folded(_FOLD_UNARY[op], a.value)
        if folded is not None:
            return folded
    if op == "neg" and a.op == "neg":
        return a.args[0]
    return _node(op, (a,))


def _binary(op: str, a: ExprLike, b: ExprLike) -> Expr:
    a, b = lift(a), lift(b)
    if a.is_bool or b.is_bool:
        raise TypeError(f"{op} takes values, not conditions")
    if a.is_const and b.is_const:
        folded = _folded(_FOLD_BINARY[op], a.value, b.value)
        if folded is not None:
            return folded
    simplified = _simplify(op, a, b)
    return simplified if simplified is not None else _node(op, (a, b))


def _simplify(op: str, a: Expr, b: Expr) -> Expr | None:
    """Algebraic identities that remove work; None when none applies."""
    if op == "add":
        if a is ZERO:
            return b
        if b is ZERO:
            return a
        if b.op == "neg":
            return sub(a, b.args[0])
    elif op == "sub":
        if b is ZERO:
            return a
        if a is ZERO:
            return neg(b)
        if a is b:
            return ZERO
    elif op == "mul":
        if a is ZERO or b is ZERO:
            return ZERO
        if a is ONE:
            return b
        if b is ONE:
            return a
        if a.is_const and a.value == -1.0:
            return neg(b)
        if b.is_const and b.value == -1.0:
            return neg(a)
    elif op == "div":
        if a is ZERO:
            return ZERO
        if b is ONE:
            return a
        if b.is_const and b.value != 0.0:  # a / 0 is left to run time, like other non-finite folds
            return mul(a, 1.0 / b.value)
    elif op == "pow":
        if b is ONE:
            return a
        if b is ZERO or a is ONE:
            return ONE
        if b.is_const and b.value == 2.0:
            return mul(a, a)
    elif op in ("max", "min") and a is b:
        return a
    return None


def add(a: ExprLike, b: ExprLike) -> Expr:
    return _binary("add", a, b)


def sub(a: ExprLike, b: ExprLike) -> Expr:
    return _binary("sub", a, b)


def mul(a: ExprLike, b: ExprLike) -> Expr:
    return _binary("mul", a, b)


def div(a: ExprLike, b: ExprLike) -> Expr:
    return _binary("div", a, b)


def pow(a: ExprLike, b: ExprLike) -> Expr:
    """``a ** b`` for ``a >= 0``; lobes clamp the base before calling it."""
    return _binary("pow", a, b)


def max(a: ExprLike, b: ExprLike) -> Expr:
    return _binary("max", a, b)


def min(a: ExprLike, b: ExprLike) -> Expr:
    return _binary("min", a, b)


def neg(a: ExprLike) -> Expr:
    return _unary("neg", a)


def sqrt(a: ExprLike) -> Expr:
    return _unary("sqrt", a)


def exp(a: ExprLike) -> Expr:
    return _unary("exp", a)


def log(a: ExprLike) -> Expr:
    return _unary("log", a)


def sin(a: ExprLike) -> Expr:
    return _unary("sin", a)


def cos(a: ExprLike) -> Expr:
    return _unary("cos", a)


def floor(a: ExprLike) -> Expr:
    """The largest integer not above ``a``; its derivative is 0 (tables use it for indices)."""
    return _unary("floor", a)


def clamp(a: ExprLike, lo: ExprLike, hi: ExprLike) -> Expr:
    return min(max(a, lo), hi)


def gt(a: ExprLike, b: ExprLike) -> Expr:
    """The condition ``a > b``."""
    a, b = lift(a), lift(b)
    if a.is_const and b.is_const:
        return TRUE if a.value > b.value else FALSE
    return _node("gt", (a, b))


def land(a: Expr, b: Expr) -> Expr:
    """Logical and of two conditions."""
    if not (a.is_bool and b.is_bool):
        raise TypeError("land takes two conditions")
    if a is FALSE or b is FALSE:
        return FALSE
    if a is TRUE:
        return b
    if b is TRUE or a is b:
        return a
    return _node("land", (a, b))


def select(cond: Expr, a: ExprLike, b: ExprLike) -> Expr:
    """``a`` where ``cond`` holds, else ``b``. Both branches are evaluated: keep both finite."""
    if not cond.is_bool:
        raise TypeError("select needs a condition made by gt() or land()")
    a, b = lift(a), lift(b)
    if cond is TRUE or a is b:
        return a
    if cond is FALSE:
        return b
    return _node("select", (cond, a, b))


def safe_sqrt(a: ExprLike) -> Expr:
    return sqrt(max(a, 0.0))


# ---------------------------------------------------------------------------------------------
# Tables: numbers a formula reads (a renderer's precomputed albedos), registered by name.

#: Table name -> its entries, float64, shape (n_x,), (n_y, n_x) or (n_z, n_y, n_x).
TABLES: dict[str, np.ndarray] = {}


def register_table(name: str, data) -> str:
    """Make ``data`` readable as table ``name`` (an identifier: backends name functions after
    it); registering the same name again must give the same entries."""
    if not name.isidentifier():
        raise ValueError(f"a table name must be an identifier, got {name!r}")
    data = np.array(data, dtype=np.float64)
    if data.ndim not in (1, 2, 3) or not np.all(np.isfinite(data)):
        raise ValueError(f"table {name!r}: needs 1 to 3 dimensions of finite numbers")
    known = TABLES.get(name)
    if known is not None and (known.shape != data.shape or not np.array_equal(known, data)):
        raise ValueError(f"table {name!r} is already registered with other entries")
    data.setflags(write=False)
    TABLES[name] = data
    return name


def texel(name: str, *indices: ExprLike) -> Expr:
    """Entry ``[k][j][i]`` of table ``name`` for indices ``(i, j, k)`` (as many as it has
    dimensions, x first), which must hold integers in range. Its derivative is 0."""
    table = TABLES[name]
    if len(indices) != table.ndim:
        raise ValueError(f"table {name!r} has {table.ndim} dimensions, got {len(indices)} indices")
    args = tuple(lift(i) for i in indices)
    if all(a.is_const for a in args):
        return const(table[tuple(int(a.value) for a in reversed(args))])
    return _node("texel", args, value=name)


def lookup(name: str, *coords: ExprLike) -> Expr:
    """Table ``name`` read at ``coords`` in [0, 1] (x first), linear between entries placed at
    0, 1 / (n - 1), ..., 1 along each axis and constant beyond them: exactly Cycles'
    ``lookup_table_read`` / ``_2D`` / ``_3D``. Its derivatives are those of that piecewise
    linear function (the slope of the cell, 0 where a coordinate is clamped)."""
    table = TABLES[name]
    sizes = table.shape[::-1]
    cells = []
    for c, n in zip(coords, sizes):
        scaled = clamp(c, 0.0, 1.0) * float(n - 1)
        low = min(floor(scaled), float(n - 1))
        cells.append((low, min(low + 1.0, float(n - 1)), scaled - low))

    def blend(axis: int, fixed: tuple) -> Expr:
        if axis < 0:
            return texel(name, *fixed)
        low, high, t = cells[axis]
        return (1.0 - t) * blend(axis - 1, (low, *fixed)) + t * blend(axis - 1, (high, *fixed))

    if len(coords) != len(sizes):
        raise ValueError(f"table {name!r} has {len(sizes)} dimensions, got {len(coords)} coordinates")
    return blend(len(sizes) - 1, ())


class Vec3:
    """A 3-vector of expressions; the local frame has z along the normal."""

    __slots__ = ("x", "y", "z")

    def __init__(self, x: ExprLike, y: ExprLike, z: ExprLike):
        self.x, self.y, self.z = lift(x), lift(y), lift(z)

    def __iter__(self):
        return iter((self.x, self.y, self.z))

    def __add__(self, o: Vec3) -> Vec3:
        return Vec3(self.x + o.x, self.y + o.y, self.z + o.z)

    def __sub__(self, o: Vec3) -> Vec3:
        return Vec3(self.x - o.x, self.y - o.y, self.z - o.z)

    def __mul__(self, s: ExprLike) -> Vec3:
        return Vec3(self.x * s, self.y * s, self.z * s)

    __rmul__ = __mul__

    def __neg__(self) -> Vec3:
        return Vec3(-self.x, -self.y, -self.z)


def dot(a: Vec3, b: Vec3) -> Expr:
    return a.x * b.x + a.y * b.y + a.z * b.z


def length(a: Vec3) -> Expr:
    return sqrt(dot(a, a))


def normalize(a: Vec3) -> Vec3:
    """``a / |a|``; a zero vector stays zero instead of becoming NaN."""
    inv = 1.0 / max(length(a), TINY)
    return a * inv


def reflect(v: Vec3, n: Vec3) -> Vec3:
    """Mirror ``v`` about the unit vector ``n`` (both pointing away from the surface)."""
    return n * (2.0 * dot(v, n)) - v


def vec_select(cond: Expr, a: Vec3, b: Vec3) -> Vec3:
    return Vec3(select(cond, a.x, b.x), select(cond, a.y, b.y), select(cond, a.z, b.z))


def direction_vars(prefix: str) -> Vec3:
    """Input direction ``prefix`` as three variables ``prefix_x``, ``prefix_y``, ``prefix_z``."""
    return Vec3(var(f"{prefix}_x"), var(f"{prefix}_y"), var(f"{prefix}_z"))


# ---------------------------------------------------------------------------------------------
# Exact derivatives, symbolically: the derivative of a graph is another graph, so every backend
# that can evaluate values can evaluate Jacobians too.


def diff(e: Expr, name: str, memo: dict[int, Expr] | None = None) -> Expr:
    """d e / d var(name), as a new expression (folded: zero where e does not depend on it)."""
    memo = {} if memo is None else memo
    order = topological([e])
    for node in order:
        memo.setdefault(id(node), _diff_node(node, name, memo))
    return memo[id(e)]


def _diff_node(e: Expr, name: str, memo: dict[int, Expr]) -> Expr:
    op = e.op
    if op == "var":
        return ONE if e.value == name else ZERO
    if op in ("const", "gt", "land", "bconst", "floor", "texel"):
        return ZERO
    d = [memo[id(a)] for a in e.args]
    a = e.args[0]
    if op == "neg":
        return neg(d[0])
    if op == "sqrt":
        return d[0] * 0.5 / max(e, TINY)
    if op == "exp":
        return d[0] * e
    if op == "log":
        return d[0] / max(a, TINY)
    if op == "sin":
        return d[0] * cos(a)
    if op == "cos":
        return -(d[0] * sin(a))
    if op == "select":
        return select(e.args[0], d[1], d[2])
    b = e.args[1]
    da, db = d
    if op == "add":
        return da + db
    if op == "sub":
        return da - db
    if op == "mul":
        return da * b + a * db
    if op == "div":
        return (da - e * db) / b
    if op == "max":
        return select(gt(a, b), da, db) if da is not db else da
    if op == "min":
        return select(gt(a, b), db, da) if da is not db else da
    if op == "pow":
        # d(a^b) = b a^(b-1) da + a^b ln(a) db. At a = 0 both terms are 0 (b > 0): guard the
        # base so that neither a^(b-1) nor ln(a) becomes infinite there.
        result = ZERO
        if da is not ZERO:
            result = select(gt(a, 0.0), b * pow(max(a, TINY), b - 1.0), ZERO) * da
        if db is not ZERO:
            result = result + e * log(max(a, TINY)) * db
        return result
    raise AssertionError(f"no derivative rule for {op}")


def topological(outputs: Iterable[Expr]) -> list[Expr]:
    """Every node reachable from ``outputs``, each after its arguments (deterministic order)."""
    order: list[Expr] = []
    seen: set[int] = set()
    for root in outputs:
        if id(root) in seen:
            continue
        stack: list[tuple[Expr, int]] = [(root, 0)]
        while stack:
            node, i = stack.pop()
            if i < len(node.args):
                stack.append((node, i + 1))
                child = node.args[i]
                if id(child) not in seen:
                    stack.append((child, 0))
            elif id(node) not in seen:
                seen.add(id(node))
                order.append(node)
    return order


def substitute(outputs: Sequence[Expr], replacements: dict[int, Expr]) -> list[Expr]:
    """``outputs`` with the nodes whose ids ``replacements`` holds replaced by its values and
    every other operation kept as it is: nothing is folded, so the new graph computes the same
    operations on the same values wherever the replacements equal what they replace."""
    rebuilt: dict[int, Expr] = {}
    for n in topological(outputs):
        if id(n) in replacements:
            rebuilt[id(n)] = replacements[id(n)]
        elif n.args:
            rebuilt[id(n)] = _node(n.op, tuple(rebuilt[id(a)] for a in n.args), n.value)
        else:
            rebuilt[id(n)] = n
    return [rebuilt[id(n)] for n in outputs]


def variables(outputs: Sequence[Expr]) -> list[str]:
    """Names of the inputs the outputs depend on, in first-use order."""
    return [n.value for n in topological(outputs) if n.op == "var"]


def count_ops(outputs: Sequence[Expr]) -> int:
    """Operations needed to evaluate ``outputs`` (inputs and constants are free)."""
    return sum(1 for n in topological(outputs) if n.op not in ("var", "const", "bconst"))
