"""Drive fit (inertia, viscous, Coulomb, offset) on closed-loop trajectories."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from smcdesign.errors import DataError
from smcdesign.friction import LuGreParams
from smcdesign.identification import (
    DriveFit,
    IdentificationWarning,
)
from smcdesign.plants import reduced_order_model, two_mass_model
from smcdesign.rig.experiments import (
    Instrument,
    closed_loop_trajectory,
)

TRUE = LuGreParams(sigma0=30.0, sigma1=0.04, sigma2=0.004, fc=0.03, fs=0.04, vs=0.02,
                   fc_neg=0.021, fs_neg=0.028)
T = 2e-4
J = reduced_order_model(friction=TRUE).mech.inertia
COULOMB = 0.5 * (TRUE.fc + TRUE.fc_negative)  # symmetric level
OFFSET = 0.5 * (TRUE.fc - TRUE.fc_negative)  # direction bias appears as an offset
# Issue tolerance: inertia within 2 %. Viscous and Coulomb are the LuGre σ2, Fc; the
# Stribeck/bristle transients near reversals are excluded by the dead-band, 5 % is ample.
TOL_J, TOL_B, TOL_FC = 0.02, 0.05, 0.05


def _traj(seed: int, plant=None, **kw):
    plant = plant or reduced_order_model(friction=TRUE)
    return closed_loop_trajectory(
        plant, T, Instrument(seed=seed, torque_noise_std=2e-3), duration=2.0, **kw
    )


def test_recovery_and_coverage_over_seeds():
    inside = 0
    for seed in range(4):
        fit = DriveFit().fit(_traj(seed))
        p, s = fit.params_, fit.stderr_
        assert abs(p["inertia"] - J) / J < TOL_J
        assert abs(p["viscous"] - TRUE.sigma2) / TRUE.sigma2 < TOL_B
        assert abs(p["coulomb"] - COULOMB) / COULOMB < TOL_FC
        assert p["offset"] == pytest.approx(OFFSET, abs=5e-4)
        inside += abs(p["inertia"] - J) <= 3 * s["inertia"]
        assert fit.condition_number_ < 100
    assert inside >= 3  # "most" of 4 seeded repetitions


def test_asymmetric_levels_and_json():
    fit = DriveFit(coulomb="asymmetric").fit(_traj(7))
    p = fit.params_
    assert p["coulomb"] == pytest.approx(TRUE.fc, rel=TOL_FC)
    assert p["coulomb_neg"] == pytest.approx(TRUE.fc_negative, rel=TOL_FC)
    d = fit.result_.to_dict()
    assert d["kind"] == "drive-fit" and {"inertia", "viscous", "coulomb", "offset"} <= set(
        d["params"])
    assert d["fit"]["condition_number"] == pytest.approx(fit.condition_number_)


def test_two_mass_plant_inertia_within_tolerance():
    fit = DriveFit().fit(_traj(8, plant=two_mass_model(friction=TRUE)))
    assert abs(fit.params_["inertia"] - J) / J < TOL_J


def test_ill_conditioned_regressor_warns():
    # a single slow sine: acceleration and Coulomb/viscous terms nearly collinear
    data = _traj(9, frequencies_hz=(1.0,), amplitudes=(0.3,))
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        DriveFit(cond_threshold=5.0).fit(data)
    assert any(issubclass(w.category, IdentificationWarning) and "ill-conditioned"
               in str(w.message) for w in rec)


def test_bad_inputs():
    t = np.arange(1000) * T
    with pytest.raises(DataError, match="not uniform"):
        tt = t.copy()
        tt[500:] += 0.5 * T
        DriveFit().fit({"time": tt, "position": np.sin(t), "force": np.sin(t)})
    with pytest.raises(DataError, match="must move both ways"):
        DriveFit().fit({"time": t, "position": t, "force": np.ones_like(t)})
    with pytest.raises(ValueError, match="coulomb"):
        DriveFit(coulomb="both").fit({"time": t, "position": t, "force": t})


def _z(fit, truth):
    return {k: (fit.params_[k] - v) / fit.stderr_[k] for k, v in truth.items()}


TRUTH = {"inertia": J, "viscous": TRUE.sigma2, "coulomb": COULOMB, "offset": OFFSET}


def test_truth_within_3_sigma_over_seeds_reduced_order():
    # 8 independent records (position and torque noise): each parameter's truth inside ±3σ
    # in at least 7 of them, and all four at once in at least 7. (With the former
    # Newey-West errors seed 3 gave z = −4.1 for the inertia.)
    zs = [_z(DriveFit().fit(_traj(seed)), TRUTH) for seed in range(8)]
    for k in TRUTH:
        assert sum(abs(z[k]) <= 3 for z in zs) >= 7, (k, [round(z[k], 1) for z in zs])
    assert sum(all(abs(v) <= 3 for v in z.values()) for z in zs) >= 7


def test_stderr_matches_scatter_over_noise_realisations():
    # The torque-record noise is the only random input of the estimate that matters, and it
    # does not act on the plant: one closed-loop run, 100 noise draws added to its record.
    # The mean reported standard error must match the actual scatter of the estimates
    # (Newey-West gives 0.6–0.75× for viscous, Coulomb and offset, 0.75–0.9× for the
    # inertia; the block jackknife 0.9–1.25×).
    clean = closed_loop_trajectory(
        reduced_order_model(friction=TRUE), T, Instrument(seed=11, torque_noise_std=0.0),
        duration=2.0,
    )
    rng = np.random.default_rng(5)
    est, se = [], []
    for _ in range(100):
        u = clean["force"] + rng.normal(0.0, 2e-3, clean["force"].size)
        fit = DriveFit().fit({"time": clean["time"], "position": clean["position"], "force": u})
        est.append([fit.params_[k] for k in TRUTH])
        se.append([fit.stderr_[k] for k in TRUTH])
    ratio = np.mean(se, axis=0) / np.std(est, axis=0, ddof=1)
    # 100 draws estimate the scatter to ≈ ±7 %
    for k, r in zip(TRUTH, ratio, strict=True):
        assert 0.8 < r < 1.5, (k, r)


def test_bundled_example_drive_within_3_sigma():
    import json
    from pathlib import Path

    from smcdesign.identification import load_data

    data_dir = Path(__file__).resolve().parents[2] / "smcdesign" / "data"
    truth = json.loads((data_dir / "example_truth.json").read_text())["drive_truth"]
    data = load_data(data_dir / "example_drive.mat",
                     {"time": "t", "position": "theta", "force": "torque"})
    fit = DriveFit().fit(data)
    z = _z(fit, truth)
    # formerly inertia z = −4.1 (stderr 1.4e-7 against an actual scatter of ≈ 2.9e-7)
    assert all(abs(v) <= 3 for v in z.values()), z


def test_newey_west_option_and_bad_stderr_options():
    data = _traj(0)
    nw = DriveFit(stderr_method="newey-west", hac_lag=20).fit(data)
    jk = DriveFit(n_blocks=12).fit(data)
    assert nw.params_ == pytest.approx(jk.params_)  # same estimate, different errors
    assert all(np.isfinite(v) and v > 0 for v in {**nw.stderr_, **jk.stderr_}.values())
    with pytest.raises(ValueError, match="stderr_method"):
        DriveFit(stderr_method="hac").fit(data)
    with pytest.raises(ValueError, match="n_blocks"):
        DriveFit(n_blocks=2).fit(data)
