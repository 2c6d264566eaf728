"""Box-constrained Levenberg-Marquardt on problems whose minima are known in closed form."""

from __future__ import annotations

import numpy as np
import pytest

from fitting.fit.lm import Cancelled, levenberg_marquardt

INF = np.inf


def rosenbrock(x, jacobian):
    """r = (10 (x1 - x0^2), 1 - x0): 0.5 |r|^2 is Rosenbrock's function / 2, minimum at (1, 1)."""
    r = np.array([10.0 * (x[1] - x[0] ** 2), 1.0 - x[0]])
    jac = np.array([[-20.0 * x[0], 10.0], [-1.0, 0.0]]) if jacobian else None
    return r, jac


def test_rosenbrock_from_the_classic_start():
    result = levenberg_marquardt(rosenbrock, np.array([-1.2, 1.0]), np.full(2, -INF), np.full(2, INF))
    assert result.status.startswith("converged")
    np.testing.assert_allclose(result.x, [1.0, 1.0], atol=1e-8)
    assert result.cost < 1e-20
    assert result.evaluations >= result.iterations > 1


def test_minimum_on_the_bound_is_found_and_kept():
    # Unconstrained minimum at (3, 0.5); the box stops x0 at 2, where the gradient points out.
    def fun(x, jacobian):
        return np.array([x[0] - 3.0, 10.0 * (x[1] - 0.5)]), np.diag([1.0, 10.0]) if jacobian else None

    result = levenberg_marquardt(fun, np.array([0.0, -3.0]), np.array([-5.0, -5.0]), np.array([2.0, 5.0]))
    assert result.status.startswith("converged")
    assert result.x[0] == 2.0  # exactly on the bound, never beyond
    assert result.x[1] == pytest.approx(0.5, abs=1e-8)
    assert result.cost == pytest.approx(0.5, rel=1e-12)  # 0.5 * (2 - 3)^2


def test_a_start_outside_the_box_is_clipped():
    def fun(x, jacobian):
        return np.array([x[0] + 1.0]), np.ones((1, 1)) if jacobian else None

    result = levenberg_marquardt(fun, np.array([10.0]), np.array([0.0]), np.array([1.0]))
    assert result.x[0] == 0.0


def test_linear_least_squares_in_a_few_iterations():
    rng = np.random.default_rng(3)
    a = rng.normal(size=(50, 3))
    b = rng.normal(size=50)
    expected = np.linalg.lstsq(a, b, rcond=None)[0]
    result = levenberg_marquardt(lambda x, j: (a @ x - b, a if j else None), np.zeros(3),
                                 np.full(3, -INF), np.full(3, INF))
    np.testing.assert_allclose(result.x, expected, rtol=1e-9, atol=1e-12)
    assert result.iterations <= 10


def test_cancel_keeps_the_best_point():
    calls = []

    def progress(iteration, cost):
        calls.append(cost)
        if iteration == 2:
            raise Cancelled

    start_cost = 0.5 * float(np.sum(rosenbrock(np.array([-1.2, 1.0]), False)[0] ** 2))
    result = levenberg_marquardt(rosenbrock, np.array([-1.2, 1.0]), np.full(2, -INF), np.full(2, INF),
                                 progress=progress)
    assert result.status == "cancelled"
    assert result.iterations == 2
    assert result.cost == calls[-1] <= start_cost
    assert np.all(np.isfinite(result.x))


@pytest.mark.parametrize("ptol", [0.0, 1e-3])
def test_a_fit_that_starts_at_its_optimum_still_reports_once(ptol):
    """Rosenbrock from (1, 1): converged before any step (by the gradient, or by the predicted
    decrease), and the progress hook hears of it with the cost, 0."""
    calls = []
    result = levenberg_marquardt(rosenbrock, np.array([1.0, 1.0]), np.full(2, -INF), np.full(2, INF),
                                 progress=lambda i, c: calls.append((i, c)), ptol=ptol)
    assert result.status.startswith("converged") and calls == [(1, 0.0)]


def test_non_finite_trial_points_are_rejected():
    # The residual overflows beyond x = 1.5, before the minimum at 2: LM must stay finite.
    def fun(x, jacobian):
        if x[0] > 1.5:
            return np.array([np.inf]), None
        return np.array([x[0] - 2.0]), np.ones((1, 1)) if jacobian else None

    result = levenberg_marquardt(fun, np.array([0.0]), np.array([0.0]), np.array([5.0]))
    assert np.isfinite(result.cost)
    assert 1.0 < result.x[0] <= 1.5


def test_a_non_finite_start_fails_clearly():
    result = levenberg_marquardt(lambda x, j: (np.array([np.nan]), None), np.zeros(1), np.full(1, -1.0), np.ones(1))
    assert result.status == "failed"
    assert "not finite" in result.message


def test_zero_gradient_stops_at_once():
    result = levenberg_marquardt(lambda x, j: (np.zeros(3), np.zeros((3, 2)) if j else None), np.ones(2),
                                 np.zeros(2), np.full(2, 2.0))
    assert result.status == "converged_gradient"
    assert result.iterations == 1


def _line(slope_true: float = 2.0):
    """r = a x - b for a straight line through noisy points: a linear least-squares problem, whose
    Gauss-Newton step is exact, so the predicted decrease is the true one."""
    t = np.linspace(0.0, 1.0, 50)
    b = slope_true * t + 1.0 + 0.01 * np.sin(37.0 * t)
    a = np.stack([t, np.ones_like(t)], axis=1)
    optimum = np.linalg.lstsq(a, b, rcond=None)[0]

    def fun(x, jacobian):
        return a @ x - b, (a if jacobian else None)

    return fun, optimum, a, b


def test_ptol_stops_near_the_optimum_after_the_first_jacobian():
    fun, optimum, a, b = _line()
    start = optimum + np.array([1e-4, -1e-4])
    result = levenberg_marquardt(fun, start, np.full(2, -INF), np.full(2, INF), ptol=1e-3)
    # The exact decrease to the optimum, relative to the cost at the start, is below 1e-3.

    def cost(x):
        return 0.5 * float((a @ x - b) @ (a @ x - b))

    assert (cost(start) - cost(optimum)) / cost(start) < 1e-3
    assert result.status == "converged_predicted" and result.evaluations == 1
    np.testing.assert_array_equal(result.x, start)
    assert result.initial_cost == pytest.approx(cost(start), rel=1e-14)


def test_ptol_keeps_iterating_while_the_predicted_decrease_is_large():
    fun, optimum, _, _ = _line()
    result = levenberg_marquardt(fun, np.array([-5.0, 4.0]), np.full(2, -INF), np.full(2, INF), ptol=1e-3)
    assert result.evaluations > 1
    np.testing.assert_allclose(result.x, optimum, rtol=1e-2)


def test_ptol_is_not_trusted_when_the_step_leaves_the_box():
    # The unconstrained optimum lies outside the box: the first Gauss-Newton step would leave
    # it, so its (large) predicted decrease is not trusted; LM goes on to the bound, where the
    # slope is held and the step on the intercept alone stays inside.
    fun, optimum, a, b = _line()
    upper = np.array([optimum[0] - 0.5, INF])
    result = levenberg_marquardt(fun, np.array([optimum[0] - 0.6, optimum[1]]), np.full(2, -INF), upper,
                                 ptol=1e-6)
    assert result.evaluations > 1 and result.x[0] == upper[0]
    best = np.array([upper[0], np.mean(b - upper[0] * a[:, 0])])  # the least-squares intercept there
    best_cost = 0.5 * float((a @ best - b) @ (a @ best - b))
    assert best_cost <= result.cost <= best_cost * (1 + 1e-6)
