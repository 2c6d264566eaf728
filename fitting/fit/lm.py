"""Box-constrained Levenberg-Marquardt in numpy.

The damping update is Nielsen's (H. B. Nielsen, "Damping parameter in Marquardt's method",
IMM-REP-1999-05; K. Madsen, H. B. Nielsen, O. Tingleff, "Methods for non-linear least squares
problems", 2004, algorithm 3.16) with Marquardt's diagonal scaling. Bounds are handled by
projection: a step is clipped to the box, and a variable sitting on a bound whose gradient
points out of the box is held fixed for that step (so it cannot stall the others).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class NormalEquations:
    """J^T J and J^T r, for residual functions that form them without forming J."""

    jtj: np.ndarray
    jtr: np.ndarray


#: residual function: x -> (r, J) with J = dr/dx (an array, or its NormalEquations), or
#: (r, None) when want_jacobian is False
Residuals = Callable[[np.ndarray, bool], tuple[np.ndarray, "np.ndarray | NormalEquations | None"]]


def normal_equations(jac: np.ndarray | NormalEquations, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(J^T J, J^T r), with non-finite entries (an overflowed derivative) set to 0."""
    if isinstance(jac, NormalEquations):
        a, g = jac.jtj, jac.jtr
    else:
        a, g = jac.T @ jac, jac.T @ r
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(g))):
        if not isinstance(jac, NormalEquations):
            jac = np.where(np.isfinite(jac), jac, 0.0)
            return jac.T @ jac, jac.T @ r
        a, g = np.where(np.isfinite(a), a, 0.0), np.where(np.isfinite(g), g, 0.0)
    return a, g


@dataclass
class LMResult:
    x: np.ndarray
    cost: float  # 0.5 * sum(r^2)
    iterations: int
    evaluations: int
    jacobians: int
    #: converged_cost | converged_step | converged_gradient | converged_predicted | max_iterations |
    #: cancelled | failed
    status: str
    message: str
    wall_time_s: float
    #: The cost at the (clipped) starting point.
    initial_cost: float = np.nan


class Cancelled(Exception):
    """Raised by a progress callback to stop the optimisation; the best point so far is kept."""


def levenberg_marquardt(
    fun: Residuals,
    x0: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    max_iterations: int = 100,
    ftol: float = 1e-8,
    xtol: float = 1e-10,
    gtol: float = 1e-12,
    progress: Callable[[int, float], None] | None = None,
    speculative_jacobian: bool = True,
    ptol: float = 0.0,
) -> LMResult:
    """Minimise 0.5 * ||fun(x)||^2 over lower <= x <= upper.

    ``ptol``: stop (``converged_predicted``) when the Gauss-Newton step, inside the box, predicts
    a relative decrease of the cost below ``ptol``: the point is that close to the minimum of the
    local quadratic model, known without another evaluation (a polish from a nearby optimum
    typically ends after its first Jacobian).

    ``speculative_jacobian``: the first trial step after an accepted one asks for the Jacobian
    with the residuals, since it is usually accepted too; an exact Jacobian costs about what
    the residuals cost again, so this saves one evaluation per iteration and wastes part of one
    per rejection. Off for finite differences, where a Jacobian costs n evaluations."""
    start = time.perf_counter()
    x = np.clip(np.asarray(x0, float), lower, upper)
    r, jac = fun(x, True)
    cost = initial_cost = 0.5 * float(r @ r)
    evaluations, jacobians = 1, 1
    if not np.isfinite(cost) or jac is None:
        return LMResult(x, cost, 0, evaluations, jacobians, "failed",
                        "the residuals are not finite at the starting point", time.perf_counter() - start, cost)
    mu, nu = None, 2.0
    status, message = "max_iterations", f"stopped after {max_iterations} iterations"
    small_decreases = 0
    iteration = 0
    try:
        for iteration in range(1, max_iterations + 1):
            a, g = normal_equations(jac, r)
            diag = np.maximum(np.diag(a), 1e-12 * max(float(np.max(np.diag(a), initial=0.0)), 1e-300))
            if mu is None:
                mu = 1e-3
            free = ~(((x <= lower) & (g > 0)) | ((x >= upper) & (g < 0)))
            if not free.any() or np.max(np.abs(g[free]), initial=0.0) <= gtol * max(cost, 1e-300):
                status, message = "converged_gradient", "gradient vanishes on the free variables"
            elif ptol > 0.0 and _gauss_newton_decrease(a, g, x, free, lower, upper) <= ptol * cost:
                status, message = "converged_predicted", f"predicted relative decrease below {ptol:g}"
            if status != "max_iterations":
                # Converged where it stands: still one report, so a caller's progress shows
                # a fit that starts at its optimum (a polish from a nearby one often does).
                if progress is not None:
                    progress(iteration, cost)
                break
            while True:
                h = np.zeros_like(x)
                af = a[np.ix_(free, free)] + mu * np.diag(diag[free])
                try:
                    h[free] = np.linalg.solve(af, -g[free])
                except np.linalg.LinAlgError:
                    h[free] = -g[free] / (mu * diag[free])
                x_new = np.clip(x + h, lower, upper)
                step = x_new - x
                if np.linalg.norm(step) <= xtol * (np.linalg.norm(x) + xtol):
                    status, message = "converged_step", "step smaller than xtol"
                    break
                speculate = speculative_jacobian and nu == 2.0  # the first trial of this iteration
                r_new, jac_new = fun(x_new, speculate)
                evaluations += 1
                jacobians += int(jac_new is not None)
                cost_new = 0.5 * float(r_new @ r_new)
                predicted = -(g @ step + 0.5 * step @ a @ step)
                rho = (cost - cost_new) / predicted if predicted > 0 else -1.0
                if np.isfinite(cost_new) and cost_new < cost and rho > 0:
                    decrease = (cost - cost_new) / max(cost, 1e-300)
                    x, cost = x_new, cost_new
                    if jac_new is None:
                        r_new, jac_new = fun(x, True)
                        jacobians += 1
                    r, jac = r_new, jac_new
                    mu *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
                    nu = 2.0
                    small_decreases = small_decreases + 1 if decrease < ftol else 0
                    break
                mu *= nu
                nu *= 2.0
                if mu > 1e16:
                    status, message = "converged_step", "no decrease possible (damping exhausted)"
                    break
            if progress is not None:
                progress(iteration, cost)
            if status != "max_iterations":
                break
            if small_decreases >= 2:
                status, message = "converged_cost", "relative cost decrease below ftol twice"
                break
    except Cancelled:
        status, message = "cancelled", f"cancelled after {iteration} iterations; best point kept"
    return LMResult(x, cost, iteration, evaluations, jacobians, status, message, time.perf_counter() - start,
                    initial_cost)


def _gauss_newton_decrease(a: np.ndarray, g: np.ndarray, x: np.ndarray, free: np.ndarray, lower: np.ndarray,
                           upper: np.ndarray) -> float:
    """The decrease -(g h + h a h / 2) the quadratic model predicts for the Gauss-Newton step h
    on the free variables; infinite when that step leaves the box (the model says nothing
    certain there, so the caller keeps iterating)."""
    h = np.zeros_like(x)
    h[free] = np.linalg.lstsq(a[np.ix_(free, free)], -g[free], rcond=None)[0]
    if not (np.all(np.isfinite(h)) and np.all(x + h >= lower) and np.all(x + h <= upper)):
        return np.inf
    return float(-(g @ h + 0.5 * h @ a @ h))
