"""Results like lmfit's: correlation, fit %, residual whiteness, compare() on new data.

Each metric is checked against a closed form computed in the test, and on a static fit of
data generated here from known parameters.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from smcdesign.identification import StaticFrictionFit, StaticFrictionParams
from smcdesign.identification.base import Estimator, FitResult
from smcdesign.identification.dynamic import DynamicFrictionFit
from smcdesign.identification.uncertainty import (
    correlation_from_covariance,
    default_lags,
    fit_quality,
    ljung_box,
)


@dataclasses.dataclass(frozen=True)
class _Result(FitResult):
    """A minimal result: a model output ``predicted`` and its residuals."""

    params: dict
    stderr: dict
    residuals: np.ndarray
    predicted: np.ndarray


def test_fit_percent_of_a_known_residual():
    n = 400
    y = np.cos(2 * np.pi * np.arange(n) / 40)  # whole periods: mean 0, ‖y‖² = n/2
    q = fit_quality(y, 0.1 * y)
    # ‖r‖ = 0.1 ‖y − ȳ‖ exactly, so fit = 100 (1 − 0.1); round-off of sums of 400 terms
    assert q.fit_percent == pytest.approx(90.0, abs=1e-9)
    assert q.rmse == pytest.approx(0.1 * math.sqrt(0.5), rel=1e-12)
    assert fit_quality(y, np.zeros(n)).fit_percent == 100.0
    assert math.isnan(fit_quality(np.ones(5), np.zeros(5)).fit_percent)  # constant y


def test_correlation_of_a_known_covariance():
    R = np.array([[1.0, 0.6, -0.3], [0.6, 1.0, 0.2], [-0.3, 0.2, 1.0]])
    D = np.diag([2.0, 1e-3, 50.0])
    np.testing.assert_allclose(correlation_from_covariance(D @ R @ D), R, atol=1e-15)
    cov = D @ R @ D
    cov[1, 1] = math.inf  # a direction the data do not determine
    C = correlation_from_covariance(cov)
    assert np.isnan(C[1]).all() and np.isnan(C[:, 1]).all()
    assert C[0, 2] == pytest.approx(-0.3, abs=1e-15)
    res = _Result(params={}, stderr={"a": 2.0, "b": 1e-3, "c": 50.0}, residuals=np.zeros(3),
                  predicted=np.zeros(3), covariance=D @ R @ D)
    np.testing.assert_allclose(res.correlation, R, atol=1e-15)
    d = res._status_dict()
    assert d["correlation"][0][1] == pytest.approx(0.6, abs=1e-15)
    assert _Result(params={}, stderr={}, residuals=np.zeros(3),
                   predicted=np.zeros(3)).correlation is None


def test_ljung_box_statistic_closed_form():
    n, h = 100, 10
    r = np.array([(-1.0) ** i for i in range(n)])  # mean 0, ρ_k = (−1)^k (n − k)/n
    q_expected = (n + 2) / n * sum(n - k for k in range(1, h + 1))
    q, p = ljung_box(r, h)
    assert q == pytest.approx(q_expected, rel=1e-12)
    assert p < 1e-100
    assert default_lags(1000) == 10 and default_lags(30) == 6 and default_lags(4) == 0
    assert all(math.isnan(x) for x in ljung_box(np.ones(50), 5))


def test_whiteness_high_on_white_noise_low_on_ar1():
    rng = np.random.default_rng(7)
    white = rng.normal(size=2000)
    ar = np.empty(2000)
    ar[0] = white[0]
    for i in range(1, ar.size):
        ar[i] = 0.5 * ar[i - 1] + white[i]
    # under whiteness p is uniform on (0, 1): for this seed it must not be in the 1 % tail
    assert fit_quality(white + 3.0, white).whiteness_p > 0.01
    # AR(1) with φ = 0.5: ρ₁ ≈ 0.5, Q ≈ n Σ φ^{2k} ≈ 2000/3 ≫ χ²₁₀ quantiles
    q = fit_quality(ar + 3.0, ar)
    assert q.lags == 10 and q.whiteness_p < 1e-10


TRUTH = StaticFrictionParams(fc=1.0, fs=1.5, vs=0.01, sigma2=0.4)
SPEEDS = np.concatenate([-np.geomspace(1e-3, 1, 30), np.geomspace(1e-3, 1, 30)])
SIGMA = 0.01  # N·m of measurement noise


def _map(seed):
    rng = np.random.default_rng(seed)
    v = np.repeat(SPEEDS, 4)
    return {"velocity": v, "force": TRUTH.steady_state(v) + SIGMA * rng.normal(size=v.size)}


def test_static_fit_json_carries_correlation_and_quality_and_compare_validates():
    fit = StaticFrictionFit().fit(_map(1))
    r = fit.result_
    d = json.loads(json.dumps(r.to_dict()))
    assert len(d["correlation"]) == len(r.param_names)
    assert all(d["correlation"][i][i] == 1.0 for i in range(len(r.param_names)))
    q = d["quality"]
    y = fit.result_.force
    expected = 100 * (1 - np.linalg.norm(r.residuals) / np.linalg.norm(y - y.mean()))
    assert q["fit_percent"] == pytest.approx(expected, rel=1e-12)
    assert q["whiteness"]["test"] == "Ljung-Box" and q["whiteness"]["lags"] == 10
    # on a second record from the same map: residuals are the noise (the fit error is
    # second order), so the RMSE is SIGMA to within its sampling error (1/sqrt(2n) ≈ 4 %,
    # plus the fit's own error) and the fit % follows from it
    val = _map(2)
    c = fit.compare(val)
    assert c.n == val["velocity"].size
    assert c.rmse == pytest.approx(SIGMA, rel=0.15)
    spread = np.std(val["force"])
    assert c.fit_percent == pytest.approx(100 * (1 - c.rmse / spread), rel=1e-12)
    assert c.whiteness_p > 0.01  # white noise in sample order (uniform p; seeded)


def test_compare_before_fit_and_without_a_predictor():
    from smcdesign.identification.base import NotFittedError

    with pytest.raises(NotFittedError):
        StaticFrictionFit().compare(_map(1))
    with pytest.raises(NotFittedError):
        DynamicFrictionFit(TRUTH, 1.0).compare(
            {"time": np.arange(5.0), "input": np.zeros(5), "position": np.zeros(5)})

    class _NoPredictor(Estimator):  # an estimator that does not override the predictor
        _signals = ("y",)

    est = _NoPredictor()
    est.__dict__.update({a: None for a in est._fitted_attributes()})  # as if fitted
    with pytest.raises(NotImplementedError, match="_NoPredictor cannot predict"):
        est.compare({"y": np.zeros(5)})
