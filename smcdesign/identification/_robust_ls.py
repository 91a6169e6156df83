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

A search over an outer parameter only needs the values that can be its minimum: given
``stop_above``, :func:`_huber_nnls_until` (and :func:`_smoothed_l1_nnls`) stop as soon as a
dual lower bound of the optimum (:func:`_huber_dual_bound`) exceeds it.

The kernels are many small iterations on a few thousand points, so what they cost is
mostly per-call overhead: three unknowns are solved on Python floats (:func:`_solve_spd`,
:func:`_nnls_gram3`, the closed-form eigenvalues of :func:`_min_max_eig_sym3`), and the
line search evaluates only the points whose zone can change along the segment.

:func:`_residual_scale` is the robust (MAD) residual scale. Nothing here knows about
friction: the caller builds ``X`` and ``y`` and interprets ``θ``.
"""

from __future__ import annotations

import math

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


def _solve_spd(G: list[list[float]], c: list[float], cols: tuple[int, ...]) -> list[float]:
    """Solution of ``G[cols, cols] x = c[cols]`` for 1–3 columns (Cramer's rule, floats).

    For the well-conditioned (Jacobi-scaled, condition < 1e8) Gram matrices of
    :func:`_nnls_gram` as accurate as an LU solve, without numpy's per-call overhead.
    """
    if len(cols) == 1:
        i = cols[0]
        return [c[i] / G[i][i]]
    if len(cols) == 2:
        i, j = cols
        det = G[i][i] * G[j][j] - G[i][j] * G[j][i]
        return [(c[i] * G[j][j] - G[i][j] * c[j]) / det,
                (G[i][i] * c[j] - G[j][i] * c[i]) / det]
    (a, b, e), (d, f, g), (h, k, m) = G
    c0, c1, c2 = c
    co0, co1, co2 = f * m - g * k, g * h - d * m, d * k - f * h  # cofactors of row 0
    det = a * co0 + b * co1 + e * co2
    return [(c0 * co0 + c1 * (e * k - b * m) + c2 * (b * g - e * f)) / det,
            (c0 * co1 + c1 * (a * m - e * h) + c2 * (e * d - a * g)) / det,
            (c0 * co2 + c1 * (b * h - a * k) + c2 * (a * f - b * d)) / det]


#: The supports :func:`_nnls_gram` enumerates for three unknowns (all but the full one).
_SUPPORTS_3 = ((0,), (1,), (2,), (0, 1), (0, 2), (1, 2))


def _nnls_gram(G: FloatArray, c: FloatArray) -> FloatArray:
    """Exact ``argmin θᵀGθ − 2cᵀθ`` over ``θ >= 0`` for a small well-conditioned SPD ``G``.

    The constrained optimum is the unconstrained one on its support, so the feasible
    candidate with the lowest objective over all supports is the optimum (three unknowns:
    the full solve, then 6 sub-supports, in floats: :func:`_solve_spd`).
    """
    if G.shape[0] != 3:
        return _nnls_gram_general(G, c)
    return np.array(_nnls_gram3(G.tolist(), c.tolist()))


def _nnls_gram3(Gl: list[list[float]], cl: list[float]) -> list[float]:
    """:func:`_nnls_gram` of three unknowns, on floats (see there)."""
    full = _solve_spd(Gl, cl, (0, 1, 2))
    if min(full) >= 0.0:
        return full
    best = [0.0, 0.0, 0.0]
    best_val = 0.0  # θ = 0
    for cols in _SUPPORTS_3:
        sol = _solve_spd(Gl, cl, cols)
        if min(sol) < 0.0:
            continue
        val = -sum(cl[j] * s for j, s in zip(cols, sol, strict=True))  # objective there
        if val < best_val:
            best = [0.0, 0.0, 0.0]
            for j, s in zip(cols, sol, strict=True):
                best[j] = s
            best_val = val
    return best


def _nnls_gram_general(G: FloatArray, c: FloatArray) -> FloatArray:
    """:func:`_nnls_gram` for any number of unknowns (numpy solves)."""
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


def _min_max_eig_sym3(G: list[list[float]]) -> tuple[float, float]:
    """Smallest and largest eigenvalue of a symmetric 3×3 matrix (closed form, floats).

    The trigonometric solution of the characteristic cubic (O. K. Smith, 1961); absolute
    error ≈ machine ε × the matrix norm, as numpy's ``eigvalsh``.
    """
    (a, b, c), (_, d, e), (_, _, f) = G
    off = b * b + c * c + e * e
    if off == 0.0:
        return min(a, d, f), max(a, d, f)
    q = (a + d + f) / 3.0
    p = math.sqrt(((a - q) ** 2 + (d - q) ** 2 + (f - q) ** 2 + 2.0 * off) / 6.0)
    a1, d1, f1 = (a - q) / p, (d - q) / p, (f - q) / p
    b1, c1, e1 = b / p, c / p, e / p
    half_det = 0.5 * (a1 * (d1 * f1 - e1 * e1) - b1 * (b1 * f1 - e1 * c1)
                      + c1 * (b1 * e1 - d1 * c1))
    phi = math.acos(min(max(half_det, -1.0), 1.0)) / 3.0
    hi = q + 2.0 * p * math.cos(phi)
    lo = q + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)
    return lo, hi


def _nnls_normal(G: FloatArray, c: FloatArray) -> FloatArray | None:
    """``argmin θᵀGθ − 2cᵀθ`` over ``θ >= 0`` with Jacobi scaling; None if ill-conditioned
    (smallest eigenvalue of the scaled matrix <= 1e-8 × the largest)."""
    if G.shape[0] != 3:
        return _nnls_normal_general(G, c)
    Gl, cl = G.tolist(), c.tolist()
    d = [math.sqrt(g) if g > 0 else 0.0 for g in (Gl[0][0], Gl[1][1], Gl[2][2])]
    if min(d) <= 0:
        return None
    Gs = [[Gl[i][j] / (d[i] * d[j]) for j in range(3)] for i in range(3)]
    lo, hi = _min_max_eig_sym3(Gs)
    if lo <= 1e-8 * hi:
        return None
    th = _nnls_gram3(Gs, [cl[i] / d[i] for i in range(3)])
    return np.array([th[i] / d[i] for i in range(3)])


def _nnls_normal_general(G: FloatArray, c: FloatArray) -> FloatArray | None:
    """:func:`_nnls_normal` for any number of unknowns (numpy)."""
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

    A point whose residual is beyond the threshold, on the same side, at both ends of the
    segment stays there all along it (``r + t g`` is linear in t): its term of the slope is
    the constant ``±m g``, summed once. Only the other points (those that cross or lie in
    the quadratic zone: few for a small threshold) are evaluated at each trial t.
    """
    r1 = r + g
    fixed = (np.minimum(np.abs(r), np.abs(r1)) > m) & ((r > 0) == (r1 > 0))
    const = m * float(np.where(fixed, np.sign(r), 0.0) @ g)
    act = np.flatnonzero(~fixed)
    ra, ga = r[act], g[act]

    def slope(t: float) -> tuple[float, float]:
        rt = ra + t * ga
        gi = ga[np.abs(rt) <= m]
        return const + float(np.minimum(np.maximum(rt, -m), m) @ ga), float(gi @ gi)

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


def _huber_dual_bound(X: FloatArray, y: FloatArray, r: FloatArray, m: float,
                      col_sums: FloatArray) -> float:
    """A lower bound of ``min Σ huber(X θ − y, m)`` over ``θ >= 0`` from residuals ``r``.

    Weak duality: with ``huber(r) = max_u (u r − u²/4)`` over ``|u| <= 2m``, every ``u`` in
    that box with ``Xᵀu >= 0`` gives ``Σ huber(Xθ − y) >= θᵀXᵀu − Σ(uᵢyᵢ + uᵢ²/4) >=
    −Σ(uᵢyᵢ + uᵢ²/4)`` for all θ >= 0. ``u`` is the loss's derivative at ``r``
    (``2 clip(r, −m, m)``: the bound is tight at the optimum), moved towards ``2m`` just
    enough that ``Xᵀu >= 0`` (``col_sums = Xᵀ1``); ``−inf`` when no such move exists.
    """
    u = 2.0 * np.minimum(np.maximum(r, -m), m)
    gu = u @ X
    lam = 0.0
    for j in np.flatnonzero(gu < 0.0):
        room = 2.0 * m * col_sums[j] - gu[j]
        if room <= 0.0:
            return -math.inf
        lam = max(lam, -gu[j] / room)
    if lam > 1.0:
        return -math.inf
    if lam > 0.0:
        u = (1.0 - lam) * u + lam * 2.0 * m
    return -float(u @ y) - 0.25 * float(u @ u)


def _huber_nnls(X: FloatArray, y: FloatArray, th: FloatArray, m: float) -> FloatArray:
    """``argmin Σ huber(X θ − y, m)`` over ``θ >= 0``, started at the feasible ``th``
    (:func:`_huber_nnls_until` without a stop)."""
    return _huber_nnls_until(X, y, th, m, None)[0]


def _huber_nnls_until(X: FloatArray, y: FloatArray, th: FloatArray, m: float,
                      stop_above: float | None) -> tuple[FloatArray, bool]:
    """``argmin Σ huber(X θ − y, m)`` over ``θ >= 0``, started at the feasible ``th``;
    returns it and False — or, given ``stop_above``, stops as soon as a lower bound of the
    minimum (:func:`_huber_dual_bound`) exceeds it and returns the current θ and True.

    Each iteration solves the current piecewise-quadratic model exactly under θ >= 0 (the
    points with |r| <= m quadratic, the others linear with their current sign: a Newton
    step) and searches the segment to it (:func:`_huber_line`; both ends are feasible); when
    that does not decrease the objective (singular model) it takes an IRLS step (weights
    ``min(1, m / |r|)``), a majorise-minimise step that decreases it unless θ is optimal.
    Once the zones settle the Newton step lands on the optimum.
    """
    p = X.shape[1]
    r = X @ th - y
    ar = np.abs(r)
    obj = _huber_sum(ar, m)
    col_sums = X.sum(axis=0)
    for _ in range(_IRLS_MAXITER):
        if stop_above is not None and _huber_dual_bound(X, y, r, m, col_sums) > stop_above:
            return th, True
        quad = ar <= m
        qi = np.flatnonzero(quad)
        new_th = None
        if qi.size >= p:
            Xq = X[qi]
            # linear zone: Σ_lin sign(r) xᵢ, as X over all points with the quadratic ones 0
            s_lin = np.where(quad, 0.0, np.sign(r))
            cand = _nnls_normal(Xq.T @ Xq, Xq.T @ y[qi] - m * (s_lin @ X))
            if cand is not None:
                step = cand - th
                g = X @ step
                t = _huber_line(r, g, m)
                trial_r = r + t * g
                trial_ar = np.abs(trial_r)
                val = _huber_sum(trial_ar, m)
                if val < obj:
                    new_th, new_r, new_ar, new_obj = th + t * step, trial_r, trial_ar, val
        if new_th is None:
            w = np.where(quad, 1.0, m / np.where(quad, 1.0, ar))
            step = _weighted_nnls(X, y, w) - th
            # the IRLS step, extended up to 10× (as far as θ >= 0 allows) by the line
            # search: plain IRLS creeps when the Huber threshold is small
            neg = step < 0
            t_max = min(10.0, float(np.min(-th[neg] / step[neg]))) if neg.any() else 10.0
            t_max = max(t_max, 1.0)
            g = X @ step
            t = t_max * _huber_line(r, t_max * g, m)
            trial_r = r + t * g
            trial_ar = np.abs(trial_r)
            val = _huber_sum(trial_ar, m)
            if not val < obj:
                break
            new_th, new_r, new_ar, new_obj = th + t * step, trial_r, trial_ar, val
        done = obj - new_obj <= _IRLS_RTOL * new_obj
        th, r, ar, obj = np.maximum(new_th, 0.0), new_r, new_ar, new_obj
        if done:
            break
    return th, False


def _smoothed_l1_nnls(X: FloatArray, y: FloatArray, th: FloatArray,
                      stop_above: float | None = None) -> tuple[FloatArray, bool]:
    """Approximately ``argmin Σ|X θ − y|`` over ``θ >= 0``, started at ``th``.

    The loss is a Huber with a small threshold ε (``_L1_EPS`` times the median absolute
    residual of the start), i.e. an ε-smoothed L1, minimised by :func:`_huber_nnls` (Newton
    on its piecewise-quadratic model: with ``_L1_EPS`` = 1e-3 enough points stay in the
    quadratic zone for the Newton model to be regular on large data, and its IRLS steps
    take over where it is not). Good enough to *locate* an optimum over an outer parameter
    (its L1 objective is within ≈ ε·n of the optimum); not an exact L1 solve (see
    :func:`_lad_lp`).

    ``stop_above``: a bound on the L1 objective ``Σ|X θ − y|``; the solve stops (returns
    True) once the minimum provably exceeds it (``Σ|r| >= Σ huber(r, ε) / 2ε``, and the
    dual bound of the latter, :func:`_huber_dual_bound`).
    """
    m = _L1_EPS * max(float(np.median(np.abs(X @ th - y))), 1e-300)
    stop = None if stop_above is None else 2.0 * m * stop_above
    return _huber_nnls_until(X, y, th, m, stop)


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
