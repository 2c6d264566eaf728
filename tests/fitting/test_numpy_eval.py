"""Blocked evaluation in fitting.numpy_eval: the same values as plain numpy, block by block.

A tiny block size makes every run cross many block boundaries and end on a short block; the
expected values are the same formulas written directly in numpy.
"""

import numpy as np
import pytest

from fitting import expr as E
from fitting import numpy_eval
from fitting.numpy_eval import Program

x, y, z = E.var("x"), E.var("y"), E.var("z")


@pytest.fixture(autouse=True)
def small_blocks(monkeypatch):
    monkeypatch.setattr(numpy_eval, "BLOCK", 7)


def reference(xs, ys):
    """exp(-x^2) (x + y) + sin(x y), and a select of two temporaries, written in numpy."""
    with np.errstate(invalid="ignore"):
        sel = np.where(xs > 0, np.sqrt(xs) * ys, -(xs * ys))
    return np.exp(-(xs * xs)) * (xs + ys) + np.sin(xs * ys), sel


GRAPH = [
    E.exp(-(x * x)) * (x + y) + E.sin(x * y),
    E.select(E.gt(x, 0.0), E.sqrt(E.max(x, 0.0)) * y, -(x * y)),
]


@pytest.mark.parametrize("n", [0, 1, 6, 7, 8, 50])
def test_blocks_match_numpy(n):
    rng = np.random.default_rng(n)
    xs, ys = rng.normal(size=n), rng.normal(size=n)
    x0, y0 = xs.copy(), ys.copy()
    f, sel = Program(GRAPH)({"x": xs, "y": ys})
    ref_f, ref_sel = reference(x0, y0)
    assert f.shape == sel.shape == (n,)
    np.testing.assert_array_equal(f, ref_f)
    np.testing.assert_array_equal(sel, ref_sel)
    np.testing.assert_array_equal(xs, x0)  # inputs untouched
    np.testing.assert_array_equal(ys, y0)


def test_outputs_that_feed_other_steps_inputs_constants_and_scalars():
    e = x * y + 1.0
    prog = Program([e, e * e, x, E.const(2.5), z * 3.0, e])
    xs, ys = np.linspace(-2, 2, 23), np.linspace(1, 3, 23)
    a, b, c, d, s, a2 = prog({"x": xs, "y": ys, "z": 2.0})
    np.testing.assert_array_equal(a, xs * ys + 1.0)
    np.testing.assert_array_equal(b, (xs * ys + 1.0) * (xs * ys + 1.0))
    assert c is xs and d == 2.5 and float(s) == 6.0 and np.ndim(s) == 0
    np.testing.assert_array_equal(a2, a)
    # The cached plan serves a second call with other values and another length.
    a, b, *_ = prog({"x": xs[:10] * 2, "y": ys[:10], "z": 1.0})
    np.testing.assert_array_equal(b, (2 * xs[:10] * ys[:10] + 1.0) ** 2)


def test_broadcast_inputs_block_along_the_first_axis():
    rows, cols = np.linspace(0.1, 1.0, 9)[:, None], np.linspace(-1.0, 1.0, 3)[None, :]
    grid_only = E.exp(y) * 2.0  # depends on the unsliced input alone: computed once
    prog = Program([x * grid_only + y, grid_only, E.sqrt(x) + 1.0])
    full, once, per_row = prog({"x": rows, "y": cols})
    np.testing.assert_array_equal(full, rows * (np.exp(cols) * 2.0) + cols)
    np.testing.assert_array_equal(once, np.exp(cols) * 2.0)
    assert once.shape == (1, 3) and per_row.shape == (9, 1)
    np.testing.assert_array_equal(per_row, np.sqrt(rows) + 1.0)
    # A lower-rank input broadcasts as numpy would.
    (full,) = Program([x * y])({"x": rows, "y": np.array([1.0, 2.0, 3.0])})
    np.testing.assert_array_equal(full, rows * np.array([1.0, 2.0, 3.0]))


def test_strided_inputs_and_float32():
    pairs = np.random.default_rng(3).normal(size=(40, 2)).astype(np.float32)
    xs, ys = pairs[:, 0], pairs[:, 1]  # strided views
    f, sel = Program(GRAPH)({"x": xs, "y": ys})
    ref_f, ref_sel = reference(xs.copy(), ys.copy())
    assert f.dtype == sel.dtype == np.float32
    np.testing.assert_array_equal(f, ref_f)
    np.testing.assert_array_equal(sel, ref_sel)


def test_numpy_promotion_decides_dtypes():
    # NumPy 1.x value-based casting: a float64 scalar too large for float32 promotes a float32
    # array to float64, a small one does not; the cached plan must follow both.
    prog = Program([x * y + 1.0])
    xs = np.ones(20, np.float32)
    (small,) = prog({"x": xs, "y": np.float64(2.0)})
    (large,) = prog({"x": xs, "y": np.float64(1e300)})
    assert small.dtype == (xs * np.float64(2.0) + 1.0).dtype
    assert large.dtype == (xs * np.float64(1e300) + 1.0).dtype
    np.testing.assert_array_equal(large, xs * np.float64(1e300) + 1.0)


@pytest.mark.parametrize("elements", [1, 3, 7, 64])
def test_thread_block_size_is_honoured_and_changes_no_value(monkeypatch, elements):
    # The error report's threads run programs in larger blocks (numpy_eval.blocks): a run must
    # cut its rows into blocks of that many elements, give the same values, and go back to
    # BLOCK (7 here) on leaving. The select step is a Python function: it counts the blocks.
    calls = []

    def counted_select(cond, a, b, out):
        calls.append(len(out))
        return numpy_eval._select(cond, a, b, out)

    monkeypatch.setitem(numpy_eval._INTO, "select", counted_select)
    rng = np.random.default_rng(elements)
    xs, ys = rng.normal(size=50), rng.normal(size=50)
    expected = reference(xs, ys)
    program = Program(GRAPH)
    with numpy_eval.blocks(elements):
        f, sel = program({"x": xs, "y": ys})
    assert calls == [min(elements, 50 - lo) for lo in range(0, 50, elements)]
    np.testing.assert_array_equal(f, expected[0])
    np.testing.assert_array_equal(sel, expected[1])
    calls.clear()
    program({"x": xs, "y": ys})
    assert calls == [min(7, 50 - lo) for lo in range(0, 50, 7)]
