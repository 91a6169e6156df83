"""The fast robust static fit gives the estimate of the long way.

The fast path of the robust vs search (issue 11: 10 000 points within 0.2 s) is

* kernels that skip work, not change the problem: 3×3 non-negative solves and the
  condition check on floats, the line search evaluating only the points whose zone can
  change along the segment;
* grid evaluations that stop once a dual lower bound proves their optimum above the best
  value so far (only the grid's argmin is used), and the refinement started from the best
  grid point's solution, each evaluation done once.

The reference here is the former implementation, kept verbatim in this file: numpy
kernels over all points at every line-search step, every grid point solved to
convergence, each refinement started from the last evaluation. Data are generated from
known maps (seeded; with and without gross outliers; Stribeck term falling and rising).
The dual bound itself is checked against cvxpy solves of the full problem.
"""

from __future__ import annotations

import numpy as np
import pytest

from smcdesign.identification import StaticFrictionFit, StaticFrictionParams
from smcdesign.identification import _robust_ls as rls
from smcdesign.identification import _static_side as side
from smcdesign.identification._robust_ls import _IRLS_MAXITER, _IRLS_RTOL, _L1_EPS

# -- the former kernels (reference) ---------------------------------------------------------


def _ref_nnls_gram(G, c):
    p = G.shape[0]
    full = np.asarray(np.linalg.solve(G, c), float)
    if full.min() >= 0.0:
        return full
    best, best_val = np.zeros(p), 0.0
    for mask in range(1, 2**p - 1):
        cols = [j for j in range(p) if mask >> j & 1]
        sol = np.linalg.solve(G[np.ix_(cols, cols)], c[cols])
        if np.any(sol < 0.0):
            continue
        val = -float(c[cols] @ sol)
        if val < best_val:
            best = np.zeros(p)
            best[cols] = sol
            best_val = val
    return best


def _ref_nnls_normal(G, c):
    d = np.sqrt(np.diag(G))
    if d.min() <= 0:
        return None
    Gs = G / np.outer(d, d)
    ev = np.linalg.eigvalsh(Gs)
    if ev[0] <= 1e-8 * ev[-1]:
        return None
    return _ref_nnls_gram(Gs, c / d) / d


def _ref_huber_line(r, g, m):
    def slope(t):
        rt = r + t * g
        inside = np.abs(rt) <= m
        return float(np.clip(rt, -m, m) @ g), float(g[inside] @ g[inside])

    d0, c0 = slope(0.0)
    if d0 >= 0.0:
        return 0.0
    d1, c1 = slope(1.0)
    if d1 <= 0.0:
        return 1.0
    lo, hi = 0.0, 1.0
    tol = 1e-3 * abs(d0)
    t, d, c = (1.0, d1, c1) if abs(d1) <= abs(d0) else (0.0, d0, c0)
    for _ in range(60):
        tn = t - d / c if c > 0 else 0.5 * (lo + hi)
        if not lo < tn < hi:
            tn = 0.5 * (lo + hi)
        if hi - lo <= 1e-14:
            break
        t = tn
        d, c = slope(t)
        if abs(d) <= tol:
            break
        if d < 0:
            lo = t
        else:
            hi = t
    return t


def _ref_huber_nnls(X, y, th, m):
    r = X @ th - y
    obj = rls._huber_sum(np.abs(r), m)
    for _ in range(_IRLS_MAXITER):
        ar = np.abs(r)
        lin = ar > m
        quad = ~lin
        new_th = None
        if np.count_nonzero(quad) >= X.shape[1]:
            Xq = X[quad]
            cand = _ref_nnls_normal(Xq.T @ Xq,
                                    Xq.T @ y[quad] - m * (X[lin].T @ np.sign(r[lin])))
            if cand is not None:
                step = cand - th
                g = X @ step
                t = _ref_huber_line(r, g, m)
                trial_r = r + t * g
                val = rls._huber_sum(np.abs(trial_r), m)
                if val < obj:
                    new_th, new_r, new_obj = th + t * step, trial_r, val
        if new_th is None:
            w = np.where(lin, m / np.where(lin, ar, 1.0), 1.0)
            step = rls._weighted_nnls(X, y, w) - th
            neg = step < 0
            t_max = min(10.0, float(np.min(-th[neg] / step[neg]))) if neg.any() else 10.0
            t_max = max(t_max, 1.0)
            g = X @ step
            t = t_max * _ref_huber_line(r, t_max * g, m)
            trial_r = r + t * g
            val = rls._huber_sum(np.abs(trial_r), m)
            if not val < obj:
                break
            new_th, new_r, new_obj = th + t * step, trial_r, val
        done = obj - new_obj <= _IRLS_RTOL * new_obj
        th, r, obj = np.maximum(new_th, 0.0), new_r, new_obj
        if done:
            break
    return th


def _ref_until(X, y, th, m, stop_above):  # never stops early
    return _ref_huber_nnls(X, y, th, m), False


def _ref_smoothed_l1(X, y, th, stop_above=None):
    m = _L1_EPS * max(float(np.median(np.abs(X @ th - y))), 1e-300)
    return _ref_huber_nnls(X, y, th, m), False


@pytest.fixture
def reference_path(monkeypatch):
    """Switch the static fit to the former (long) path."""
    def use():
        monkeypatch.setattr(rls, "_nnls_normal", _ref_nnls_normal)
        monkeypatch.setattr(side, "_huber_nnls_until", _ref_until)
        monkeypatch.setattr(side, "_smoothed_l1_nnls", _ref_smoothed_l1)
        monkeypatch.setattr(side._SideProblem, "warm_start", lambda self, vs, delta: None)
        real = side._SideProblem._profile_branch

        def uncached(self, *args, **kwargs):
            self._done.clear()
            return real(self, *args, **kwargs)

        monkeypatch.setattr(side._SideProblem, "_profile_branch", uncached)
    return use


def _map(seed: int, shape: str, outliers: bool, n_per_side: int = 2500):
    # more than _L1_LP_MAX_N points per side: the L1 stage runs on the numpy kernels
    assert n_per_side > rls._L1_LP_MAX_N
    if shape == "falling":
        truth = StaticFrictionParams(fc=0.03, fs=0.04, vs=0.02, sigma2=0.004, fc_neg=0.021,
                                     fs_neg=0.028, vs_neg=0.02, sigma2_neg=0.004)
    else:
        truth = StaticFrictionParams(fc=0.03, fs=0.02, vs=0.05, sigma2=0.004, fc_neg=0.025,
                                     fs_neg=0.012, vs_neg=0.03, sigma2_neg=0.005)
    rng = np.random.default_rng(seed)
    a = np.geomspace(2e-3, 5.0, n_per_side)
    v = np.concatenate([a, -a])
    f = truth.steady_state(v) + rng.normal(0.0, 2e-4, v.size)
    if outliers:
        bad = rng.choice(v.size, v.size // 50, replace=False)  # 2 %, one-sided
        f[bad] += np.sign(v[bad]) * rng.uniform(0.01, 0.03, bad.size)
    return {"velocity": v, "force": f}, truth


CASES = [(0, "falling", False), (1, "falling", True), (2, "rising", False),
         (3, "rising", True)]


@pytest.mark.parametrize(("seed", "shape", "outliers"), CASES)
def test_fast_robust_fit_equals_the_reference_path(seed, shape, outliers, reference_path):
    data, truth = _map(seed, shape, outliers)
    fast = StaticFrictionFit(asymmetric=True, robust=True).fit(data).params_.to_dict()
    reference_path()
    ref = StaticFrictionFit(asymmetric=True, robust=True).fit(data).params_.to_dict()
    for k, val in ref.items():
        # both paths locate vs by the same bounded search to xatol = 1e-5 in ln vs, on the
        # same grid argmin: the estimates agree to that precision (measured: ≈ 1e-9)
        assert fast[k] == pytest.approx(val, rel=1e-5), k
    # and they are estimates of the map the data came from (σ = 2e-4 noise on levels of
    # 0.012–0.04 with 5 000 points: well within 3 %)
    for k, val in truth.to_dict().items():
        if k.startswith(("fc", "fs")):
            assert fast[k] == pytest.approx(val, rel=0.03), k
    assert StaticFrictionParams(**fast).shape() == shape


def test_fast_kernels_reach_the_reference_optimum():
    rng = np.random.default_rng(7)
    for trial in range(20):
        n = 3000
        a = np.geomspace(1e-3, 3.0, n)
        vs = 10 ** rng.uniform(-2.5, 0)
        e = np.exp(-((a / vs) ** 2))
        X = np.column_stack([1 - e, e, a])
        X /= np.linalg.norm(X, axis=0)
        y = X @ rng.uniform(0, 1, 3) * (1 if trial % 2 else -1) + rng.normal(0, 1e-3, n)
        y[rng.choice(n, 60, replace=False)] += 0.05
        th0 = rls._weighted_nnls(X, y, None)
        m = float(10 ** rng.uniform(-5, -2))
        fast, ref = rls._huber_nnls(X, y, th0, m), _ref_huber_nnls(X, y, th0, m)
        f_fast = rls._huber_sum(np.abs(X @ fast - y), m)
        f_ref = rls._huber_sum(np.abs(X @ ref - y), m)
        # both stop when the relative decrease falls below _IRLS_RTOL = 1e-10: the same
        # optimum to ≈ that, with a margin
        assert f_fast == pytest.approx(f_ref, rel=1e-8), trial


def test_dual_bound_is_below_the_optimum_and_tight_there():
    cp = pytest.importorskip("cvxpy")
    rng = np.random.default_rng(11)
    for trial in range(8):
        n = 400
        a = np.geomspace(1e-3, 3.0, n)
        e = np.exp(-((a / 0.03) ** 2))
        X = np.column_stack([1 - e, e, a])
        X /= np.linalg.norm(X, axis=0)
        y = X @ rng.uniform(-0.5, 1, 3) + rng.normal(0, 1e-2, n)
        m = 0.01
        th = cp.Variable(3, nonneg=True)
        prob = cp.Problem(cp.Minimize(cp.sum(cp.huber(X @ th - y, m))))
        prob.solve(solver="CLARABEL")
        # cvxpy's huber is 2m|r| − m² beyond m, as ours: the same objective
        f_opt = float(prob.value)
        sums = X.sum(axis=0)
        for th_try in (np.zeros(3), rng.uniform(0, 1, 3), np.asarray(th.value)):
            lb = rls._huber_dual_bound(X, y, X @ th_try - y, m, sums)
            # a lower bound (up to the solver's relative accuracy ≈ 1e-8)
            assert lb <= f_opt * (1 + 1e-7) + 1e-12, trial
        ours = rls._huber_nnls(X, y, np.zeros(3), m)
        lb = rls._huber_dual_bound(X, y, X @ ours - y, m, sums)
        # at the optimum the bound closes the gap (strong duality), to the kernel's
        # convergence (relative decrease 1e-10) and round-off
        assert lb == pytest.approx(f_opt, rel=1e-6), trial
