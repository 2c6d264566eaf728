"""Starting points for a fit given as a model string (no user guess).

Scales need no guess: a linear metric solves them exactly at every step, and the log metric
starts from the solution of its linearisation. What needs a guess is each lobe's sharpness
(Phong exponents, microfacet roughness: the parameters optimised in log space, and the
Roughness of Blender's closures, which their lobe types name as widths), where a
start on the wrong side of the peak's width can trap LM in a local minimum. Three sources of
candidates, all screened on a small evenly spread subset of the samples:

1. the model's own defaults (or the user's stack);
2. a data-driven guess: the half width at half maximum of the specular peak, measured on the
   data in theta_h near the mirror configuration (theta_d < 30 degrees) above the diffuse
   level (a low percentile of the values away from the peak, theta_h > 40 degrees); each
   lobe's sharpness is set so that the lobe's own half width matches it (the second
   specular lobe three times as wide, the third nine times, and so on);
3. a grid: every combination of 8 levels across each sharp lobe's (log) range, with repeated
   lobes of one type kept in increasing order so that they always start distinct.

Candidates are ranked by their cost with the scales solved, the best few are polished by a
short LM on the screening subset, and the best result is the start of the real fit. In a
Fixed stack every channel has its own lobes and its own cost, so each channel is screened
on its own; channels whose lobes share a tied sharpness (a native material) are screened
together.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache, lru_cache

import numpy as np

from ..coords import half_diff_to_dirs
from ..evaluate import Directions, lobe_value
from .lm import Cancelled

#: Samples of the screening subset.
SCREEN_SAMPLES = 2000
#: Grid levels across each sharp lobe's log range.
LEVELS = 8
#: At most this many grid candidates are screened (a seeded random choice beyond it).
MAX_CANDIDATES = 160
#: Iterations of each polishing LM run on the screening subset.
POLISH_ITERATIONS = 10
#: A polishing run stops once the Gauss-Newton step predicts a relative decrease below this: the
#: runs only rank the starts, and the fit goes on from the best.
POLISH_PTOL = 1e-3
#: Samples the data's peak width is measured on.
WIDTH_SAMPLES = 20000
#: Each further specular lobe of a data-driven start is this much wider than the previous.
WIDTH_STEP = 3.0


@dataclass
class Start:
    x: np.ndarray
    #: Scales from the polishing run (a start for joint fits), or None.
    scales: np.ndarray | None
    note: str
    cancelled: bool = False


def sharp_params(model) -> list[list[int]]:
    """Per column, the indices of its free sharpness parameters (log-scaled ones, and the
    widths its lobe type names)."""
    return [[i for i in model.column_params[k] if model.free[i].sharp] for k in range(model.n_columns)]


def _distinct(columns, sharp: list[list[int]]) -> list[int]:
    """The columns with sharpness parameters, one per set of them (lobes whose sharpness is
    tied, such as the channels of a native material, are screened as one)."""
    seen: set[tuple[int, ...]] = set()
    out = []
    for k in columns:
        if sharp[k] and tuple(sharp[k]) not in seen:
            seen.add(tuple(sharp[k]))
            out.append(k)
    return out


def choose_start(problem, x0: np.ndarray, count: int, check: Callable[[], None] | None = None,
                 seed: int = 0) -> Start:
    """The best of the candidates above after screening, and ``count`` polishing runs.
    ``check()`` may raise :class:`~fitting.fit.lm.Cancelled`; the best point so far is returned."""
    model = problem.model
    sharp = sharp_params(model)
    if not any(sharp):
        return Start(x0, None, "no sharpness parameters: starting from the given values")
    sub = problem.subproblem(SCREEN_SAMPLES)
    lo, hi = model.bounds()
    rng = np.random.default_rng(seed)
    candidates = [x0]
    guess = _data_driven(problem, x0, sharp)
    if guess is not None:
        candidates.append(guess)
    per_group = [_grid(model, cols, sharp, rng) for cols, _ in problem.coupled_groups]
    for j in range(max(map(len, per_group))):
        x = x0.copy()
        for combos in per_group:
            for i, value in combos[j % len(combos)].items():
                x[i] = lo[i] + value * (hi[i] - lo[i])
        candidates.append(x)
    best_x, best_cost, note = x0, math.inf, ""
    try:
        costs, cache = [], {}
        for x in candidates:
            costs.append(sub.channel_costs(x, cache))
            if check is not None and len(costs) % 16 == 0:
                check()
        costs = np.array(costs)
        starts = _assemble(problem, candidates, costs, max(count, 1))
        best_x = starts[0]
        note = f"{len(candidates)} candidates screened on {len(sub)} samples"
        if count <= 1:
            return Start(best_x, None, note)
        best_scales = None
        for x in starts:
            xs, scales, lm = sub.local_fit(x, POLISH_ITERATIONS, progress=(lambda i, c: check()) if check else None,
                                           ptol=POLISH_PTOL)
            if lm.status == "cancelled":
                raise Cancelled
            if lm.cost < best_cost:
                best_x, best_scales, best_cost = xs, scales, lm.cost
        return Start(best_x, best_scales, note + f", best {len(starts)} polished")
    except Cancelled:
        return Start(best_x, None, note or "cancelled while choosing a start", cancelled=True)


def _grid(model, cols: list[int], sharp: list[list[int]], rng) -> list[dict[int, float]]:
    """Level combinations for the sharp columns among ``cols``: {param index: fraction of
    its range}; repeated lobes of one type in strictly increasing level order."""
    columns = _distinct(cols, sharp)
    kinds = [(model.lobes[k].type, tuple(sorted(model.lobes[k].options.items()))) for k in columns]
    combos = []
    for levels in itertools.product(range(LEVELS), repeat=len(columns)):
        if any(kinds[a] == kinds[b] and levels[a] >= levels[b]
               for a, b in itertools.combinations(range(len(columns)), 2)):
            continue
        combos.append({i: (level + 0.5) / LEVELS for k, level in zip(columns, levels) for i in sharp[k]})
    if len(combos) > MAX_CANDIDATES:
        combos = [combos[j] for j in sorted(rng.choice(len(combos), MAX_CANDIDATES, replace=False))]
    return combos or [{}]


def _assemble(problem, candidates: list[np.ndarray], costs: np.ndarray, count: int) -> list[np.ndarray]:
    """The ``count`` best starts: per channel group its r-th best distinct candidate."""
    starts = [candidates[0].copy() for _ in range(count)]
    filled = 0
    for cols, chans in problem.coupled_groups:
        params = list(dict.fromkeys(i for k in cols for i in problem.model.column_params[k]))
        order = np.argsort(costs[:, chans].sum(axis=1), kind="stable")
        chosen: list[np.ndarray] = []
        for j in order:
            x = candidates[j][params]
            if np.isfinite(costs[j, chans].sum()) and not any(np.allclose(x, y) for y in chosen):
                chosen.append(x)
            if len(chosen) == count:
                break
        for r, x in enumerate(chosen):
            starts[r][params] = x
        filled = max(filled, len(chosen))
    return starts[:max(filled, 1)]


# -- the data-driven guess --------------------------------------------------------------------

#: theta_d of the mirror-like configurations the peak width is measured on.
NEAR_MIRROR_THETA_D = math.radians(30.0)
#: theta_h beyond which the data count as away from the peak (the diffuse level).
AWAY_THETA_H = math.radians(40.0)


def half_width(theta_h: np.ndarray, values: np.ndarray, bins: int = 30) -> float | None:
    """Half width at half maximum (radians of theta_h) of the data's peak at theta_h = 0 above
    their level away from it (medians in theta_h bins, fine near the peak as in MERL's
    table), or None where there is no clear peak."""
    edges = np.linspace(0.0, 1.0, bins + 1) ** 2 * (math.pi / 2)
    index = np.clip(np.searchsorted(edges, theta_h, side="right") - 1, 0, bins - 1)
    order = np.argsort(index, kind="stable")
    groups = np.split(values[order], np.cumsum(np.bincount(index, minlength=bins))[:-1])
    full = [b for b in range(bins) if len(groups[b]) >= 3]
    away = theta_h > AWAY_THETA_H
    if len(full) < 3 or not away.any():
        return None
    centres = 0.5 * (edges[full] + edges[np.array(full) + 1])
    medians = np.array([np.median(groups[b]) for b in full])
    return _curve_half_width(centres, medians, float(np.percentile(values[away], 25)))


def _curve_half_width(theta: np.ndarray, curve: np.ndarray, level: float) -> float | None:
    """Where ``curve`` (sampled at increasing ``theta``, peaking in its first points) first
    falls to half way between its peak and ``level``, linearly interpolated."""
    excess = curve - level
    top = int(np.argmax(excess[:3]))
    peak = float(excess[top])
    if not peak > 0 or not peak > 0.2 * max(level, 0.0):
        return None
    below = np.flatnonzero(excess[top:] < 0.5 * peak)
    if not len(below):
        return None
    j = top + int(below[0])
    t0, t1, e0, e1 = theta[j - 1], theta[j], excess[j - 1], excess[j]
    return float(t0 + (e0 - 0.5 * peak) / (e0 - e1) * (t1 - t0))


def _data_driven(problem, x0: np.ndarray, sharp: list[list[int]]) -> np.ndarray | None:
    """x0 with each sharp lobe set to the data's peak width (later ones wider), measured on up
    to WIDTH_SAMPLES of the fit's samples (a sharp peak needs many)."""
    problem = problem.subproblem(WIDTH_SAMPLES)
    s = problem.samples
    h = s.wi + s.wo
    h /= np.linalg.norm(h, axis=1, keepdims=True)
    theta_h = np.arccos(np.clip(h[:, 2], -1.0, 1.0))
    cos_d = np.sum(s.wi * h, axis=1)
    near = cos_d > math.cos(NEAR_MIRROR_THETA_D)
    if near.sum() < 50:
        near = np.ones(len(s), bool)
    model = problem.model
    x = x0.copy()
    changed = False
    tables: dict = {}
    for cols, chans in problem.coupled_groups:
        width = half_width(theta_h[near], s.values[near][:, chans].mean(axis=1))
        if width is None:
            continue
        for rank, k in enumerate(_distinct(cols, sharp)):
            target = min(width * WIDTH_STEP**rank, math.radians(60.0))
            value = _matching_level(model, x0, k, sharp[k], target, tables)
            if value is not None:
                x[sharp[k]] = value
                changed = True
    return x if changed else None


@cache
def _lobe_width_dirs() -> tuple[np.ndarray, Directions]:
    """theta_h from 0 to 80 degrees (dense near 0) at theta_d = 15, phi_d = 90 degrees."""
    theta_h = np.linspace(0.0, 1.0, 400) ** 2 * math.radians(80.0)
    wi, wo = half_diff_to_dirs(theta_h, 0.0, math.radians(15.0), math.pi / 2)
    return theta_h, Directions(wi, wo, np.float64)


def _matching_level(model, x0: np.ndarray, k: int, params: list[int], target: float,
                    tables: dict) -> float | None:
    """The common value of ``params`` (log space) whose lobe k has half width ``target``.
    ``tables`` keeps the widths of each lobe and start (the channels of a Fixed stack share them)."""
    lobe = model.lobes[k]
    others = tuple(v for i, v in enumerate(x0) if k in model.free[i].columns and i not in params)
    key = (lobe.type, lobe.options_key, others, tuple(model.free[i].name for i in params))
    if key not in tables:
        tables[key] = _width_table(model, x0, k, params)
    best, best_miss = None, math.inf
    for value, width in tables[key]:
        if abs(math.log(width / target)) < best_miss:
            best, best_miss = value, abs(math.log(width / target))
    return best


def _width_table(model, x0: np.ndarray, k: int, params: list[int]) -> list[tuple[float, float]]:
    """(value in log space, half width) of lobe k with its ``params`` set to that value."""
    lo, hi = model.bounds()
    lobe = model.lobes[k]
    table = []
    for fraction in np.linspace(0.02, 0.98, 33):
        x = x0.copy()
        x[params] = lo[params] + fraction * (hi[params] - lo[params])
        width = _lobe_half_width(lobe.type, lobe.options_key, tuple(model.params(x)[k].items()))
        if width is not None:
            table.append((float(x[params[0]]), width))
    return table


@lru_cache(maxsize=4096)
def _lobe_half_width(type_id: str, options: tuple[tuple[str, str], ...], params: tuple[tuple[str, float], ...]
                     ) -> float | None:
    """The half width of one lobe's peak (:func:`_curve_half_width` on :func:`_lobe_width_dirs`),
    or None; kept for the process, since every fit of a model string measures the same lobes."""
    theta_h, dirs = _lobe_width_dirs()
    curve = lobe_value(type_id, dict(params), dirs, dict(options))
    if not np.all(np.isfinite(curve)):
        return None
    return _curve_half_width(theta_h, curve, float(np.percentile(curve[theta_h > AWAY_THETA_H], 25)))
