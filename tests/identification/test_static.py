"""Static (Stribeck) friction map fit on virtual constant-velocity PI sweeps."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from smcdesign.errors import DataError, FitError
from smcdesign.friction import LuGreParams
from smcdesign.identification import (
    IdentificationWarning,
    MeasuredData,
    StaticFrictionFit,
    StaticFrictionParams,
    StaticFrictionResult,
)
from smcdesign.plants import reduced_order_model
from smcdesign.rig.experiments import (
    Instrument,
    constant_velocity_sweep,
    sweep_velocities,
)

TRUE = LuGreParams(sigma0=30.0, sigma1=0.04, sigma2=0.004, fc=0.03, fs=0.04, vs=0.02,
                   fc_neg=0.021, fs_neg=0.028)
TRUTH = StaticFrictionParams.from_lugre(TRUE).to_dict()
T = 2e-4
# Torque record noise 2 mN·m rms (≈ 7 % of Fc per sample: current sensing), interferometer
# 632.8 nm/512 with 1 nm rms noise: the defaults of Instrument plus torque noise.
INSTRUMENT = dict(torque_noise_std=2e-3)
VELOCITIES = sweep_velocities(0.005, 4.0, 10)

# Tolerances of the issue ("Identification from measured data"): Fc, Fs 3 %, σ2 8 %,
# vs 20 %.
TOL = {"fc": 0.03, "fs": 0.03, "sigma2": 0.08, "vs": 0.20}


def _sweep(seed: int) -> MeasuredData:
    plant = reduced_order_model(friction=TRUE)
    return constant_velocity_sweep(
        plant, T, Instrument(seed=seed, **INSTRUMENT), VELOCITIES,
        settle_travel=15e-6, average_travel=8e-6, average_time=0.15,
    )


@pytest.fixture(scope="module")
def sweep0() -> MeasuredData:
    return _sweep(0)


def _rel_errors(params: StaticFrictionParams) -> dict[str, float]:
    got = params.to_dict()
    return {k: abs(got[k] - TRUTH[k]) / TRUTH[k] for k in TRUTH if k != "delta"}


def _tol(name: str) -> float:
    return TOL[name.removesuffix("_neg")]


def test_noise_free_map_is_recovered_exactly():
    v = np.concatenate([-np.geomspace(1e-3, 1, 15), np.geomspace(1e-3, 1, 15)])
    truth = StaticFrictionParams(fc=1.0, fs=1.5, vs=0.01, sigma2=0.4)
    fit = StaticFrictionFit().fit({"velocity": v, "force": truth.steady_state(v)})
    for k, val in truth.to_dict().items():
        assert fit.params_.to_dict()[k] == pytest.approx(val, rel=1e-5)  # solver tolerance
    assert fit.result_.r2 == pytest.approx(1.0)
    assert fit.residuals_.shape == v.shape


def test_asymmetric_recovery_from_pi_sweep(sweep0):
    fit = StaticFrictionFit(asymmetric=True).fit(sweep0)
    err = _rel_errors(fit.params_)
    for k, e in err.items():
        assert e < _tol(k), (k, e)
    r = fit.result_
    assert r.n == VELOCITIES.size and r.r2 > 0.999
    d = r.to_dict()
    assert d["kind"] == "static-friction-fit" and set(d["params_negative"]) == {
        "fc", "fs", "vs", "sigma2"}
    assert set(d["fit"]) >= {"rmse", "r2", "n"}


def test_truth_inside_3_sigma_in_most_seeded_repetitions():
    # 4 independent noise realisations; "most" = at least 3 of 4 contain all eight true
    # parameters in ±3σ (the sweep has a small deterministic bias from velocity ripple
    # at the lowest speeds, ≈ 1e-5 N·m, well inside the ≈ 3e-5 N·m standard errors).
    inside = 0
    for seed in range(1, 5):
        fit = StaticFrictionFit(asymmetric=True).fit(_sweep(seed))
        got = fit.params_.to_dict()
        inside += all(abs(got[k] - TRUTH[k]) <= 3 * fit.stderr_[k]
                      for k in TRUTH if k != "delta")
        for k, e in _rel_errors(fit.params_).items():
            assert e < _tol(k), (seed, k, e)
    assert inside >= 3


def test_outliers_robust_loss_holds_plain_ls_does_not(sweep0):
    v = np.array(sweep0["velocity"])
    f = np.array(sweep0["force"])
    # three gross outliers (+40 %, −35 %, +50 %): two on the positive side, one negative
    for i, factor in ((4, 1.40), (7, 0.65), (15, 1.50)):
        f[i] *= factor
    data = {"velocity": v, "force": f}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        # the outliers pull the plain fit's vs onto the support floor: it is refused unless
        # forced (tests/identification/test_failures_static.py)
        plain = StaticFrictionFit(asymmetric=True).fit(data, force=True)
    robust = StaticFrictionFit(asymmetric=True, robust=True).fit(data)
    err_r = _rel_errors(robust.params_)
    err_p = _rel_errors(plain.params_)
    for k, e in err_r.items():
        assert e < _tol(k), (k, e)
    assert any(e > _tol(k) for k, e in err_p.items()), err_p
    assert robust.result_.robust and robust.result_.to_dict()["fit"]["robust"] is True


def _delta_data():
    rng = np.random.default_rng(3)
    v = np.concatenate([-np.geomspace(2e-3, 2, 20), np.geomspace(2e-3, 2, 20)])
    truth = StaticFrictionParams(fc=0.03, fs=0.04, vs=0.02, sigma2=0.004, delta=1.5)
    return {"velocity": v, "force": truth.steady_state(v) + rng.normal(0, 5e-5, v.size)}


def test_fit_delta():
    fit = StaticFrictionFit(fit_delta=True).fit(_delta_data())
    # noise 5e-5 N·m on 40 points determines δ to ≈ 1 %; 10 % leaves margin
    assert fit.params_.delta == pytest.approx(1.5, rel=0.1)
    assert set(fit.stderr_) == {"fc", "fs", "vs", "sigma2", "delta"}


def test_bootstrap_stderr_agrees_with_jacobian():
    data = _delta_data()
    jac = StaticFrictionFit(delta=1.5).fit(data).stderr_
    boot = StaticFrictionFit(delta=1.5, bootstrap=15, random_state=0).fit(data).stderr_
    for k in jac:
        # 15 resamples estimate a standard deviation to ≈ ±20 %; allow a factor 2.5
        assert jac[k] / 2.5 < boot[k] < 2.5 * jac[k], (k, jac[k], boot[k])


def test_options_and_input_are_not_mutated():
    v = np.concatenate([-np.geomspace(1e-3, 1, 8), np.geomspace(1e-3, 1, 8)])
    f = StaticFrictionParams(fc=1.0, fs=1.5, vs=0.01, sigma2=0.4).steady_state(v)
    v0, f0 = v.copy(), f.copy()
    est = StaticFrictionFit(vs_guess=0.01, units={"velocity": "m/s", "force": "N"})
    est.fit({"velocity": v, "force": f})
    np.testing.assert_array_equal(v, v0)
    np.testing.assert_array_equal(f, f0)
    assert est.vs_guess == 0.01 and est.result_.units["force"] == "N"
    assert est.predict([0.5]).shape == (1,)


def test_zero_velocity_and_too_few_points_per_side():
    with pytest.raises(DataError, match=r"row 2 has zero velocity"):
        StaticFrictionFit().fit({"velocity": [1.0, 0.0, 2, 3, 4, 5], "force": [1.0] * 6})
    with pytest.raises(DataError, match=r"only 2 point\(s\) with negative velocity"):
        StaticFrictionFit(asymmetric=True).fit(
            {"velocity": [1.0, 2, 3, 4, 5, -1, -2], "force": [1.0] * 5 + [-1.0] * 2})
    with pytest.raises(ValueError, match="grid_points"):
        StaticFrictionFit(grid_points=2).fit({"velocity": [1.0] * 6, "force": [1.0] * 6})


def test_unresolved_vs_is_refused_unless_forced():
    # speeds 1 … 2 only: the Stribeck drop is not in the data, vs lands on a grid edge
    v = np.concatenate([-np.geomspace(1.0, 2.0, 6), np.geomspace(1.0, 2.0, 6)])
    f = np.sign(v) * 1.0 + 0.4 * v + np.random.default_rng(0).normal(0, 1e-3, v.size)
    with pytest.raises(FitError, match=r"^static fit refused: map: .*vs = "):
        StaticFrictionFit().fit({"velocity": v, "force": f})
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        fit = StaticFrictionFit().fit({"velocity": v, "force": f}, force=True)
    assert any(issubclass(w.category, IdentificationWarning) for w in rec)
    assert fit.forced_ and "forced:" in fit.result_.message


def test_result_json_roundtrip_and_plot(sweep0, tmp_path):
    r = StaticFrictionFit(asymmetric=True).fit(sweep0).result_
    r.save(tmp_path / "fit.json")
    params, stderr = StaticFrictionResult.load_params(tmp_path / "fit.json")
    assert params == r.params and stderr["fs_neg"] == pytest.approx(r.stderr["fs_neg"])
    fig = r.plot(tmp_path / "fit.png")
    assert (tmp_path / "fit.png").stat().st_size > 1000 and len(fig.axes) == 2
    lo, hi = r.interval("fc")
    assert lo < r.params.fc < hi


# --- solvers of the vs profile, large robust fits, robust bootstrap ----------------------
def _side_problem_cases():
    from smcdesign.identification.static import _SideProblem

    rng = np.random.default_rng(7)
    a = np.geomspace(2e-3, 3.0, 60)
    cases = []
    # (truth fc, fs, sigma2): interior optimum, Fs = Fc (no Stribeck drop), σ2 = 0
    for fc, fs, s2 in ((0.03, 0.04, 0.004), (0.03, 0.03, 0.004), (0.03, 0.045, 0.0)):
        y = fc + (fs - fc) * np.exp(-((a / 0.02) ** 2)) + s2 * a + rng.normal(0, 2e-4, a.size)
        y[[5, 20, 41]] *= (1.5, 0.6, 1.4)  # gross outliers
        for loss in ("ls", "huber", "l1"):
            cases.append(_SideProblem(a, y, loss=loss, huber_m=1.345, solver="CLARABEL",
                                      scale=float(np.max(y)), robust_scale=0.01))
    return cases


def test_profile_solver_agrees_with_cvxpy():
    # the numpy solver used for the vs search and the cvxpy solve used for the estimate
    # minimise the same convex problem, also where a constraint is active
    for sp in _side_problem_cases():
        for vs in (0.004, 0.02, 0.3):
            obj_np, th_np = sp.profile(vs, 2.0)
            obj_cp, th_cp = sp.solve(vs, 2.0)
            assert obj_np == pytest.approx(obj_cp, rel=1e-6, abs=1e-12), (sp.loss, vs)
            if sp.loss != "l1":  # the L1 minimiser need not be unique
                np.testing.assert_allclose(th_np, th_cp, rtol=1e-4, atol=1e-7 * sp.scale)


def _big_map(seed: int, n_per_side: int = 5000):
    static = StaticFrictionParams.from_lugre(TRUE)
    rng = np.random.default_rng(seed)
    a = np.geomspace(2e-3, 5.0, n_per_side)
    v = np.concatenate([a, -a])
    f = static.steady_state(v) + rng.normal(0.0, 2e-4, v.size)
    bad = rng.choice(v.size, v.size // 50, replace=False)  # 2 % gross outliers, one-sided
    f[bad] += np.sign(v[bad]) * rng.uniform(0.01, 0.03, bad.size)
    return {"velocity": v, "force": f}


def test_robust_fit_of_10000_points_is_robust():
    # its time is measured by benchmarks/bench_identification.py (tests do not time): the
    # vs search runs on the numpy kernels, cvxpy solves only the final problems, reduced to
    # the points near the loss's kink
    data = _big_map(0)
    fit = StaticFrictionFit(asymmetric=True, robust=True).fit(data)
    for k, e in _rel_errors(fit.params_).items():
        assert e < 0.2 * _tol(k), (k, e)
    plain = StaticFrictionFit(asymmetric=True).fit(data)
    assert max(_rel_errors(plain.params_)[k] / _tol(k) for k in ("fc", "fc_neg")) > 0.2


def test_bootstrap_discards_unresolved_resamples_and_is_robust(tmp_path):
    from smcdesign.identification import load_data

    data = load_data(Path(__file__).resolve().parents[2] / "smcdesign" / "data"
                     / "example_static_map.csv",
                     {"velocity": "velocity_rad_s", "force": "torque_Nm"})
    jac = StaticFrictionFit(asymmetric=True).fit(data).stderr_
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        fit = StaticFrictionFit(asymmetric=True, bootstrap=40, random_state=1).fit(data)
    info = fit.bootstrap_info_
    # a few resamples drop the slowest runs: their Fs, vs are arbitrary (the former plain
    # standard deviation came out 10⁴ times the Jacobian error for fs_neg)
    assert info["discarded"] > 0 and info["used"] + info["discarded"] == 40
    assert info["discarded"] == sum(info[k] for k in ("failed", "grid_edge", "bound",
                                                      "below_data"))
    assert any("bootstrap resamples discarded" in str(w.message) for w in rec)
    for k in jac:
        assert jac[k] / 3 < fit.stderr_[k] < 3 * jac[k], (k, jac[k], fit.stderr_[k])
    d = fit.result_.to_dict()
    assert d["fit"]["bootstrap"]["discarded"] == info["discarded"]
    assert d["fit"]["bootstrap"]["spread"] == "scaled MAD"
    fit.result_.save(tmp_path / "boot.json")
    assert StaticFrictionResult.load_params(tmp_path / "boot.json")[1] == pytest.approx(
        fit.stderr_)
    assert StaticFrictionFit().fit(_delta_data()).bootstrap_info_ is None


def test_robust_fit_with_exactly_repeated_rows():
    # 8 distinct runs per side, some repeated exactly (as in a bootstrap resample): the L1
    # start interpolates most distinct rows, so the MAD of all residuals collapsed to
    # round-off and the Huber solve failed ("infeasible"); the scale now comes from the
    # distinct non-zero residuals
    from smcdesign.identification import load_data

    data = load_data(Path(__file__).resolve().parents[2] / "smcdesign" / "data"
                     / "example_static_map.csv",
                     {"velocity": "velocity_rad_s", "force": "torque_Nm"})
    pos = [0, 0, 1, 3, 3, 3, 5, 6, 8, 8, 10, 11]
    idx = np.array(pos + [12 + i for i in pos])
    fit = StaticFrictionFit(asymmetric=True, robust=True).fit(
        {"velocity": data["velocity"][idx], "force": data["force"][idx]})
    for k, e in _rel_errors(fit.params_).items():
        assert e < _tol(k), (k, e)
