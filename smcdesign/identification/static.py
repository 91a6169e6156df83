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
full problem (reduced to the points near the loss's kink for large robust fits, see
:meth:`~smcdesign.identification._static_side._SideProblem._solve_reduced`) — not a cvxpy
solve of the n-residual problem per profile point. Standard errors come from the Jacobian of
the full nonlinear model at the optimum (or from a robust pairs bootstrap on request, see
:func:`smcdesign.identification.uncertainty.pairs_bootstrap`).

The module is split by job: the parameters (:mod:`~smcdesign.identification._static_params`),
the result (:mod:`~smcdesign.identification._static_result`), the point estimate
(:mod:`~smcdesign.identification._static_core`) and one side's problem
(:mod:`~smcdesign.identification._static_side`); everything public is imported from here.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from smcdesign.errors import DataError, FitError
from smcdesign.identification._common import fit_metrics, pick_solver, warn
from smcdesign.identification._static_core import (
    _SCALE_ITERATIONS,
    CoreOptions,
    _CoreFit,
    fit_core,
)
from smcdesign.identification._static_params import (
    _SIDE_KEYS,
    STATIC_VECTOR_ORDER,
    StaticFrictionParams,
)
from smcdesign.identification._static_result import StaticFrictionResult
from smcdesign.identification._static_side import (
    ISOLATED_GAP_DECADES,
    STRIBECK_CHOICES,
    _side_jacobian,
    isolated_slow_cluster,
    peak_speeds,
    support_floor,
)
from smcdesign.identification._static_side import (
    _SideProblem as _SideProblem,  # importable from here (tests, former callers)
)
from smcdesign.identification.base import (
    Choice,
    Estimator,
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

__all__ = ["StaticFrictionParams", "StaticFrictionResult", "StaticFrictionFit",
           "STATIC_VECTOR_ORDER"]

FloatArray = NDArray[np.float64]

#: A speed is resolved when it is at least this many velocity resolutions (relative error
#: at most 10 %).
RESOLVED_STEPS = 10
#: Distinct speeds a side must keep after excluding unresolved ones (as
#: :data:`~smcdesign.identification.sanity.MIN_DISTINCT_SPEEDS`).
MIN_SPEEDS_LEFT = 3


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
        Unit labels ``{"velocity": ..., "force": ...}`` for results (default: the data's
        units, :attr:`MeasuredData.units`, else rad/s and N·m).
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

    def _core_options(self) -> CoreOptions:
        return CoreOptions(
            asymmetric=bool(self.asymmetric), robust=bool(self.robust),
            huber_threshold=float(self.huber_threshold), delta=float(self.delta),
            fit_delta=bool(self.fit_delta), stribeck=self.stribeck, vs_guess=self.vs_guess,
            grid_points=int(self.grid_points), grid_decades=float(self.grid_decades),
            min_peak_speeds=int(self.min_peak_speeds),
        )

    def _fit_core(self, v: FloatArray, f: FloatArray, solver: str,
                  support: list[FloatArray] | None = None) -> _CoreFit:
        """Point estimate of the map (:func:`~smcdesign.identification._static_core.
        fit_core`); ``support``: per side the speeds that set the floor of the vs grid
        (default: the data's own; a bootstrap passes those of the full data)."""
        return fit_core(self._core_options(), v, f, solver, support)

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
            units=dict(self.units or data.unit_labels({"velocity": "rad/s", "force": "N·m"})),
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
