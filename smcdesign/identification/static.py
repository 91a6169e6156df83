"""Fit of the steady-state (Stribeck) friction map to constant-velocity data.

Model (per velocity side when asymmetric)::

    F_ss(v) = sign(v) g(v) + sigma2 v,     g(v) = Fc + (Fs - Fc) exp(-|v / vs|**delta)

For fixed ``vs`` (and ``delta``) the model is linear in ``(Fc, Fs - Fc, sigma2)``: that
constrained least-squares problem (``Fs >= Fc >= 0``, ``sigma2 >= 0``), optionally with the
Huber loss for robustness to outliers, is convex. ``vs`` is found by profiling its optimum on
a log grid and refining with a bounded scalar minimisation (``delta`` likewise, in an outer
loop, when ``fit_delta=True``). The many profile evaluations use a numpy/scipy solver of
the same convex problem (exact non-negative least squares of the 3×3 reduced problem; a
safeguarded Newton / iteratively-reweighted iteration for the Huber loss; a HiGHS linear
programme, or IRLS for large n, for the L1 start), and the estimate at the selected vs is
the cvxpy solution of the full problem — so a robust fit of 10⁴ points takes about a second
instead of a cvxpy solve of the n-residual Huber problem per profile point. Standard
errors come from the Jacobian of the full nonlinear model at the optimum (or from a robust
pairs bootstrap on request).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize_scalar

from smcdesign._validate import nonnegative, positive
from smcdesign.errors import DataError
from smcdesign.friction import LuGreParams
from smcdesign.identification._common import (
    VERSION,
    covariance_from_jacobian,
    fit_metrics,
    new_figure,
    pick_solver,
    read_fit_json,
    save_or_return,
    warn,
    write_json,
)
from smcdesign.identification.data import MeasuredData, as_measured

__all__ = ["StaticFrictionParams", "StaticFrictionResult", "StaticFrictionFit"]

FloatArray = NDArray[np.float64]

_SIDE_KEYS = ("fc", "fs", "vs", "sigma2")


@dataclass(frozen=True)
class StaticFrictionParams:
    """Steady-state friction map parameters (the static part of LuGre).

    Parameters
    ----------
    fc, fs : float
        Coulomb and static levels for v > 0 [N or N·m], ``fs >= fc >= 0``, ``fs > 0``.
    vs : float
        Stribeck velocity for v > 0 [m/s or rad/s], > 0.
    sigma2 : float
        Viscous coefficient for v > 0 [N·s/m or N·m·s/rad], >= 0.
    delta : float
        Stribeck exponent [-], > 0 (default 2).
    fc_neg, fs_neg, vs_neg, sigma2_neg : float or None
        Magnitudes of the terms for v < 0; ``None`` means symmetric.
    """

    fc: float
    fs: float
    vs: float
    sigma2: float
    delta: float = 2.0
    fc_neg: float | None = None
    fs_neg: float | None = None
    vs_neg: float | None = None
    sigma2_neg: float | None = None

    def __post_init__(self) -> None:
        nonnegative("fc", self.fc)
        positive("fs", self.fs)
        positive("vs", self.vs)
        nonnegative("sigma2", self.sigma2)
        positive("delta", self.delta)
        neg = (self.fc_neg, self.fs_neg, self.vs_neg, self.sigma2_neg)
        if any(v is None for v in neg) and any(v is not None for v in neg):
            raise ValueError("give all of fc_neg, fs_neg, vs_neg, sigma2_neg or none of them")
        if self.fs < self.fc:
            raise ValueError(f"fs must be >= fc, got fs={self.fs!r} < fc={self.fc!r}")
        if self.fc_neg is not None:
            nonnegative("fc_neg", self.fc_neg)
            positive("fs_neg", float(self.fs_neg))  # type: ignore[arg-type]
            positive("vs_neg", float(self.vs_neg))  # type: ignore[arg-type]
            nonnegative("sigma2_neg", float(self.sigma2_neg))  # type: ignore[arg-type]
            if float(self.fs_neg) < self.fc_neg:  # type: ignore[arg-type]
                raise ValueError(
                    f"fs_neg must be >= fc_neg, got fs_neg={self.fs_neg!r} < "
                    f"fc_neg={self.fc_neg!r}"
                )

    @property
    def asymmetric(self) -> bool:
        """Whether separate negative-side values are given."""
        return self.fc_neg is not None

    def side(self, negative: bool) -> tuple[float, float, float, float]:
        """``(fc, fs, vs, sigma2)`` magnitudes of one side."""
        if negative and self.asymmetric:
            return (
                float(self.fc_neg),  # type: ignore[arg-type]
                float(self.fs_neg),  # type: ignore[arg-type]
                float(self.vs_neg),  # type: ignore[arg-type]
                float(self.sigma2_neg),  # type: ignore[arg-type]
            )
        return (self.fc, self.fs, self.vs, self.sigma2)

    def steady_state(self, v: ArrayLike) -> FloatArray:
        """F_ss(v) = sign(v) g(v) + σ2 v for velocity ``v`` [m/s or rad/s]."""
        vv = np.asarray(v, dtype=float)
        out = np.zeros_like(vv)
        for negative, mask in ((False, vv > 0), (True, vv < 0)):
            fc, fs, vs, s2 = self.side(negative)
            a = np.abs(vv[mask])
            out[mask] = np.sign(vv[mask]) * (
                fc + (fs - fc) * np.exp(-((a / vs) ** self.delta)) + s2 * a
            )
        return out

    def to_lugre(self, sigma0: float, sigma1: float) -> LuGreParams:
        """Complete LuGre parameters with bristle stiffness ``sigma0`` and damping ``sigma1``."""
        return LuGreParams(
            sigma0=float(sigma0),
            sigma1=float(sigma1),
            sigma2=self.sigma2,
            fc=self.fc,
            fs=self.fs,
            vs=self.vs,
            delta=self.delta,
            fc_neg=self.fc_neg,
            fs_neg=self.fs_neg,
            vs_neg=self.vs_neg,
            sigma2_neg=self.sigma2_neg,
        )

    @classmethod
    def from_lugre(cls, p: LuGreParams) -> StaticFrictionParams:
        """The static part of a LuGre parameter set."""
        neg: dict[str, float | None] = {
            "fc_neg": None, "fs_neg": None, "vs_neg": None, "sigma2_neg": None
        }
        if p.asymmetric:
            neg = {
                "fc_neg": p.fc_negative,
                "fs_neg": p.fs_negative,
                "vs_neg": p.vs_negative,
                "sigma2_neg": p.sigma2_negative,
            }
        return cls(fc=p.fc, fs=p.fs, vs=p.vs, sigma2=p.sigma2, delta=p.delta, **neg)

    def to_dict(self) -> dict[str, float]:
        """Set fields as a dict (``None`` omitted)."""
        return {k: float(v) for k, v in dataclasses.asdict(self).items() if v is not None}

    def as_vector(self) -> FloatArray:
        """Parameters in the order of ``STATIC_VECTOR_ORDER`` (negative side filled in)."""
        fcn, fsn, vsn, s2n = self.side(True)
        return np.array(
            [self.sigma2, self.fc, self.fs, self.vs, self.delta, fcn, fsn, vsn, s2n], float
        )

    @classmethod
    def from_fit_dict(cls, data: Mapping[str, Any], source: str = "fit") -> StaticFrictionParams:
        """Static parameters from a fit-JSON dict (``params`` and ``params_negative``)."""
        par = data.get("params")
        if not isinstance(par, Mapping):
            raise DataError(f"{source}: missing 'params' object")
        try:
            kw: dict[str, Any] = {k: float(par[k]) for k in _SIDE_KEYS}
            kw["delta"] = float(par.get("delta", 2.0))
            neg = data.get("params_negative")
            if neg is not None:
                if not isinstance(neg, Mapping):
                    raise DataError(f"{source}: 'params_negative' must be an object")
                for k in _SIDE_KEYS:
                    kw[f"{k}_neg"] = float(neg[k])
            return cls(**kw)
        except KeyError as exc:
            raise DataError(f"{source}: missing parameter {exc.args[0]!r} in the fit") from None
        except (TypeError, ValueError) as exc:
            raise DataError(f"{source}: invalid static parameters: {exc}") from None


#: Order of :meth:`StaticFrictionParams.as_vector`.
STATIC_VECTOR_ORDER = (
    "sigma2", "fc", "fs", "vs", "delta", "fc_neg", "fs_neg", "vs_neg", "sigma2_neg"
)


@dataclass(frozen=True)
class StaticFrictionResult:
    """Result of a static friction fit (maps to the ``static-friction-fit`` JSON).

    Attributes
    ----------
    params : StaticFrictionParams
        Estimated map.
    stderr : dict of str to float
        Standard errors, keys ``fc, fs, vs, sigma2`` (+ ``delta`` if fitted) and, when
        asymmetric, ``fc_neg, fs_neg, vs_neg, sigma2_neg``; same units as the parameters.
    velocity, force : ndarray
        The data [m/s or rad/s], [N or N·m].
    residuals : ndarray
        ``force - F_ss(velocity)``.
    rmse, r2 : float
        Root-mean-square residual [N or N·m] and coefficient of determination.
    n : int
        Number of points.
    robust : bool
        Whether the Huber loss was used.
    units : dict
        Unit labels of velocity and force.
    bootstrap : dict or None
        With a bootstrap: ``resamples``, ``used``, ``discarded`` and the reasons
        (``failed``, ``grid_edge``, ``bound``, ``below_data``) and the ``spread`` measure
        (scaled MAD).
    """

    params: StaticFrictionParams
    stderr: Mapping[str, float]
    velocity: FloatArray
    force: FloatArray
    residuals: FloatArray
    rmse: float
    r2: float
    n: int
    robust: bool = False
    units: Mapping[str, str] = dataclasses.field(
        default_factory=lambda: {"velocity": "rad/s", "force": "N·m"}
    )
    bootstrap: Mapping[str, Any] | None = None

    KIND = "static-friction-fit"

    def interval(self, name: str, k: float = 3.0) -> tuple[float, float]:
        """``value ± k·stderr`` of a parameter (e.g. ``"fc"``, ``"vs_neg"``)."""
        val = self.params.to_dict()[name]
        s = self.stderr[name]
        return (val - k * s, val + k * s)

    def to_dict(self) -> dict[str, Any]:
        """The fit JSON structure."""
        p = self.params
        out: dict[str, Any] = {
            "kind": self.KIND,
            "smcdesign": VERSION,
            "units": dict(self.units),
            "params": {"fc": p.fc, "fs": p.fs, "vs": p.vs, "sigma2": p.sigma2, "delta": p.delta},
        }
        if p.asymmetric:
            fc, fs, vs, s2 = p.side(True)
            out["params_negative"] = {"fc": fc, "fs": fs, "vs": vs, "sigma2": s2}
        out["stderr"] = {k: float(v) for k, v in self.stderr.items()}
        out["fit"] = {"rmse": self.rmse, "r2": self.r2, "n": self.n, "robust": self.robust}
        if self.bootstrap is not None:
            out["fit"]["bootstrap"] = dict(self.bootstrap)
        return out

    def save(self, path: str | Path) -> Path:
        """Write :meth:`to_dict` as JSON (atomic)."""
        return write_json(path, self.to_dict())

    @staticmethod
    def load_params(path: str | Path) -> tuple[StaticFrictionParams, dict[str, float]]:
        """Static parameters and their standard errors from a static or dynamic fit file."""
        data = read_fit_json(path, ("static-friction-fit", "dynamic-friction-fit"))
        params = StaticFrictionParams.from_fit_dict(data, str(path))
        raw = data.get("stderr") or {}
        stderr = {}
        if isinstance(raw, Mapping):
            for k, v in raw.items():
                if isinstance(v, (int, float)) and not isinstance(v, bool):
                    stderr[str(k)] = float(v)
        return params, stderr

    def plot(self, path: str | Path | None = None) -> Any:
        """Data, fitted map and residuals against velocity; saved to ``path`` if given.

        Returns the matplotlib ``Figure`` (built without pyplot).
        """
        fig, (ax, axr) = new_figure(2, sharex=True)
        v, f = self.velocity, self.force
        vmin = float(np.min(np.abs(v)))
        vmax = float(np.max(np.abs(v)))
        ax.plot(v, f, "o", ms=4, label="data")
        for sgn, label in ((1.0, "fit"), (-1.0, None)):
            if np.any(np.sign(v) == sgn):
                vv = sgn * np.geomspace(vmin, vmax, 200)
                ax.plot(vv, self.params.steady_state(vv), "-", color="C1", label=label)
        ax.set_xscale("symlog", linthresh=vmin)
        ax.set_ylabel(f"friction [{self.units.get('force', '')}]")
        ax.legend()
        ax.grid(True, alpha=0.3)
        axr.plot(v, self.residuals, "o", ms=3)
        axr.axhline(0.0, color="k", lw=0.8)
        axr.set_xlabel(f"velocity [{self.units.get('velocity', '')}]")
        axr.set_ylabel("residual")
        axr.grid(True, alpha=0.3)
        ax.set_title(f"static friction fit: RMSE {self.rmse:.3g}, R² {self.r2:.5f}, n={self.n}")
        return save_or_return(fig, path)


# ---------------------------------------------------------------------------------------
# one side: profile over vs of a constrained linear problem
# ---------------------------------------------------------------------------------------
#: IRLS stops when the relative decrease of the (smoothed) objective falls below this
#: (objective then within ≈ 1e-8 of the optimum), or after this many iterations.
_IRLS_RTOL = 1e-10
_IRLS_MAXITER = 300
#: ε of the smoothed L1 loss, relative to the median absolute residual of the start.
_L1_EPS = 1e-6
#: Up to this many points the L1 profile is solved exactly as a linear programme (HiGHS);
#: above, IRLS on the smoothed L1 is faster.
_L1_LP_MAX_N = 2000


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
    return float(np.sum(np.where(ar > m, 2 * m * ar - m * m, ar * ar)))


def _huber_line(r: FloatArray, g: FloatArray, m: float) -> float:
    """Exact ``argmin_t Σ huber(r + t g, m)`` over ``t ∈ [0, 1]``.

    The derivative ``2 Σ clip(r + t g, −m, m) g`` is monotone and piecewise linear in t, so
    a safeguarded Newton iteration on it finds its root in a few steps.
    """
    def slope(t: float) -> tuple[float, float]:
        rt = r + t * g
        inside = np.abs(rt) <= m
        return float(np.clip(rt, -m, m) @ g), float(g[inside] @ g[inside])

    d0, _ = slope(0.0)
    if d0 >= 0.0:
        return 0.0
    d1, _ = slope(1.0)
    if d1 <= 0.0:
        return 1.0
    lo, hi, t = 0.0, 1.0, 0.0
    tol = 1e-12 * abs(d0)
    for _ in range(60):
        d, c = slope(t)
        if abs(d) <= tol:
            break
        if d < 0:
            lo = t
        else:
            hi = t
        tn = t - d / c if c > 0 else 0.5 * (lo + hi)
        if not lo < tn < hi:
            tn = 0.5 * (lo + hi)
        if hi - lo <= 1e-14:
            break
        t = tn
    return t


def _huber_nnls(X: FloatArray, y: FloatArray, th: FloatArray, m: float) -> FloatArray:
    """``argmin Σ huber(X θ − y, m)`` over ``θ >= 0``, started at the feasible ``th``.

    Each iteration solves the current piecewise-quadratic model exactly under θ >= 0 (the
    points with |r| <= m quadratic, the others linear with their current sign: a Newton
    step) and searches the segment to it exactly (both ends are feasible); when that does
    not decrease the objective (singular model) it takes an IRLS step (weights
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
            # the IRLS step, extended up to 10× (as far as θ >= 0 allows) by the exact line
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


class _SideProblem:
    """Constrained LS / L1 / Huber fit in (Fc, Fs−Fc, σ2) for given vs, δ.

    Data: ``a = |v| > 0``, ``y = sign(v) F`` (magnitudes); the constraints are
    ``Fc, Fs − Fc, σ2 >= 0``. Columns are scaled to unit norm for conditioning and the
    residuals are in units of ``scale`` (and of ``robust_scale`` inside the Huber loss):
    objectives ``Σ r²``, ``Σ |r|`` or ``Σ huber(r / s, M)``.

    Two solvers of the same convex problem:

    * :meth:`profile` — numpy, used for the many evaluations of the vs (δ) search: plain
      LS exactly (3×3 normal equations, or a QR reduction when they are ill-conditioned,
      then an exact non-negative solve by support enumeration); Huber by a safeguarded
      Newton iteration on its piecewise-quadratic model, falling back to iteratively
      reweighted least squares steps (weights ``min(1, M / |r|)``, majorise-minimise), so
      the objective decreases monotonically to the Huber optimum; L1 exactly
      as a linear programme (scipy/HiGHS) up to ``_L1_LP_MAX_N`` points, above that by
      IRLS with weights ``1 / max(|r|, ε)`` (an ε-smoothed L1; it only *locates* vs).
    * :meth:`solve` — cvxpy, used for the final estimate at the selected vs.
    """

    def __init__(self, a: FloatArray, y: FloatArray, *, loss: str, huber_m: float,
                 solver: str, scale: float, robust_scale: float = 1.0):
        if loss not in ("ls", "l1", "huber"):  # pragma: no cover - internal
            raise ValueError(f"unknown loss {loss!r}")
        self.a = a
        self.y = y
        self.loss = loss
        self.huber_m = huber_m
        self.solver = solver
        self.scale = scale
        self.robust_scale = robust_scale
        self._warm: FloatArray | None = None  # last (Fc, Fs−Fc, σ2) of profile(), data units

    # -- shared pieces ------------------------------------------------------------------
    def _design(self, vs: float, delta: float) -> tuple[FloatArray, FloatArray]:
        e = np.exp(-((self.a / vs) ** delta))
        X = np.column_stack([np.ones_like(self.a), e, self.a])
        norms = np.linalg.norm(X, axis=0)
        norms[norms == 0] = 1.0
        return X, norms

    def _objective(self, r: FloatArray) -> float:
        """Objective of residuals ``r`` in units of ``scale``."""
        if self.loss == "l1":
            return float(np.sum(np.abs(r)))
        if self.loss == "huber":
            return float(np.sum(_huber(r / self.robust_scale, self.huber_m)))
        return float(np.sum(r**2))

    # -- numpy: profile evaluations -----------------------------------------------------
    def profile(self, vs: float, delta: float) -> tuple[float, FloatArray]:
        """Optimal objective and (Fc, Fs−Fc, σ2) in data units (numpy solver)."""
        X, norms = self._design(vs, delta)
        Xs = X / norms
        ys = self.y / self.scale
        th_lp = None
        if self.loss == "l1" and self.a.size <= _L1_LP_MAX_N:
            th_lp = _lad_lp(Xs, ys)
        if self.loss == "ls":
            th_s = _weighted_nnls(Xs, ys, None)
        elif th_lp is not None:
            th_s = th_lp
        else:
            th_s = self._irls(Xs, ys, norms)
        th = np.maximum(th_s, 0.0) / norms * self.scale
        self._warm = th
        return self._objective((X @ th - self.y) / self.scale), th

    def _irls(self, Xs: FloatArray, ys: FloatArray, norms: FloatArray) -> FloatArray:
        if self._warm is not None:
            th = self._warm * norms / self.scale
        else:
            th = _weighted_nnls(Xs, ys, None)
        if self.loss == "huber":
            # threshold in units of `scale`
            return _huber_nnls(Xs, ys, th, self.huber_m * self.robust_scale)
        # smoothed L1 = Huber with a tiny threshold ε, by IRLS (the Newton model of a
        # Huber with almost all points in the linear zone is singular)
        m = _L1_EPS * max(float(np.median(np.abs(Xs @ th - ys))), 1e-300)
        obj = math.inf
        for _ in range(_IRLS_MAXITER):
            ar = np.abs(Xs @ th - ys)
            lin = ar > m
            new = _huber_sum(ar, m)
            if obj - new <= _IRLS_RTOL * new:
                break
            obj = new
            w = np.where(lin, m / np.where(lin, ar, 1.0), 1.0)
            th = _weighted_nnls(Xs, ys, w)
        return th

    # -- cvxpy: final solves --------------------------------------------------------------
    def solve(self, vs: float, delta: float) -> tuple[float, FloatArray]:
        """Optimal objective and (Fc, Fs−Fc, σ2) in data units (cvxpy).

        The problem is built with constant data: it is solved once per fit stage, and
        compiling a DPP version (``cp.Parameter`` design matrix) of the n-residual Huber
        problem costs far more (seconds at n = 5000) than building it afresh (≈ 0.1 s).
        """
        import cvxpy as cp

        X, norms = self._design(vs, delta)
        Xs = X / norms
        ys = self.y / self.scale
        theta = cp.Variable(3, nonneg=True)
        if self.loss == "ls":
            # reduced by QR to 3 residuals (same minimiser, objective differs by a constant)
            q, r = np.linalg.qr(Xs)
            obj = cp.sum_squares(r @ theta - q.T @ ys)
        elif self.loss == "l1":
            obj = cp.norm1(Xs @ theta - ys)
        else:
            rs = self.robust_scale
            obj = cp.sum(cp.huber((Xs / rs) @ theta - ys / rs, self.huber_m))  # type: ignore[arg-type]
        prob = cp.Problem(cp.Minimize(obj))
        prob.solve(solver=self.solver)
        if theta.value is None or prob.status not in ("optimal", "optimal_inaccurate"):
            raise FloatingPointError(
                f"static fit: cvxpy/{self.solver} failed at vs={vs:g} ({prob.status})"
            )
        th = np.maximum(np.asarray(theta.value, float), 0.0) / norms * self.scale
        return self._objective((X @ th - self.y) / self.scale), th


#: Residuals below this (in units of the largest |force|) are round-off of the solvers.
_ZERO_RESIDUAL = 1e-6


def _residual_scale(a: FloatArray, y: FloatArray, r: FloatArray) -> float:
    """Robust scale 1.4826·MAD of residuals ``r`` (in units of the largest |force|).

    Computed over the distinct (|v|, F) rows: exact repeats of a row (bootstrap resamples)
    carry no information on the noise. An L1 fit interpolates as many points as it has
    parameters, so with few distinct speeds half of the residuals can be zero and the MAD
    collapse to round-off; then the MAD of the non-zero residuals is used. The scale is at
    least ``_ZERO_RESIDUAL`` (noise-free data).
    """
    _, first = np.unique(np.column_stack([a, y]), axis=0, return_index=True)
    r = r[first]
    mad = 1.4826 * float(np.median(np.abs(r - np.median(r))))
    if mad <= _ZERO_RESIDUAL:
        nz = r[np.abs(r) > _ZERO_RESIDUAL]
        if nz.size >= 2:
            mad = 1.4826 * float(np.median(np.abs(nz - np.median(nz))))
    return max(mad, _ZERO_RESIDUAL)


def _huber(r: FloatArray, m: float) -> FloatArray:
    ar = np.abs(r)
    return np.where(ar <= m, r**2, 2 * m * ar - m**2)


@dataclass(frozen=True)
class _SideFit:
    fc: float
    fs: float
    vs: float
    sigma2: float
    objective: float
    at_edge: bool
    #: whether a constraint (Fc >= 0, Fs >= Fc, σ2 >= 0) is active at the optimum
    at_bound: bool = False


def _side_fit(sp: _SideProblem, th: FloatArray, vs: float, obj: float,
              at_edge: bool) -> _SideFit:
    # a constraint is active when its term contributes < 1e-6 of the largest |force| (the
    # solvers return tiny positive values rather than exact zeros)
    contrib = np.abs(th) * np.array([1.0, 1.0, float(np.max(sp.a))])
    return _SideFit(
        fc=float(th[0]), fs=float(th[0] + th[1]), vs=vs, sigma2=float(th[2]),
        objective=obj, at_edge=at_edge, at_bound=bool(np.any(contrib <= 1e-6 * sp.scale)),
    )


def _profile_side(sp: _SideProblem, delta: float, grid: FloatArray) -> _SideFit:
    """Profile the (numpy) optimum over log vs: grid, then bounded refinement."""
    lg = np.log(grid)
    vals = np.array([sp.profile(float(v), delta)[0] for v in grid])
    k = int(np.argmin(vals))
    at_edge = k in (0, grid.size - 1)
    lo = lg[max(k - 1, 0)]
    hi = lg[min(k + 1, grid.size - 1)]
    best_lv, best_val = lg[k], vals[k]
    if hi > lo:
        res = minimize_scalar(
            lambda lv: sp.profile(float(np.exp(lv)), delta)[0],
            bounds=(lo, hi),
            method="bounded",
            options={"xatol": 1e-5},
        )
        if res.fun <= best_val:
            best_lv, best_val = float(res.x), float(res.fun)
    vs = float(np.exp(best_lv))
    obj, th = sp.profile(vs, delta)
    return _side_fit(sp, th, vs, obj, at_edge)


def _final_side(sp: _SideProblem, delta: float, sf: _SideFit) -> _SideFit:
    """The cvxpy solve at the selected vs (the reported estimate)."""
    obj, th = sp.solve(sf.vs, delta)
    return _side_fit(sp, th, sf.vs, obj, sf.at_edge)


def _side_jacobian(a: FloatArray, fc: float, fs: float, vs: float, s2: float,
                   delta: float) -> tuple[FloatArray, FloatArray]:
    """Model magnitude and its Jacobian w.r.t. (fc, fs, vs, sigma2, delta)."""
    ratio = a / vs
    pw = ratio**delta
    e = np.exp(-pw)
    model = fc + (fs - fc) * e + s2 * a
    with np.errstate(divide="ignore", invalid="ignore"):
        d_delta = -(fs - fc) * e * pw * np.where(ratio > 0, np.log(ratio), 0.0)
    jac = np.column_stack(
        [1.0 - e, e, (fs - fc) * e * pw * delta / vs, a, d_delta]
    )
    return model, jac


class StaticFrictionFit:
    """Estimator of the steady-state friction map from constant-velocity data.

    Parameters
    ----------
    asymmetric : bool
        Fit each velocity side separately (Fc, Fs, vs, σ2 per side; δ shared).
    robust : bool
        Use the Huber loss instead of squares (robust to gross outliers). It is started from
        a least-absolute-deviations fit; the residual scale is the MAD of the residuals,
        re-estimated until it settles.
    huber_threshold : float
        Huber threshold in units of the robust residual scale (default 1.345, 95 %
        efficiency for Gaussian noise).
    delta : float
        Stribeck exponent δ (fixed unless ``fit_delta``), default 2.
    fit_delta : bool
        Also estimate δ (grid 0.5 … 4 and bounded refinement).
    vs_guess : float, optional
        Centre of the log grid for vs [m/s or rad/s]; default: the grid spans the measured
        |v| range.
    grid_points : int
        Points of the vs log grid (default 25).
    grid_decades : float
        Half-width of the grid around ``vs_guess`` in decades (default 1.5).
    min_points_per_side : int
        Minimum number of points on each velocity side (default 5).
    bootstrap : int
        If > 0, number of pairs-bootstrap refits; the standard errors are then a robust
        bootstrap spread (default 0: Jacobian standard errors). Resamples whose fit fails,
        whose vs (or δ) is at the edge of the grid or vs below the slowest speed they kept,
        or that put a parameter on a bound, are discarded unless the fit of the full data
        does the same (they did not resolve the Stribeck term, e.g. because they dropped the slowest
        runs); the spread of the others is the scaled MAD
        1.4826·median|θ* − median θ*|. How many were discarded, and why, is in
        ``bootstrap_info_`` (and the fit JSON), and a warning says so.
    random_state : int, optional
        Seed of the bootstrap.
    solver : str, optional
        cvxpy solver name; default: the first installed of CLARABEL, ECOS, OSQP, SCS.
    units : mapping, optional
        Unit labels ``{"velocity": ..., "force": ...}`` for results (default rad/s, N·m).

    Attributes
    ----------
    params_ : StaticFrictionParams
    stderr_ : dict of str to float
    residuals_ : ndarray
        ``force − F_ss(velocity)`` [N or N·m].
    bootstrap_info_ : dict or None
        Resample counts of the bootstrap (see ``bootstrap``); ``None`` without one.
    result_ : StaticFrictionResult

    Examples
    --------
    >>> import numpy as np
    >>> v = np.concatenate([-np.geomspace(1e-3, 1, 15), np.geomspace(1e-3, 1, 15)])
    >>> truth = StaticFrictionParams(fc=1.0, fs=1.5, vs=0.01, sigma2=0.4)
    >>> fit = StaticFrictionFit().fit({"velocity": v, "force": truth.steady_state(v)})
    >>> round(fit.params_.fs, 3)
    1.5
    """

    def __init__(
        self,
        *,
        asymmetric: bool = False,
        robust: bool = False,
        huber_threshold: float = 1.345,
        delta: float = 2.0,
        fit_delta: bool = False,
        vs_guess: float | None = None,
        grid_points: int = 25,
        grid_decades: float = 1.5,
        min_points_per_side: int = 5,
        bootstrap: int = 0,
        random_state: int | None = None,
        solver: str | None = None,
        units: Mapping[str, str] | None = None,
    ) -> None:
        self.asymmetric = asymmetric
        self.robust = robust
        self.huber_threshold = huber_threshold
        self.delta = delta
        self.fit_delta = fit_delta
        self.vs_guess = vs_guess
        self.grid_points = grid_points
        self.grid_decades = grid_decades
        self.min_points_per_side = min_points_per_side
        self.bootstrap = bootstrap
        self.random_state = random_state
        self.solver = solver
        self.units = units

    # ---------------------------------------------------------------------------------
    def _check_options(self) -> None:
        positive("huber_threshold", self.huber_threshold)
        positive("delta", self.delta)
        if self.vs_guess is not None:
            positive("vs_guess", self.vs_guess)
        positive("grid_decades", self.grid_decades)
        for name in ("grid_points", "min_points_per_side", "bootstrap"):
            val = getattr(self, name)
            if not isinstance(val, int) or isinstance(val, bool) or val < 0:
                raise ValueError(f"{name} must be a non-negative integer, got {val!r}")
        if self.grid_points < 3:
            raise ValueError(f"grid_points must be >= 3, got {self.grid_points}")
        if self.min_points_per_side < 4:
            raise ValueError(
                f"min_points_per_side must be >= 4 (4 parameters per side), got "
                f"{self.min_points_per_side}"
            )

    def _validate(self, data: MeasuredData) -> tuple[FloatArray, FloatArray]:
        v = data["velocity"]
        f = data["force"]
        zero = np.flatnonzero(v == 0)
        if zero.size:
            raise DataError(
                f"{data.where('velocity')}: {data.row(int(zero[0]))} has zero velocity "
                f"({zero.size} such rows); a static map needs constant non-zero velocities"
            )
        npos, nneg = int(np.sum(v > 0)), int(np.sum(v < 0))
        need = self.min_points_per_side
        if self.asymmetric:
            for name, cnt in (("positive", npos), ("negative", nneg)):
                if cnt < need:
                    raise DataError(
                        f"{data.where('velocity')}: only {cnt} point(s) with {name} velocity; "
                        f"an asymmetric fit needs at least {need} on each side"
                    )
        elif npos + nneg < need:
            raise DataError(
                f"{data.where('velocity')}: only {npos + nneg} point(s); the fit needs at "
                f"least {need}"
            )
        if self.fit_delta:
            for name, sel in (("positive", v > 0), ("negative", v < 0)):
                if sel.any() and np.unique(np.abs(v[sel])).size < 3:
                    raise DataError(
                        f"{data.where('velocity')}: fewer than 3 distinct {name} speeds"
                    )
        return v, f

    def _grid(self, a: FloatArray) -> FloatArray:
        if self.vs_guess is not None:
            c = math.log10(self.vs_guess)
            return np.logspace(c - self.grid_decades, c + self.grid_decades, self.grid_points)
        lo, hi = float(np.min(a)), float(np.max(a))
        if hi <= lo * 1.0001:
            hi = lo * 10.0
        return np.geomspace(lo / 3.0, hi, self.grid_points)

    def _fit_core(self, v: FloatArray, f: FloatArray, solver: str) -> tuple[
        StaticFrictionParams, list[tuple[NDArray[np.bool_], _SideFit]], float, list[float],
        bool,
    ]:
        """Point estimate: params, per-side (mask, fit), shared δ, robust residual scales,
        and whether δ is at the edge of its grid (``fit_delta``)."""
        if self.asymmetric:
            masks = [v > 0, v < 0]
        else:
            masks = [np.ones(v.size, bool)]
        problems = []
        for m in masks:
            a = np.abs(v[m])
            y = np.sign(v[m]) * f[m]
            scale = float(np.max(np.abs(y))) or 1.0
            problems.append((m, a, y, scale))

        cache: dict[tuple[int, str, float], _SideProblem] = {}

        def side_problem(k: int, loss: str, rs: float) -> _SideProblem:
            if (k, loss, rs) not in cache:
                _m, a, y, scale = problems[k]
                cache[(k, loss, rs)] = _SideProblem(
                    a, y, loss=loss, huber_m=self.huber_threshold, solver=solver,
                    scale=scale, robust_scale=rs,
                )
            return cache[(k, loss, rs)]

        def side_fits(delta: float, loss: str, rscales: list[float]) -> list[_SideFit]:
            return [
                _profile_side(side_problem(k, loss, rs), delta, self._grid(problems[k][1]))
                for k, rs in enumerate(rscales)
            ]

        delta_edge = [False]

        def best_delta(loss: str, rscales: list[float]) -> tuple[float, list[_SideFit]]:
            """δ and the per-side profile optima (numpy solver)."""
            if not self.fit_delta:
                return self.delta, side_fits(self.delta, loss, rscales)
            grid = np.array([0.5, 0.75, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0])
            vals = [sum(s.objective for s in side_fits(d, loss, rscales)) for d in grid]
            k = int(np.argmin(vals))
            delta_edge[0] = k in (0, grid.size - 1)
            lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
            res = minimize_scalar(
                lambda d: sum(s.objective for s in side_fits(float(d), loss, rscales)),
                bounds=(lo, hi), method="bounded", options={"xatol": 1e-3},
            )
            d = float(res.x) if res.fun <= vals[k] else float(grid[k])
            return d, side_fits(d, loss, rscales)

        def final(loss: str, rscales: list[float], delta: float,
                  fits: list[_SideFit]) -> list[_SideFit]:
            """cvxpy solves at the selected vs (and δ): the reported estimate."""
            return [
                _final_side(side_problem(k, loss, rs), delta, sf)
                for k, (rs, sf) in enumerate(zip(rscales, fits, strict=True))
            ]

        ones = [1.0] * len(problems)
        robust_scales = [p[3] for p in problems]
        if not self.robust:
            delta, fits = best_delta("ls", ones)
            fits = final("ls", ones, delta, fits)
        else:
            # Huber with the MAD scale of the current fit, iterated; the start is the
            # least-absolute-deviations fit (insensitive to gross outliers), whose residual
            # MAD is the first scale. vs (and δ) are profiled with the numpy solver of each
            # loss; the L1 start and the final Huber estimate are cvxpy solves at the
            # selected vs.
            rscales = ones
            delta, robust_fits = best_delta("l1", rscales)
            robust_fits = final("l1", rscales, delta, robust_fits)
            huber_scales = rscales
            for it in range(6):
                new = []
                for (_m, a, y, scale), sf in zip(problems, robust_fits, strict=True):
                    model, _ = _side_jacobian(a, sf.fc, sf.fs, sf.vs, sf.sigma2, delta)
                    new.append(_residual_scale(a, y, (y - model) / scale))
                done = it > 0 and all(
                    abs(a_ - b_) <= 0.05 * b_ for a_, b_ in zip(new, rscales, strict=True)
                )
                rscales = new
                if done:
                    break
                huber_scales = rscales
                delta, robust_fits = best_delta("huber", huber_scales)
            fits = final("huber", huber_scales, delta, robust_fits)
            robust_scales = [rs * p[3] for rs, p in zip(rscales, problems, strict=True)]
        fp, fn = fits[0], fits[-1]
        neg: dict[str, float | None] = {
            "fc_neg": None, "fs_neg": None, "vs_neg": None, "sigma2_neg": None
        }
        if self.asymmetric:
            neg = {"fc_neg": fn.fc, "fs_neg": fn.fs, "vs_neg": fn.vs, "sigma2_neg": fn.sigma2}
        params = StaticFrictionParams(
            fc=fp.fc, fs=max(fp.fs, 1e-300), vs=fp.vs, sigma2=fp.sigma2, delta=delta, **neg
        )
        sides = [(m, sf) for (m, *_), sf in zip(problems, fits, strict=True)]
        return params, sides, delta, robust_scales, delta_edge[0]

    def fit(self, data: MeasuredData | Mapping[str, ArrayLike]) -> StaticFrictionFit:
        """Fit the map to ``data`` with signals ``velocity`` [m/s|rad/s] and ``force`` [N|N·m].

        Returns
        -------
        self
        """
        self._check_options()
        md = as_measured(data, ("velocity", "force"))
        v, f = self._validate(md)
        solver = pick_solver(self.solver)
        params, sides, delta, rscales, delta_at_edge = self._fit_core(v, f, solver)
        if delta_at_edge:
            warn(
                f"static fit: delta = {delta:.4g} is at the edge of its search grid "
                "(0.5 … 4); the data may not resolve the Stribeck exponent (fix delta)"
            )
        for _m, sf in sides:
            if sf.at_edge:
                warn(
                    f"static fit: vs = {sf.vs:.4g} is at the edge of the search grid; the data "
                    "may not resolve the Stribeck velocity (give vs_guess or more low speeds)"
                )
        model = params.steady_state(v)
        resid = f - model
        # Jacobian of the full nonlinear model, columns per side (+ shared delta)
        names: list[str] = []
        cols: list[FloatArray] = []
        for k, (m, sf) in enumerate(sides):
            a = np.abs(v[m])
            _, jac = _side_jacobian(a, sf.fc, sf.fs, sf.vs, sf.sigma2, delta)
            sgn = np.sign(v[m])
            suffix = "_neg" if k == 1 else ""
            for j, key in enumerate(_SIDE_KEYS):
                col = np.zeros(v.size)
                col[m] = sgn * jac[:, [0, 1, 2, 3][j]]
                cols.append(col)
                names.append(key + suffix)
            if self.fit_delta:
                if k == 0:
                    cols.append(np.zeros(v.size))
                    names.append("delta")
                cols[names.index("delta")][m] = sgn * jac[:, 4]
        J = np.column_stack(cols)
        weights = None
        if self.robust:
            weights = np.ones(v.size)
            for (m, _sf), rs in zip(sides, rscales, strict=True):
                u = np.abs(resid[m]) / (rs * self.huber_threshold)
                weights[m] = np.where(u <= 1.0, 1.0, 1.0 / np.maximum(u, 1e-300))
        cov = covariance_from_jacobian(J, resid, weights)
        stderr = {n: float(math.sqrt(cov[i, i])) for i, n in enumerate(names)}
        if not all(math.isfinite(s) for s in stderr.values()):
            warn("static fit: some parameters are not identifiable from these data "
                 "(singular Jacobian); their standard errors are reported as infinite")
        boot_info: dict[str, Any] | None = None
        if self.bootstrap > 0:
            stderr, boot_info = self._bootstrap(v, f, solver, names, sides, delta_at_edge)
        self.bootstrap_info_ = boot_info
        for key in ("vs", "vs_neg"):
            if key in stderr and stderr[key] > 0.5 * params.to_dict()[key]:
                warn(
                    f"static fit: {key} = {params.to_dict()[key]:.4g} ± {stderr[key]:.2g} is "
                    "poorly determined; measure more speeds around and below it"
                )
        metrics = fit_metrics(f, resid)
        self.params_ = params
        self.stderr_ = stderr
        self.residuals_ = resid
        self.result_ = StaticFrictionResult(
            params=params,
            stderr=stderr,
            velocity=v.copy(),
            force=f.copy(),
            residuals=resid,
            rmse=metrics["rmse"],
            r2=metrics["r2"],
            n=int(metrics["n"]),
            robust=self.robust,
            units=dict(self.units or {"velocity": "rad/s", "force": "N·m"}),
            bootstrap=boot_info,
        )
        return self

    def _bootstrap(self, v: FloatArray, f: FloatArray, solver: str, names: list[str],
                   full_sides: list[tuple[NDArray[np.bool_], _SideFit]],
                   full_delta_edge: bool) -> tuple[dict[str, float], dict[str, Any]]:
        """Pairs-bootstrap spread of the parameters and a summary of the resamples.

        A resample is *discarded* when its fit fails (solver error, or a side keeps fewer
        distinct speeds than the 4 parameters of a side), or, unless the fit of the full
        data does the same, when its vs (or δ) lands at the edge of the search grid, when it
        puts a parameter on a bound (Fc = 0, Fs = Fc or σ2 = 0), or when its vs falls below
        the slowest speed it kept: those resamples did not resolve the Stribeck term
        (typically they dropped the slowest runs) and their Fs, vs are extrapolated or
        arbitrary. The spread of the others is the scaled MAD,
        1.4826·median|θ* − median θ*| (the standard deviation for normal data, unaffected by
        a minority of wild values).
        """
        rng = np.random.default_rng(self.random_state)
        idx_sides = [np.flatnonzero(v > 0), np.flatnonzero(v < 0)]
        full_bound = [sf.at_bound for _m, sf in full_sides]
        full_edge = [sf.at_edge for _m, sf in full_sides]
        full_resolved = [sf.vs >= float(np.min(np.abs(v[m]))) for m, sf in full_sides]
        counts = {"failed": 0, "grid_edge": 0, "bound": 0, "below_data": 0}
        samples = []
        for _ in range(self.bootstrap):
            if self.asymmetric:
                idx = np.concatenate([rng.choice(s, s.size) for s in idx_sides])
            else:
                idx = rng.choice(v.size, v.size)
            vb, fb = v[idx], f[idx]
            masks = [vb > 0, vb < 0] if self.asymmetric else [np.ones(vb.size, bool)]
            if any(np.unique(np.abs(vb[m])).size < 4 for m in masks):
                counts["failed"] += 1
                continue
            try:
                p, sides, _d, _s, d_edge = self._fit_core(vb, fb, solver)
            except (FloatingPointError, ValueError, np.linalg.LinAlgError):
                counts["failed"] += 1
                continue
            if (d_edge and not full_delta_edge) or any(
                sf.at_edge and not fe for (_m, sf), fe in zip(sides, full_edge, strict=True)
            ):
                counts["grid_edge"] += 1
                continue
            if any(sf.at_bound and not fb_ for (_m, sf), fb_ in
                   zip(sides, full_bound, strict=True)):
                counts["bound"] += 1
                continue
            if any(ok and sf.vs < float(np.min(np.abs(vb[m]))) for (m, sf), ok in
                   zip(sides, full_resolved, strict=True)):
                counts["below_data"] += 1
                continue
            d = p.to_dict()
            samples.append([d[n] for n in names])
        arr = np.asarray(samples, float).reshape(-1, len(names))
        used = arr.shape[0]
        discarded = self.bootstrap - used
        info: dict[str, Any] = {
            "resamples": self.bootstrap, "used": used, "discarded": discarded, **counts,
            "spread": "scaled MAD",
        }
        if used < 2:
            warn(f"static fit: only {used} of {self.bootstrap} bootstrap resamples gave a "
                 "usable fit; the bootstrap standard errors are reported as infinite",
                 stacklevel=4)
            return {n: math.inf for n in names}, info
        if discarded:
            why = ", ".join(f"{c} {k.replace('_', ' ')}" for k, c in counts.items() if c)
            warn(f"static fit: {discarded} of {self.bootstrap} bootstrap resamples discarded "
                 f"({why}); the standard errors are the scaled MAD of the {used} others",
                 stacklevel=4)
        med = np.median(arr, axis=0)
        mad = 1.4826 * np.median(np.abs(arr - med), axis=0)
        return {n: float(mad[i]) for i, n in enumerate(names)}, info

    def predict(self, velocity: ArrayLike) -> FloatArray:
        """Fitted steady-state friction at ``velocity``."""
        if not hasattr(self, "params_"):
            raise ValueError("StaticFrictionFit is not fitted yet: call fit(data) first")
        return self.params_.steady_state(velocity)
