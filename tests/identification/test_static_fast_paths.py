"""The shortcuts of the robust static fit give the answer of the long way.

* the reduced cvxpy solve of a large L1 / Huber problem (points far from the kink folded
  into their piece) has the optimum of the full cvxpy problem, also when its zones are
  wrong (it then falls back to the full problem);
* the Stribeck sign is searched by the robust stages themselves (a sign decided from the
  least-squares profile, a tempting shortcut, is wrong when outliers fake a stiction
  peak): the result is that of the search over the one sign allowed.

Data are generated here from known maps.
"""

from __future__ import annotations

import numpy as np
import pytest

from smcdesign.identification import StaticFrictionFit
from smcdesign.identification._static_side import _REDUCE_MIN_N, _SideProblem


def _side(n: int, seed: int, loss: str) -> _SideProblem:
    rng = np.random.default_rng(seed)
    a = np.geomspace(2e-3, 3.0, n)
    y = 0.03 + 0.01 * np.exp(-((a / 0.02) ** 2)) + 0.004 * a + rng.normal(0, 2e-4, n)
    bad = rng.choice(n, n // 50, replace=False)
    y[bad] += rng.uniform(0.01, 0.03, bad.size)  # 2 % gross one-sided outliers
    return _SideProblem(a, y, loss=loss, huber_m=1.345, solver="CLARABEL",
                        scale=float(np.max(y)), robust_scale=0.01, stribeck="either")


@pytest.mark.parametrize("loss", ["huber", "l1"])
def test_reduced_final_solve_has_the_full_problems_optimum(loss, monkeypatch):
    n = 4 * _REDUCE_MIN_N
    sp = _side(n, 3, loss)
    for vs in (0.01, 0.02, 0.05):
        obj_red, th_red = sp.solve(vs, 2.0)
        # the full problem: the reduction switched off
        monkeypatch.setattr(_SideProblem, "_solve_reduced", lambda *a, **k: None)
        obj_full, th_full = sp.solve(vs, 2.0)
        monkeypatch.undo()
        # both are cvxpy optima of the same convex problem: objectives to the solver's
        # relative accuracy (≈ 1e-8), with a margin
        assert obj_red == pytest.approx(obj_full, rel=1e-6), (loss, vs)
        if loss == "huber":  # the Huber minimiser is unique (the L1 one need not be)
            np.testing.assert_allclose(th_red, th_full, rtol=1e-4, atol=1e-7 * sp.scale)


def test_reduced_solve_with_wrong_zones_falls_back_to_the_full_problem(monkeypatch):
    sp = _side(4 * _REDUCE_MIN_N, 4, "huber")
    obj_ok, th_ok = sp.solve(0.02, 2.0)
    calls = []
    real = _SideProblem._cvxpy

    def spy(self, Xs, ys, vs, zones):
        calls.append(zones is None)
        return real(self, Xs, ys, vs, zones)

    # zones taken from a wrong start (θ = 0: every residual beyond the threshold)
    monkeypatch.setattr(_SideProblem, "_profile_branch",
                        lambda self, vs, delta, branch: (0.0, np.zeros(3)))
    monkeypatch.setattr(_SideProblem, "_cvxpy", spy)
    obj, th = sp.solve(0.02, 2.0)
    assert calls and calls[-1] is True  # the last solve is the full problem
    assert obj == pytest.approx(obj_ok, rel=1e-6)
    np.testing.assert_allclose(th, th_ok, rtol=1e-4, atol=1e-7 * sp.scale)


def test_robust_fit_finds_the_sign_that_least_squares_gets_wrong():
    # friction rising from rest (Fs < Fc), with outliers at the slowest speeds that make
    # the least-squares fit see a stiction peak (Fs > Fc)
    rng = np.random.default_rng(5)
    a = np.repeat(np.geomspace(2e-3, 2.0, 40), 5)
    g = 0.03 + (0.02 - 0.03) * np.exp(-((a / 0.05) ** 2))
    f = g + 0.004 * a + rng.normal(0, 2e-4, a.size)
    slow = np.flatnonzero(a < 0.02)
    bad = rng.choice(slow, 2 * slow.size // 5, replace=False)
    f[bad] += 0.06
    data = {"velocity": np.concatenate([a, -a]), "force": np.concatenate([f, -f])}
    ls = StaticFrictionFit().fit(data).params_
    assert ls.shape() == "falling"  # the outliers fool least squares
    either = StaticFrictionFit(robust=True).fit(data).params_
    rising = StaticFrictionFit(robust=True, stribeck="rising").fit(data).params_
    assert either.shape() == "rising"
    # the same search as with the sign given: the same estimate (solver accuracy)
    for k in ("fc", "fs", "vs", "sigma2"):
        assert getattr(either, k) == pytest.approx(getattr(rising, k), rel=1e-6), k
    # and the truth within the noise (σ = 2e-4 on levels of 0.02–0.03)
    assert either.fc == pytest.approx(0.03, abs=1e-3)
    assert either.fs == pytest.approx(0.02, abs=2e-3)
