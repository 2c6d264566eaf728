"""Expression graphs: folding and identities, hash-consing, symbolic derivatives against
hand derivatives, zero-scale lobes vanishing, and numpy Programs over scalars and arrays."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fitting import expr as E
from fitting import lobes
from fitting.evaluate import param_vars
from fitting.numpy_eval import Program
from fitting.stack import Lobe, Stack
from fitting.stack_graph import stack_graph

x, y = E.var("x"), E.var("y")


def run(e, **env):
    (out,) = Program([e])(env)
    return out


# ---------------------------------------------------------------------------------------------
# Folding and identities


def test_constants_fold():
    six = E.const(2.0) * E.const(3.0)
    assert six.is_const and six.value == 6.0
    assert E.sqrt(E.const(16.0)).value == 4.0
    assert E.exp(E.const(0.0)) is E.ONE
    assert (E.const(1.0) - E.const(1.0)) is E.ZERO
    assert E.max(E.const(2.0), E.const(5.0)).value == 5.0
    assert E.pow(E.const(2.0), E.const(-3.0)).value == 0.125
    assert E.const(-0.0) is E.ZERO
    nested = (E.const(3.0) * 2.0 + 1.0) / 7.0
    assert nested is E.ONE


def test_identities():
    assert x * 0.0 is E.ZERO and 0.0 * x is E.ZERO
    assert (x * 0.0).is_const and (x * 0.0).value == 0.0
    assert x + 0.0 is x and 0.0 + x is x
    assert x - 0.0 is x and x - x is E.ZERO
    assert (0.0 - x) is E.neg(x)
    assert x * 1.0 is x and 1.0 * x is x
    assert x * -1.0 is E.neg(x)
    assert E.neg(E.neg(x)) is x and -E.neg(y) is y
    assert x / 1.0 is x and 0.0 / x is E.ZERO
    assert x / 4.0 is x * 0.25
    assert x**1 is x and x**0 is E.ONE and 1.0**x is E.ONE
    assert x**2 is x * x
    assert E.max(x, x) is x and E.min(y, y) is y
    # A whole product with a zero factor vanishes, however deep the other factor is.
    deep = E.exp(E.sqrt(x * y + 3.0)) / (1.0 + y * y)
    assert deep * E.const(0.0) is E.ZERO
    assert E.count_ops([deep * 0.0 + x]) == 0


def test_select_on_constant_conditions():
    a, b = E.sin(x), E.cos(x)
    assert E.select(E.TRUE, a, b) is a
    assert E.select(E.FALSE, a, b) is b
    assert E.select(E.gt(2.0, 1.0), a, b) is a
    assert E.select(E.gt(1.0, 2.0), a, b) is b
    assert E.select(E.gt(x, y), a, a) is a
    c = E.gt(x, y)
    assert E.land(c, E.FALSE) is E.FALSE and E.land(E.TRUE, c) is c and E.land(c, c) is c
    assert E.select(E.land(E.gt(3.0, 1.0), c), a, b) is E.select(c, a, b)


def test_non_finite_constants_are_left_to_run_time():
    """A constant operation without a finite result is not folded (and not an error while
    tracing); it is evaluated, with numpy's semantics, at run time."""
    for e in (E.div(1.0, 0.0), E.div(x, 0.0), E.log(E.const(0.0)), E.sqrt(E.const(-1.0)),
              E.exp(E.const(1000.0)), E.pow(E.const(-8.0), E.const(1.0 / 3.0))):
        assert not e.is_const
    with np.errstate(divide="ignore"):
        assert run(E.div(x, 0.0), x=np.array([2.0]))[0] == np.inf
    with pytest.raises(ValueError):
        E.const(float("nan"))


def test_conditions_are_not_values():
    with pytest.raises(TypeError):
        bool(E.gt(x, y))
    with pytest.raises(TypeError):
        bool(x)
    with pytest.raises(TypeError):
        E.add(E.gt(x, y), 1.0)
    with pytest.raises(TypeError):
        E.select(x, 1.0, 2.0)
    with pytest.raises(TypeError):
        E.lift(True)


# ---------------------------------------------------------------------------------------------
# Hash-consing


def build():
    return E.exp(-(x * x + 2.0 * y)) * E.sqrt(E.max(x, 0.0)) + E.select(E.gt(x, y), x, y)


def test_same_expression_is_same_object():
    a, b = build(), build()
    assert a is b
    assert E.var("x") is x
    assert E.const(0.5) is E.const(0.5)
    # Shared subexpressions are counted once.
    s = E.sin(x * y)
    assert E.count_ops([s + s * s]) == 4  # mul(x, y), sin, mul(s, s), add


def test_traced_lobes_are_shared():
    lt = lobes.get("cook_torrance")
    wi, wo = E.direction_vars("wi"), E.direction_vars("wo")
    p = param_vars(lt)
    a = lt.value(wi, wo, p, {"distribution": "ggx"})
    b = lt.value(wi, wo, p, {"distribution": "ggx"})
    c = lt.value(wi, wo, p, {"distribution": "beckmann"})
    assert a is b and a is not c
    assert set(E.variables([a])) == {f"w{d}_{k}" for d in "io" for k in "xyz"} | set(lt.param_names)


# ---------------------------------------------------------------------------------------------
# Symbolic derivatives against hand derivatives

X = np.random.default_rng(0).uniform(0.2, 2.0, 500)
Y = np.random.default_rng(1).uniform(-1.5, 1.5, 500)

HAND = [
    # (expression, d/dx, d/dy) with the derivatives written out by hand
    (x * x * E.sin(y), lambda a, b: 2 * a * np.sin(b), lambda a, b: a * a * np.cos(b)),
    (E.exp(x * y) / (1.0 + x * x),
     lambda a, b: b * np.exp(a * b) / (1 + a * a) - 2 * a * np.exp(a * b) / (1 + a * a) ** 2,
     lambda a, b: a * np.exp(a * b) / (1 + a * a)),
    (E.sqrt(x * x + y * y), lambda a, b: a / np.hypot(a, b), lambda a, b: b / np.hypot(a, b)),
    (E.pow(x, y), lambda a, b: b * a ** (b - 1), lambda a, b: a**b * np.log(a)),
    (E.log(x) * E.cos(y), lambda a, b: np.cos(b) / a, lambda a, b: -np.log(a) * np.sin(b)),
    (E.pow(x, 3.5) - 2.0 / y, lambda a, b: 3.5 * a**2.5, lambda a, b: 2 / b**2),
    (E.max(x, y) * E.min(x, 2.0 * y),
     lambda a, b: np.where(a > b, np.minimum(a, 2 * b), 0) + np.where(a > 2 * b, 0, np.maximum(a, b)),
     lambda a, b: np.where(a > b, 0, np.minimum(a, 2 * b)) + np.where(a > 2 * b, 2 * np.maximum(a, b), 0)),
    (E.select(E.gt(x, y), x * y, x - y), lambda a, b: np.where(a > b, b, 1.0), lambda a, b: np.where(a > b, a, -1.0)),
    (-E.cos(x) * E.exp(-y), lambda a, b: np.sin(a) * np.exp(-b), lambda a, b: np.cos(a) * np.exp(-b)),
]


@pytest.mark.parametrize("i", range(len(HAND)))
def test_diff_matches_hand_derivatives(i):
    e, dx, dy = HAND[i]
    gx, gy = Program([E.diff(e, "x"), E.diff(e, "y")])({"x": X, "y": Y})
    np.testing.assert_allclose(np.broadcast_to(gx, X.shape), dx(X, Y), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.broadcast_to(gy, X.shape), dy(X, Y), rtol=1e-12, atol=1e-12)


def test_diff_of_absent_variable_is_zero():
    assert E.diff(build(), "z") is E.ZERO
    assert E.diff(x, "x") is E.ONE
    assert E.diff(E.const(3.0), "x") is E.ZERO


def test_diff_of_power_at_zero_base_is_finite():
    # d/dx x^3 = 3 x^2 is 0 at x = 0; the derivative graph must not produce 0 * inf there.
    g = run(E.diff(E.pow(E.max(x, 0.0), 3.0), "x"), x=np.array([0.0, -1.0, 2.0]))
    np.testing.assert_array_equal(g, [0.0, 0.0, 12.0])


# ---------------------------------------------------------------------------------------------
# Zero-scale lobes vanish from the graph


def traced_stack(stack: Stack, include_zero: bool) -> list[E.Expr]:
    """Channel expressions sum_k s_kc lobe_k with the scales as constants."""
    wi, wo = E.direction_vars("wi"), E.direction_vars("wo")
    channels = [E.ZERO] * stack.channels
    for term in stack.terms(include_zero=include_zero):
        lt = term.lobe.lobe_type
        f = lt.value(wi, wo, param_vars(lt, term.path + "."), dict(term.lobe.options_key))
        channels = [ch + E.const(w) * f for ch, w in zip(channels, term.weights)]
    return channels


def test_zero_scale_lobe_has_no_nodes():
    lobes_ = [
        Lobe.make("lambert", [0.2, 0.1]),
        Lobe.make("cook_torrance", [0.0, 0.0], alpha_x=0.3),
        Lobe.make("blinn_phong", [0.5, 0.0], n=20.0),
    ]
    stack = Stack.linear(lobes_)
    assert [t.path for t in stack.terms()] == ["lobes[0]", "lobes[2]"]
    skipped = traced_stack(stack, include_zero=False)
    folded = traced_stack(stack, include_zero=True)
    # Multiplying by a constant 0 removes the whole lobe: the graphs are the same objects.
    assert all(a is b for a, b in zip(skipped, folded))
    names = E.variables(folded)
    assert not any(n.startswith("lobes[1].") for n in names)
    assert "lobes[2].n" in names
    on = traced_stack(Stack.linear([lobes_[0], lobes_[1].with_scale([0.3, 0.0]), lobes_[2]]), include_zero=False)
    assert E.count_ops(on) > E.count_ops(folded) + 20
    assert any(n.startswith("lobes[1].") for n in E.variables(on))
    # Channel 1 has only the Lambert lobe: a constant times the horizon mask.
    assert not any(n.startswith("lobes[2].") for n in E.variables([folded[1]]))
    assert E.count_ops([folded[1]]) < 6


# ---------------------------------------------------------------------------------------------
# Programs


def test_program_scalars_and_arrays():
    prog = Program([x * y + 1.0, E.sqrt(x), E.const(2.5)])
    assert sorted(prog.inputs) == ["x", "y"]
    a, b, c = prog({"x": 4.0, "y": -0.5})
    assert np.ndim(a) == 0 and float(a) == -1.0 and float(b) == 2.0 and c == 2.5
    xs, ys = np.array([1.0, 4.0, 9.0]), np.array([2.0, 3.0, 4.0])
    a, b, _ = prog({"x": xs, "y": ys})
    np.testing.assert_array_equal(a, [3.0, 13.0, 37.0])
    np.testing.assert_array_equal(b, [1.0, 2.0, 3.0])
    a, _, _ = prog({"x": 2.0, "y": ys})  # scalar and array broadcast
    np.testing.assert_array_equal(a, [5.0, 7.0, 9.0])
    with pytest.raises(KeyError, match="'y'"):
        prog({"x": 1.0})


def test_program_leaves_inputs_alone_and_repeats():
    e = E.exp(-(x * x)) * (x + y) + E.sin(x * y)
    prog = Program([e, x * x])
    xs, ys = np.linspace(-1, 1, 7), np.linspace(0, 2, 7)
    x0, y0 = xs.copy(), ys.copy()
    first = [o.copy() for o in prog({"x": xs, "y": ys})]
    second = prog({"x": xs, "y": ys})
    np.testing.assert_array_equal(xs, x0)
    np.testing.assert_array_equal(ys, y0)
    for a, b in zip(first, second):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(first[0], np.exp(-x0 * x0) * (x0 + y0) + np.sin(x0 * y0), rtol=1e-15)
    np.testing.assert_array_equal(first[1], x0 * x0)


def test_program_keeps_float32():
    e = E.exp(-(x * x)) * 3.0 + E.sqrt(E.max(y, 0.0)) / (1.0 + x * y) + math.pi
    prog = Program([e, E.diff(e, "x")])
    xs = np.linspace(-1, 1, 11, dtype=np.float32)
    for env in ({"x": xs, "y": np.float32(0.7)}, {"x": xs, "y": np.linspace(0.1, 0.9, 11, dtype=np.float32)}):
        out = prog(env)
        assert all(o.dtype == np.float32 for o in out)
        ref = Program([e, E.diff(e, "x")])({k: np.asarray(v, np.float64) for k, v in env.items()})
        for o, r in zip(out, ref):
            np.testing.assert_allclose(o, r, rtol=3e-6, atol=3e-6)


def test_stack_graph_drops_zero_scales():
    lam = Lobe.make("lambert", [0.2, 0.1])
    ct = Lobe.make("cook_torrance", [0.3, 0.0], alpha_x=0.3)
    with_ct = stack_graph(Stack.linear([lam, ct]))
    without = stack_graph(Stack.linear([lam]))
    # Channel 1 gives the Cook-Torrance lobe scale 0: its graph is the Lambert-only graph.
    assert with_ct.channels[1] is without.channels[1]
    assert with_ct.channels[0] is not without.channels[0]
    assert E.count_ops(with_ct.channels) > E.count_ops(without.channels) + 20
    off = stack_graph(Stack.linear([lam, ct.with_scale([0.0, 0.0])]))
    assert off.channels == without.channels
    # Bound to variables, a zero scale stays an input a slider can move.
    live = stack_graph(Stack.linear([lam, ct.with_scale([0.0, 0.0])]), "variables")
    assert E.count_ops(live.channels) > E.count_ops(with_ct.channels)
    assert set(live.inputs) >= {"l1_scale0", "l1_scale1", "l1_alpha_x"}


def test_substitute_replaces_nodes_and_folds_nothing():
    x, y = E.var("x"), E.var("y")
    xy = x * y
    out = [xy + E.exp(xy), y * 2.0]
    new = E.substitute(out, {id(y): E.const(1.0), id(xy): E.var("q")})
    # x * 1 would fold to x if rebuilt by the operators; here the product is gone because it
    # was replaced, and y * 2 keeps its multiplication by the constant 1.
    assert E.count_ops(new) == E.count_ops(out) - 1
    assert E.variables(new) == ["q"]
    a, b = Program(new)({"q": np.array([0.5, 2.0])})
    np.testing.assert_array_equal(a, np.array([0.5, 2.0]) + np.exp([0.5, 2.0]))
    assert float(b) == 2.0
    assert E.substitute(out, {}) == out  # hash-consed: the same nodes
