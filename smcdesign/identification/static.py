"""Fit of the steady-state (Stribeck) friction map to constant-velocity data.

Model (per velocity side when asymmetric)::

    F_ss(v) = sign(v) g(v) + sigma2 v,     g(v) = Fc + (Fs - Fc) exp(-|v / vs|**delta)

For fixed ``vs`` (and ``delta``) the model is linear in ``(Fc, Fs - Fc, sigma2)``: that
constrained least-squares problem (``Fs >= Fc >= 0``, ``sigma2 >= 0``) is solved with cvxpy,
optionally with the Huber loss for robustness to outliers. ``vs`` is found by profiling that
optimum on a log grid and refining with a bounded scalar minimisation (``delta`` likewise,
in an outer loop, when ``fit_delta=True``). Standard errors come from the Jacobian of the full
nonlinear model at the optimum (or from a bootstrap on request).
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


def _pos(name: str, value: float, *, allow_zero: bool) -> None:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    if value < 0 or (value == 0 and not allow_zero):
        raise ValueError(f"{name} must be {'>=' if allow_zero else '>'} 0, got {value!r}")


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
        _pos("fc", self.fc, allow_zero=True)
        _pos("fs", self.fs, allow_zero=False)
        _pos("vs", self.vs, allow_zero=False)
        _pos("sigma2", self.sigma2, allow_zero=True)
        _pos("delta", self.delta, allow_zero=False)
        neg = (self.fc_neg, self.fs_neg, self.vs_neg, self.sigma2_neg)
        if any(v is None for v in neg) and any(v is not None for v in neg):
            raise ValueError("give all of fc_neg, fs_neg, vs_neg, sigma2_neg or none of them")
        if self.fs < self.fc:
            raise ValueError(f"fs must be >= fc, got fs={self.fs!r} < fc={self.fc!r}")
        if self.fc_neg is not None:
            _pos("fc_neg", self.fc_neg, allow_zero=True)
            _pos("fs_neg", float(self.fs_neg), allow_zero=False)  # type: ignore[arg-type]
            _pos("vs_neg", float(self.vs_neg), allow_zero=False)  # type: ignore[arg-type]
            _pos("sigma2_neg", float(self.sigma2_neg), allow_zero=True)  # type: ignore[arg-type]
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
    """Constrained (optionally Huber) LS in (Fc, Fs−Fc, σ2) for given vs, δ; cvxpy-backed.

    Data: ``a = |v| > 0``, ``y = sign(v) F`` (magnitudes). Columns are scaled to unit norm
    for conditioning. The plain-LS problem is reduced by a QR factorisation to 3 residuals
    (same minimiser, objective differs by a constant), so its cost does not grow with n.
    The Huber problem keeps all n residuals, ``sum huber((X θ − y) / s, M)``.
    """

    def __init__(self, a: FloatArray, y: FloatArray, *, robust: bool | str, huber_m: float,
                 solver: str, scale: float, robust_scale: float = 1.0):
        import cvxpy as cp

        self.a = a
        self.y = y
        self.l1 = robust == "l1"
        self.robust = bool(robust)
        self.huber_m = huber_m
        self.solver = solver
        self.scale = scale
        self.robust_scale = robust_scale
        self.theta = cp.Variable(3, nonneg=True)
        if self.l1:
            self.A = cp.Parameter((a.size, 3))
            self.b = cp.Parameter(a.size)
            obj = cp.norm1(self.A @ self.theta - self.b)
        elif robust:
            self.A = cp.Parameter((a.size, 3))
            self.b = cp.Parameter(a.size)
            obj = cp.sum(cp.huber(self.A @ self.theta - self.b, huber_m))  # type: ignore[arg-type]
        else:
            self.A = cp.Parameter((3, 3))
            self.b = cp.Parameter(3)
            obj = cp.sum_squares(self.A @ self.theta - self.b)
        self.prob = cp.Problem(cp.Minimize(obj))

    def solve(self, vs: float, delta: float) -> tuple[float, FloatArray]:
        """Optimal objective and (Fc, Fs−Fc, σ2) in data units."""
        e = np.exp(-((self.a / vs) ** delta))
        X = np.column_stack([np.ones_like(self.a), e, self.a])
        norms = np.linalg.norm(X, axis=0)
        norms[norms == 0] = 1.0
        Xs = X / norms
        ys = self.y / self.scale
        if self.robust:
            self.A.value = Xs / self.robust_scale
            self.b.value = ys / self.robust_scale
        else:
            q, r = np.linalg.qr(Xs)
            self.A.value = r
            self.b.value = q.T @ ys
        self.prob.solve(solver=self.solver)
        if self.theta.value is None or self.prob.status not in ("optimal", "optimal_inaccurate"):
            raise FloatingPointError(
                f"static fit: cvxpy/{self.solver} failed at vs={vs:g} ({self.prob.status})"
            )
        th = np.maximum(np.asarray(self.theta.value, float), 0.0) / norms * self.scale
        r = (X @ th - self.y) / self.scale
        if self.l1:
            obj = float(np.sum(np.abs(r)))
        elif self.robust:
            obj = float(np.sum(_huber(r / self.robust_scale, self.huber_m)))
        else:
            obj = float(np.sum(r**2))
        return obj, th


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


def _profile_side(sp: _SideProblem, delta: float, grid: FloatArray) -> _SideFit:
    lg = np.log(grid)
    vals = np.array([sp.solve(float(v), delta)[0] for v in grid])
    k = int(np.argmin(vals))
    at_edge = k in (0, grid.size - 1)
    lo = lg[max(k - 1, 0)]
    hi = lg[min(k + 1, grid.size - 1)]
    best_lv, best_val = lg[k], vals[k]
    if hi > lo:
        res = minimize_scalar(
            lambda lv: sp.solve(float(np.exp(lv)), delta)[0],
            bounds=(lo, hi),
            method="bounded",
            options={"xatol": 1e-5},
        )
        if res.fun <= best_val:
            best_lv, best_val = float(res.x), float(res.fun)
    vs = float(np.exp(best_lv))
    obj, th = sp.solve(vs, delta)
    return _SideFit(
        fc=float(th[0]), fs=float(th[0] + th[1]), vs=vs, sigma2=float(th[2]),
        objective=obj, at_edge=at_edge,
    )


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
        If > 0, number of pairs-bootstrap refits; the standard errors are then the bootstrap
        standard deviations (default 0: Jacobian standard errors).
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
        _pos("huber_threshold", self.huber_threshold, allow_zero=False)
        _pos("delta", self.delta, allow_zero=False)
        if self.vs_guess is not None:
            _pos("vs_guess", self.vs_guess, allow_zero=False)
        _pos("grid_decades", self.grid_decades, allow_zero=False)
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
        StaticFrictionParams, list[tuple[NDArray[np.bool_], _SideFit]], float, list[float]
    ]:
        """Point estimate: params, per-side (mask, fit), shared δ, robust residual scales."""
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

        cache: dict[tuple[int, bool | str], _SideProblem] = {}

        def side_fits(delta: float, robust: bool | str,
                      rscales: list[float]) -> list[_SideFit]:
            out = []
            for k, ((_m, a, y, scale), rs) in enumerate(zip(problems, rscales, strict=True)):
                if (k, robust) not in cache:
                    cache[(k, robust)] = _SideProblem(
                        a, y, robust=robust, huber_m=self.huber_threshold, solver=solver,
                        scale=scale, robust_scale=rs,
                    )
                out.append(_profile_side(cache[(k, robust)], delta, self._grid(a)))
            return out

        def best_delta(robust: bool | str,
                       rscales: list[float]) -> tuple[float, list[_SideFit]]:
            if not self.fit_delta:
                return self.delta, side_fits(self.delta, robust, rscales)
            grid = np.array([0.5, 0.75, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0])
            vals = [sum(s.objective for s in side_fits(d, robust, rscales)) for d in grid]
            k = int(np.argmin(vals))
            lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
            res = minimize_scalar(
                lambda d: sum(s.objective for s in side_fits(float(d), robust, rscales)),
                bounds=(lo, hi), method="bounded", options={"xatol": 1e-3},
            )
            d = float(res.x) if res.fun <= vals[k] else float(grid[k])
            return d, side_fits(d, robust, rscales)

        ones = [1.0] * len(problems)
        delta, fits = best_delta(False, ones)
        robust_scales = [p[3] for p in problems]
        if self.robust:
            # Huber with the MAD scale of the current fit, iterated; the start is the
            # least-absolute-deviations fit (insensitive to gross outliers), whose residual
            # MAD is the first scale
            rscales = [1.0] * len(problems)
            delta, robust_fits = best_delta("l1", rscales)
            for it in range(6):
                new = []
                for (_m, a, y, scale), sf in zip(problems, robust_fits, strict=True):
                    model, _ = _side_jacobian(a, sf.fc, sf.fs, sf.vs, sf.sigma2, delta)
                    r = (y - model) / scale
                    mad = 1.4826 * float(np.median(np.abs(r - np.median(r))))
                    new.append(mad if mad > 0 else (float(np.std(r)) or 1.0))
                done = it > 0 and all(
                    abs(a_ - b_) <= 0.05 * b_ for a_, b_ in zip(new, rscales, strict=True)
                )
                rscales = new
                if done:
                    break
                cache.clear()
                delta, robust_fits = best_delta(True, rscales)
            fits = robust_fits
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
        return params, sides, delta, robust_scales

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
        params, sides, delta, rscales = self._fit_core(v, f, solver)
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
        if self.bootstrap > 0:
            stderr = self._bootstrap(v, f, solver, names)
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
        )
        return self

    def _bootstrap(self, v: FloatArray, f: FloatArray, solver: str,
                   names: list[str]) -> dict[str, float]:
        rng = np.random.default_rng(self.random_state)
        idx_sides = [np.flatnonzero(v > 0), np.flatnonzero(v < 0)]
        samples = []
        for _ in range(self.bootstrap):
            if self.asymmetric:
                idx = np.concatenate([rng.choice(s, s.size) for s in idx_sides])
            else:
                idx = rng.choice(v.size, v.size)
            p, *_ = self._fit_core(v[idx], f[idx], solver)
            d = p.to_dict()
            samples.append([d[n] for n in names])
        arr = np.asarray(samples)
        return {n: float(np.std(arr[:, i], ddof=1)) for i, n in enumerate(names)}

    def predict(self, velocity: ArrayLike) -> FloatArray:
        """Fitted steady-state friction at ``velocity``."""
        if not hasattr(self, "params_"):
            raise ValueError("StaticFrictionFit is not fitted yet: call fit(data) first")
        return self.params_.steady_state(velocity)
