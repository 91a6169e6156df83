"""Fit of the steady-state (Stribeck) friction map to constant-velocity data.

Model (per velocity side when asymmetric)::

    F_ss(v) = sign(v) g(v) + sigma2 v,     g(v) = Fc + (Fs - Fc) exp(-|v / vs|**delta)

For fixed ``vs`` (and ``delta``) the model is linear in ``(Fc, Fs - Fc, sigma2)``: that
constrained least-squares problem (``Fs >= Fc >= 0``, ``sigma2 >= 0``), optionally with the
Huber loss for robustness to outliers, is convex. ``vs`` is found by profiling its optimum on
a log grid and refining with a bounded scalar minimisation (``delta`` likewise, in an outer
loop, when ``fit_delta=True``). The many profile evaluations use a numpy/scipy solver of
the same convex problem (the kernels of :mod:`smcdesign.identification._robust_ls`: exact
non-negative least squares of the 3×3 reduced problem; a safeguarded Newton /
iteratively-reweighted iteration for the Huber loss; a HiGHS linear programme, or IRLS for
large n, for the L1 start), and the estimate at the selected vs is the cvxpy solution of the
full problem — so a robust fit of 10⁴ points takes about a second instead of a cvxpy solve
of the n-residual Huber problem per profile point. Standard errors come from the Jacobian of
the full nonlinear model at the optimum (or from a robust pairs bootstrap on request, see
:func:`smcdesign.identification.uncertainty.pairs_bootstrap`).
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

from smcdesign._core.validate import nonnegative, positive
from smcdesign.errors import DataError
from smcdesign.friction import StribeckSide, steady_state_map, stribeck
from smcdesign.friction.lugre import LuGreParams
from smcdesign.identification._common import (
    VERSION,
    FitSolverError,
    fit_metrics,
    new_figure,
    pick_solver,
    read_fit_json,
    save_or_return,
    warn,
    write_json,
)
from smcdesign.identification._robust_ls import (
    _L1_LP_MAX_N,
    _huber,
    _huber_nnls,
    _lad_lp,
    _residual_scale,
    _smoothed_l1_nnls,
    _weighted_nnls,
)
from smcdesign.identification.base import (
    Estimator,
    FitResult,
    Integer,
    Real,
    check_is_fitted,
)
from smcdesign.identification.data import MeasuredData
from smcdesign.identification.uncertainty import (
    BootstrapResult,
    covariance_from_jacobian,
    pairs_bootstrap,
    stderr_from_covariance,
)

__all__ = ["StaticFrictionParams", "StaticFrictionResult", "StaticFrictionFit"]

FloatArray = NDArray[np.float64]

_SIDE_KEYS = ("fc", "fs", "vs", "sigma2")
#: cvxpy statuses of a final solve that are accepted (anything else raises); only
#: ``"optimal"`` counts as converged.
_ACCEPTED_STATUS = ("optimal", "optimal_inaccurate")
#: Iterations of the robust residual scale (MAD of the current Huber fit).
_SCALE_ITERATIONS = 6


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
        pos, neg = (StribeckSide(*self.side(negative)) for negative in (False, True))
        return steady_state_map(v, pos, neg, self.delta)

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
class StaticFrictionResult(FitResult):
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
    success : bool
        Whether every final cvxpy solve (one per side, at the selected vs) returned
        ``optimal`` and, for a robust fit, the residual-scale iteration settled. False when a
        solver stopped early with ``optimal_inaccurate`` (iteration limit or reduced
        accuracy) or the scale had not settled after its iterations.
    message : str
        The solver, the status of each side's solve, and the reason of a failure.
    covariance : ndarray or None
        In the order of the ``stderr`` keys (:attr:`param_names`): the Gauss-Newton
        covariance ``s² (Jᵀ W J)⁻¹`` of the full nonlinear model (Huber weights when
        robust; ``inf`` where the Jacobian is singular), or with a bootstrap the scaled MAD
        of each parameter combined with the correlation of the used resamples (``None``
        when fewer than two resamples were usable).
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
        """The fit JSON structure (``covariance`` rows/columns in the ``stderr`` key order)."""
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
        out.update(self._status_dict())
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
class _SideProblem:
    """Constrained LS / L1 / Huber fit in (Fc, Fs−Fc, σ2) for given vs, δ.

    Data: ``a = |v| > 0``, ``y = sign(v) F`` (magnitudes); the constraints are
    ``Fc, Fs − Fc, σ2 >= 0``. Columns are scaled to unit norm for conditioning and the
    residuals are in units of ``scale`` (and of ``robust_scale`` inside the Huber loss):
    objectives ``Σ r²``, ``Σ |r|`` or ``Σ huber(r / s, M)``.

    Two solvers of the same convex problem:

    * :meth:`profile` — numpy (the kernels of :mod:`~smcdesign.identification._robust_ls`),
      used for the many evaluations of the vs (δ) search: plain LS exactly (3×3 normal
      equations, or a QR reduction when they are ill-conditioned, then an exact
      non-negative solve by support enumeration); Huber by a safeguarded Newton iteration on
      its piecewise-quadratic model, falling back to iteratively reweighted least squares
      steps (weights ``min(1, M / |r|)``, majorise-minimise), so the objective decreases
      monotonically to the Huber optimum; L1 exactly as a linear programme (scipy/HiGHS) up
      to ``_L1_LP_MAX_N`` points, above that by IRLS with weights ``1 / max(|r|, ε)`` (an
      ε-smoothed L1; it only *locates* vs).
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
        e = stribeck(self.a, 0.0, 1.0, vs, delta)  # the Stribeck term's shape, exp(-|a/vs|^δ)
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
        return _smoothed_l1_nnls(Xs, ys, th)

    # -- cvxpy: final solves --------------------------------------------------------------
    def solve(self, vs: float, delta: float) -> tuple[float, FloatArray]:
        """Optimal objective and (Fc, Fs−Fc, σ2) in data units (cvxpy)."""
        obj, th, _status = self.solve_status(vs, delta)
        return obj, th

    def solve_status(self, vs: float, delta: float) -> tuple[float, FloatArray, str]:
        """:meth:`solve` and the cvxpy status (``"optimal"`` or ``"optimal_inaccurate"``).

        The problem is built with constant data: it is solved once per fit stage, and
        compiling a DPP version (``cp.Parameter`` design matrix) of the n-residual Huber
        problem costs far more (seconds at n = 5000) than building it afresh (≈ 0.1 s).
        Raises :class:`~smcdesign.errors.SolverError` (also a ``FloatingPointError``) for
        any other status.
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
        if theta.value is None or prob.status not in _ACCEPTED_STATUS:
            raise FitSolverError(
                f"static fit: cvxpy/{self.solver} failed at vs={vs:g} ({prob.status})"
            )
        th = np.maximum(np.asarray(theta.value, float), 0.0) / norms * self.scale
        return self._objective((X @ th - self.y) / self.scale), th, str(prob.status)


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
    #: cvxpy status of the final solve ("profile" for a numpy profile optimum)
    status: str = "profile"


def _side_fit(sp: _SideProblem, th: FloatArray, vs: float, obj: float,
              at_edge: bool, status: str = "profile") -> _SideFit:
    # a constraint is active when its term contributes < 1e-6 of the largest |force| (the
    # solvers return tiny positive values rather than exact zeros)
    contrib = np.abs(th) * np.array([1.0, 1.0, float(np.max(sp.a))])
    return _SideFit(
        fc=float(th[0]), fs=float(th[0] + th[1]), vs=vs, sigma2=float(th[2]),
        objective=obj, at_edge=at_edge, at_bound=bool(np.any(contrib <= 1e-6 * sp.scale)),
        status=status,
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
    obj, th, status = sp.solve_status(sf.vs, delta)
    return _side_fit(sp, th, sf.vs, obj, sf.at_edge, status)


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


@dataclass(frozen=True)
class _CoreFit:
    """Point estimate of :meth:`StaticFrictionFit._fit_core`.

    ``sides``: per side the row mask and the final fit; ``robust_scales``: the Huber residual
    scale of each side in data units (the largest |force| without ``robust``);
    ``delta_at_edge``: δ at the edge of its grid (``fit_delta``); ``scale_settled``: whether
    the robust residual scale settled (always True without ``robust``).
    """

    params: StaticFrictionParams
    sides: list[tuple[NDArray[np.bool_], _SideFit]]
    delta: float
    robust_scales: list[float]
    delta_at_edge: bool
    scale_settled: bool


class StaticFrictionFit(Estimator):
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
        Also carries ``success``, ``message`` and ``covariance``.

    Reading a fitted attribute before :meth:`fit` raises
    :class:`~smcdesign.identification.base.NotFittedError`.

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

    _signals = ("velocity", "force")
    _options = {
        "huber_threshold": Real(),
        "delta": Real(),
        "vs_guess": Real(optional=True),
        "grid_decades": Real(),
        "grid_points": Integer(3),
        "min_points_per_side": Integer(4, note=" (4 parameters per side)"),
        "bootstrap": Integer(0),
    }
    _extra_fitted = {"bootstrap_info_": "bootstrap"}

    # ---------------------------------------------------------------------------------
    def fit(self, data: MeasuredData | Mapping[str, ArrayLike], *,
            force: bool = False) -> StaticFrictionFit:
        """Fit the map to ``data`` with signals ``velocity`` [m/s|rad/s] and ``force`` [N|N·m].

        Data and estimate must pass the plausibility checks of
        :mod:`~smcdesign.identification.sanity` (enough distinct speeds on each side, a
        friction with the sign of the velocity, not all zero, no value beyond ±1e12, no
        map on its bounds), else :class:`~smcdesign.errors.FitError` says why; with
        ``force=True`` each such reason is warned instead and listed in ``forced_``.

        Returns
        -------
        self
        """
        from smcdesign.identification import sanity

        guard = sanity.FitGuard("static fit", force)
        md = guard.before(self, data, sanity.static_data_problems)
        super().fit(md)
        guard.after(self, sanity.static_result_problems)
        return self

    def _validate(self, data: MeasuredData) -> None:
        v = data["velocity"]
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

    def _grid(self, a: FloatArray) -> FloatArray:
        if self.vs_guess is not None:
            c = math.log10(self.vs_guess)
            return np.logspace(c - self.grid_decades, c + self.grid_decades, self.grid_points)
        lo, hi = float(np.min(a)), float(np.max(a))
        if hi <= lo * 1.0001:
            hi = lo * 10.0
        return np.geomspace(lo / 3.0, hi, self.grid_points)

    def _fit_core(self, v: FloatArray, f: FloatArray, solver: str) -> _CoreFit:
        """Point estimate of the map (see :class:`_CoreFit`)."""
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
        settled = True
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
            settled = False
            for it in range(_SCALE_ITERATIONS):
                new = []
                for (_m, a, y, scale), sf in zip(problems, robust_fits, strict=True):
                    model, _ = _side_jacobian(a, sf.fc, sf.fs, sf.vs, sf.sigma2, delta)
                    new.append(_residual_scale(a, y, (y - model) / scale))
                settled = it > 0 and all(
                    abs(a_ - b_) <= 0.05 * b_ for a_, b_ in zip(new, rscales, strict=True)
                )
                rscales = new
                if settled:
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
        return _CoreFit(params, sides, delta, robust_scales, delta_edge[0], settled)

    def _fit(self, data: MeasuredData) -> StaticFrictionResult:
        v = data["velocity"]
        f = data["force"]
        solver = pick_solver(self.solver)
        core = self._fit_core(v, f, solver)
        params, sides, delta = core.params, core.sides, core.delta
        if core.delta_at_edge:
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
                col[m] = sgn * jac[:, j]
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
            for (m, _sf), rs in zip(sides, core.robust_scales, strict=True):
                u = np.abs(resid[m]) / (rs * self.huber_threshold)
                weights[m] = np.where(u <= 1.0, 1.0, 1.0 / np.maximum(u, 1e-300))
        jac_cov = covariance_from_jacobian(J, resid, weights)
        stderr = stderr_from_covariance(jac_cov, names)
        cov: FloatArray | None = jac_cov
        if not all(math.isfinite(s) for s in stderr.values()):
            warn("static fit: some parameters are not identifiable from these data "
                 "(singular Jacobian); their standard errors are reported as infinite")
        boot_info: dict[str, Any] | None = None
        if self.bootstrap > 0:
            boot = self._bootstrap(v, f, solver, names, core)
            stderr, cov, boot_info = boot.stderr, boot.covariance, boot.info
        for key in ("vs", "vs_neg"):
            if key in stderr and stderr[key] > 0.5 * params.to_dict()[key]:
                warn(
                    f"static fit: {key} = {params.to_dict()[key]:.4g} ± {stderr[key]:.2g} is "
                    "poorly determined; measure more speeds around and below it"
                )
        success, message = self._status(solver, core)
        metrics = fit_metrics(f, resid)
        return StaticFrictionResult(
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
            success=success,
            message=message,
            covariance=cov,
        )

    def _status(self, solver: str, core: _CoreFit) -> tuple[bool, str]:
        """``success`` and ``message`` from the final solves and the scale iteration."""
        labels = ["positive side", "negative side"] if self.asymmetric else ["map"]
        solves = ", ".join(f"{lab}: {sf.status}" for lab, (_m, sf) in
                           zip(labels, core.sides, strict=True))
        inaccurate = [lab for lab, (_m, sf) in zip(labels, core.sides, strict=True)
                      if sf.status != "optimal"]
        loss = "Huber" if self.robust else "least-squares"
        if inaccurate:
            return False, (
                f"cvxpy/{solver} stopped before converging ({solves}): the {loss} estimate of "
                f"the {' and '.join(inaccurate)} is approximate"
            )
        if not core.scale_settled:
            return False, (
                f"the robust residual scale did not settle within {_SCALE_ITERATIONS} "
                f"iterations (cvxpy/{solver}: {solves})"
            )
        return True, f"converged: {loss} fit, cvxpy/{solver} ({solves})"

    def _bootstrap(self, v: FloatArray, f: FloatArray, solver: str, names: list[str],
                   full: _CoreFit) -> BootstrapResult:
        """Pairs-bootstrap spread of the parameters and a summary of the resamples.

        A resample is *discarded* when its fit fails (solver error, or a side keeps fewer
        distinct speeds than the 4 parameters of a side), or, unless the fit of the full
        data does the same, when its vs (or δ) lands at the edge of the search grid, when it
        puts a parameter on a bound (Fc = 0, Fs = Fc or σ2 = 0), or when its vs falls below
        the slowest speed it kept: those resamples did not resolve the Stribeck term
        (typically they dropped the slowest runs) and their Fs, vs are extrapolated or
        arbitrary. The spread of the others is the scaled MAD,
        1.4826·median|θ* − median θ*| (the standard deviation for normal data, unaffected by
        a minority of wild values); see :func:`~smcdesign.identification.uncertainty.
        pairs_bootstrap`.
        """
        full_bound = [sf.at_bound for _m, sf in full.sides]
        full_edge = [sf.at_edge for _m, sf in full.sides]
        full_resolved = [sf.vs >= float(np.min(np.abs(v[m]))) for m, sf in full.sides]

        def refit(idx: NDArray[np.intp]) -> list[float] | str:
            vb, fb = v[idx], f[idx]
            masks = [vb > 0, vb < 0] if self.asymmetric else [np.ones(vb.size, bool)]
            if any(np.unique(np.abs(vb[m])).size < 4 for m in masks):
                return "failed"
            try:
                c = self._fit_core(vb, fb, solver)
            except (FloatingPointError, ValueError, np.linalg.LinAlgError):
                return "failed"
            if (c.delta_at_edge and not full.delta_at_edge) or any(
                sf.at_edge and not fe for (_m, sf), fe in zip(c.sides, full_edge, strict=True)
            ):
                return "grid_edge"
            if any(sf.at_bound and not fb_ for (_m, sf), fb_ in
                   zip(c.sides, full_bound, strict=True)):
                return "bound"
            if any(ok and sf.vs < float(np.min(np.abs(vb[m]))) for (m, sf), ok in
                   zip(c.sides, full_resolved, strict=True)):
                return "below_data"
            d = c.params.to_dict()
            return [d[n] for n in names]

        if self.asymmetric:
            strata = [np.flatnonzero(v > 0), np.flatnonzero(v < 0)]
        else:
            strata = [np.arange(v.size)]
        boot = pairs_bootstrap(
            refit, strata, names, self.bootstrap, np.random.default_rng(self.random_state),
            ("failed", "grid_edge", "bound", "below_data"),
        )
        info = boot.info
        used, discarded = info["used"], info["discarded"]
        if used < 2:
            warn(f"static fit: only {used} of {self.bootstrap} bootstrap resamples gave a "
                 "usable fit; the bootstrap standard errors are reported as infinite")
        elif discarded:
            why = ", ".join(f"{info[k]} {k.replace('_', ' ')}"
                            for k in ("failed", "grid_edge", "bound", "below_data") if info[k])
            warn(f"static fit: {discarded} of {self.bootstrap} bootstrap resamples discarded "
                 f"({why}); the standard errors are the scaled MAD of the {used} others")
        return boot

    def predict(self, velocity: ArrayLike) -> FloatArray:
        """Fitted steady-state friction at ``velocity``."""
        check_is_fitted(self, ("params_",))
        return self.params_.steady_state(velocity)
