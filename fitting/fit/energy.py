"""Energy conservation of a fit's result: every returned stack has maximum directional albedo
<= 1 per channel, as :func:`fitting.albedo.max_albedo` measures it.

A cheap screen (proven albedo bounds, then the quadrature on the search grid) clears most
stacks; one that fails it and exceeds 1 gets its scales solved again under albedo <= 1 at the
search directions (a small quadratic programme) and a refit of parameters and scales under
nlopt's albedo constraint; the better of the two is kept, any excess left between the
constrained directions removed by scaling the channel down.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .. import albedo
from ..stack import Stack
from .model import StackModel
from .nlopt import run_nlopt
from .problem import Problem

#: Incident polar angles (degrees) of the albedo constraint: the grid albedo.max_albedo searches.
_ENERGY_THETAS = np.concatenate([np.linspace(0.0, 88.0, 31), [89.0, 89.5, albedo.THETA_MAX_DEG]])
#: Constrained scales aim this far below 1, so the quadrature between the constrained angles
#: rarely needs the final rescaling.
_ENERGY_MARGIN = 2e-4
#: Evaluation budget (in LM-iteration units) of the constrained refit.
ENERGY_REFIT_ITERATIONS = 50
#: A stack whose albedo on the search grid (at the search quadrature) stays this far below 1
#: conserves energy without the full search: the albedo of a smooth lobe varies far less
#: between grid directions, and the quadrature errs far less (albedo.SEARCH_GRID's 1e-3).
_SCREEN_MARGIN = 0.02


def energy_directions(isotropic: bool, extra: tuple[tuple[float, float], ...] = ()) -> np.ndarray:
    """Incident directions (M, 3) the energy constraint holds at: the search grid of
    :func:`fitting.albedo.max_albedo` and the ``extra`` (theta, phi) in degrees."""
    phis = np.array([0.0]) if isotropic else np.linspace(0.0, 90.0, 7)
    tt, pp = np.meshgrid(_ENERGY_THETAS, phis, indexing="ij")
    thetas = np.concatenate([tt.ravel(), [t for t, _ in extra]])
    return albedo.direction(thetas, np.concatenate([pp.ravel(), [p for _, p in extra]]))


def albedo_upper_bounds(model: StackModel, x: np.ndarray, scales: np.ndarray, wi: np.ndarray,
                         proven: bool = True, known: dict | None = None) -> np.ndarray:
    """(M, K): for every column an upper bound of its lobe's albedo at ``wi``: the lobe's proven
    bound where it has one (``proven``), else the albedo by quadrature on the search grid (each
    distinct lobe once, never above a proven bound); columns with zero scales are left 0.
    ``known``: the quadratures at these ``wi`` so far, by lobe and parameters, kept by a caller
    that asks more than once."""
    params = model.params(x)
    table = np.zeros((len(wi), model.n_columns))
    known = {} if known is None else known
    for k, lobe in enumerate(model.lobes):
        if not np.any(scales[k] > 0):
            continue
        bound = lobe.lobe_type.albedo_bound
        if bound is not None and proven:
            table[:, k] = bound
            continue
        key = (lobe.type, lobe.options_key, tuple(params[k].values()))
        if key not in known:
            known[key] = albedo.lobe_albedo(lobe.type, params[k], wi, lobe.options, albedo.SEARCH_GRID)
        table[:, k] = known[key] if bound is None else np.minimum(known[key], bound)
    return table


def passes_screen(model: StackModel, x: np.ndarray, scales: np.ndarray, isotropic: bool) -> bool:
    """True when the stack certainly conserves energy without the full search: its albedo
    bounds on the search grid stay _SCREEN_MARGIN below 1. Proven bounds first (free); where
    they are too loose (Lafortune's pi is reached only by n = 0 and c = +-1) the quadrature."""
    wi = energy_directions(isotropic)
    known: dict = {}  # a lobe without a proven bound is integrated once, not once per pass
    for proven in (True, False):
        if np.max(albedo_upper_bounds(model, x, scales, wi, proven, known) @ scales,
                  initial=0.0) <= 1.0 - _SCREEN_MARGIN:
            return True
    return False


def conserve_energy(problem: Problem, x: np.ndarray, scales: np.ndarray, refit: bool = True,
                     check: Callable[[], None] | None = None) -> tuple[Stack, str, bool]:
    """The stack of (x, scales) made energy conserving, what was done ('' if nothing) and
    whether the stack changed.

    Two candidates when the fit breaks energy conservation: the scales solved again at x under
    albedo <= 1 on the search grid, and a refit of parameters and scales from there under the
    albedo constraint (nlopt's SLSQP, :mod:`fitting.fit.nlopt`); each is checked with
    :func:`fitting.albedo.max_albedo` and scaled down by what remains, and the one of lower
    cost is kept. ``refit`` False skips the refit (after a cancel); ``check`` may cancel it.
    A stack with held scales (a native material's closures, whose colours are parameters) is
    returned as it is: its energy is the closures' own, and the note states an excess."""
    model = problem.model
    stack = model.stack(x, scales)
    if passes_screen(model, x, scales, stack.isotropic):
        return stack, "", False
    peak = albedo.max_albedo(stack)
    if peak.overall <= 1.0:
        return stack, "", False
    if model.held_columns:
        return stack, f"maximum albedo {peak.overall:.4g} > 1 with held scales: left as the closures give it", False
    wi = energy_directions(stack.isotropic, tuple(zip(peak.theta_deg, peak.phi_deg)))
    constrained = constrained_scales(problem, x, scales, model.lobe_albedos(x, wi), 1.0 - _ENERGY_MARGIN)
    candidates = [(x, constrained, "scales solved again under albedo <= 1")]
    if refit:
        xr, sr, result = run_nlopt(problem, "LD_SLSQP", model.template, ENERGY_REFIT_ITERATIONS,
                                   (lambda i, c: check()) if check else (lambda i, c: None),
                                   x0=x, scales0=constrained)
        if result.status != "failed":
            candidates.append((xr, sr, "refitted under albedo <= 1 (nlopt LD_SLSQP)"))
    best = None
    for xc, sc, what in candidates:
        sc, what = _within_albedo(model, xc, sc, what)
        cost = problem.metric_cost(model.columns(xc, problem.dirs, False)[0], sc)
        if best is None or cost < best[0]:
            best = (cost, model.stack(xc, sc), what)
    return best[1], f"maximum albedo {peak.overall:.4g} > 1: {best[2]}", True


def _within_albedo(model: StackModel, x: np.ndarray, scales: np.ndarray, what: str) -> tuple[np.ndarray, str]:
    """``scales`` with each channel scaled down by what :func:`fitting.albedo.max_albedo` finds
    above 1 (the excess left between the constrained directions), and ``what`` saying so."""
    final = albedo.max_albedo(model.stack(x, scales))
    if final.overall <= 1.0:
        return scales, what
    factors = np.array([min(1.0, 1.0 / v) if v > 0 else 1.0 for v in final.values])
    return scales * factors[None, :], what + f", then scaled down from {final.overall:.5g}"


def refit_under_energy(problem: Problem, stack: Stack, check: Callable[[], None] | None = None
                       ) -> tuple[Stack, str] | None:
    """``stack`` (energy conserving, of the problem's structure) refitted on the problem's samples
    under albedo <= 1 (nlopt's SLSQP from it) and checked as :func:`conserve_energy` checks;
    None unless that lowers the problem's cost. What polishes a subset's fit whose energy
    constraint is active on a larger set: the unconstrained optimum is no start there."""
    model = problem.model
    x, scales = model.encode(stack), model.scales_matrix(stack)
    xr, sr, result = run_nlopt(problem, "LD_SLSQP", model.template, ENERGY_REFIT_ITERATIONS,
                               (lambda i, c: check()) if check else (lambda i, c: None), x0=x, scales0=scales)
    if result.status == "failed":
        return None
    sr, what = _within_albedo(model, xr, sr, "refitted under albedo <= 1 (nlopt LD_SLSQP)")
    if not problem.metric_cost(model.columns(xr, problem.dirs, False)[0], sr) < problem.stack_cost(stack):
        return None
    return model.stack(xr, sr), what


def constrained_scales(problem: Problem, x: np.ndarray, scales: np.ndarray, table: np.ndarray,
                        limit: float) -> np.ndarray:
    """Scales minimising the fitted metric at fixed lobe parameters with every channel's
    albedo sum_k s_kc table[m, k] <= limit (a small convex programme, SLSQP)."""
    from scipy.optimize import minimize

    values, _ = problem.model.columns(x, problem.dirs, False)
    mask = problem.mask
    # A feasible start: each channel scaled down to the limit on the table.
    peak = np.max(table @ scales, axis=0)
    start = scales * np.minimum(1.0, limit / np.maximum(peak, 1e-300))[None, :]
    ref = np.maximum(np.abs(start), 1e-6 * max(float(np.max(np.abs(start))), 1e-300))[mask]

    def unpack(u):
        s = np.zeros(mask.shape)
        s[mask] = u * ref
        return s

    def objective(u):
        s = unpack(u)
        r, dr_df = problem.scaled_residual(values, s)
        grad = values.T @ (r * dr_df)  # (K, C)
        return 0.5 * float(np.sum(r * r)), grad[mask] * ref

    ks, cs = np.nonzero(mask)
    jac = np.zeros((table.shape[0] * mask.shape[1], len(ks)))
    for j, (k, c) in enumerate(zip(ks, cs)):
        jac[c * table.shape[0]:(c + 1) * table.shape[0], j] = table[:, k] * ref[j]
    constraint = {"type": "ineq", "fun": lambda u: limit - jac @ u, "jac": lambda u: -jac}
    res = minimize(objective, np.ones(len(ks)), jac=True, bounds=[(0.0, None)] * len(ks),
                   constraints=[constraint], method="SLSQP", options={"maxiter": 200, "ftol": 1e-12})
    u = np.maximum(res.x, 0.0)
    if not np.all(jac @ u <= limit * (1 + 1e-9)) or not np.all(np.isfinite(u)):
        u = np.ones(len(ks))
    return unpack(u)
