"""Generic plants: the linear-motor stage against an independent Radau reference, a hand-built
plant of another name (same physics: nothing depends on the name), the user's state-space
model plus friction, to_nlsys, payload and inertia hooks."""

from __future__ import annotations

import dataclasses
import math

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp

from smcdesign.config import config_from_dict
from smcdesign.design import design_point, study_from_config
from smcdesign.errors import ModelError
from smcdesign.friction import GMS, GMSParams, LuGreParams
from smcdesign.plants import LinearStageParams, compose, from_statespace, linear_stage
from smcdesign.rig import Rig
from smcdesign.sim import ClosedLoop, Instruments, Simulator
from smcdesign.sim.references import Sine

T = 1e-4
FR = LuGreParams(sigma0=2e6, sigma1=900.0, sigma2=40.0, fc=3.0, fs=4.0, vs=2e-3)
M, KF = 2.5, 8.0
FLEX = {"load_mass": 0.8, "load_stiffness": 2e7, "load_damping": 60.0}


def lugre_np(z: float, v: float) -> tuple[float, float]:
    """LuGre written out by hand (numpy), independent of smcdesign's CasADi expressions."""
    g = FR.fc + (FR.fs - FR.fc) * math.exp(-((v / FR.vs) ** 2))
    dz = v - abs(v) * FR.sigma0 * z / g
    return dz, FR.sigma0 * z + FR.sigma1 * dz + FR.sigma2 * v


def stage_rhs(t: float, x: np.ndarray, u: float) -> list[float]:
    """Carriage + flexible load + LuGre on the carriage, by hand."""
    xc, vc, xl, vl, z = x
    dz, fr = lugre_np(z, vc)
    fc = FLEX["load_stiffness"] * (xc - xl) + FLEX["load_damping"] * (vc - vl)
    return [vc, (u - fr - fc) / M, vl, fc / FLEX["load_mass"], dz]


def test_flexible_stage_matches_radau_reference():
    """ZOH force steps through creep, breakaway and reversal: the engine (RK4 substeps with
    refinement at reversals) against Radau over each sample (rtol 1e-11). 0.05 nm: half the
    project's 0.1 nm target; measured 0.027 nm with the default 6 substeps (4 gave 0.13 nm,
    which is why the minimum is 6)."""
    plant = linear_stage(M, FR, KF, measure="carriage", **FLEX)
    u = np.concatenate([np.full(300, 3.5), np.full(300, 4.5), np.full(400, -4.5)])
    res = Simulator(plant, T).simulate(u)
    x = np.zeros(5)
    ref = [0.0]
    for uk in u:
        sol = solve_ivp(stage_rhs, (0.0, T), x, method="Radau", rtol=1e-11,
                        atol=[1e-16, 1e-13, 1e-16, 1e-13, 1e-17], args=(uk,))
        x = sol.y[:, -1]
        ref.append(x[0])
    err = np.max(np.abs(res.position - np.array(ref)))
    assert np.max(np.abs(ref)) > 1e-6  # it did break away (a real test of sliding)
    assert err < 0.05e-9, err


def test_load_mode_is_the_closed_form():
    """Free-free two-mass mode: ω² = k (1/m + 1/m_l), ζ = b (1/m + 1/m_l) / (2ω)."""
    plant = linear_stage(M, FR, KF, **FLEX)
    md = plant.modes()
    mu = 1 / M + 1 / FLEX["load_mass"]
    w = math.sqrt(FLEX["load_stiffness"] * mu)
    assert md.frequency_hz[0] == pytest.approx(w / (2 * math.pi), rel=1e-9)
    assert md.damping[0] == pytest.approx(FLEX["load_damping"] * mu / (2 * w), rel=1e-6)
    assert plant.rigid_inertia == M + FLEX["load_mass"] and plant.drive_inertia == M
    assert plant.transmission == 1.0 and plant.actuator_gain == KF


def test_hand_built_plant_of_another_name_has_the_same_physics():
    """The bug the architecture fixes: physics depended on the plant's name. A stage written
    by hand with compose() under another name, and the library's stage renamed, give the same
    open-loop run, closed-loop run and design as linear_stage()."""
    lib = linear_stage(M, FR, KF, measure="load", **FLEX)
    p = LinearStageParams(M, KF, **FLEX)

    def rhs(x, u, fr):
        import casadi as ca

        fc = p.load_stiffness * (x[0] - x[2]) + p.load_damping * (x[1] - x[3])
        return ca.vertcat(x[1], (u - fr - fc) / p.mass, x[3], fc / p.load_mass)

    hand = compose("my_motor", ("pos", "vel", "tool", "tool_vel"), rhs, lambda x: x[2], FR,
                   mech=p, drive_position=0, drive_velocity=1, drive_inertia=M,
                   rigid_inertia=M + p.load_mass, actuator_gain=KF, u_max=10.0,
                   transmission=1.0, rest_direction=(1.0, 0.0, 1.0, 0.0))
    renamed = dataclasses.replace(lib, name="two_mass")  # the name the old code tested for
    u = np.concatenate([np.full(200, 4.5), np.full(300, -4.5)])
    r0 = Simulator(lib, T).simulate(u)
    for other in (hand, renamed):
        r = Simulator(other, T).simulate(u)
        assert r.substeps == r0.substeps
        # same expressions, same order of operations: equal to rounding
        assert_allclose(r.x, r0.x, rtol=1e-13, atol=1e-18)
    assert_allclose(hand.modes().frequency_hz, lib.modes().frequency_hz, rtol=1e-12)
    # closed loop with a registry controller built from each plant as its own nominal model
    from smcdesign.controllers.registry import ControllerContext, build_controller

    ins = Instruments(quantization=1e-9, noise_std=0.3e-9, delay=1, seed=1)
    runs = []
    for plant in (lib, hand, renamed):
        ctx = ControllerContext(plant, T=T, kalman=False, lam=300.0, eta=0.02)
        ctrl = build_controller("vgsmc", {}, ctx)
        runs.append(ClosedLoop(plant, ctrl, ins).run(0.05, Sine(1e-6, 5.0)))
    for r in runs[1:]:
        assert_allclose(r.signals["y"], runs[0].signals["y"], rtol=0, atol=1e-15)


def test_design_of_a_stage_does_not_depend_on_the_plant_name():
    """λ from the stage's own load mode (not a guessed 24 Hz mode): a config with the stage,
    and the same config whose true and nominal plants are renamed, design the same point."""
    cfg = config_from_dict({
        "rig": {"sample_time": 2e-4,
                "plant": {"kind": "linear_stage", "mass": M, "force_constant": KF,
                          "load_mass": 0.8, "load_stiffness": 2e6, "load_damping": 20.0,
                          "measure": "carriage"},
                "friction": {"model": "lugre", **FR.to_dict()}},
        "design": {"k_flex": 5.0, "lambda_T_max": 0.5, "eta_min": 0.02,
                   "phi_candidates": [1e-4, 1e-3]},
        "controller": {"kind": "vgsmc", "kalman": False},
    }, "stage")
    study = study_from_config(cfg)
    pt = design_point(study)
    w_load = math.sqrt(2e6 * (1 / M + 1 / 0.8))
    assert pt.lam.binding == "flexure" and pt.lam.lam == pytest.approx(w_load / 5, rel=1e-9)
    renamed = dataclasses.replace(
        study, plant_true=dataclasses.replace(study.plant_true, name="anything"),
        plant_nominal=dataclasses.replace(study.plant_nominal, name="two_mass"))
    pt2 = design_point(renamed)
    assert (pt2.lam.lam, pt2.eta.eta, pt2.K_fixed, pt2.phi.phi) == (
        pt.lam.lam, pt.eta.eta, pt.K_fixed, pt.phi.phi)


def test_state_space_plant_with_friction_at_its_input():
    """The user's control.StateSpace of the flexible stage plus LuGre at its input: the same
    physics as linear_stage (matrix form: agreement to rounding, 1e-9 relative), inertias
    derived from (A, B, C) (rigid inertia by the low-frequency limit: 1e-5)."""
    lib = linear_stage(M, FR, KF, measure="carriage", **FLEX)
    sys = lib.linearize(friction="none")
    ss = from_statespace(sys, FR, drive_position=0, drive_velocity=1, actuator_gain=KF,
                         name="from_fe_model")
    assert ss.drive_inertia == pytest.approx(M, rel=1e-12)
    assert ss.rigid_inertia == pytest.approx(M + FLEX["load_mass"], rel=1e-5)
    assert_allclose(ss.rest_direction, [1.0, 0.0, 1.0, 0.0], atol=1e-9)
    u = np.concatenate([np.full(200, 4.5), np.full(300, -4.5)])
    r0 = Simulator(lib, T).simulate(u)
    r1 = Simulator(ss, T, substeps=r0.substeps).simulate(u)
    assert_allclose(r1.position, r0.position, rtol=1e-9, atol=1e-15)
    with pytest.raises(ModelError, match="must equal"):
        from_statespace(sys, FR, drive_position=1, drive_velocity=0, actuator_gain=KF)
    with pytest.raises(ModelError, match="continuous-time"):
        from_statespace(control.c2d(sys, T), FR, drive_position=0, drive_velocity=1,
                        actuator_gain=KF)


def test_to_nlsys_is_the_plant():
    """control.NonlinearIOSystem whose dynamics and outputs are the plant's (checked against
    the hand-written rhs at random states)."""
    plant = linear_stage(M, FR, KF, measure="carriage", **FLEX)
    nl = plant.to_nlsys()
    assert isinstance(nl, control.NonlinearIOSystem)
    assert nl.ninputs == 1 and nl.noutputs == 3 and nl.nstates == 5
    assert list(nl.state_labels) == list(plant.states)
    rng = np.random.default_rng(0)
    for _ in range(20):
        x = rng.normal(size=5) * [1e-6, 1e-2, 1e-6, 1e-2, 1e-6]
        u = rng.normal() * 5
        assert_allclose(nl.dynamics(0.0, x, [u]), stage_rhs(0.0, x, u), rtol=1e-12,
                        atol=1e-12)
        dz, fr = lugre_np(x[4], x[1])
        assert_allclose(nl.output(0.0, x, [u]), [x[0], x[1], fr], rtol=1e-12, atol=1e-15)


def test_payload_and_inertia_hooks():
    lib = linear_stage(M, FR, KF, measure="load", **FLEX)
    heavy = lib.with_payload(0.5)  # on the measured body: the load
    assert heavy.mech.load_mass == 1.3 and heavy.mech.mass == M
    assert heavy.rigid_inertia == pytest.approx(M + 1.3)
    j = lib.with_rigid_inertia(4.0)
    assert j.rigid_inertia == pytest.approx(4.0) and j.mech.load_mass == 0.8
    rigid = linear_stage(M, FR, KF).with_payload(1.0)
    assert rigid.mech.mass == M + 1.0
    ss = from_statespace(lib.linearize(friction="none"), FR, drive_position=0,
                         drive_velocity=1, actuator_gain=KF)
    with pytest.raises(ModelError, match="payload"):
        ss.with_payload(1.0)


def test_any_friction_model_rides_on_any_plant():
    """GMS on the stage: the plant's friction states are the model's, the engine runs, and
    a long constant push reaches the GMS steady state (the Stribeck curve) within 0.1 %."""
    gp = GMSParams(k=(1.2e6, 6e5, 3e5, 1e5), alpha=(0.4, 0.3, 0.2, 0.1),
                   sigma1=(400.0, 200.0, 100.0, 30.0), sigma2=40.0, fc=3.0, fs=4.0, vs=2e-3)
    plant = linear_stage(M, gp, KF)
    assert plant.states == ("x", "v", "z1", "z2", "z3", "z4")
    res = Simulator(plant, T).simulate(np.full(10000, 5.0))  # 16 time constants m/σ2
    v_end = res.velocity[-1]
    assert v_end > 0.01  # sliding
    # at steady state the force balances friction: 5 N = F_ss(v)
    assert float(GMS(gp).steady_state(v_end)) == pytest.approx(5.0, rel=1e-3)


def test_rig_of_a_linear_stage_runs_from_a_config():
    """A user's config with only the stage: nominal = the stage (no paper numbers leak in),
    an empty uncertainty box."""
    cfg = config_from_dict({
        "duration": 0.05,
        "rig": {"sample_time": T,
                "plant": {"kind": "linear_stage", "mass": M, "force_constant": KF},
                "friction": {"model": "lugre", **FR.to_dict()}},
        "controller": {"kind": "vgsmc", "lam": 300.0, "eta": 0.02, "kalman": False},
    }, "stage.toml")
    assert cfg.nominal_plant.rigid_inertia == M
    assert cfg.nominal_friction.params == FR
    assert cfg.tables["uncertainty"] == {}
    res = Rig(cfg).run()
    assert res.signals["y"].shape == (500,)
    e = res.signals["r"] - res.signals["y"]
    assert np.sqrt(np.mean(e[200:] ** 2)) < 50e-9


def test_state_space_plant_from_a_config_table():
    """[rig.plant] kind = "state_space" with the user's matrices (a rigid 2.5 kg stage)."""
    cfg = config_from_dict({
        "duration": 0.02,
        "rig": {"sample_time": T,
                "plant": {"kind": "state_space", "A": [[0.0, 1.0], [0.0, 0.0]],
                          "B": [0.0, 1 / M], "C": [[1.0, 0.0]], "drive_position": 0,
                          "drive_velocity": 1, "actuator_gain": KF,
                          "states": ["x", "v"]},
                "friction": {"model": "lugre", **FR.to_dict()}},
        "controller": {"kind": "vgsmc", "lam": 300.0, "eta": 0.02, "kalman": False},
    }, "ss.toml")
    assert cfg.plant.states == ("x", "v", "z")
    assert cfg.plant.drive_inertia == pytest.approx(M, rel=1e-15)
    assert cfg.plant.rigid_inertia == pytest.approx(M, rel=1e-6)
    ref = linear_stage(M, FR, KF)
    u = np.full(300, 4.5)
    # same physics as the library's rigid stage (matrix form: rounding only)
    assert_allclose(Simulator(cfg.plant, T, substeps=6).simulate(u).position,
                    Simulator(ref, T, substeps=6).simulate(u).position, rtol=1e-12, atol=1e-18)
    assert Rig(cfg).run().signals["y"].shape == (200,)
    from smcdesign.errors import ConfigError

    with pytest.raises(ConfigError, match=r"\[rig.plant\].*unknown state-space plant key"):
        config_from_dict({"rig": {"plant": {"kind": "state_space", "A": [[0.0]], "Bx": 1}}},
                         "bad.toml")
