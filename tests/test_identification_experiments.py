"""Virtual identification experiments and the shipped example data."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from smcdesign.friction.lugre import LuGreParams
from smcdesign.identification import load_data
from smcdesign.plants.ballscrew import reduced_order_model, two_mass_model
from smcdesign.rig.experiments import (
    HENE_LAMBDA_512,
    Instrument,
    closed_loop_trajectory,
    constant_velocity_sweep,
    presliding_experiment,
    sweep_velocities,
)

TRUE = LuGreParams(sigma0=30.0, sigma1=0.04, sigma2=0.004, fc=0.03, fs=0.04, vs=0.02,
                   fc_neg=0.021, fs_neg=0.028)
T = 2e-4
DATA = Path(__file__).resolve().parents[1] / "smcdesign" / "data"


def test_instrument_validation_and_quantization():
    with pytest.raises(ValueError, match="noise_std"):
        Instrument(noise_std=-1.0)
    inst = Instrument(noise_std=0.0)
    y = inst.measure(np.array([0.4 * HENE_LAMBDA_512, 1.6 * HENE_LAMBDA_512]), 0.0)
    np.testing.assert_allclose(y, [0.0, 2 * HENE_LAMBDA_512])


def test_presliding_stays_below_breakaway_and_is_quantized():
    plant = reduced_order_model(friction=TRUE)
    d = presliding_experiment(plant, T, Instrument(seed=0), hold=0.05, ramp_time=0.2)
    assert np.max(np.abs(d["input"])) == pytest.approx(0.5 * TRUE.fs_negative)
    # presliding: motion well inside Fs/σ0 ≈ 1.3e-3 rad
    assert np.max(np.abs(d["true_position"])) < TRUE.fs / TRUE.sigma0
    counts = d["position"] * plant.mech.lead / HENE_LAMBDA_512
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)


def test_sweep_measures_the_reference_velocity():
    plant = reduced_order_model(friction=TRUE)
    v = sweep_velocities(0.05, 1.0, 3)
    d = constant_velocity_sweep(plant, T, Instrument(seed=0), v, average_time=0.1)
    np.testing.assert_allclose(d["velocity"], v, rtol=0.01)
    assert np.all(np.sign(d["force"]) == np.sign(v))
    with pytest.raises(ValueError, match="non-zero"):
        constant_velocity_sweep(plant, T, Instrument(), [0.0, 1.0])


def test_trajectory_runs_on_two_mass_plant():
    d = closed_loop_trajectory(two_mass_model(friction=TRUE), T, Instrument(seed=1),
                               duration=0.5)
    assert np.all(np.isfinite(d["position"]))
    assert np.max(np.abs(d["position"] - d["reference"])) < 0.05  # PD tracking error [rad]


def test_example_data_and_truth_sidecar():
    truth = json.loads((DATA / "example_truth.json").read_text())
    assert LuGreParams.from_dict(truth["friction"]) == TRUE
    total = 0
    for name, cols in truth["files"].items():
        d = load_data(DATA / name, cols)
        assert len(d) > 10
        total += (DATA / name).stat().st_size
    assert total < 300_000  # issue: example data < 300 kB
