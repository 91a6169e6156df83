"""gains_from_data: η and the baseline's fixed K from a measured |u − u_m| distribution, on
synthetic data of a known distribution (closed-form quantile and mean)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smcdesign.design.rules import gains_from_data
from smcdesign.errors import DataError


def test_uniform_model_error_gives_closed_form_eta_and_K():
    """d = u − u_m iid uniform on [−a, a]: |d| ~ U(0, a), so mean|d| = a/2 and the growth
    |d[k]| − |d[k−1]| (difference of two iid U(0, a)) is triangular on [−a, a] with
    P(g ≤ x) = 1 − (a − x)²/(2a²) for x ≥ 0, hence the q-quantile x_q = a (1 − √(2(1 − q))).

    Tolerances: n = 4e5; the quantile's standard error √(q(1−q)/n)/pdf(x_q) = 1.1e-3 a for
    q = 0.95 (pdf = √(2(1−q))/a), doubled for the dependence of consecutive differences, and
    5 of those: 0.011 a. The mean's standard error a/√(12 n) = 4.6e-4 a; 5 of those 0.0023 a.
    """
    rng = np.random.default_rng(7)
    a, n = 0.04, 400_000
    u_m = rng.normal(0.0, 0.3, n)  # any model command: only the difference matters
    u = u_m + rng.uniform(-a, a, n)
    for q in (0.8, 0.95):
        g = gains_from_data(u, u_m, eta_quantile=q)
        x_q = a * (1 - math.sqrt(2 * (1 - q)))
        assert g.eta == pytest.approx(x_q, abs=0.011 * a)
        assert g.mean_abs == pytest.approx(a / 2, abs=0.0023 * a)
        assert g.K == pytest.approx(a / 2 + x_q, abs=0.011 * a + 0.0023 * a)
        # the rule's meaning: K[k] = |d[k−1]| + η covers |d[k]| at a fraction q (sampling
        # error of a fraction, 5 √(q(1−q)/n) ≤ 0.0032)
        assert g.coverage == pytest.approx(q, abs=0.0032)
        assert g.binding == "quantile" and g.n == n


def test_eta_min_binds_and_start_skips():
    rng = np.random.default_rng(1)
    d = np.full(100, 0.02)  # constant error: no growth, η from the quantile is 0
    d[:10] = 5.0  # a transient the caller skips
    g = gains_from_data(d, np.zeros(100), eta_min=0.01, start=10)
    assert g.eta == 0.01 and g.binding == "eta_min"
    assert g.K == pytest.approx(0.03, abs=1e-15)
    assert g.max_abs == pytest.approx(0.02, abs=1e-15)
    g_all = gains_from_data(d + 1e-3 * rng.standard_normal(100), np.zeros(100))
    assert g_all.max_abs > 4.0


@pytest.mark.parametrize(("kw", "match"), [
    ({"u": [[0.0] * 20]}, "u must be 1-D"),
    ({"u_m": [0.0] * 19}, "same length"),
    ({"u": [0.0] * 5 + [math.nan] + [0.0] * 14}, r"u\[5\] is not finite"),
    ({"u_m": ["a"] * 20}, "u_m must be an array"),
    ({"eta_quantile": 1.0}, "eta_quantile"),
    ({"eta_min": -1.0}, "eta_min"),
    ({"start": 15}, "at least 10 samples"),
    ({"start": -1}, "start"),
])
def test_bad_input_is_named(kw, match):
    args = {"u": [0.0] * 20, "u_m": [0.0] * 20, **kw}
    u, u_m = args.pop("u"), args.pop("u_m")
    with pytest.raises(DataError, match=match):
        gains_from_data(u, u_m, **args)
