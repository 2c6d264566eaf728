"""The error metrics against their definitions, evaluated by hand on a few samples."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fitting.fit import metrics
from fitting.sources.base import SampleSet
from tests.helpers import sph


def _samples() -> SampleSet:
    wi = sph(np.array([0.0, 30.0, 60.0, 85.0]), np.array([0.0, 10.0, 20.0, 30.0]))
    wo = sph(np.array([10.0, 40.0, 70.0, 20.0]), np.array([180.0, 190.0, 200.0, 0.0]))
    values = np.array([[1.0, 2.0], [0.5, 0.25], [3.0, 0.0], [2.0, 1.0]])
    weights = np.array([0.1, 0.2, 0.3, 0.4])
    return SampleSet(wi, wo, values, weights)


MODEL = np.array([[0.5, 2.5], [0.5, 0.0], [1.0, 1.0], [4.0, 1.0]])


def test_l2_is_the_plain_sum_of_squares():
    s = _samples()
    assert metrics.error("l2", s, MODEL) == pytest.approx(0.25 + 0.25 + 0.0 + 0.0625 + 4.0 + 1.0 + 4.0 + 0.0)


def test_cosine_l2_weights_by_cos_theta_i_squared():
    s = _samples()
    cos = np.cos(np.radians([0.0, 30.0, 60.0, 85.0]))
    diff = s.values - MODEL
    assert metrics.error("cosine_l2", s, MODEL) == pytest.approx(float(np.sum((diff * cos[:, None]) ** 2)))


def test_ngan_drops_samples_beyond_80_degrees_and_takes_the_weighted_rms():
    s = _samples()
    cos = np.cos(np.radians([0.0, 30.0, 60.0]))  # the 85-degree sample is dropped
    w = s.weights[:3]
    diff = (s.values - MODEL)[:3]
    expected = math.sqrt(np.sum(w[:, None] * (diff * cos[:, None]) ** 2) / (np.sum(w) * 2))
    assert metrics.error("ngan", s, MODEL) == pytest.approx(expected)


def test_log_metric_is_low_et_al_e2():
    s = _samples()
    cos = np.cos(np.radians([0.0, 30.0, 60.0, 85.0]))[:, None]
    d = np.log(1.0 + s.values * cos) - np.log(1.0 + MODEL * cos)
    expected = np.sum(s.weights[:, None] * d * d) / (np.sum(s.weights) * 2)
    assert metrics.error("log", s, MODEL) == pytest.approx(float(expected))


def test_negative_model_values_count_as_zero_in_the_log_metric():
    s = _samples()
    assert metrics.error("log", s, -np.ones_like(MODEL)) == pytest.approx(metrics.error("log", s, np.zeros_like(MODEL)))


@pytest.mark.parametrize("metric", metrics.LINEAR_METRICS)
def test_weighting_reproduces_the_linear_metrics(metric):
    s = _samples()
    w = metrics.weighting(metric, s)
    value = w.scale * float(np.sum(w.weights[:, None] * (s.values - MODEL) ** 2))
    assert (math.sqrt(value) if w.root else value) == pytest.approx(metrics.error(metric, s, MODEL))


def test_every_metric_is_zero_for_a_perfect_model_and_reported_together():
    s = _samples()
    errors = metrics.all_errors(s, s.values)
    assert set(errors) == set(metrics.METRICS)
    assert all(v == 0.0 for v in errors.values())


def test_all_errors_agrees_with_each_metric_alone():
    s = _samples()
    model = MODEL * 1.3 - 0.1
    assert metrics.all_errors(s, model) == pytest.approx({m: metrics.error(m, s, model) for m in metrics.METRICS})


@pytest.mark.parametrize("block", [100, metrics.REPORT_BLOCK])
@pytest.mark.parametrize("workers", [1, 2, 3])
def test_errors_in_parts_and_threads_equal_the_whole(workers, block):
    # The fit's report evaluates the model part by part in threads; the sums must not depend
    # on the split, and each part must see its own samples (a model that is a function of the
    # directions, so a misplaced part would change the errors).
    rng = np.random.default_rng(4)
    wi, wo = (sph(rng.uniform(0, 85, 1001), rng.uniform(0, 360, 1001)) for _ in range(2))
    s = SampleSet(wi, wo, rng.uniform(0, 2, (1001, 3)), rng.uniform(0.1, 1, 1001))

    def evaluate(dirs):
        return np.stack([dirs.env["wi_z"] * dirs.env["wo_z"], dirs.env["wi_x"] ** 2, dirs.env["wo_y"] + 1.0], axis=-1)

    whole = metrics.all_errors(s, evaluate(s.directions))
    assert metrics.all_errors_of(s, evaluate, workers=workers, block=block) == pytest.approx(whole, rel=1e-12)
