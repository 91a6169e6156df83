"""Virtual identification experiments and the shipped example data."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from smcdesign.friction import LuGreParams
from smcdesign.identification import load_data
from smcdesign.plants import reduced_order_model, two_mass_model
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
DATA = Path(__file__).resolve().parents[2] / "smcdesign" / "data"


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


# ---- one engine: the instrument is the engine's Instruments ----------------------------------
def test_instrument_maps_onto_the_engine_instruments():
    plant = reduced_order_model(friction=TRUE)
    inst = Instrument(quantization=1e-9, noise_std=2e-9, seed=5, delay=1, u_max=3.0)
    ins = inst.instruments(plant)
    assert (ins.quantization, ins.noise_std, ins.delay, ins.u_max, ins.seed) == (
        1e-9, 2e-9, 1, 3.0, 5)
    assert Instrument().instruments(plant).u_max == plant.u_max  # default: the plant's DAC
    assert Instrument().instruments(plant).delay == 0
    assert isinstance(Instrument(seed=None).instruments(plant).seed, int)
    with pytest.raises(ValueError, match="delay"):
        Instrument(delay=2)
    with pytest.raises(ValueError, match="u_max"):
        Instrument(u_max=0.0)


def test_presliding_is_measured_by_the_engine_with_the_instrument_noise_stream():
    plant = reduced_order_model(friction=TRUE)
    inst = Instrument(seed=4, noise_std=2e-9)
    d = presliding_experiment(plant, T, inst, hold=0.02, ramp_time=0.04)
    lead = plant.transmission
    noise = inst.rng().normal(0.0, inst.noise_std, len(d))
    np.testing.assert_allclose(d["position"], inst.measure(d["true_position"] * lead, noise)
                               / lead, rtol=0, atol=1e-12 * HENE_LAMBDA_512 / lead)


def test_delay_and_dac_limit_act_on_the_recorded_input():
    plant = reduced_order_model(friction=TRUE)
    base = presliding_experiment(plant, T, Instrument(seed=0), hold=0.01, ramp_time=0.0)
    late = presliding_experiment(plant, T, Instrument(seed=0, delay=1), hold=0.01,
                                 ramp_time=0.0)
    assert late["input"][0] == 0.0
    np.testing.assert_allclose(late["input"][1:], base["input"][:-1], rtol=1e-12)
    # the record is what the current sensor sees: K_u times the clipped command
    u_lim = 0.25 * float(np.max(base["input"])) / plant.actuator_gain
    clip = presliding_experiment(plant, T, Instrument(seed=0, u_max=u_lim), hold=0.01,
                                 ramp_time=0.0)
    assert np.max(np.abs(clip["input"])) == pytest.approx(plant.actuator_gain * u_lim)


# ---- a linear-motor stage: nothing in the experiments is specific to the ball screw ------------
STAGE_FRICTION = LuGreParams(sigma0=2e6, sigma1=900.0, sigma2=40.0, fc=3.0, fs=4.0, vs=2e-3)
#: A linear encoder of 10 nm resolution; its error is the quantization (no white noise).
ENCODER = Instrument(quantization=1e-8, noise_std=0.0, seed=0)


@pytest.fixture(scope="module")
def stage():
    from smcdesign.plants import linear_stage

    return linear_stage(mass=2.5, friction=STAGE_FRICTION, force_constant=8.0)


def test_sweep_on_a_linear_stage_measures_the_steady_state_map(stage):
    v = sweep_velocities(5e-4, 0.1, 5)  # 0.25 vs ... 50 vs [m/s], both directions
    d = constant_velocity_sweep(stage, T, ENCODER, v)
    np.testing.assert_allclose(d["velocity"], v, rtol=1e-3)
    # Error sources of the mean force against F_ss(mean measured speed): the window's speed
    # from two encoder readings, ±q / 0.2 s = ±5e-8 m/s, times the steepest slope of the map
    # (Stribeck ≈ 430 N·s/m) ≈ 2e-5 N; the bristle transient after >= 20 µm of travel, ten
    # deflection lengths Fs/σ0 = 2 µm (e^-10); the mean acceleration over the window ≈ 0;
    # and the speed jitter of ±1 count per sample (±5e-5 m/s) through the curvature of the
    # map, ½·F''·var(v) ≈ 1e-4 N. Together <= 5e-5 relative (observed 2e-5); 1e-3 leaves a
    # wide margin and still resolves the Stribeck dip (Fs - Fc = 1 N) and the viscous slope
    # (σ2·0.1 m/s = 4 N) by far.
    np.testing.assert_allclose(d["force"], stage.friction.steady_state(d["velocity"]),
                               rtol=1e-3)
    assert np.all(d["force_std"] < 0.1)  # N: one count of speed jitter times Kp ≈ 0.08 N


def test_presliding_on_a_linear_stage_is_the_bristle_spring(stage):
    fr = STAGE_FRICTION
    r = 0.1  # force / Fs: a small force, well below breakaway
    force = r * fr.fs
    nh, nr = int(round(0.05 / T)), int(round(0.4 / T))
    d = presliding_experiment(stage, T, ENCODER, amplitude=force, levels=[0.0], hold=0.05,
                              ramp_time=0.4)
    k_pos, k_neg = nh + nr // 4, nh + 3 * nr // 4  # the triangle's +force and -force samples
    assert d["input"][k_pos] == pytest.approx(force)
    assert d["input"][k_neg] == pytest.approx(-force)
    x = d["position"]
    half_swing = 0.5 * (x[k_pos] - x[k_neg])
    # Quasi-static LuGre presliding between ±F: dz/dx = 1 ∓ σ0 z / Fs, so the swing is
    # (Fs/σ0)·2·atanh(r), i.e. F/σ0 · atanh(r)/r = F/σ0 · (1 + 0.34 %) at r = 0.1; the two
    # encoder readings add ±q/2 = ±2.5 % of F/σ0 = 20 counts; the ramp (0.1 s to the peak,
    # presliding mode at 142 Hz) lags by well under 1 %. Tolerance 4 %.
    assert half_swing == pytest.approx(force / fr.sigma0, rel=0.04)
    expected = fr.fs / fr.sigma0 * math.atanh(r)
    true_swing = 0.5 * (d["true_position"][k_pos] - d["true_position"][k_neg])
    assert true_swing == pytest.approx(expected, rel=0.01)  # the dynamic lag alone
    counts = x / ENCODER.quantization
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)


@pytest.mark.slow
def test_the_studys_short_presliding_experiment_keeps_sigma0_sigma1() -> None:
    """identify_testbed's presliding experiment (50 ms levels, 0.3 s ramp) identifies σ0
    and σ1 within two standard errors of the default-length one (0.1 s, 0.6 s) on the
    default rig, and both fits converge."""
    from smcdesign.rig.identify import identify_rig, identify_testbed
    from smcdesign.rig.testbed import Testbed as Rig

    tb = Rig.load()
    short = identify_testbed(tb)
    long = identify_rig(tb.true_plant(), tb.T, tb.instruments, speeds=(0.005, 1.5),
                        seed=11, force_noise_std=2e-3, sweep_bandwidth_hz=50.0)
    assert short.convergence["dynamic"]["success"] and long.convergence["dynamic"]["success"]
    for key in ("sigma0", "sigma1"):
        a, b = getattr(short.friction, key), getattr(long.friction, key)
        # the standard errors of the two fits combined: a difference of two estimates
        se = math.hypot(short.dynamic_fit["stderr"][key], long.dynamic_fit["stderr"][key])
        assert abs(a - b) < 2 * se, (key, a, b, se)
