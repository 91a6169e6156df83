"""Static (Stribeck) friction map fit on virtual constant-velocity PI sweeps."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from smcdesign.errors import DataError
from smcdesign.friction import LuGreParams
from smcdesign.identification import (
    IdentificationWarning,
    Instrument,
    MeasuredData,
    StaticFrictionFit,
    StaticFrictionParams,
    StaticFrictionResult,
    constant_velocity_sweep,
    sweep_velocities,
)
from smcdesign.plant import reduced_order_model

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
    plain = StaticFrictionFit(asymmetric=True).fit(data)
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


def test_unresolved_vs_warns():
    v = np.concatenate([-np.geomspace(1.0, 2.0, 6), np.geomspace(1.0, 2.0, 6)])
    f = np.sign(v) * 1.0 + 0.4 * v + np.random.default_rng(0).normal(0, 1e-3, v.size)
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        StaticFrictionFit().fit({"velocity": v, "force": f})
    assert any(issubclass(w.category, IdentificationWarning) for w in rec)


def test_result_json_roundtrip_and_plot(sweep0, tmp_path):
    r = StaticFrictionFit(asymmetric=True).fit(sweep0).result_
    r.save(tmp_path / "fit.json")
    params, stderr = StaticFrictionResult.load_params(tmp_path / "fit.json")
    assert params == r.params and stderr["fs_neg"] == pytest.approx(r.stderr["fs_neg"])
    fig = r.plot(tmp_path / "fit.png")
    assert (tmp_path / "fit.png").stat().st_size > 1000 and len(fig.axes) == 2
    lo, hi = r.interval("fc")
    assert lo < r.params.fc < hi
