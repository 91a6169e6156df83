"""Dynamic LuGre fit (σ0, σ1) by output-error multiple shooting on presliding data."""

from __future__ import annotations

import pytest

from smcdesign.friction import LuGreParams
from smcdesign.identification import (
    DynamicFrictionFit,
    StaticFrictionFit,
    StaticFrictionParams,
    initial_guess,
)
from smcdesign.plants import reduced_order_model
from smcdesign.rig.experiments import (
    Instrument,
    constant_velocity_sweep,
    presliding_experiment,
    sweep_velocities,
)

TRUE = LuGreParams(sigma0=30.0, sigma1=0.04, sigma2=0.004, fc=0.03, fs=0.04, vs=0.02,
                   fc_neg=0.021, fs_neg=0.028)
T = 2e-4
PLANT = reduced_order_model(friction=TRUE)
J = PLANT.mech.inertia
STATIC_TRUE = StaticFrictionParams.from_lugre(TRUE)
# Tolerances of the issue: σ0 within 10 %, σ1 within 30 %.
TOL_S0, TOL_S1 = 0.10, 0.30


def _presliding(seed: int):
    # shortened Fig.-3 protocol (0.05 s per level + 0.3 s ramp ≈ 0.8 s, 4000 samples)
    return presliding_experiment(PLANT, T, Instrument(seed=seed), hold=0.05, ramp_time=0.3)


@pytest.fixture(scope="module")
def static_fit():
    sweep = constant_velocity_sweep(
        PLANT, T, Instrument(seed=11, torque_noise_std=2e-3), sweep_velocities(0.005, 4.0, 10),
        settle_travel=15e-6, average_travel=8e-6, average_time=0.15,
    )
    return StaticFrictionFit(asymmetric=True).fit(sweep)


def test_physical_initial_guess_is_close():
    g = initial_guess(_presliding(0), STATIC_TRUE, J)
    # plateau stiffness ignores the overshoot path (≈ 5 %); the 2nd-order fit ≈ 10 %
    assert g["sigma0"] == pytest.approx(30.0, rel=0.15)
    assert g["sigma1"] == pytest.approx(0.04, rel=0.3)


def test_recovery_with_fitted_static_map(static_fit):
    fit = DynamicFrictionFit(
        static_fit.params_, J, static_stderr=static_fit.stderr_
    ).fit(_presliding(1))
    p = fit.params_
    assert abs(p.sigma0 - 30.0) / 30.0 < TOL_S0
    assert abs(p.sigma1 - 0.04) / 0.04 < TOL_S1
    r = fit.result_
    assert r.rmse < 5e-6  # ≈ quantization 1.55e-6 rad + 1.26e-6 rad noise
    assert r.stderr["sigma0"] >= r.stderr_conditional["sigma0"]  # static uncertainty added
    d = r.to_dict()
    assert d["kind"] == "dynamic-friction-fit"
    assert {"sigma0", "sigma1", "fc", "fs", "vs", "sigma2"} <= set(d["params"])
    assert "params_negative" in d and set(d["stderr"]) == {"sigma0", "sigma1"}


def test_truth_inside_3_sigma_in_most_seeded_repetitions():
    # conditional on the true static map (the Gauss-Newton standard errors describe the
    # measurement noise); at least 2 of 3 seeds must cover both parameters
    inside = 0
    for seed in (2, 3, 4):
        fit = DynamicFrictionFit(STATIC_TRUE, J).fit(_presliding(seed))
        lo0, hi0 = fit.result_.interval("sigma0")
        lo1, hi1 = fit.result_.interval("sigma1")
        inside += (lo0 <= 30.0 <= hi0) and (lo1 <= 0.04 <= hi1)
        assert abs(fit.params_.sigma0 - 30.0) / 30.0 < TOL_S0
        assert abs(fit.params_.sigma1 - 0.04) / 0.04 < TOL_S1
    assert inside >= 2


def test_initial_values_are_not_mutated_and_options_validated(tmp_path):
    init = {"sigma0": 20.0, "sigma1": 0.02}
    est = DynamicFrictionFit(STATIC_TRUE, J, initial=init, shooting_interval=20)
    est.fit(_presliding(5))
    assert init == {"sigma0": 20.0, "sigma1": 0.02}
    assert est.initial_guess_ == init
    assert abs(est.params_.sigma0 - 30.0) / 30.0 < TOL_S0
    fig = est.result_.plot(tmp_path / "dyn.png")
    assert len(fig.axes) == 3 and (tmp_path / "dyn.png").exists()
    with pytest.raises(ValueError, match="unknown parameter"):
        DynamicFrictionFit(STATIC_TRUE, J, free=("sigma9",)).fit(_presliding(5))
    with pytest.raises(ValueError, match="inertia"):
        DynamicFrictionFit(STATIC_TRUE, -1.0).fit(_presliding(5))
