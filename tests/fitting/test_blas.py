"""BLAS in one thread while a fit works on few samples (fitting.fit.blas), and its threads
left as they were for fits on many and outside a fit. The ambient count is set to 2 first, so
that "one thread" is told apart from the default on a machine with one core too."""

from __future__ import annotations

import numpy as np
import pytest
from threadpoolctl import ThreadpoolController

from fitting import stackfile
from fitting.fit import blas, fit, metrics
from fitting.fit import problem as problem_module
from fitting.fit import run as run_module
from fitting.sources import StackSource
from fitting.sources.base import SampleSet


def _blas_threads() -> set[int]:
    counts = {lib["num_threads"] for lib in ThreadpoolController().info() if lib["user_api"] == "blas"}
    assert counts, "numpy loaded no BLAS that threadpoolctl knows"
    return counts


@pytest.fixture
def two_threads():
    with ThreadpoolController().limit(limits=2, user_api="blas"):
        assert _blas_threads() == {2}
        yield


def test_one_thread_inside_and_the_count_restored_after(two_threads):
    with blas.one_thread():
        assert _blas_threads() == {1}
    assert _blas_threads() == {2}
    with blas.for_samples(blas.ONE_THREAD_MAX_SAMPLES):
        assert _blas_threads() == {1}
    with blas.for_samples(blas.ONE_THREAD_MAX_SAMPLES + 1):
        assert _blas_threads() == {2}


@pytest.mark.parametrize("samples, local_fits", [("auto", {1}), (None, {1, 2})])
def test_a_fit_runs_blas_in_one_thread_exactly_where_it_works_on_few_samples(two_threads, monkeypatch, samples,
                                                                              local_fits):
    # 137,100 samples: the default fits 20,000 and polishes on 100,000 (one thread for both);
    # --samples all fits all of them (BLAS's threads; the start's polishing runs, LM too, one).
    # The start works on 2,000 either way; a report on fewer than PARALLEL_MIN_SAMPLES runs in the caller's thread (BLAS's threads).
    seen: dict[str, set[int]] = {}

    def recording(name, function):
        def wrapper(*args, **kwargs):
            seen.setdefault(name, set()).update(_blas_threads())
            return function(*args, **kwargs)
        return wrapper

    monkeypatch.setattr(run_module, "choose_start", recording("start", run_module.choose_start))
    monkeypatch.setattr(problem_module.Problem, "local_fit",
                        recording("local_fit", problem_module.Problem.local_fit))
    monkeypatch.setattr(metrics, "_sums", recording("report", metrics._sums))
    source = StackSource(stackfile.load(stackfile.preset_path("lambert_lafortune")))
    assert blas.ONE_THREAD_MAX_SAMPLES < len(source.samples()) < metrics.PARALLEL_MIN_SAMPLES
    result = fit(source, "lambert+lafortune", samples=samples, max_iterations=3)
    assert (result.polish is not None) == (samples == "auto")
    assert seen == {"start": {1}, "local_fit": local_fits, "report": {2}}
    assert _blas_threads() == {2}


def test_the_report_s_threads_run_blas_in_one_and_the_count_comes_back(two_threads, monkeypatch):
    seen = set()
    real_sums = metrics._sums

    def recording(*args):
        seen.update(_blas_threads())
        return real_sums(*args)

    monkeypatch.setattr(metrics, "_sums", recording)
    rng = np.random.default_rng(1)
    n = metrics.PARALLEL_MIN_SAMPLES
    wi = np.tile([0.0, 0.0, 1.0], (n, 1))
    samples = SampleSet(wi, wi, rng.uniform(0, 1, (n, 3)), np.ones(n))
    errors = metrics.all_errors_of(samples, lambda dirs: np.full(dirs.shape + (3,), 0.5))
    assert seen == {1}
    assert errors["l2"] == pytest.approx(float(np.sum((samples.values - 0.5) ** 2)), rel=1e-12)
    assert _blas_threads() == {2}
