"""Output-error fit of the dynamic LuGre parameters (σ0, σ1, optionally more) to presliding data.

The model is the reduced-order drive ``J θ̈ = u − F(θ̇, z)`` with the LuGre state of
:func:`smcdesign.friction.lugre.lugre_rhs` (the single model definition), the static map fixed
from a static fit and the inertia J given. The input torque is held over each sample (ZOH)
and the model is discretised by substepped RK4, the engine's own step
(:func:`smcdesign.sim.integrators.rk4`).

The fit minimises the squared position error ``Σ (θ_meas,k − θ_model,k)²`` by direct
multiple shooting: the samples are cut into intervals of ``shooting_interval`` samples,
the (scaled) states at the interval starts are decision variables tied by continuity
constraints, and the free parameters are optimised as ``log(p / p_guess)``. IPOPT
(``casadi.nlpsol``) solves the NLP with exact second derivatives. Guesses are physical:

* σ0 from the static stiffness at torque plateaus: each step between two plateaus at rest
  follows the LuGre bristle curve ``(g ∓ F) = (g ∓ F_r) exp(∓σ0 Δθ / g)`` so
  ``σ0 = g ln((g − F_r)/(g − F)) / Δθ`` (loading in +θ, mirrored for −θ), g = Fs of that
  side; that reduces to Δu/Δθ for small steps. The median over the steps is used.
* σ1 from the damping of the largest step response: a second-order step response is fitted
  to it, giving ωn and ζ, and ``σ1 = 2 ζ ωn J − σ2``.

Standard errors use the Gauss-Newton approximation ``s² (JᵀJ)⁻¹`` of the output-error
Hessian, J the sensitivity of the simulated positions to the free parameters and the
initial state; when standard errors of the static parameters are supplied, their effect is
propagated (``S Σ_static Sᵀ`` with ``S = −(JᵀJ)⁻¹ Jᵀ J_static``; see
:mod:`smcdesign.identification.uncertainty`).

Split by job: the guesses (:mod:`~smcdesign.identification._dynamic_guess`), the result
(:mod:`~smcdesign.identification._dynamic_result`), the sample step and the IPOPT stop rule
(:mod:`~smcdesign.identification._dynamic_model`); everything public is imported from here.
"""


from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from smcdesign.errors import DataError, FitError
from smcdesign.friction.lugre import PARAM_VECTOR_ORDER, LuGreParams
from smcdesign.identification._common import FitSolverError, fit_metrics, warn
from smcdesign.identification._dynamic_guess import initial_guess
from smcdesign.identification._dynamic_model import _StallStop, _step_function
from smcdesign.identification._dynamic_result import DynamicFrictionResult, _dynamic_units
from smcdesign.identification.base import Choice, Estimator, Integer, Real
from smcdesign.identification.data import MeasuredData
from smcdesign.identification.static import StaticFrictionParams
from smcdesign.identification.uncertainty import (
    covariance_from_jacobian,
    propagate_fixed_parameters,
    stderr_from_covariance,
)

__all__ = ["DynamicFrictionFit", "DynamicFrictionResult", "initial_guess"]

FloatArray = NDArray[np.float64]

#: Parameters that may be freed (LuGre field names).
FREEABLE = PARAM_VECTOR_ORDER


def _static_vector(static: StaticFrictionParams, sigma0: float, sigma1: float) -> FloatArray:
    return static.to_lugre(sigma0, sigma1).as_vector()


class DynamicFrictionFit(Estimator):
    """Output-error estimator of σ0, σ1 (optionally more LuGre parameters).

    Parameters
    ----------
    static : StaticFrictionParams
        Static map (from :class:`StaticFrictionFit`), held fixed unless freed.
    inertia : float
        Drive inertia J [kg·m²] (screw coordinates), > 0.
    free : sequence of str
        LuGre parameters to estimate (names of :data:`smcdesign.friction.lugre.PARAM_VECTOR_ORDER`),
        default ``("sigma0", "sigma1")``. Negative-side names require an asymmetric map.
    initial : mapping of str to float, optional
        Starting values overriding the physically derived guesses (not modified).
    static_stderr : mapping of str to float, optional
        Standard errors of the static parameters (keys as in the static fit JSON) to
        propagate into the reported standard errors.
    shooting_interval : int
        Samples per multiple-shooting interval (default 10).
    substeps : int, optional
        RK4 substeps per sample (default: from the guesses so that h·ρ <= 0.3 with a
        margin, at least 2).
    estimate_initial_state : bool
        Estimate θ(0), θ̇(0), z(0) (default) or fix them to (θ_meas[0], 0, 0).
    max_iter : int
        IPOPT iteration limit.
    tol : float
        IPOPT tolerance.
    hessian : {"gauss-newton", "exact"}
        Hessian of the Lagrangian given to IPOPT: the generalised Gauss-Newton matrix
        Jᵣᵀ Jᵣ of the position residuals (default; cheap and positive semi-definite) or the
        exact second derivatives.
    verbose : bool
        Print IPOPT's iteration log (progress on long fits).
    time_budget : float
        CPU-time budget of the IPOPT solve [s] (default 120). A solve that runs out of it
        returns ``success=False`` with a message saying so (the CLI then writes nothing).
    position_resolution : float, optional
        Position resolution [rad] (one encoder count). Default: the quantization step of
        the position data when its values lie on a grid (an encoder), else unknown (and the
        identifiability check below is skipped).
    min_counts : float
        Identifiability of σ0: the position must move by at least this many resolutions
        (default 3). The presliding displacement is ≈ F/σ0, so a 10 % change of σ0 moves
        the position by at most a tenth of its range: below a few counts σ0 is not
        determined, and the fit is refused before solving, with the numbers.
    drift : bool
        Estimate a linear drift of the position sensor [rad/s] with the parameters
        (default True; reported as ``drift`` in the result). The position offset is always
        removed before solving (the record's first position is subtracted and θ(0)
        estimated relative to it), so an encoder offset does not degrade the scaling.
    max_gap : float
        Sampling may be irregular (the input is held over each actual step), but a step
        longer than ``max_gap`` × the median step is refused: a gap in the record (default
        5).

    Attributes
    ----------
    params_ : LuGreParams
    stderr_ : dict of str to float
    residuals_ : ndarray
        Position residuals [rad].
    initial_guess_ : dict of str to float
        Starting values of the free parameters (a copy: changing it changes nothing).
    result_ : DynamicFrictionResult
        Also carries ``success``, ``message`` and ``covariance``.

    Reading a fitted attribute before :meth:`fit` raises
    :class:`~smcdesign.identification.base.NotFittedError`.
    """

    _signals = ("time", "input", "position")
    _options = {
        "inertia": Real(unit="kg·m²"),
        "shooting_interval": Integer(1),
        "max_iter": Integer(1),
        "substeps": Integer(1, optional=True),
        "hessian": Choice(("gauss-newton", "exact")),
        "tol": Real(),
        "time_budget": Real(unit="s"),
        "position_resolution": Real(optional=True, unit="rad"),
        "min_counts": Real(),
        "max_gap": Real(minimum=1.0),
    }
    _extra_fitted = {"initial_guess_": "initial_guess"}

    def __init__(
        self,
        static: StaticFrictionParams,
        inertia: float,
        *,
        free: Sequence[str] = ("sigma0", "sigma1"),
        initial: Mapping[str, float] | None = None,
        static_stderr: Mapping[str, float] | None = None,
        shooting_interval: int = 10,
        substeps: int | None = None,
        estimate_initial_state: bool = True,
        max_iter: int = 200,
        tol: float = 1e-9,
        hessian: str = "gauss-newton",
        verbose: bool = False,
        time_budget: float = 120.0,
        position_resolution: float | None = None,
        min_counts: float = 3.0,
        drift: bool = True,
        max_gap: float = 5.0,
    ) -> None:
        self.static = static
        self.inertia = inertia
        self.free = free
        self.initial = initial
        self.static_stderr = static_stderr
        self.shooting_interval = shooting_interval
        self.substeps = substeps
        self.estimate_initial_state = estimate_initial_state
        self.max_iter = max_iter
        self.tol = tol
        self.hessian = hessian
        self.verbose = verbose
        self.time_budget = time_budget
        self.position_resolution = position_resolution
        self.min_counts = min_counts
        self.drift = drift
        self.max_gap = max_gap

    # ---------------------------------------------------------------------------------
    def _check_more_options(self) -> None:
        if not isinstance(self.static, StaticFrictionParams):
            raise TypeError(
                f"static must be a StaticFrictionParams, got {type(self.static).__name__}"
            )
        free = tuple(self.free)
        if not free:
            raise ValueError("free must name at least one parameter")
        bad = [f for f in free if f not in FREEABLE]
        if bad:
            raise ValueError(
                f"unknown parameter(s) in free: {', '.join(bad)}; choose from "
                f"{', '.join(FREEABLE)}"
            )
        if len(set(free)) != len(free):
            raise ValueError(f"free lists a parameter twice: {free}")
        if any(f.endswith("_neg") for f in free) and not self.static.asymmetric:
            raise ValueError("negative-side parameters can only be freed for an asymmetric map")
        if self.initial is not None:
            unknown = sorted(set(self.initial) - set(FREEABLE))
            if unknown:
                raise ValueError(f"unknown parameter(s) in initial: {', '.join(unknown)}")

    def _validate(self, md: MeasuredData) -> None:
        from smcdesign.identification.sanity import quantization_step

        md.check_time("time", min_samples=20)
        if np.ptp(md["input"]) == 0:
            raise DataError(f"{md.where('input')}: the input torque is constant: no excitation")
        if np.ptp(md["position"]) == 0:
            raise DataError(f"{md.where('position')}: the position never changes")
        dt = np.diff(md["time"])
        med = float(np.median(dt))
        gap = int(np.argmax(dt))
        if dt[gap] > self.max_gap * med:
            raise DataError(
                f"{md.where('time')}: a gap in the sampling at {md.row(gap + 1)}: step "
                f"{dt[gap]:.4g} s is {dt[gap] / med:.3g} × the median step {med:.4g} s "
                f"(more than max_gap={self.max_gap:g}); split the record there"
            )
        th = md["position"]
        q = self.position_resolution
        origin = "given"
        if q is None:
            q = quantization_step(th - th[0])
            origin = "the data's quantization"
        if q is not None:
            counts = float(np.ptp(th)) / q
            if counts < self.min_counts:
                raise FitError(
                    f"dynamic fit refused: {md.where('position')} moves by {counts:.3g} "
                    f"count(s) (range {float(np.ptp(th)):.3g} rad at a resolution of "
                    f"{q:.3g} rad, from {origin}), fewer than min_counts={self.min_counts:g}: "
                    f"a 10 % change of sigma0 moves it by at most {0.1 * counts:.2g} count, "
                    "so the data cannot determine sigma0 (excite a larger presliding motion)"
                )

    def fit(self, data: MeasuredData | Mapping[str, ArrayLike]) -> DynamicFrictionFit:
        """Fit to ``data`` with signals ``time`` [s], ``input`` [N·m], ``position`` [rad].

        Returns
        -------
        self
        """
        return super().fit(data)

    def _fit(self, md: MeasuredData) -> DynamicFrictionResult:
        free = tuple(self.free)
        t = np.asarray(md["time"], float)
        u = np.asarray(md["input"], float)
        th_raw = np.asarray(md["position"], float)
        # the offset is removed before solving: an encoder offset of 1e-3 rad on a presliding
        # range of 1e-6 rad leaves the scaled initial state at 1e3 and IPOPT failing
        # (Invalid_Number_Detected); θ(0) is estimated relative to the first sample
        th_ref = float(th_raw[0])
        th = th_raw - th_ref
        tt = t - t[0]
        n = t.size
        J = float(self.inertia)
        static = self.static

        guess = initial_guess(md, static, J)
        base = {**dict(zip(PARAM_VECTOR_ORDER, _static_vector(static, guess["sigma0"],
                                                              guess["sigma1"]), strict=True))}
        for k, v in (self.initial or {}).items():
            base[k] = float(v)
        start = {k: base[k] for k in free}
        if any(not (math.isfinite(v) and v > 0) for v in start.values()):
            raise FitError(f"initial values of free parameters must be > 0, got {start}")
        p_base = np.array([base[k] for k in PARAM_VECTOR_ORDER])
        # tie negative-side entries of a symmetric map to the positive ones
        tied = not static.asymmetric

        dt = np.diff(t)
        h = np.concatenate([dt, [float(np.median(dt))]])
        substeps = self.substeps or self._default_substeps(p_base, J, float(np.max(h)))

        # --- symbolic model -----------------------------------------------------------
        step = _step_function(J, substeps, None if "delta" in free else float(base["delta"]))
        ps = ca.SX.sym("p", 11)

        # scaling: presliding range and its natural frequency
        s0g, fsg = float(p_base[0]), max(static.fs, static.side(True)[1])
        th_sc = fsg / s0g
        w_sc = th_sc * math.sqrt(s0g / J)
        xsc = np.array([th_sc, w_sc, th_sc])
        y_sc = max(float(np.std(np.diff(th))), 1e-3 * float(np.ptp(th)), 1e-300)

        M = self.shooting_interval
        K = int(math.ceil(n / M))
        pad = K * M - n
        up = np.concatenate([u, np.full(pad, u[-1])]).reshape(K, M).T
        hp = np.concatenate([h, np.zeros(pad)]).reshape(K, M).T
        yp = np.concatenate([th, np.zeros(pad)]).reshape(K, M).T
        wp = np.concatenate([np.ones(n), np.zeros(pad)]).reshape(K, M).T
        tp = np.concatenate([tt, np.zeros(pad)]).reshape(K, M).T

        # interval function on scaled states
        xs0 = ca.SX.sym("xs0", 3)
        Ui = ca.SX.sym("U", M)
        Hi = ca.SX.sym("H", M)
        xk = xs0 * xsc
        outs = []
        for i in range(M):
            outs.append(xk[0])
            xk = step(xk, Ui[i], Hi[i], ps)
        interval = ca.Function(
            "interval", [xs0, Ui, Hi, ps], [ca.vertcat(*outs), xk / xsc]
        )
        imap = interval.map(K, "serial")

        nf = len(free)
        nd = 1 if self.drift else 0
        xi = ca.MX.sym("xi", nf)
        dr = ca.MX.sym("drift", nd)
        # drift scaled so that one unit moves the position by y_sc over the record
        dr_sc = y_sc / max(float(tt[-1]), 1e-300)
        Xs = ca.MX.sym("X", 3, K)
        pvec = []
        idx = {k: i for i, k in enumerate(free)}
        for name in PARAM_VECTOR_ORDER:
            src = name
            if tied and name.endswith("_neg") and name[:-4] in idx:
                src = name[:-4]
            if src in idx:
                pvec.append(start[src] * ca.exp(xi[idx[src]]))
            else:
                pvec.append(ca.MX(float(base[name])))
        p_mx = ca.vertcat(*pvec)
        Theta, Xend = imap(Xs, ca.DM(up), ca.DM(hp), ca.repmat(p_mx, 1, K))
        model_y = Theta + dr_sc * dr * ca.DM(tp) if nd else Theta
        rvec = ca.vec(ca.DM(np.sqrt(wp / n)) * (model_y - ca.DM(yp)) / y_sc)
        obj = 0.5 * ca.sumsqr(rvec)
        g = ca.vec(Xend[:, : K - 1] - Xs[:, 1:])
        wvar = ca.veccat(xi, dr, Xs)

        # initial nodes: the model with the guessed parameters simulated on the input from
        # rest at the first sample (z ≈ u / σ0, clipped), so that the shooting gaps start
        # at 0. Nodes from the data (θ measured, ω by differences) leave gaps that IPOPT's
        # first steps close with huge moves, into parameters and states where the RK4
        # overflows ("NaN detected" warnings, twice as many iterations); they are the
        # fall-back when the simulation is not finite.
        th_s = np.convolve(th, np.ones(5) / 5, mode="same")
        om = np.gradient(th_s, t)
        zmax = 0.95 * min(static.fs, static.side(True)[1]) / s0g
        z0 = np.clip(u / s0g, -zmax, zmax)
        nodes = np.arange(K) * M
        X0 = np.vstack([th[nodes], om[nodes], z0[nodes]]) / xsc[:, None]
        start_x = np.array([th[0], 0.0, z0[0] if self.estimate_initial_state else 0.0])
        with np.errstate(all="ignore"):
            guessed = np.asarray(step.mapaccum("guess", n - 1)(
                ca.DM(start_x), ca.DM(u[None, :-1]), ca.DM(h[None, :-1]),
                ca.repmat(ca.DM(p_base), 1, n - 1)))
        if np.all(np.isfinite(guessed)):
            X0 = np.column_stack([start_x, guessed])[:, nodes] / xsc[:, None]
        nx = nf + nd
        lbx = -np.inf * np.ones(nx + 3 * K)
        ubx = np.inf * np.ones(nx + 3 * K)
        lbx[:nf] = -8.0
        ubx[:nf] = 8.0
        if not self.estimate_initial_state:
            fixed0 = np.array([th[0], 0.0, 0.0]) / xsc
            lbx[nx:nx + 3] = fixed0
            ubx[nx:nx + 3] = fixed0
            X0[:, 0] = fixed0
        w0 = np.concatenate([np.zeros(nx), X0.T.ravel()])
        opts: dict[str, Any] = {
            "ipopt.print_level": 5 if self.verbose else 0,
            "print_time": bool(self.verbose),
            "ipopt.max_iter": self.max_iter,
            "ipopt.tol": float(self.tol),
            # the problem is non-smooth at rest (|v|, sign v): stop once the objective is
            # flat and the trajectory continuous instead of chasing the dual infeasibility
            "ipopt.acceptable_tol": 1e3,
            "ipopt.acceptable_obj_change_tol": 1e-10,
            "ipopt.acceptable_constr_viol_tol": 1e-9,
            "ipopt.acceptable_iter": 3,
            "ipopt.max_cpu_time": float(self.time_budget),
            "ipopt.sb": "yes",
        }
        if self.hessian == "gauss-newton":
            # generalised Gauss-Newton: Jᵣᵀ Jᵣ, no second derivatives of the RK4 model
            lam_f = ca.MX.sym("lam_f")
            lam_g = ca.MX.sym("lam_g", g.size1())
            jr = ca.jacobian(rvec, wvar)
            opts["hess_lag"] = ca.Function(
                "gn_hess_lag",
                [wvar, ca.MX.sym("p", 0), lam_f, lam_g],
                [ca.triu(lam_f * ca.mtimes(jr.T, jr))],
                ["x", "p", "lam_f", "lam_g"],
                ["hess_gamma_x_x"],
            )
        stall = _StallStop(wvar.size1(), g.size1(), nf)
        opts["iteration_callback"] = stall
        solver = ca.nlpsol("dynfit", "ipopt", {"x": wvar, "f": obj, "g": g}, opts)
        t0 = time.perf_counter()
        sol = solver(x0=w0, lbx=lbx, ubx=ubx, lbg=0.0, ubg=0.0)
        solve_time = time.perf_counter() - t0
        stats = solver.stats()
        status = str(stats.get("return_status", "unknown"))
        wopt = np.asarray(sol["x"]).ravel()
        gviol = float(np.max(np.abs(np.asarray(sol["g"])))) if K > 1 else 0.0
        # |v| and sign(v) make the problem non-smooth at rest: a search direction that
        # becomes too small at a feasible point is the converged solution, and so is an
        # iterate that only chatters (objective and parameters flat over the last
        # iterations, trajectory continuous: _StallStop ends the solve there)
        stalled = stall.stalled
        converged = bool(stats.get("success", False)) or (
            (status in ("Solved_To_Acceptable_Level", "Search_Direction_Becomes_Too_Small")
             or stalled)
            and gviol < 1e-6
        )
        iterations = int(stats.get("iter_count", -1))
        budget = status in ("Maximum_CpuTime_Exceeded", "Maximum_WallTime_Exceeded")
        if converged:
            success = True
            message = f"converged: IPOPT {status} after {iterations} iterations"
            if status != "Solve_Succeeded":
                message += (f" (accepted as converged: the problem is non-smooth at rest; "
                            f"shooting gaps {gviol:.1e} < 1e-6"
                            f"{', ' + _StallStop.WHAT if stalled else ''})")
        elif budget:
            warn(f"dynamic fit: IPOPT ran out of its time budget ({self.time_budget:g} s CPU)")
            success = False
            message = (f"not converged: IPOPT used its time budget of {self.time_budget:g} s "
                       f"CPU after {iterations} iterations ({status}); the estimate is its "
                       "last iterate (raise time_budget, CLI --time-budget, or fit a "
                       "shorter record)")
        else:
            if status != "Maximum_Iterations_Exceeded":
                raise FitSolverError(
                    f"dynamic fit: IPOPT failed ({status}) after {iterations} iterations; "
                    "check the static map, the inertia and the units of the data (--scale)"
                )
            warn(f"dynamic fit: IPOPT stopped at the iteration limit ({self.max_iter})")
            success = False
            message = (f"not converged: IPOPT stopped at the iteration limit max_iter="
                       f"{self.max_iter} ({status}); the estimate is its last iterate")
            if gviol > 1e-6:
                message += (f", whose shooting gaps ({gviol:.1e} > 1e-6) leave the fitted "
                            "trajectory discontinuous")
        xi_opt = wopt[:nf]
        if np.any(np.abs(xi_opt) > 7.9):
            warn("dynamic fit: a parameter hit its search bound (1/3000 … 3000 × guess)")
        est = {k: start[k] * math.exp(xi_opt[i]) for i, k in enumerate(free)}
        pfull = dict(base)
        pfull.update(est)
        if tied:
            for k in ("fc", "fs", "vs", "sigma2"):
                pfull[f"{k}_neg"] = pfull[k]
        x0_opt = wopt[nx:nx + 3] * xsc
        drift = float(wopt[nf] * dr_sc) if nd else 0.0

        # --- single-shooting prediction and sensitivities ------------------------------
        pnum = np.array([pfull[k] for k in PARAM_VECTOR_ORDER])
        x0s = ca.MX.sym("x0", 3)
        pp = ca.MX.sym("pp", 11)
        sim = step.mapaccum("sim", n - 1)
        Xtraj = sim(x0s, ca.DM(u[None, :-1]), ca.DM(h[None, :-1]), ca.repmat(pp, 1, n - 1))
        theta_pred = ca.horzcat(x0s[0], Xtraj[0, :]).T
        jac_fn = ca.Function(
            "oe_sensitivity", [x0s, pp], [theta_pred, ca.jacobian(theta_pred, ca.vertcat(x0s, pp))]
        )
        pred, jac = jac_fn(x0_opt, pnum)
        pred = np.asarray(pred).ravel() + drift * tt
        jac = np.asarray(jac)
        resid = th - pred

        def col(name: str) -> FloatArray:
            j = jac[:, 3 + PARAM_VECTOR_ORDER.index(name)]
            if tied and name in ("fc", "fs", "vs", "sigma2"):
                j = j + jac[:, 3 + PARAM_VECTOR_ORDER.index(name + "_neg")]
            return np.asarray(j)

        cols = [col(k) for k in free]
        nuisance = [tt] if nd else []
        if self.estimate_initial_state:
            nuisance = [jac[:, 0], jac[:, 1], jac[:, 2], *nuisance]
        cols = [*nuisance, *cols]
        Jf = np.column_stack(cols)
        cov = covariance_from_jacobian(Jf, resid)
        off = len(nuisance)
        se_cond = stderr_from_covariance(cov, free, off)
        se = dict(se_cond)
        cov_free = cov[off:, off:]
        sstd = self._static_stderr_vector(free)
        if sstd:
            names = list(sstd)
            Js = np.column_stack([col(k) for k in names])
            try:
                cov_tot = propagate_fixed_parameters(
                    cov, Jf, Js, np.array([sstd[k] ** 2 for k in names])
                )
                se = stderr_from_covariance(cov_tot, free, off)
                cov_free = cov_tot[off:, off:]
            except np.linalg.LinAlgError:
                pass
        if success and not np.all(np.isfinite(pred)):
            success = False
            message = f"not converged: the simulated positions are not finite (IPOPT {status})"
        params = LuGreParams(**{
            k: float(pfull[k]) for k in PARAM_VECTOR_ORDER
            if not (tied and k.endswith("_neg"))
        })
        metrics = fit_metrics(th, resid)
        return DynamicFrictionResult(
            params=params,
            stderr=se,
            stderr_conditional=se_cond,
            free=free,
            inertia=J,
            time=t.copy(),
            input=u.copy(),
            position=th_raw.copy(),
            predicted=pred + th_ref,
            residuals=resid,
            rmse=metrics["rmse"],
            r2=metrics["r2"],
            n=n,
            initial_guess=dict(start),
            iterations=iterations,
            solve_time=solve_time,
            drift=drift,
            offset=th_ref,
            units=_dynamic_units(md),
            success=success,
            message=message,
            covariance=cov_free,
        )

    def _observed_and_predicted(self, data: MeasuredData) -> tuple[FloatArray, FloatArray]:
        """Measured position of ``data`` and the fitted model's simulation of it (compare()).

        The fitted LuGre drive is simulated on the record's input (held over each sample,
        the fit's substepped RK4) from rest, ``θ̇(0) = z(0) = 0`` (a validation record
        starts at rest); as in the fit's objective, the sensor's position offset (with
        ``estimate_initial_state``; else the first sample) and its linear drift (with
        ``drift``) are the record's own and are fitted to it by linear least squares —
        nothing of the friction is refitted.
        """
        res: DynamicFrictionResult = self.result_  # type: ignore[assignment]
        t = np.asarray(data["time"], float)
        u = np.asarray(data["input"], float)
        th = np.asarray(data["position"], float)
        n = t.size
        dt = np.diff(t)
        h = np.concatenate([dt, [float(np.median(dt))]])
        pnum = res.params.as_vector()
        substeps = self.substeps or self._default_substeps(pnum, res.inertia, float(np.max(h)))
        step = _step_function(res.inertia, substeps, float(res.params.delta))
        sim = step.mapaccum("sim", n - 1)
        traj = sim(ca.DM.zeros(3), ca.DM(u[None, :-1]), ca.DM(h[None, :-1]),
                   ca.repmat(ca.DM(pnum), 1, n - 1))
        pred = np.concatenate([[0.0], np.asarray(traj[0, :]).ravel()])
        cols = []
        if self.estimate_initial_state:
            cols.append(np.ones(n))
        if self.drift:
            cols.append(t - t[0])
        if cols:
            A = np.column_stack(cols)
            coef, *_ = np.linalg.lstsq(A, th - pred, rcond=None)
            pred = pred + A @ coef
        if not self.estimate_initial_state:
            pred = pred + th[0]
        return th, pred

    def _static_stderr_vector(self, free: tuple[str, ...]) -> dict[str, float]:
        if not self.static_stderr:
            return {}
        out = {}
        allowed = ("fc", "fs", "vs", "sigma2", "delta")
        for k, v in self.static_stderr.items():
            if k in free or not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                continue
            base = k[:-4] if k.endswith("_neg") else k
            if base not in allowed:
                continue
            if k.endswith("_neg") and not self.static.asymmetric:
                continue
            out[k] = float(v)
        return out

    @staticmethod
    def _default_substeps(p: FloatArray, J: float, h: float) -> int:
        """h·ρ <= 0.3 for the presliding mode with σ0 up to 4× the guess, at least 2."""
        s0, s1, s2 = p[0], p[1], p[2]
        rho = max(math.sqrt(4 * s0 / J), 4 * (s1 + s2) / J)
        return max(2, int(math.ceil(h * rho / 0.3)))
