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
from smcdesign.errors import DataError, FitError
from smcdesign.friction import StribeckSide, steady_state_map
from smcdesign.friction.lugre import LuGreParams
from smcdesign.identification._common import (
    VERSION,
    fit_metrics,
    new_figure,
    pick_solver,
    read_fit_json,
    save_or_return,
    warn,
    write_json,
)
from smcdesign.identification._robust_ls import _residual_scale
from smcdesign.identification._static_side import (
    ISOLATED_GAP_DECADES,
    STRIBECK_CHOICES,
    _final_side,
    _profile_side,
    _side_jacobian,
    _SideFit,
    _SideProblem,
    isolated_slow_cluster,
    peak_speeds,
    support_floor,
)
from smcdesign.identification.base import (
    Choice,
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
#: A speed is resolved when it is at least this many velocity resolutions (relative error
#: at most 10 %).
RESOLVED_STEPS = 10
#: Distinct speeds a side must keep after excluding unresolved ones (as
#: :data:`~smcdesign.identification.sanity.MIN_DISTINCT_SPEEDS`).
MIN_SPEEDS_LEFT = 3
#: Iterations of the robust residual scale (MAD of the current Huber fit).
_SCALE_ITERATIONS = 6


@dataclass(frozen=True)
class StaticFrictionParams:
    """Steady-state friction map parameters (the static part of LuGre).

    Parameters
    ----------
    fc, fs : float
        Coulomb and static levels for v > 0 [N or N·m], ``fc >= 0``, ``fs > 0``. Either
        order: ``fs > fc`` is the classical Stribeck peak (friction falling away from rest),
        ``fs < fc`` friction rising from rest (:meth:`shape` says which).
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
        if self.fc_neg is not None:
            nonnegative("fc_neg", self.fc_neg)
            positive("fs_neg", float(self.fs_neg))  # type: ignore[arg-type]
            positive("vs_neg", float(self.vs_neg))  # type: ignore[arg-type]
            nonnegative("sigma2_neg", float(self.sigma2_neg))  # type: ignore[arg-type]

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

    def shape(self, negative: bool = False, rtol: float = 1e-4) -> str:
        """Sign of one side's Stribeck term: ``"falling"`` (fs > fc, a stiction peak),
        ``"rising"`` (fs < fc) or ``"none"`` (|fs − fc| <= ``rtol``·max(fs, fc))."""
        fc, fs, _vs, _s2 = self.side(negative)
        if abs(fs - fc) <= rtol * max(fs, fc):
            return "none"
        return "falling" if fs > fc else "rising"

    def steady_state(self, v: ArrayLike) -> FloatArray:
        """F_ss(v) = sign(v) g(v) + σ2 v for velocity ``v`` [m/s or rad/s]."""
        pos, neg = (StribeckSide(*self.side(negative)) for negative in (False, True))
        return steady_state_map(v, pos, neg, self.delta)

    def to_lugre(self, sigma0: float, sigma1: float) -> LuGreParams:
        """Complete LuGre parameters with bristle stiffness ``sigma0`` and damping ``sigma1``.

        LuGre (:class:`~smcdesign.friction.lugre.LuGreParams`) takes the classical falling
        map only (fs >= fc): a rising map raises :class:`~smcdesign.errors.DataError`.
        """
        for negative, label in ((False, ""), (True, "_neg")):
            fc, fs, _vs, _s2 = self.side(negative)
            if fs < fc:
                raise DataError(
                    f"the static map's Stribeck term rises from rest (fs{label}={fs:.4g} < "
                    f"fc{label}={fc:.4g}); the LuGre model here needs fs >= fc"
                )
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
    support : dict or None
        Data support of the fit (JSON ``fit.support``): per side (``map`` or
        ``positive`` / ``negative``) the Stribeck ``shape``, ``vs_edge`` (``"low"``: vs on
        the lowest value the data support, ``"high"``: on the fastest speed, ``""``:
        inside), ``peak_speeds`` (distinct speeds seeing half the term or more),
        ``vs_floor``, the slowest and fastest speed; ``delta`` ``"free"`` or ``"fixed"``;
        ``excluded`` points at unresolved speeds and ``excluded_why``.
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
    support: Mapping[str, Any] | None = None

    KIND = "static-friction-fit"
    OUTPUT = "force"  # the measured output of the residuals (FitResult.quality)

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
        out["stribeck"] = p.shape()
        if p.asymmetric:
            out["stribeck_negative"] = p.shape(negative=True)
        out["fit"] = {"rmse": self.rmse, "r2": self.r2, "n": self.n, "robust": self.robust}
        if self.support is not None:
            out["fit"]["support"] = dict(self.support)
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
    stribeck : {"either", "falling", "rising"}
        Sign of the Stribeck term on each side: ``"either"`` (default) fits the better of a
        peak falling away from rest (Fs >= Fc) and a friction rising from rest (Fs < Fc),
        independently per side; the others allow one shape only. The result's
        :meth:`StaticFrictionParams.shape` (JSON ``"stribeck"``) says which was found.
    velocity_resolution : float, optional
        Resolution of the velocity data [m/s or rad/s] (e.g. one encoder count per
        averaging window). Points slower than 10 resolutions are excluded (their speed is
        known to worse than 10 %), and said. Independently, a few near-zero points cut off
        from the rest by more than 1.5 decades of speed (fewer than a quarter of the side's
        points) are excluded as unresolved.
    min_peak_speeds : int
        Data support of the Stribeck term: vs is searched only where at least this many
        distinct speeds see half of the term's height or more (default 2). A fit whose vs
        lands on that floor (or on the top of the grid) has a peak the data do not support
        and is refused (see :mod:`~smcdesign.identification.sanity`).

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
        stribeck: str = "either",
        velocity_resolution: float | None = None,
        min_peak_speeds: int = 2,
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
        self.stribeck = stribeck
        self.velocity_resolution = velocity_resolution
        self.min_peak_speeds = min_peak_speeds

    _signals = ("velocity", "force")
    _options = {
        "huber_threshold": Real(),
        "delta": Real(),
        "vs_guess": Real(optional=True),
        "grid_decades": Real(),
        "grid_points": Integer(3),
        "min_points_per_side": Integer(4, note=" (4 parameters per side)"),
        "bootstrap": Integer(0),
        "stribeck": Choice(STRIBECK_CHOICES),
        "velocity_resolution": Real(optional=True, unit="m/s or rad/s"),
        "min_peak_speeds": Integer(1),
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

    def _grid(self, a: FloatArray, delta: float) -> FloatArray:
        """Log grid of vs, starting no lower than the speeds ``a`` support it
        (:func:`~smcdesign.identification._static_side.support_floor`)."""
        floor = support_floor(a, delta, self.min_peak_speeds)
        if self.vs_guess is not None:
            c = math.log10(self.vs_guess)
            lo, hi = 10.0 ** (c - self.grid_decades), 10.0 ** (c + self.grid_decades)
        else:
            lo, hi = float(np.min(a)) / 3.0, float(np.max(a))
        lo = max(lo, floor)
        if hi <= lo * 1.0001:
            hi = lo * 10.0
        return np.geomspace(lo, hi, self.grid_points)

    def _fit_core(self, v: FloatArray, f: FloatArray, solver: str,
                  support: list[FloatArray] | None = None) -> _CoreFit:
        """Point estimate of the map (see :class:`_CoreFit`).

        ``support``: per side the speeds that set the floor of the vs grid (default: the
        data's own; a bootstrap passes those of the full data, so that its resamples search
        the same vs range).
        """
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
                    scale=scale, robust_scale=rs, stribeck=self.stribeck,
                )
            return cache[(k, loss, rs)]

        def side_fits(delta: float, loss: str, rscales: list[float]) -> list[_SideFit]:
            return [
                _profile_side(side_problem(k, loss, rs), delta,
                              self._grid(problems[k][1] if support is None else support[k],
                                         delta))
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

    def _resolved(self, data: MeasuredData) -> tuple[NDArray[np.bool_], dict[str, Any]]:
        """Rows at speeds the data resolve, and what was excluded and why.

        Excluded per side: speeds below ``RESOLVED_STEPS × velocity_resolution`` (relative
        error above 1/RESOLVED_STEPS), and a few near-zero points cut off from the others by
        a wide gap in speed (:func:`~smcdesign.identification._static_side.
        isolated_slow_cluster`).
        """
        v = data["velocity"]
        a = np.abs(v)
        keep = np.ones(v.size, bool)
        info: dict[str, Any] = {"excluded": 0}
        res_floor = RESOLVED_STEPS * float(self.velocity_resolution or 0.0)
        masks = ([("positive", v > 0), ("negative", v < 0)] if self.asymmetric
                 else [("map", np.ones(v.size, bool))])
        reasons = []
        for label, m in masks:
            gap = isolated_slow_cluster(a[m])
            cut = max(res_floor, gap)
            drop = m & (a < cut)
            if not drop.any():
                continue
            keep &= ~drop
            k = int(drop.sum())
            why = (f"below {RESOLVED_STEPS} × the velocity resolution" if cut == res_floor
                   else f"cut off by a gap of more than {ISOLATED_GAP_DECADES} decades in "
                   "speed")
            reasons.append(f"{label}: {k} point(s) with |v| < {cut:.4g} ({why})")
        if reasons:
            info["excluded"] = int((~keep).sum())
            info["excluded_why"] = reasons
            warn(f"static fit: {info['excluded']} point(s) at speeds the data do not resolve "
                 f"are excluded ({'; '.join(reasons)}); velocity_resolution "
                 "(CLI --velocity-resolution) sets the limit")
            vk = v[keep]
            for label, m in (("positive", vk > 0), ("negative", vk < 0)):
                if np.unique(np.abs(vk[m])).size < MIN_SPEEDS_LEFT:
                    raise FitError(
                        f"static fit refused: after excluding {info['excluded']} point(s) at "
                        f"unresolved speeds ({'; '.join(reasons)}), fewer than "
                        f"{MIN_SPEEDS_LEFT} distinct {label} speeds remain"
                    )
        if self.velocity_resolution:
            info["velocity_resolution"] = float(self.velocity_resolution)
        return keep, info

    def _support(self, v: FloatArray, core: _CoreFit) -> dict[str, Any]:
        """Per side: the Stribeck shape, vs grid edge, speeds supporting the term, vs floor."""
        out: dict[str, Any] = {}
        labels = ["positive", "negative"] if self.asymmetric else ["map"]
        for k, (label, (m, sf)) in enumerate(zip(labels, core.sides, strict=True)):
            a = np.abs(v[m])
            out[label] = {
                "stribeck": core.params.shape(negative=k == 1),
                "vs_edge": sf.edge,
                "peak_speeds": peak_speeds(a, sf.vs, core.delta),
                "vs_floor": support_floor(a, core.delta, self.min_peak_speeds),
                "slowest_speed": float(np.min(a)),
                "fastest_speed": float(np.max(a)),
            }
        out["min_peak_speeds"] = int(self.min_peak_speeds)
        out["delta"] = "free" if self.fit_delta else "fixed"
        out["delta_edge"] = bool(core.delta_at_edge)
        out["stribeck_allowed"] = self.stribeck
        return out

    def _fit(self, data: MeasuredData) -> StaticFrictionResult:
        keep, excluded = self._resolved(data)
        v = data["velocity"][keep]
        f = data["force"][keep]
        solver = pick_solver(self.solver)
        core = self._fit_core(v, f, solver)
        params, sides, delta = core.params, core.sides, core.delta
        support = {**self._support(v, core), **excluded}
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
            support=support,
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
        full_speeds = [np.abs(v[m]) for m, _sf in full.sides]
        full_edge = [sf.at_edge for _m, sf in full.sides]
        full_resolved = [sf.vs >= float(np.min(np.abs(v[m]))) for m, sf in full.sides]

        def refit(idx: NDArray[np.intp]) -> list[float] | str:
            vb, fb = v[idx], f[idx]
            masks = [vb > 0, vb < 0] if self.asymmetric else [np.ones(vb.size, bool)]
            if any(np.unique(np.abs(vb[m])).size < 4 for m in masks):
                return "failed"
            try:
                c = self._fit_core(vb, fb, solver, full_speeds)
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

    def _observed_and_predicted(self, data: MeasuredData) -> tuple[FloatArray, FloatArray]:
        """Measured friction and the fitted map at the measured speeds (for compare())."""
        return data["force"], self.predict(data["velocity"])
