"""Numeric kernels of constrained (robust) least squares, used by the static friction fit.

Each kernel solves ``argmin_θ Σ loss(X θ − y)`` over ``θ >= 0`` for a design matrix ``X``
with a few columns (three in the static fit), for one of the losses

* squares — :func:`_weighted_nnls` (normal equations with Jacobi scaling, or a QR reduction
  when they are ill-conditioned, then an exact non-negative solve by support enumeration:
  :func:`_nnls_normal`, :func:`_nnls_gram`, :func:`_nnls_small`);
* Huber — :func:`_huber_nnls` (safeguarded Newton on the piecewise-quadratic model, with
  iteratively-reweighted least-squares steps as the fall-back; line search
  :func:`_huber_line`);
* absolute values — :func:`_lad_lp` (exact, the dual linear programme with HiGHS) or
  :func:`_smoothed_l1_nnls` (the Huber kernel on an ε-smoothed L1, for many points).

:func:`_residual_scale` is the robust (MAD) residual scale. Nothing here knows about
friction: the caller builds ``X`` and ``y`` and interprets ``θ``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: IRLS stops when the relative decrease of the (smoothed) objective falls below this
#: (objective then within ≈ 1e-8 of the optimum), or after this many iterations.
_IRLS_RTOL = 1e-10
_IRLS_MAXITER = 300
#: ε of the smoothed L1 loss, relative to the median absolute residual of the start.
_L1_EPS = 1e-3
#: Up to this many points an L1 problem is best solved exactly as a linear programme
#: (:func:`_lad_lp`, HiGHS); above, IRLS on the smoothed L1 (:func:`_smoothed_l1_nnls`) is
#: faster.
_L1_LP_MAX_N = 2000
#: The line search of the Huber iteration stops at a slope this fraction of the initial one.
_LINE_RTOL = 1e-3
#: Residuals below this (in units of the scale of ``y``) are round-off of the solvers.
_ZERO_RESIDUAL = 1e-6


def _lad_lp(X: FloatArray, y: FloatArray) -> FloatArray | None:
    """Exact ``argmin Σ|X θ − y|`` over ``θ >= 0`` via the dual LP (HiGHS); None on failure.

    Dual: ``max yᵀλ`` subject to ``Xᵀλ <= 0``, ``−1 <= λ <= 1``; θ is minus the multiplier
    of ``Xᵀλ <= 0``.
    """
    from scipy.optimize import linprog

    res = linprog(-y, A_ub=X.T, b_ub=np.zeros(X.shape[1]), bounds=(-1.0, 1.0),
                  method="highs")
    marg = getattr(getattr(res, "ineqlin", None), "marginals", None)
    if res.status != 0 or marg is None:
        return None
    return np.maximum(-np.asarray(marg, float), 0.0)


def _nnls_small(R: FloatArray, b: FloatArray) -> FloatArray:
    """Exact ``argmin ||R θ − b||²`` over ``θ >= 0`` for a few columns (support enumeration).

    The constrained optimum is the unconstrained least-squares solution on its support, so
    the feasible candidate with the smallest residual over all supports is the optimum.
    """
    p = R.shape[1]
    full, *_ = np.linalg.lstsq(R, b, rcond=None)
    if full.min() >= 0.0:
        return np.asarray(full, float)
    best = np.zeros(p)
    best_val = float(b @ b)
    for mask in range(1, 2**p - 1):
        cols = [j for j in range(p) if mask >> j & 1]
        sol, *_ = np.linalg.lstsq(R[:, cols], b, rcond=None)
        if np.any(sol < 0.0):
            continue
        th = np.zeros(p)
        th[cols] = sol
        res = R @ th - b
        val = float(res @ res)
        if val < best_val:
            best, best_val = th, val
    return best


def _nnls_gram(G: FloatArray, c: FloatArray) -> FloatArray:
    """Exact ``argmin θᵀGθ − 2cᵀθ`` over ``θ >= 0`` for a small well-conditioned SPD ``G``."""
    p = G.shape[0]
    full = np.asarray(np.linalg.solve(G, c), float)
    if full.min() >= 0.0:
        return full
    best = np.zeros(p)
    best_val = 0.0  # θ = 0
    for mask in range(1, 2**p - 1):
        cols = [j for j in range(p) if mask >> j & 1]
        sol = np.linalg.solve(G[np.ix_(cols, cols)], c[cols])
        if np.any(sol < 0.0):
            continue
        val = -float(c[cols] @ sol)  # objective at the unconstrained optimum on `cols`
        if val < best_val:
            best = np.zeros(p)
            best[cols] = sol
            best_val = val
    return best


def _nnls_normal(G: FloatArray, c: FloatArray) -> FloatArray | None:
    """``argmin θᵀGθ − 2cᵀθ`` over ``θ >= 0`` with Jacobi scaling; None if ill-conditioned."""
    d = np.sqrt(np.diag(G))
    if d.min() <= 0:
        return None
    Gs = G / np.outer(d, d)
    ev = np.linalg.eigvalsh(Gs)
    if ev[0] <= 1e-8 * ev[-1]:
        return None
    return _nnls_gram(Gs, c / d) / d


def _weighted_nnls(X: FloatArray, y: FloatArray, w: FloatArray | None) -> FloatArray:
    """``argmin Σ w (X θ − y)²`` over ``θ >= 0`` (p = 3 columns).

    Normal equations with Jacobi scaling when they are well conditioned (cheap for large
    n), otherwise a QR reduction to p rows; then an exact non-negative solve.
    """
    Xw = X if w is None else X * w[:, None]
    th = _nnls_normal(Xw.T @ X, Xw.T @ y)
    if th is not None:
        return th
    if w is None:
        q, r = np.linalg.qr(X)
        return _nnls_small(r, q.T @ y)
    sw = np.sqrt(w)
    q, r = np.linalg.qr(X * sw[:, None])
    return _nnls_small(r, q.T @ (sw * y))


def _huber_sum(ar: FloatArray, m: float) -> float:
    """``Σ huber(r, m)`` of absolute residuals ``ar``."""
    c = np.minimum(ar, m)  # c (2|r| − c): r² inside, 2 m |r| − m² beyond (no r² overflow)
    return float(np.sum(c * (2.0 * ar - c)))


def _huber_line(r: FloatArray, g: FloatArray, m: float) -> float:
    """``argmin_t Σ huber(r + t g, m)`` over ``t ∈ [0, 1]``.

    The derivative ``2 Σ clip(r + t g, −m, m) g`` is monotone and piecewise linear in t, so
    a safeguarded Newton iteration on it (started from the end of the segment with the
    smaller slope) finds its root in a few steps; it stops once the slope is below
    :data:`_LINE_RTOL` of the slope at 0 (the objective along the segment is then within
    that fraction of its decrease of the minimum: the callers' iterations converge on
    their own criterion, and a Newton step whose zones have settled lands on t = 1).
    """
    def slope(t: float) -> tuple[float, float]:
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
    tol = _LINE_RTOL * abs(d0)
    # Newton from the end with the smaller |slope| (near 1 for a Newton step of the caller)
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


def _huber_nnls(X: FloatArray, y: FloatArray, th: FloatArray, m: float) -> FloatArray:
    """``argmin Σ huber(X θ − y, m)`` over ``θ >= 0``, started at the feasible ``th``.

    Each iteration solves the current piecewise-quadratic model exactly under θ >= 0 (the
    points with |r| <= m quadratic, the others linear with their current sign: a Newton
    step) and searches the segment to it (:func:`_huber_line`; both ends are feasible); when
    that does not decrease the objective (singular model) it takes an IRLS step (weights
    ``min(1, m / |r|)``), a majorise-minimise step that decreases it unless θ is optimal.
    Once the zones settle the Newton step lands on the optimum.
    """
    r = X @ th - y
    obj = _huber_sum(np.abs(r), m)
    for _ in range(_IRLS_MAXITER):
        ar = np.abs(r)
        lin = ar > m
        quad = ~lin
        new_th = None
        if np.count_nonzero(quad) >= X.shape[1]:
            Xq = X[quad]
            cand = _nnls_normal(Xq.T @ Xq, Xq.T @ y[quad] - m * (X[lin].T @ np.sign(r[lin])))
            if cand is not None:
                step = cand - th
                g = X @ step
                t = _huber_line(r, g, m)
                trial_r = r + t * g
                val = _huber_sum(np.abs(trial_r), m)
                if val < obj:
                    new_th, new_r, new_obj = th + t * step, trial_r, val
        if new_th is None:
            w = np.where(lin, m / np.where(lin, ar, 1.0), 1.0)
            step = _weighted_nnls(X, y, w) - th
            # the IRLS step, extended up to 10× (as far as θ >= 0 allows) by the line
            # search: plain IRLS creeps when the Huber threshold is small
            neg = step < 0
            t_max = min(10.0, float(np.min(-th[neg] / step[neg]))) if neg.any() else 10.0
            t_max = max(t_max, 1.0)
            g = X @ step
            t = t_max * _huber_line(r, t_max * g, m)
            trial_r = r + t * g
            val = _huber_sum(np.abs(trial_r), m)
            if not val < obj:
                break
            new_th, new_r, new_obj = th + t * step, trial_r, val
        done = obj - new_obj <= _IRLS_RTOL * new_obj
        th, r, obj = np.maximum(new_th, 0.0), new_r, new_obj
        if done:
            break
    return th


def _smoothed_l1_nnls(X: FloatArray, y: FloatArray, th: FloatArray) -> FloatArray:
    """Approximately ``argmin Σ|X θ − y|`` over ``θ >= 0``, started at ``th``.

    The loss is a Huber with a small threshold ε (``_L1_EPS`` times the median absolute
    residual of the start), i.e. an ε-smoothed L1, minimised by :func:`_huber_nnls` (Newton
    on its piecewise-quadratic model: with ``_L1_EPS`` = 1e-3 enough points stay in the
    quadratic zone for the Newton model to be regular on large data, and its IRLS steps
    take over where it is not). Good enough to *locate* an optimum over an outer parameter
    (its L1 objective is within ≈ ε·n of the optimum); not an exact L1 solve (see
    :func:`_lad_lp`).
    """
    m = _L1_EPS * max(float(np.median(np.abs(X @ th - y))), 1e-300)
    return _huber_nnls(X, y, th, m)


def _huber(r: FloatArray, m: float) -> FloatArray:
    """Elementwise Huber loss ``r²`` for ``|r| <= m``, ``2 m |r| − m²`` beyond."""
    ar = np.abs(r)
    return np.where(ar <= m, r**2, 2 * m * ar - m**2)


def _residual_scale(a: FloatArray, y: FloatArray, r: FloatArray) -> float:
    """Robust scale 1.4826·MAD of residuals ``r`` (in units of the scale of ``y``).

    Computed over the distinct ``(a, y)`` rows (regressor value and response): exact repeats
    of a row (bootstrap resamples) carry no information on the noise. An L1 fit interpolates
    as many points as it has parameters, so with few distinct regressor values half of the
    residuals can be zero and the MAD collapse to round-off; then the MAD of the non-zero
    residuals is used. The scale is at least ``_ZERO_RESIDUAL`` (noise-free data).
    """
    _, first = np.unique(np.column_stack([a, y]), axis=0, return_index=True)
    r = r[first]
    mad = 1.4826 * float(np.median(np.abs(r - np.median(r))))
    if mad <= _ZERO_RESIDUAL:
        nz = r[np.abs(r) > _ZERO_RESIDUAL]
        if nz.size >= 2:
            mad = 1.4826 * float(np.median(np.abs(nz - np.median(nz))))
    return max(mad, _ZERO_RESIDUAL)
