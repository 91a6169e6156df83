"""Estimator base contract and the success / message / covariance of every fit result."""

from __future__ import annotations

import dataclasses
import json
import warnings

import numpy as np
import pytest

from smcdesign.errors import DataError
from smcdesign.friction import LuGreParams
from smcdesign.identification import (
    DriveFit,
    DriveFitResult,
    DynamicFrictionFit,
    DynamicFrictionResult,
    FitResult,
    IdentificationWarning,
    NotFittedError,
    StaticFrictionFit,
    StaticFrictionParams,
    StaticFrictionResult,
)
from smcdesign.identification.base import check_is_fitted
from smcdesign.plants import reduced_order_model
from smcdesign.rig.experiments import Instrument, closed_loop_trajectory, presliding_experiment

TRUE = LuGreParams(sigma0=30.0, sigma1=0.04, sigma2=0.004, fc=0.03, fs=0.04, vs=0.02,
                   fc_neg=0.021, fs_neg=0.028)
STATIC_TRUE = StaticFrictionParams.from_lugre(TRUE)
T = 2e-4
PLANT = reduced_order_model(friction=TRUE)
J = PLANT.mech.inertia

#: sqrt(diag(covariance)) against stderr: both are read off the same matrix (the stderr is
#: its diagonal's square root), so they agree to rounding; 1e-12 leaves room for that and
#: nothing else (a covariance in another parameter order, or from another estimate, fails).
SAME_MATRIX_RTOL = 1e-12


def _static_data(seed: int = 3) -> dict[str, np.ndarray]:
    # the truth map (asymmetric), 20 speeds per side, 5e-5 N·m noise: every parameter is
    # resolved and none is on a bound
    rng = np.random.default_rng(seed)
    a = np.geomspace(2e-3, 2.0, 20)
    v = np.concatenate([a, -a])
    return {"velocity": v, "force": STATIC_TRUE.steady_state(v) + rng.normal(0, 5e-5, v.size)}


def _presliding(seed: int):
    return presliding_experiment(PLANT, T, Instrument(seed=seed), hold=0.05, ramp_time=0.3)


def _trajectory(seed: int):
    return closed_loop_trajectory(
        PLANT, T, Instrument(seed=seed, torque_noise_std=2e-3), duration=2.0
    )


@pytest.fixture(scope="module")
def presliding():
    return _presliding(5)


@pytest.fixture(scope="module")
def trajectory():
    return _trajectory(0)


def _check_covariance(result: FitResult) -> np.ndarray:
    """Common checks of a fitted covariance; returns it."""
    cov = result.covariance
    assert cov is not None
    names = result.param_names
    assert names == tuple(result.stderr)
    assert cov.shape == (len(names), len(names))
    assert not cov.flags.writeable
    np.testing.assert_allclose(cov, cov.T, rtol=1e-12, atol=0.0)
    np.testing.assert_allclose(np.sqrt(np.diag(cov)), [result.stderr[n] for n in names],
                               rtol=SAME_MATRIX_RTOL, atol=0.0)
    corr = cov / np.outer(np.sqrt(np.diag(cov)), np.sqrt(np.diag(cov)))
    assert np.all(np.abs(corr) <= 1.0 + 1e-12)
    assert np.linalg.eigvalsh(corr).min() > -1e-10  # positive semi-definite
    return cov


def _check_json(result: FitResult) -> None:
    d = result.to_dict()
    # the DESIGN contract keys are still there; the new ones are additive
    assert {"kind", "smcdesign", "units", "params", "stderr", "fit"} <= set(d)
    assert d["success"] is result.success and d["message"] == result.message
    cov = d["covariance"]
    if result.covariance is None:
        assert cov is None
    else:
        assert list(d["stderr"]) == list(result.param_names)
        back = np.array([[np.inf if x is None else x for x in row] for row in cov], float)
        np.testing.assert_array_equal(back, result.covariance)
    json.dumps(cov, allow_nan=False)  # plain JSON: nested lists of numbers / null


# ---------------------------------------------------------------------------------------
# the estimator base
# ---------------------------------------------------------------------------------------
ESTIMATORS = [
    (StaticFrictionFit, {}),
    (DynamicFrictionFit, {"static": STATIC_TRUE, "inertia": J}),
    (DriveFit, {}),
]


@pytest.mark.parametrize(("cls", "kwargs"), ESTIMATORS)
def test_fitted_attributes_before_fit_raise_not_fitted(cls, kwargs):
    est = cls(**kwargs)
    names = ["params_", "stderr_", "residuals_", "result_", *cls._extra_fitted]
    for name in names:
        with pytest.raises(NotFittedError, match=rf"{cls.__name__} is not fitted yet: call "
                                                 rf"fit\(data\) before using {name}"):
            getattr(est, name)
        assert not hasattr(est, name)
    with pytest.raises(NotFittedError):
        check_is_fitted(est)
    with pytest.raises(AttributeError, match="no attribute 'nonsense_'"):
        est.nonsense_  # noqa: B018 - any other attribute is a plain AttributeError
    # the option rules and extra fitted attributes name real parameters / result fields
    assert set(cls._options) <= set(cls._param_names())
    result_cls = {StaticFrictionFit: StaticFrictionResult, DynamicFrictionFit:
                  DynamicFrictionResult, DriveFit: DriveFitResult}[cls]
    fields = {f.name for f in dataclasses.fields(result_cls)}
    assert set(cls._extra_fitted.values()) <= fields
    assert {"success", "message", "covariance"} <= fields


def test_predict_before_fit_raises_not_fitted():
    with pytest.raises(NotFittedError, match="StaticFrictionFit is not fitted yet"):
        StaticFrictionFit().predict([0.1])


def test_init_stores_options_only_and_fit_validates():
    units = {"velocity": "m/s", "force": "N"}
    est = StaticFrictionFit(grid_points=2, units=units)  # invalid, but not checked yet
    assert est.get_params()["units"] is units and est.get_params()["grid_points"] == 2
    with pytest.raises(ValueError, match=r"grid_points must be an integer >= 3, got 2"):
        est.fit(_static_data())
    with pytest.raises(ValueError, match=r"n_blocks must be an integer >= 3, got 2"):
        DriveFit(n_blocks=2).fit({"time": [0.0], "position": [0.0], "force": [0.0]})
    with pytest.raises(ValueError, match=r"stderr_method must be 'jackknife' or 'newey-west'"):
        DriveFit(stderr_method="hac").fit({"time": [0.0], "position": [0.0], "force": [0.0]})
    with pytest.raises(ValueError, match=r"deadband must be >= 0 \[rad/s\], got -1.0"):
        DriveFit(deadband=-1.0).fit({"time": [0.0], "position": [0.0], "force": [0.0]})
    with pytest.raises(ValueError, match=r"inertia must be > 0 \[kg·m²\], got -1.0"):
        DynamicFrictionFit(STATIC_TRUE, -1.0).fit({"time": [0.0], "input": [0.0],
                                                   "position": [0.0]})
    with pytest.raises(ValueError, match=r"hessian must be 'gauss-newton' or 'exact'"):
        DynamicFrictionFit(STATIC_TRUE, J, hessian="bfgs").fit(
            {"time": [0.0], "input": [0.0], "position": [0.0]})
    # a numpy integer is an integer
    assert StaticFrictionFit(grid_points=np.int64(9)).fit(_static_data()).result_.success


def test_fit_returns_self_and_a_failed_refit_leaves_nothing_stale(trajectory):
    est = StaticFrictionFit(asymmetric=True)
    assert est.fit(_static_data()) is est
    check_is_fitted(est)
    assert est.result_.params == est.params_ and est.stderr_ is est.result_.stderr
    assert est.bootstrap_info_ is None
    bad = _static_data()
    bad["velocity"] = bad["velocity"].copy()
    bad["velocity"][3] = 0.0
    with pytest.raises(DataError, match="zero velocity"):
        est.fit(bad)
    with pytest.raises(NotFittedError):
        est.params_  # noqa: B018 - the previous fit's estimate is gone
    drive = DriveFit()
    assert drive.fit(trajectory) is drive
    assert drive.condition_number_ == drive.result_.condition_number


def test_caller_initial_guesses_and_data_are_not_mutated(presliding):
    init = {"sigma0": 20.0, "sigma1": 0.02}
    pos0 = np.array(presliding["position"])
    est = DynamicFrictionFit(STATIC_TRUE, J, initial=init)
    assert est.fit(presliding) is est
    assert init == {"sigma0": 20.0, "sigma1": 0.02} and est.initial is init
    assert est.get_params()["initial"] is init
    np.testing.assert_array_equal(presliding["position"], pos0)
    # the fitted copy is the caller's guess, but a separate object
    assert est.initial_guess_ == init and est.initial_guess_ is not init
    est.initial_guess_["sigma0"] = -1.0
    assert est.result_.initial_guess["sigma0"] == 20.0 and init["sigma0"] == 20.0


# ---------------------------------------------------------------------------------------
# success / message / covariance: static
# ---------------------------------------------------------------------------------------
def _gauss_newton_reference(params: StaticFrictionParams, data, names) -> np.ndarray:
    """s² (JᵀJ)⁻¹ with J by central differences of the map: independent of the estimator."""
    v, f = data["velocity"], data["force"]
    base = params.to_dict()
    cols = []
    for n in names:
        h = 1e-6 * base[n]
        up = StaticFrictionParams(**{**base, n: base[n] + h}).steady_state(v)
        dn = StaticFrictionParams(**{**base, n: base[n] - h}).steady_state(v)
        cols.append((up - dn) / (2 * h))
    jac = np.column_stack(cols)
    r = f - params.steady_state(v)
    s2 = float(r @ r) / (v.size - len(names))
    return s2 * np.linalg.inv(jac.T @ jac)


def test_static_good_fit_success_and_gauss_newton_covariance():
    data = _static_data()
    r = StaticFrictionFit(asymmetric=True).fit(data).result_
    assert r.success is True
    assert r.message == ("converged: least-squares fit, cvxpy/CLARABEL (positive side: "
                         "optimal, negative side: optimal)")
    cov = _check_covariance(r)
    assert r.param_names == ("fc", "fs", "vs", "sigma2", "fc_neg", "fs_neg", "vs_neg",
                             "sigma2_neg")
    # against an independent Gauss-Newton covariance (finite-difference Jacobian),
    # compared on the correlation scale: the central differences (h = 1e-6 relative) are
    # accurate to ≈ 1e-9, 1e-6 leaves room for the conditioning of JᵀJ
    ref = _gauss_newton_reference(r.params, data, r.param_names)
    sd = np.sqrt(np.diag(ref))
    assert np.max(np.abs(cov - ref) / np.outer(sd, sd)) < 1e-6
    # the two sides are fitted separately: no correlation between them
    assert np.all(cov[:4, 4:] == 0.0)
    # and the estimate is where the covariance says (within 4σ of the truth)
    truth = STATIC_TRUE.to_dict()
    got = r.params.to_dict()
    assert all(abs(got[n] - truth[n]) < 4 * r.stderr[n] for n in r.param_names)
    _check_json(r)


def test_static_bootstrap_covariance_matches_its_stderr():
    data = _static_data()
    r = StaticFrictionFit(asymmetric=True, bootstrap=40, random_state=0).fit(data).result_
    assert r.success is True and r.bootstrap["used"] == 40
    cov = _check_covariance(r)  # its diagonal is the scaled-MAD stderr
    jac = StaticFrictionFit(asymmetric=True).fit(data).result_.covariance
    # the off-diagonal is the correlation of the resamples: Fc and σ2 trade off on each side
    # (Jacobian ρ = −0.68); 40 resamples estimate ρ to ≈ ±0.1 and the pairs bootstrap
    # differs somewhat from the Jacobian (−0.4 … −0.9 over seeds), so ρ < −0.3 is required
    # (a covariance without the correlations would give 0)
    rho_b = cov / np.outer(np.sqrt(np.diag(cov)), np.sqrt(np.diag(cov)))
    rho_j = jac / np.outer(np.sqrt(np.diag(jac)), np.sqrt(np.diag(jac)))
    names = r.param_names
    for a, b in (("fc", "sigma2"), ("fc_neg", "sigma2_neg")):
        i, j = names.index(a), names.index(b)
        assert rho_j[i, j] == pytest.approx(-0.68, abs=0.05)
        assert rho_b[i, j] < -0.3, (a, b, rho_b[i, j])
    _check_json(r)


def test_static_bootstrap_with_no_usable_resample_has_no_covariance():
    # one resample cannot give a spread: no standard errors, no covariance
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        r = StaticFrictionFit(bootstrap=1, random_state=0).fit(_static_data()).result_
    assert any("bootstrap resamples gave a usable fit" in str(w.message) for w in rec)
    assert r.bootstrap["used"] <= 1 and r.covariance is None
    assert r.success is True  # the estimate itself converged
    assert all(s == np.inf for s in r.stderr.values())
    _check_json(r)


@pytest.mark.filterwarnings("ignore:Solution may be inaccurate:UserWarning")
def test_static_solver_stopped_early_is_not_a_success(monkeypatch):
    # CLARABEL limited to 2 interior-point iterations, its "reduced" tolerances opened so it
    # reports AlmostSolved (cvxpy: optimal_inaccurate) instead of MaxIterations (which the
    # fit reports as an error, as before)
    import cvxpy as cp

    real_solve = cp.Problem.solve

    def two_iterations(self, *args, **kwargs):
        kwargs.update(max_iter=2, reduced_tol_gap_abs=1.0, reduced_tol_gap_rel=1.0,
                      reduced_tol_feas=1.0, reduced_tol_ktratio=1.0)
        return real_solve(self, *args, **kwargs)

    data = _static_data()
    good = StaticFrictionFit(asymmetric=True).fit(data).result_
    monkeypatch.setattr(cp.Problem, "solve", two_iterations)
    r = StaticFrictionFit(asymmetric=True, solver="CLARABEL").fit(data).result_
    assert r.success is False and good.success is True
    assert "stopped before converging" in r.message
    assert "positive side: optimal_inaccurate" in r.message
    assert r.params != good.params  # the early stop really changed the estimate
    assert r.to_dict()["success"] is False
    _check_json(r)


# ---------------------------------------------------------------------------------------
# success / message / covariance: dynamic
# ---------------------------------------------------------------------------------------
def test_dynamic_good_fit_success_and_covariance(presliding):
    est = DynamicFrictionFit(STATIC_TRUE, J).fit(presliding)
    r = est.result_
    assert r.success is True and r.message.startswith("converged: IPOPT ")
    assert f"after {r.iterations} iterations" in r.message
    assert r.param_names == ("sigma0", "sigma1") == r.free
    _check_covariance(r)
    # without static errors the covariance is the conditional one
    np.testing.assert_allclose(np.sqrt(np.diag(r.covariance)),
                               [r.stderr_conditional[k] for k in r.free], rtol=1e-12)
    _check_json(r)
    # with static errors propagated the covariance grows with them, still matching stderr
    stderr = {"fc": 3e-4, "fs": 3e-4, "vs": 2e-3, "sigma2": 1e-4}
    rs = DynamicFrictionFit(STATIC_TRUE, J, static_stderr=stderr).fit(presliding).result_
    cov = _check_covariance(rs)
    assert np.all(np.diag(cov) > np.diag(r.covariance))


def test_dynamic_iteration_limit_is_not_a_success(presliding):
    # 6 iterations: the shooting gaps are closed (< 1e-6) but IPOPT has not met its
    # tolerance; the fit returns its last iterate, flagged
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        r = DynamicFrictionFit(STATIC_TRUE, J, max_iter=6).fit(presliding).result_
    assert r.success is False
    assert r.message == ("not converged: IPOPT stopped at the iteration limit max_iter=6 "
                         "(Maximum_Iterations_Exceeded); the estimate is its last iterate")
    assert r.iterations == 6
    assert any(issubclass(w.category, IdentificationWarning) and "iteration limit"
               in str(w.message) for w in rec)
    _check_covariance(r)  # the Jacobian information of the last iterate is still there
    assert r.to_dict()["success"] is False
    # with 1 iteration the trajectory is still discontinuous: not a success, and it says so
    # (the CLI refuses to write such a fit, see tests/test_cli.py)
    with pytest.warns(IdentificationWarning, match="iteration limit"):
        r1 = DynamicFrictionFit(STATIC_TRUE, J, max_iter=1).fit(presliding).result_
    assert r1.success is False
    assert "shooting gaps" in r1.message and "discontinuous" in r1.message


# ---------------------------------------------------------------------------------------
# success / message / covariance: drive
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("method", ["jackknife", "newey-west"])
def test_drive_good_fit_success_and_covariance(trajectory, method):
    r = DriveFit(stderr_method=method).fit(trajectory).result_
    assert r.success is True
    assert r.message == f"least squares: full rank 4, condition number {r.condition_number:.3g}"
    assert r.param_names == ("inertia", "viscous", "coulomb", "offset")
    _check_covariance(r)
    assert abs(r.params["inertia"] - J) < 4 * r.stderr["inertia"]
    _check_json(r)


def test_drive_ill_conditioned_but_full_rank_is_still_a_success():
    # constant speed ±1 rad/s (triangle position): viscous and Coulomb torque separate only
    # through the filtered reversals; the regressor is ill-conditioned (≈ 1e4) but of full
    # rank, so the solve is a success with large standard errors, not a solver failure. The
    # data carry no acceleration, so the inertia comes out meaningless (-3.4e-6): the sanity
    # check refuses that by default, and force=True records why it was kept.
    from smcdesign.errors import FitError

    t = np.arange(20000) * T
    ph = (t % 0.5) / 0.5
    pos = np.where(ph < 0.5, ph, 1.0 - ph) * 0.5
    u = np.where(ph < 0.5, 1.0, -1.0) * (0.03 + 0.004)
    data = {"time": t, "position": pos, "force": u}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IdentificationWarning)
        with pytest.raises(FitError, match="inertia"):
            DriveFit().fit(data)
        fit = DriveFit().fit(data, force=True)
    r = fit.result_
    assert r.condition_number > 1e3 and r.success is True
    assert any("inertia" in reason for reason in fit.forced_)
    _check_covariance(r)


def test_drive_rank_deficient_regressor_is_not_a_success(trajectory):
    # A recorded trajectory never gives an exactly rank-deficient regressor (the filters
    # keep the columns independent, see above). Stretching the time axis by 1e170 makes the
    # acceleration θ/T² (≈ 1e-340) underflow to exactly 0.0: the data then carry no
    # information on the inertia at double precision.
    data = {"time": trajectory["time"] * 1e170, "position": trajectory["position"],
            "force": trajectory["force"]}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IdentificationWarning)
        r = DriveFit().fit(data).result_
    assert r.success is False
    assert r.message.startswith("rank-deficient regressor (rank ")
    assert "inertia" in r.message.split("not separable")[0]
    # no standard errors either: the jackknife needs full-rank leave-one-out regressors
    assert r.covariance is None and all(s == np.inf for s in r.stderr.values())
    assert "no standard errors" in r.message
    _check_json(r)


def test_fit_result_rejects_a_covariance_of_the_wrong_shape():
    r = StaticFrictionFit().fit(_static_data()).result_
    with pytest.raises(ValueError, match=r"covariance must be 4×4"):
        dataclasses.replace(r, covariance=np.eye(3))
