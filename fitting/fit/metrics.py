"""Fitting error metrics. Every fit reports all of them on every valid sample of its source.

- ``l2``: the paper's least-squares error, sum over samples and channels of (y - f)^2
  (section 6, eq. 1).
- ``cosine_l2``: sum of ((y - f) cos(theta_i))^2, the error in reflected radiance under
  unit irradiance, which tempers the grazing-angle values that dominate plain L2.
- ``ngan``: sqrt of the solid-angle-weighted mean of ((y - f) cos(theta_i))^2 over samples
  with theta_i and theta_o below 80 degrees (Ngan, Durand, Matusik, "Experimental analysis of
  BRDF models", EGSR 2005, section 4.1).
- ``log``: Low et al.'s E2, the solid-angle-weighted mean of
  (ln(1 + y cos(theta_i)) - ln(1 + f cos(theta_i)))^2 (Low, Kronander, Ynnerman, Unger,
  "BRDF models for accurate and efficient rendering of glossy surfaces", ToG 2012, eq. 15),
  which compresses the dynamic range the way a tone-mapped image does.

The first three are linear in f, so the fitter can solve a Linear stack's scales exactly
inside each step (variable projection); ``log`` is not.
"""

from __future__ import annotations

import itertools
import math
import os
import threading
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from .. import numpy_eval
from ..evaluate import Directions, keep_invariants
from ..sources.base import SampleSet
from ..stack import Lobe
from . import blas

METRICS = ("l2", "cosine_l2", "ngan", "log")
LINEAR_METRICS = ("l2", "cosine_l2", "ngan")
NGAN_MAX_THETA = math.radians(80.0)


@dataclass(frozen=True)
class Weighting:
    """A linear metric as per-sample weights: error = scale * sum_i w_i sum_c (y_ic - f_ic)^2,
    reported after ``finish`` (a square root for ngan)."""

    weights: np.ndarray
    scale: float
    root: bool


def weighting(metric: str, samples: SampleSet) -> Weighting:
    cos_i = samples.wi[:, 2]
    if metric == "l2":
        return Weighting(np.ones(len(samples)), 1.0, False)
    if metric == "cosine_l2":
        return Weighting(cos_i * cos_i, 1.0, False)
    if metric == "ngan":
        return _ngan(cos_i, samples.wo[:, 2], samples.weights, samples.channels)
    raise ValueError(f"{metric!r} is not a linear metric; linear metrics: {LINEAR_METRICS}")


def _ngan(cos_i: np.ndarray, cos_o: np.ndarray, weights: np.ndarray, channels: int) -> Weighting:
    keep = (cos_i > math.cos(NGAN_MAX_THETA)) & (cos_o > math.cos(NGAN_MAX_THETA))
    w = np.where(keep, weights * cos_i * cos_i, 0.0)
    total = np.sum(np.where(keep, weights, 0.0)) * channels
    return Weighting(w, 1.0 / total if total > 0 else 0.0, True)


def log_residual_weights(samples: SampleSet) -> np.ndarray:
    """Weights of the log metric's squared residuals (normalised solid angle)."""
    return _log_weights(samples.weights, samples.channels)


def _log_weights(weights: np.ndarray, channels: int) -> np.ndarray:
    total = weights.sum() * channels
    return weights / total if total > 0 else np.zeros(len(weights))


@dataclass(frozen=True)
class _DataTerms:
    """What every metric needs of the data alone, computed once per sample set (a fit's error
    report on all samples of a MERL table spent half its time here; see bench/fit_pareto.py)."""

    cos_i: np.ndarray
    cos2: np.ndarray
    ngan: Weighting
    log_weights: np.ndarray
    #: ln(1 + max(y, 0) cos(theta_i)), (N, C).
    log_data: np.ndarray


def _terms(cos_i: np.ndarray, cos_o: np.ndarray, weights: np.ndarray, values: np.ndarray) -> _DataTerms:
    cos_i = np.ascontiguousarray(cos_i)
    channels = values.shape[1]
    # In place: memory touched for the first time is dear (a MERL table's (N, 3) temporaries
    # are 27 MB each).
    log_data = np.maximum(values, 0.0)
    log_data *= cos_i[:, None]
    np.log1p(log_data, out=log_data)
    return _DataTerms(cos_i, cos_i * cos_i, _ngan(cos_i, cos_o, weights, channels), _log_weights(weights, channels),
                      log_data)


def _data_terms(samples: SampleSet) -> _DataTerms:
    terms = samples.memo.get("metric_terms")
    if terms is None:
        terms = samples.memo["metric_terms"] = _terms(samples.wi[:, 2], samples.wo[:, 2], samples.weights,
                                                      samples.values)
    return terms


@dataclass(frozen=True)
class _MirrorLayout:
    """A sample set in the order a report of a mirror-symmetric model reads it (``SampleSet.mirror``:
    the model has one value at both samples of a pair): first one sample of each pair, then the
    samples without a partner, which ``directions`` hold, then the pairs' other samples, whose
    model values are those of the first ``pairs`` of ``directions``. ``values`` and ``terms``
    hold the data of every sample in that order (a report of a MERL table then evaluates its
    model at 51 % of the samples; bench/README.md)."""

    directions: Directions
    pairs: int
    values: np.ndarray
    terms: _DataTerms


def _mirror_layout(samples: SampleSet) -> _MirrorLayout:
    layout = samples.memo.get("mirror_layout")
    if layout is None:
        mirror = np.asarray(samples.mirror())
        own = np.arange(len(samples))
        first = np.flatnonzero(mirror > own)
        second = mirror[first]
        alone = np.flatnonzero((mirror < 0) | (mirror == own))
        if 2 * len(first) + len(alone) != len(samples) or np.any(mirror[second] != first):
            raise ValueError("SampleSet.mirror must pair samples with each other (mirror[mirror[i]] == i)")
        evaluated = np.concatenate([first, alone])
        order = np.concatenate([evaluated, second])
        # np.take: half the time of fancy indexing here. The set's own Directions are not made:
        # their 53 MB for a MERL table would be touched only to be copied from.
        values = np.take(samples.values, order, axis=0)
        layout = samples.memo["mirror_layout"] = _MirrorLayout(
            Directions.gathered(samples.wi, samples.wo, evaluated), len(first), values,
            _terms(np.take(samples.wi[:, 2], order), np.take(samples.wo[:, 2], order),
                   np.take(samples.weights, order), values))
    return layout


def reads_pairs(samples: SampleSet, symmetric: bool) -> bool:
    """Whether :func:`all_errors_of` with ``symmetric`` evaluates its model at one sample of each
    mirror pair of ``samples`` (in directions of its own, :func:`_mirror_layout`) rather than at
    ``samples.directions``."""
    return symmetric and samples.mirror is not None


def _log_squares(terms: _DataTerms, model: np.ndarray, part: slice) -> np.ndarray:
    """(N, C) the log metric's squared residuals over the samples in ``part``, unweighted."""
    d = np.maximum(model, 0.0)
    d *= terms.cos_i[part, None]
    np.log1p(d, out=d)
    d -= terms.log_data[part]
    d *= d
    return d


def _log_sum(terms: _DataTerms, model: np.ndarray, part: slice) -> float:
    return float(np.sum(terms.log_weights[part] @ _log_squares(terms, model, part)))


def error(metric: str, samples: SampleSet, model: np.ndarray) -> float:
    """The metric's value for model values ``model`` (N, C) against the samples."""
    if metric == "log":
        return _log_sum(_data_terms(samples), model, slice(None))
    w = weighting(metric, samples)
    value = w.scale * float(np.sum(w.weights[:, None] * (samples.values - model) ** 2))
    return math.sqrt(value) if w.root else value


def _sums(terms: _DataTerms, values: np.ndarray, model: np.ndarray, part: slice) -> np.ndarray:
    """Over the samples in ``part``: the sums behind l2, cosine_l2, ngan (before its scale and
    root) and log."""
    # Squares in place and BLAS products over the channels: einsum's three-wide inner loops
    # cost more (bench/README.md).
    d = values[part] - model
    d *= d
    per_sample = d @ np.ones(d.shape[1])
    return np.array([per_sample.sum(), per_sample @ terms.cos2[part], per_sample @ terms.ngan.weights[part],
                     terms.log_weights[part] @ (_log_squares(terms, model, part) @ np.ones(d.shape[1]))])


def _finish(terms: _DataTerms, sums: np.ndarray) -> dict[str, float]:
    return {"l2": float(sums[0]), "cosine_l2": float(sums[1]),
            "ngan": math.sqrt(terms.ngan.scale * float(sums[2])), "log": float(sums[3])}


def all_errors(samples: SampleSet, model: np.ndarray) -> dict[str, float]:
    """Every metric at once (what :func:`error` gives each), sharing the per-sample work."""
    terms = _data_terms(samples)
    return _finish(terms, _sums(terms, samples.values, model, slice(None)))


def data_errors(samples: SampleSet) -> dict[str, float]:
    """Every metric of the zero BRDF f = 0: the data's own size under each metric, which a fit's
    errors are read against (an ngan error of 3 % of the data's own misses 3 % of it)."""
    if "data_errors" not in samples.memo:
        # Sums in any order: the report's reordered terms serve where it made them.
        layout = samples.memo.get("mirror_layout")
        terms, values = (_data_terms(samples), samples.values) if layout is None else (layout.terms, layout.values)
        per_sample = np.einsum("ij,ij->i", values, values)
        log = float(np.einsum("i,ij,ij->", terms.log_weights, terms.log_data, terms.log_data))
        samples.memo["data_errors"] = _finish(terms, np.array(
            [per_sample.sum(), per_sample @ terms.cos2, per_sample @ terms.ngan.weights, log]))
    return dict(samples.memo["data_errors"])


def relative(errors: dict[str, float], own: dict[str, float]) -> dict[str, float]:
    """``errors`` over the data's own (:func:`data_errors`); NaN where the data's own is 0."""
    return {name: value / own[name] if own[name] > 0 else math.nan for name, value in errors.items()}


def prepare(samples: SampleSet, symmetric: bool = False, lobes: Iterable[Lobe] = ()) -> threading.Thread:
    """Starts making what :func:`all_errors_of` (for ``symmetric`` as it will be given) and
    :func:`data_errors` read of ``samples`` in a thread of its own and returns it: a fit joins
    it before its report. The fit on a subset runs in one thread (fitting.fit.blas), so on a
    table's first fit this work takes the other core (the whole command on a MERL table about
    40 ms, 5 %, faster; bench/README.md). For ``lobes``, the lobes of the model to be reported,
    it also stores what their values take from the directions alone
    (:func:`fitting.evaluate.keep_invariants`), so the report computes only the rest. Nothing is
    lost if it fails: the report makes the same terms again and fails there, in the caller's
    thread."""
    lobes = list(lobes)

    def work() -> None:
        try:
            if reads_pairs(samples, symmetric):
                directions = _mirror_layout(samples).directions
            else:
                _data_terms(samples)
                directions = samples.directions
            data_errors(samples)
            for lobe in lobes:
                keep_invariants(directions, lobe.type, lobe.options, (False,))
        except Exception:  # noqa: BLE001 (the report meets it again, in the fit's own thread)
            pass

    thread = threading.Thread(target=work, name="fit report terms", daemon=True)
    thread.start()
    return thread


#: Threads of :func:`all_errors_of`, and the fewest samples worth splitting between them.
REPORT_WORKERS = max(1, min(4, os.cpu_count() or 1))
PARALLEL_MIN_SAMPLES = 200_000
#: Samples per part of :func:`all_errors_of`: each part's temporaries stay in a core's cache,
#: where whole-table arrays stream through memory (the report on a MERL table 5-40 % faster in
#: two threads; bench/README.md).
REPORT_BLOCK = 131_072
#: Elements per block of the numpy programs the report's threads run (``numpy_eval.blocks``).
REPORT_PROGRAM_BLOCK = 65_536


def all_errors_of(samples: SampleSet, evaluate: Callable[[Directions], np.ndarray],
                  workers: int | None = None, block: int = REPORT_BLOCK, symmetric: bool = False
                  ) -> dict[str, float]:
    """:func:`all_errors` of the model values ``evaluate(directions)`` gives, evaluated and
    compared in parts of ``block`` samples, in threads (numpy releases the GIL inside its loops):
    on a whole MERL table the report costs as much as a fit on a subset (timed in
    bench/README.md). ``symmetric``: the model is reciprocal and mirror symmetric
    (``Stack.mirror_symmetric``), so on a set that knows its mirror pairs (``SampleSet.mirror``)
    it is evaluated at one sample of each pair; the sums are the same but for their order."""
    if reads_pairs(samples, symmetric):
        layout = _mirror_layout(samples)
        directions, pairs, values, terms = layout.directions, layout.pairs, layout.values, layout.terms
    else:
        directions, pairs, values, terms = samples.directions, 0, samples.values, _data_terms(samples)
    evaluated = directions.shape[0]
    if workers is None:
        workers = REPORT_WORKERS if len(samples) >= PARALLEL_MIN_SAMPLES else 1
    # As many parts for each thread: 5 parts on 2 threads left one thread a part alone at the
    # end (the report on a MERL table 36-42 ms against 34-37 ms in 4 or 6; bench/README.md).
    count = workers * -(-max(1, -(-evaluated // block)) // workers)
    bounds = np.linspace(0, evaluated, count + 1).round().astype(int)
    parts = [slice(int(a), int(b)) for a, b in itertools.pairwise(bounds)]

    def work(part: slice) -> np.ndarray:
        with numpy_eval.blocks(REPORT_PROGRAM_BLOCK):
            model = evaluate(directions.part(part))
        sums = _sums(terms, values, model, part)
        end = min(part.stop, pairs)
        if end > part.start:  # the other samples of these pairs, stored after the evaluated ones
            sums += _sums(terms, values, model[:end - part.start], slice(evaluated + part.start, evaluated + end))
        return sums

    if workers == 1 or len(parts) == 1:
        return _finish(terms, sum(map(work, parts)))
    # BLAS's own threads (its dot products here) would compete with these (fitting.fit.blas).
    with blas.one_thread(), ThreadPoolExecutor(min(workers, len(parts))) as pool:
        return _finish(terms, sum(pool.map(work, parts)))
