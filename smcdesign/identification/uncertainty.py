"""Uncertainty of the estimates: covariance, bootstrap and jackknife helpers.

* :func:`covariance_from_jacobian` — Gauss-Newton covariance ``s² (Jᵀ W J)⁻¹`` (static and
  dynamic fits), non-identifiable directions reported as infinite;
* :func:`propagate_fixed_parameters` — add the effect of uncertain *fixed* parameters to
  that covariance (the static map's errors in the dynamic fit);
* :func:`stderr_from_covariance` — named standard errors from a covariance diagonal;
* :func:`pairs_bootstrap` — (stratified) pairs bootstrap with discarded resamples and a
  robust spread (scaled MAD), with a covariance consistent with it (static fit);
* :func:`block_jackknife` — delete-one-block jackknife covariance of linear least squares,
  :func:`newey_west` — HAC covariance of linear least squares (drive fit);
* :func:`correlation_from_covariance`, and the residual diagnostics of every fit:
  :func:`fit_quality` (NRMSE fit %, RMSE) and :func:`ljung_box` (whiteness).

Covariances are ndarrays in the order of the parameter names the caller passes; the
estimators store them on their results (``FitResult.covariance``, order
``FitResult.param_names``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "covariance_from_jacobian",
    "propagate_fixed_parameters",
    "stderr_from_covariance",
    "BootstrapResult",
    "pairs_bootstrap",
    "block_jackknife",
    "newey_west",
    "correlation_from_covariance",
    "default_lags",
    "ljung_box",
    "FitQuality",
    "fit_quality",
]

FloatArray = NDArray[np.float64]

#: Scale factor of the MAD: 1.4826·MAD estimates the standard deviation of normal data.
MAD_SCALE = 1.4826


def covariance_from_jacobian(
    jac: FloatArray, residuals: FloatArray, weights: FloatArray | None = None
) -> FloatArray:
    """Gauss-Newton covariance s² (Jᵀ W J)⁻¹ with s² = Σ w r² / (Σ w − p).

    ``jac`` is the Jacobian of the *model* (or residual) with respect to the parameters
    (shape n × p). Singular directions get infinite variance (pseudo-inverse is not used
    so that non-identifiable parameters are not silently reported as well determined).
    """
    n, p = jac.shape
    w = np.ones(n) if weights is None else np.asarray(weights, float)
    dof = float(np.sum(w)) - p
    s2 = float(np.sum(w * residuals**2)) / dof if dof > 0 else math.inf
    # column scaling for a well-conditioned inverse
    colscale = np.sqrt(np.sum(w[:, None] * jac**2, axis=0))
    colscale[colscale == 0] = 1.0
    js = jac / colscale
    info = js.T @ (w[:, None] * js)
    try:
        cond = np.linalg.cond(info)
    except np.linalg.LinAlgError:  # pragma: no cover - defensive
        cond = math.inf
    if not np.isfinite(cond) or cond > 1e14:
        cov = np.full((p, p), math.inf)
        u, sv, vt = np.linalg.svd(info)
        good = sv > sv[0] * 1e-14
        inv = (vt[good].T / sv[good]) @ u[:, good].T
        diag_ok = np.all(np.abs(vt[~good]) < 1e-8, axis=0) if np.any(~good) else np.ones(p, bool)
        for i in np.flatnonzero(diag_ok):
            cov[i, i] = inv[i, i]
        return cov * s2 / np.outer(colscale, colscale)
    return np.linalg.inv(info) * s2 / np.outer(colscale, colscale)


def propagate_fixed_parameters(
    cov: FloatArray, jac: FloatArray, jac_fixed: FloatArray, var_fixed: FloatArray
) -> FloatArray:
    """Covariance of the estimate including the uncertainty of parameters held fixed.

    To first order the estimate moves by ``S δ`` when the fixed parameters are off by δ,
    ``S = −(JᵀJ)⁻¹ Jᵀ J_fixed`` (``jac``: n × p, ``jac_fixed``: n × q sensitivities of the
    model), so the total covariance is ``cov + S diag(var_fixed) Sᵀ``. Raises
    ``numpy.linalg.LinAlgError`` when ``JᵀJ`` is singular.
    """
    S = -np.linalg.solve(jac.T @ jac, jac.T @ jac_fixed)
    return cov + S @ np.diag(np.asarray(var_fixed, float)) @ S.T


def stderr_from_covariance(cov: FloatArray, names: Sequence[str],
                           offset: int = 0) -> dict[str, float]:
    """``{name: sqrt(cov[offset + i, offset + i])}`` (negative round-off clipped to 0)."""
    d = np.diag(cov)[offset:offset + len(names)]
    return {n: float(math.sqrt(max(float(v), 0.0))) for n, v in zip(names, d, strict=True)}


# ---------------------------------------------------------------------------------------
# bootstrap
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class BootstrapResult:
    """Outcome of :func:`pairs_bootstrap`.

    Attributes
    ----------
    stderr : dict of str to float
        Scaled MAD of the used resamples per parameter (``inf`` with fewer than 2).
    covariance : ndarray or None
        ``D R D`` with ``D = diag(stderr)`` and R the correlation matrix of the used
        resamples (so ``sqrt(diag) == stderr``); ``None`` with fewer than 2 used.
    info : dict
        ``resamples``, ``used``, ``discarded``, one count per discard reason and
        ``spread`` (``"scaled MAD"``).
    """

    stderr: dict[str, float]
    covariance: FloatArray | None
    info: dict[str, Any]


def pairs_bootstrap(
    refit: Callable[[NDArray[np.intp]], Sequence[float] | str],
    strata: Sequence[NDArray[np.intp]],
    names: Sequence[str],
    resamples: int,
    rng: np.random.Generator,
    reasons: Sequence[str],
) -> BootstrapResult:
    """Pairs bootstrap: refit on resampled rows, discard unusable refits, robust spread.

    Each resample draws, for every stratum (an array of row indices), as many rows as the
    stratum has, with replacement, and concatenates them; ``refit(rows)`` returns the
    parameter vector in the order of ``names``, or the *reason* (one of ``reasons``) why the
    resample is discarded. The spread of the used ones is the scaled MAD
    ``1.4826·median|θ* − median θ*|`` (the standard deviation for normal data, unaffected
    by a minority of wild values); their correlation (Pearson) completes the covariance.
    """
    counts = {r: 0 for r in reasons}
    samples = []
    for _ in range(resamples):
        if len(strata) == 1:
            rows = rng.choice(strata[0], strata[0].size)
        else:
            rows = np.concatenate([rng.choice(s, s.size) for s in strata])
        out = refit(rows)
        if isinstance(out, str):
            counts[out] += 1
            continue
        samples.append([float(x) for x in out])
    arr = np.asarray(samples, float).reshape(-1, len(names))
    used = arr.shape[0]
    info: dict[str, Any] = {
        "resamples": resamples, "used": used, "discarded": resamples - used, **counts,
        "spread": "scaled MAD",
    }
    if used < 2:
        return BootstrapResult({n: math.inf for n in names}, None, info)
    med = np.median(arr, axis=0)
    mad = MAD_SCALE * np.median(np.abs(arr - med), axis=0)
    return BootstrapResult(
        {n: float(mad[i]) for i, n in enumerate(names)},
        mad[:, None] * _correlation(arr) * mad[None, :],
        info,
    )


def _correlation(samples: FloatArray) -> FloatArray:
    """Pearson correlation of the columns; a constant column is uncorrelated (ρ = 0)."""
    dev = samples - samples.mean(axis=0)
    norm = np.sqrt(np.sum(dev**2, axis=0))
    ok = norm > 0
    corr = np.eye(samples.shape[1])
    d = dev[:, ok] / norm[ok]
    corr[np.ix_(ok, ok)] = np.clip(d.T @ d, -1.0, 1.0)
    np.fill_diagonal(corr, 1.0)
    return corr


# ---------------------------------------------------------------------------------------
# linear least squares: jackknife and HAC
# ---------------------------------------------------------------------------------------
def block_jackknife(X: FloatArray, y: FloatArray, blocks: NDArray[np.intp]) -> FloatArray:
    """Delete-one-block jackknife covariance of the least-squares coefficients.

    ``blocks`` labels each row with its (contiguous) block. Each block is left out in turn
    and the fit repeated; ``V = (G − 1)/G Σ (θ₍g₎ − θ̄)(θ₍g₎ − θ̄)ᵀ`` over the G non-empty
    blocks. Correlation of the residuals within a block is accounted for whatever its form,
    and, unlike a sandwich estimate from the residuals, the jackknife is not biased low by
    the residuals being orthogonal to the regressors (which matters when the effective
    number of independent samples is small). Raises ``numpy.linalg.LinAlgError`` with
    fewer than 3 blocks or when a leave-one-block-out regressor is rank deficient.
    """
    labels = np.unique(blocks)
    g = labels.size
    if g < 3:
        raise np.linalg.LinAlgError("fewer than 3 non-empty blocks")
    p = X.shape[1]
    thetas = np.empty((g, p))
    for i, lab in enumerate(labels):
        keep = blocks != lab
        Xk = X[keep]
        if np.linalg.matrix_rank(Xk) < p:
            raise np.linalg.LinAlgError("a leave-one-block-out regressor is rank deficient")
        thetas[i], *_ = np.linalg.lstsq(Xk, y[keep], rcond=None)
    dev = thetas - thetas.mean(axis=0)
    return (g - 1) / g * (dev.T @ dev)


def newey_west(X: FloatArray, r: FloatArray, lag: int) -> FloatArray:
    """HAC covariance (XᵀX)⁻¹ S (XᵀX)⁻¹ with Bartlett weights up to ``lag``.

    Raises ``numpy.linalg.LinAlgError`` when ``XᵀX`` is singular.
    """
    xr = X * r[:, None]
    S = xr.T @ xr
    for lg in range(1, min(lag, X.shape[0] - 1) + 1):
        w = 1.0 - lg / (lag + 1.0)
        G = xr[lg:].T @ xr[:-lg]
        S += w * (G + G.T)
    n, p = X.shape
    inv = np.linalg.inv(X.T @ X)
    return inv @ S @ inv * (n / max(n - p, 1))



# ---------------------------------------------------------------------------------------
# correlation and residual diagnostics
# ---------------------------------------------------------------------------------------
def correlation_from_covariance(cov: FloatArray) -> FloatArray:
    """Correlation matrix ``C_ij / sqrt(C_ii C_jj)``; NaN where a variance is 0 or not finite.

    The diagonal is 1 where the variance is finite and positive.
    """
    c = np.asarray(cov, dtype=float)
    d = np.diag(c).copy()
    ok = np.isfinite(d) & (d > 0)
    s = np.where(ok, np.sqrt(np.where(ok, d, 1.0)), np.nan)
    with np.errstate(invalid="ignore"):
        r = c / np.outer(s, s)
    r[~np.isfinite(r)] = np.nan
    r = np.clip(r, -1.0, 1.0)
    r[np.diag_indices_from(r)] = np.where(ok, 1.0, np.nan)
    return r


def default_lags(n: int) -> int:
    """Ljung-Box lags ``min(10, n // 5)`` (Hyndman & Athanasopoulos: 10 for non-seasonal
    data, at most a fifth of the record); 0 for fewer than 5 samples (no test)."""
    return int(min(10, n // 5))


def ljung_box(residuals: FloatArray, lags: int) -> tuple[float, float]:
    """Ljung-Box statistic ``Q = n(n+2) Σₖ ρₖ²/(n−k)`` (k = 1 … ``lags``) and its p-value.

    ``ρₖ`` is the sample autocorrelation of the mean-removed residuals in sample order; the
    p-value is the χ² survival function with ``lags`` degrees of freedom (no correction for
    fitted parameters). A small p-value (e.g. < 0.05) says the residuals are not white: the
    model leaves structure in them, so the standard errors that assume independent errors
    are too small. ``(nan, nan)`` for constant residuals or ``lags`` < 1.
    """
    from scipy.stats import chi2

    r = np.asarray(residuals, dtype=float)
    n = r.size
    if lags < 1 or n <= lags:
        return math.nan, math.nan
    e = r - r.mean()
    denom = float(e @ e)
    if not denom > 0:
        return math.nan, math.nan
    k = np.arange(1, lags + 1)
    rho = np.array([float(e[j:] @ e[:-j]) for j in k]) / denom
    q = float(n * (n + 2) * np.sum(rho**2 / (n - k)))
    return q, float(chi2.sf(q, lags))


@dataclass(frozen=True)
class FitQuality:
    """Goodness of fit of a model output ``ŷ`` against measured ``y`` (lmfit-like report).

    Attributes
    ----------
    n : int
        Samples.
    rmse : float
        ``sqrt(mean r²)`` with ``r = y − ŷ``, in the unit of ``y``.
    fit_percent : float
        NRMSE fit ``100 (1 − ‖r‖/‖y − ȳ‖)`` [%] (100 for a perfect fit, 0 for the mean,
        negative when worse than the mean; NaN for constant ``y``).
    lags : int
        Lags of the whiteness test (:func:`default_lags` unless given).
    ljung_box : float
        Ljung-Box statistic of the residuals (:func:`ljung_box`).
    whiteness_p : float
        Its p-value: the probability of so much autocorrelation in white residuals.
    """

    n: int
    rmse: float
    fit_percent: float
    lags: int
    ljung_box: float
    whiteness_p: float

    def to_dict(self) -> dict[str, Any]:
        """JSON form: ``fit_percent``, ``rmse``, ``n`` and ``whiteness`` (test, lags, Q, p)."""
        return {
            "fit_percent": self.fit_percent, "rmse": self.rmse, "n": self.n,
            "whiteness": {"test": "Ljung-Box", "lags": self.lags,
                          "statistic": self.ljung_box, "p_value": self.whiteness_p},
        }


def fit_quality(y: FloatArray, residuals: FloatArray, lags: int | None = None) -> FitQuality:
    """:class:`FitQuality` of residuals ``r = y − ŷ`` (both 1-D, same length)."""
    yy = np.asarray(y, dtype=float).reshape(-1)
    r = np.asarray(residuals, dtype=float).reshape(-1)
    if yy.shape != r.shape:
        raise ValueError(f"y and residuals differ in length ({yy.size} and {r.size})")
    n = int(r.size)
    h = default_lags(n) if lags is None else int(lags)
    spread = float(np.linalg.norm(yy - yy.mean())) if n else 0.0
    fit = 100.0 * (1.0 - float(np.linalg.norm(r)) / spread) if spread > 0 else math.nan
    q, p = ljung_box(r, h)
    rmse = math.sqrt(float(r @ r) / n) if n else math.nan
    return FitQuality(n=n, rmse=rmse, fit_percent=fit, lags=h, ljung_box=q, whiteness_p=p)
