"""The least-squares problem of one fit: residuals and Jacobians of one metric on one sample
set for one stack structure, with the scales eliminated by variable projection (linear
metrics) or moved with the parameters (the log metric, ``lm-joint``, the baseline).

Variable projection: Golub & Pereyra 1973, with Kaufman's 1975 Jacobian; the scales of each
channel come from one non-negative least-squares solve per step (as Ngan et al. 2005 solve
Linear stacks), Lawson and Hanson's active-set method on the few columns of a stack, written
here in numpy so that a fit does not wait for scipy.optimize's import (a third of a second,
more than the rest of a MERL fit's command on 20,000 samples).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..evaluate import keep_invariants
from ..sources.base import SampleSet
from ..sources.sampling import spread_index
from . import metrics
from .lm import LMResult, NormalEquations, levenberg_marquardt
from .model import StackModel

Progress = Callable[[int, float], None]


def _thin_qr(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The thin QR of a tall (N, K) matrix. CholeskyQR2 (Fukaya et al. 2014: R from the
    Cholesky factor of a^T a, twice) takes two passes of matrix products over a, several times
    faster than Householder for K of a few; it is as accurate when a is well conditioned
    (cond < 1e6 here), and Householder takes over otherwise."""
    try:
        r1 = np.linalg.cholesky(a.T @ a).T
        if np.linalg.cond(r1) < 1e6:
            q1 = a @ np.linalg.inv(r1)
            r2 = np.linalg.cholesky(q1.T @ q1).T
            return q1 @ np.linalg.inv(r2), r2 @ r1
    except np.linalg.LinAlgError:
        pass
    return np.linalg.qr(a)


def nnls(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The x >= 0 minimising |a x - b| for a (M, K) and b (M,): Lawson & Hanson, "Solving Least
    Squares Problems" (1974), chapter 23, algorithm NNLS. Columns join the passive set (x > 0)
    by the largest gradient -a^T (a x - b) while it is positive beyond rounding (a column whose
    solution would not be positive is passed over until x moves: rounding cannot make it cycle);
    when the least-squares solution on the passive set leaves it, x moves towards that solution
    until a variable reaches 0, which leaves the set. At most 3 K outer steps (scipy's default):
    a cycling active set ends at the last feasible x. First, though, the unconstrained solution:
    when it is non-negative, as it is for most fits' scales, it is the answer (five times
    faster than the active-set loop for the few columns of a stack)."""
    m, k = a.shape
    try:
        z = np.linalg.solve(a, b) if m == k else np.linalg.lstsq(a, b, rcond=None)[0]
    except np.linalg.LinAlgError:
        z = None
    if z is not None and np.all(z >= 0.0) and np.all(np.isfinite(z)):
        return z
    x = np.zeros(k)
    passive, passed_over = np.zeros(k, bool), np.zeros(k, bool)
    tolerance = 10.0 * np.finfo(float).eps * float(np.max(np.abs(a).sum(axis=0), initial=0.0)) * max(m, k)

    def solution(columns: np.ndarray) -> np.ndarray:
        z = np.zeros(k)
        z[columns] = np.linalg.lstsq(a[:, columns], b, rcond=None)[0]
        return z

    for _ in range(3 * k):
        gradient = a.T @ (b - a @ x)
        entering = np.where(passive | passed_over, -np.inf, gradient)
        j = int(np.argmax(entering))
        if not entering[j] > tolerance:
            break
        passive[j] = True
        z = solution(passive)
        if not z[j] > 0.0:
            passive[j], passed_over[j] = False, True
            continue
        passed_over[:] = False
        while True:
            leaving = passive & (z <= 0.0)
            if not leaving.any():
                break
            ratios = x[leaving] / (x[leaving] - z[leaving])
            x = x + float(np.min(ratios)) * (z - x)
            x[np.flatnonzero(leaving)[np.argmin(ratios)]] = 0.0  # exactly: the one that reached 0 leaves
            passive &= x > tolerance
            x[~passive] = 0.0
            z = solution(passive)
        x = z
    return x


def _nnls(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, dict[tuple[int, ...], tuple[np.ndarray, list[int]]]]:
    """min |a s - b_j| with s >= 0 for every column b_j of ``b``, through one QR of ``a``.

    Returns the solutions (K, M) and, by set of active (non-zero) columns, an orthonormal
    basis of those columns of ``a`` with the indices j it serves (for the projections)."""
    if a.shape[1] == 0:
        return np.zeros((0, b.shape[1])), {(): (np.zeros((len(a), 0)), list(range(b.shape[1])))}
    q, r = _thin_qr(a)
    qtb = q.T @ b
    solutions = np.zeros((a.shape[1], b.shape[1]))
    bases: dict[tuple[int, ...], tuple[np.ndarray, list[int]]] = {}
    for j in range(b.shape[1]):
        s = nnls(r, qtb[:, j])
        solutions[:, j] = s
        active = tuple(int(i) for i in np.flatnonzero(s > 0))
        if active not in bases:
            if len(active) == a.shape[1]:
                basis = q
            elif active:
                # a[:, active] = q r[:, active], so its basis is q times the basis of r[:, active].
                basis = q @ np.linalg.qr(r[:, list(active)])[0]
            else:
                basis = np.zeros((len(a), 0))
            bases[active] = (basis, [])
        bases[active][1].append(j)
    return solutions, bases


class Problem:
    """Residuals and Jacobians of one metric on one sample set for one stack structure.

    Samples the metric gives no weight (Ngan's theta > 80 degrees) are dropped up front.
    ``sqrt_w``: the square roots of the residual weights, when already known (subproblems)."""

    def __init__(self, model: StackModel, samples: SampleSet, metric: str, sqrt_w: np.ndarray | None = None):
        self.model, self.metric = model, metric
        self.linear = metric in metrics.LINEAR_METRICS
        if sqrt_w is None:
            samples, sqrt_w = _weighted(samples, metric)
        self.samples, self.sqrt_w = samples, sqrt_w
        self.dirs = samples.directions  # shared with the error report when it is the same set
        # A fit evaluates its lobes here at every step: what they compute from the directions
        # alone is computed once (Cook-Torrance's values in 55 % of the time; bench/README.md).
        for lobe in model.lobes:
            keep_invariants(self.dirs, lobe.type, lobe.options)
        self.cos_i = samples.wi[:, 2]
        self.mask = model.scale_mask()
        self.scale_index = np.flatnonzero(self.mask.ravel())
        #: The held scales (K, C), or None where every scale is free.
        self.held = model.held_scales() if model.held_columns else None
        # Channels fed by the same columns (all of them in a Linear stack) share one QR, over
        # the columns whose scales are free; entries of all of them move their residual.
        groups: dict[tuple[int, ...], list[int]] = {}
        for c, cols in enumerate(model.channel_columns):
            groups.setdefault(tuple(cols), []).append(c)
        held = set(model.held_columns)
        self.groups = [(list(cols), chans) for cols, chans in groups.items()]
        self.group_free = [[k for k in cols if k not in held] for cols, _ in self.groups]
        self.group_entries = [np.flatnonzero(np.isin(model.entry_columns, cols)) for cols, _ in self.groups]
        #: Groups joined where a free parameter reaches into several (a tie across channels):
        #: what a start must choose together.
        self.coupled_groups = _coupled(self.groups, model)
        #: x.tobytes() -> the scales varpro solved there, during one local_fit.
        self._solved: dict[bytes, np.ndarray] = {}
        if self.linear:
            self.b = sqrt_w[:, None] * samples.values
        else:
            self.target = np.log1p(np.maximum(samples.values, 0.0) * self.cos_i[:, None])

    def __len__(self) -> int:
        return len(self.sqrt_w)

    @property
    def n_unknowns(self) -> int:
        return len(self.model.free) + len(self.scale_index)

    def subproblem(self, count: int) -> Problem:
        """The problem on ``count`` of its samples spread evenly in sample order
        (:func:`fitting.sources.sampling.spread_index`; for grid sources a stratified subset),
        each weight scaled up to keep the total."""
        if len(self) <= count:
            return self
        index = spread_index(len(self), count)
        s = self.samples
        sub = SampleSet(s.wi[index], s.wo[index], s.values[index], s.weights[index])
        return Problem(self.model, sub, self.metric, self.sqrt_w[index] * np.sqrt(len(self) / len(index)))

    # -- scales -----------------------------------------------------------------------------

    def solve_scales(self, values: np.ndarray):
        """NNLS scales (K, C), the weighted residual b - a s (N, C) and the projections
        [(orthonormal basis of the active columns, channels it serves, indices of the entries
        of the group's columns)] (linear metrics). Held scales stay as they are; the free ones
        are solved for what the held columns leave."""
        a = self.sqrt_w[:, None] * values
        if self.held is None:
            scales, b = np.zeros((self.model.n_columns, self.model.channels)), self.b
        else:
            scales, b = self.held.copy(), self.b - a @ self.held
        projections = []
        for (_, chans), free, entries in zip(self.groups, self.group_free, self.group_entries):
            s, bases = _nnls(a[:, free], b[:, chans])
            scales[np.ix_(free, chans)] = s
            projections += [(basis, [chans[j] for j in js], entries) for basis, js in bases.values()]
        return scales, self.b - a @ scales, projections

    def start_scales(self, values: np.ndarray) -> np.ndarray:
        """Scales at fixed lobe values: the exact NNLS for a linear metric; for the log metric
        the NNLS of its linearisation about the data (weights d log(1 + y cos) / dy)."""
        if self.linear:
            return self.solve_scales(values)[0]
        y = np.maximum(self.samples.values, 0.0)
        w = self.sqrt_w[:, None] * self.cos_i[:, None] / (1.0 + y * self.cos_i[:, None])
        scales = np.zeros((self.model.n_columns, self.model.channels)) if self.held is None else self.held.copy()
        rest = y if self.held is None else y - values @ self.held
        for c, cols in enumerate(self.model.channel_columns):
            free = [k for k in cols if self.mask[k, c]]
            s, _ = _nnls(w[:, c:c + 1] * values[:, free], (w[:, c] * rest[:, c])[:, None])
            scales[free, c] = s[:, 0]
        return scales

    # -- variable projection (linear metrics) ---------------------------------------------

    def varpro(self, x: np.ndarray, jacobian: bool):
        """r = f - y (weighted, channel by channel: r[c * N + n]) with the scales solved, and
        the normal equations of Kaufman's projected Jacobian."""
        values, grads = self.model.columns(x, self.dirs, jacobian)
        if not np.all(np.isfinite(values)):
            return np.full(self.b.size, np.inf), None
        scales, residual, projections = self.solve_scales(values)
        # LM ends at a point it evaluated: its scales are kept, not solved for again (a whole
        # evaluation of a MERL table's 1.1 M samples).
        self._solved[x.tobytes()] = scales
        r = -residual.T.ravel()
        if not jacobian:
            return r, None
        v = grads * self.sqrt_w[None, :]  # (E, N), one row per entry
        s_of_entry = scales[self.model.entry_columns]  # (E, C)
        # J = dr/dx = +P_perp dL/dx s (Kaufman 1975, with the residual convention r = f - y),
        # in channel c: J_c[n, e] = pv[e, n] s[e, c] per entry e. So J^T J = (pv pv^T) * (S S^T)
        # and (J^T r)_e = sum_c s[e, c] (pv r_c)_e, without the (N C, E) array; tied entries
        # are then summed (model.sum_entries), the chain rule of the tie.
        e = len(v)
        jtj, jtr = np.zeros((e, e)), np.zeros(e)
        # Far from the data (a trial step towards a huge exponent) derivatives can overflow;
        # lm.normal_equations zeroes what is not finite, so the warnings say nothing.
        with np.errstate(over="ignore", invalid="ignore"):
            for basis, chans, entries in projections:
                pv = v[entries] if len(entries) < e else v
                if basis.shape[1]:
                    pv = pv - (pv @ basis) @ basis.T
                s = s_of_entry[np.ix_(entries, chans)]
                jtj[np.ix_(entries, entries)] += (pv @ pv.T) * (s @ s.T)
                jtr[entries] -= np.sum((pv @ residual[:, chans]) * s, axis=1)
        if self.model.tied_across_columns:
            jtj = self.model.sum_entries(self.model.sum_entries(jtj).T)
            jtr = self.model.sum_entries(jtr)
        return r, NormalEquations(jtj, jtr)

    def cost(self, x: np.ndarray) -> float:
        """Half the squared residual at x with the scales solved (linear metrics)."""
        r, _ = self.varpro(x, False)
        return 0.5 * float(r @ r)

    # -- joint parameters and scales (any metric) -----------------------------------------

    def split(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(x, (K, C) scales) from a joint vector."""
        p = len(self.model.free)
        scales = np.zeros(self.mask.size) if self.held is None else self.held.ravel().copy()
        scales[self.scale_index] = z[p:]
        return z[:p], scales.reshape(self.mask.shape)

    def join(self, x: np.ndarray, scales: np.ndarray) -> np.ndarray:
        return np.concatenate([x, scales.ravel()[self.scale_index]])

    def scaled_residual(self, values: np.ndarray, scales: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """r (N, C) for lobe values at given scales, and dr/df (N, C)."""
        f = values @ scales
        if self.linear:
            return self.sqrt_w[:, None] * f - self.b, np.broadcast_to(self.sqrt_w[:, None], f.shape)
        fc = np.maximum(f, 0.0) * self.cos_i[:, None]
        r = self.sqrt_w[:, None] * (np.log1p(fc) - self.target)
        return r, np.where(f > 0, self.sqrt_w[:, None] * self.cos_i[:, None] / (1.0 + fc), 0.0)

    def zero_cost(self) -> float:
        """The cost of the zero BRDF (the data's own size under the metric)."""
        r = self.b if self.linear else self.sqrt_w[:, None] * self.target
        return 0.5 * float(np.sum(r * r))

    def stack_cost(self, stack) -> float:
        """Half the squared residual of the fitted metric for ``stack``, of this structure."""
        x = np.clip(self.model.encode(stack), *self.model.bounds())
        return self.metric_cost(self.model.columns(x, self.dirs, False)[0], self.model.scales_matrix(stack))

    def metric_cost(self, values: np.ndarray, scales: np.ndarray) -> float:
        """Half the squared residual of the fitted metric at given lobe values and scales."""
        r, _ = self.scaled_residual(values, scales)
        return 0.5 * float(np.sum(r * r))

    def joint(self, z: np.ndarray, jacobian: bool):
        """r (channel by channel, as :meth:`varpro`) and its Jacobian in parameters and scales."""
        x, s = self.split(z)
        values, grads = self.model.columns(x, self.dirs, jacobian)
        if not np.all(np.isfinite(values)):
            return np.full(len(values) * self.model.channels, np.inf), None
        r, dr_df = self.scaled_residual(values, s)
        r, dr_df = r.T, dr_df.T  # (C, N)
        if not jacobian:
            return r.ravel(), None
        channels, n = r.shape
        p = len(x)
        jac = np.zeros((len(z), channels, n))
        if p:
            per_entry = grads[:, None, :] * dr_df[None, :, :] * s[self.model.entry_columns][:, :, None]
            jac[:p] = self.model.sum_entries(per_entry)
        ks, cs = np.unravel_index(self.scale_index, self.mask.shape)
        for j, (k, c) in enumerate(zip(ks, cs)):
            np.multiply(dr_df[c], values[:, k], out=jac[p + j, c])
        return r.ravel(), jac.reshape(len(z), channels * n).T

    def joint_bounds(self, scale_hi: float | np.ndarray = 1e6) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = self.model.bounds()
        m = len(self.scale_index)
        return np.concatenate([lo, np.zeros(m)]), np.concatenate([hi, np.broadcast_to(scale_hi, (m,))])

    def channel_costs(self, x: np.ndarray, cache: dict | None = None) -> np.ndarray:
        """Per channel, half the squared residual at x with the start scales (for screening;
        ``cache`` as in :meth:`StackModel.columns`)."""
        values, _ = self.model.columns(x, self.dirs, False, cache)
        if not np.all(np.isfinite(values)):
            return np.full(self.model.channels, np.inf)
        r, _ = self.scaled_residual(values, self.start_scales(values))
        return 0.5 * np.sum(r * r, axis=0)

    def local_fit(self, x0: np.ndarray, max_iterations: int, progress: Progress | None = None, joint: bool = False,
                  scales0: np.ndarray | None = None, finite_differences: bool = False, ptol: float = 0.0
                  ) -> tuple[np.ndarray, np.ndarray, LMResult]:
        """LM from x0; returns (x, scales, result). A linear metric uses variable projection
        unless ``joint``; otherwise parameters and scales move together, starting from
        ``scales0`` or the start scales at x0. ``ptol``: as in
        :func:`~fitting.fit.lm.levenberg_marquardt`."""
        if self.linear and not joint:
            lo, hi = self.model.bounds()
            if not self.model.free:
                values, _ = self.model.columns(x0, self.dirs, False)
                return x0, self.solve_scales(values)[0], LMResult(
                    x0, self.cost(x0), 0, 1, 0, "converged_gradient",
                    "no non-linear parameters: scales solved directly", 0.0)
            fun = self.varpro if not finite_differences else forward_differences(self.varpro, hi)
            self._solved = {}
            lm = levenberg_marquardt(fun, x0, lo, hi, max_iterations, progress=progress,
                                     speculative_jacobian=not finite_differences, ptol=ptol)
            scales = self._solved.get(lm.x.tobytes())
            if scales is None:
                scales = self.solve_scales(self.model.columns(lm.x, self.dirs, False)[0])[0]
            return lm.x, scales, lm
        if scales0 is None:
            scales0 = self.start_scales(self.model.columns(x0, self.dirs, False)[0])
        lo, hi = self.joint_bounds()
        fun = self.joint if not finite_differences else forward_differences(self.joint, hi)
        lm = levenberg_marquardt(fun, np.clip(self.join(x0, scales0), lo, hi), lo, hi, max_iterations,
                                 progress=progress, speculative_jacobian=not finite_differences, ptol=ptol)
        x, scales = self.split(lm.x)
        return x, scales, lm


def _weighted(samples: SampleSet, metric: str) -> tuple[SampleSet, np.ndarray]:
    """The samples ``metric`` gives weight and the square roots of their residual weights,
    made once per sample set and metric (kept in its memo, with the kept set's own memo: its
    directions), since every fit of a source on one subset asks for the same."""
    key = ("weighted", metric)
    if key not in samples.memo:
        if metric in metrics.LINEAR_METRICS:
            w = metrics.weighting(metric, samples)
            sqrt_w = np.sqrt(w.weights * w.scale)
        else:
            sqrt_w = np.sqrt(metrics.log_residual_weights(samples))
        kept = samples
        keep = sqrt_w > 0
        if not keep.all():
            kept = SampleSet(samples.wi[keep], samples.wo[keep], samples.values[keep], samples.weights[keep])
            sqrt_w = sqrt_w[keep]
        samples.memo[key] = (kept, sqrt_w)
    return samples.memo[key]


def forward_differences(fun, upper: np.ndarray):
    """The paper's set-up (levmar's default): Jacobians by forward differences, step
    max(1e-6 |z|, 1e-6), taken backwards at an upper bound."""

    def wrapped(z: np.ndarray, jacobian: bool):
        r, _ = fun(z, False)
        if not jacobian:
            return r, None
        jac = np.empty((len(r), len(z)))
        for i in range(len(z)):
            h = max(1e-6 * abs(z[i]), 1e-6)
            step = z.copy()
            step[i] = z[i] + h if z[i] + h <= upper[i] else z[i] - h
            jac[:, i] = (fun(step, False)[0] - r) / (step[i] - z[i])
        return r, jac

    return wrapped


def _coupled(groups: list[tuple[list[int], list[int]]], model) -> list[tuple[list[int], list[int]]]:
    """``groups`` (columns, channels) merged where one free parameter has entries in both."""
    merged: list[tuple[list[int], list[int]]] = []
    for cols, chans in groups:
        params = {i for k in cols for i in model.column_params[k]}
        touching = [g for g in merged if params & {i for k in g[0] for i in model.column_params[k]}]
        for g in touching:
            merged.remove(g)
            cols, chans = g[0] + [k for k in cols if k not in g[0]], g[1] + chans
        merged.append((cols, chans))
    return merged
