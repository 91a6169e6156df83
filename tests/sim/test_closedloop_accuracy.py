"""Error study of the closed-loop engine: its trajectory against tight independent references.

The plant is the paper's two-mass ball screw (Table 1) on the testbed-like direction-biased
LuGre set of ``tests/conftest.py``; the controller is the rig's variable-gain SMC with its
Kalman front end; the reference model below is written from the literal numbers of
``conftest`` (numpy), not from smcdesign.

* **replay**: the applied torque sequence of an engine run is integrated sample by sample by
  ``solve_ivp(Radau, rtol=1e-11)`` from the same initial state; the engine's own trajectory
  (the loop's substeps, refinement and speed rule) must stay within 0.1 nm of it;
* **closed loop**: the whole loop is re-run sample by sample in Python with the numeric
  controller step and DOP853 (rtol 1e-12) for the plant. Without noise and quantization and
  with a boundary layer (so that no sign decision can flip on a rounding difference), the
  two loops must agree within 0.1 nm.

The 0.1 nm bound is the engine's accuracy requirement (DESIGN.md, integrators.py). The 1 s
runs are ``slow``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from smcdesign.rig import testbed as tbmod
from smcdesign.sim import ClosedLoop, Instruments
from smcdesign.sim.references import Sine, Step

NM = 1e-9
#: The engine's accuracy requirement [m] (module docstring).
TOL = 0.1 * NM


def lugre(z: float, v: float, p: dict[str, float]) -> tuple[float, float]:
    fc, fs = (p["fc"], p["fs"]) if v >= 0 else (p["fc_neg"], p["fs_neg"])
    g = fc + (fs - fc) * math.exp(-((v / p["vs"]) ** 2))
    dz = v - abs(v) * p["sigma0"] * z / g
    return dz, p["sigma0"] * z + p["sigma1"] * dz + p["sigma2"] * v


def two_mass_rhs(m: dict[str, float], p: dict[str, float]):
    lp = m["lead"]

    def rhs(t, x, u):
        th, w, x1, v1, x2, v2, z = x
        dz, fr = lugre(z, w, p)
        f_nut = m["k_nut"] * (lp * th - x1) + m["b_nut"] * (lp * w - v1)
        f_flex = m["k_f"] * (x1 - x2) + m["b_f"] * (v1 - v2)
        return [w, (u - fr - lp * f_nut) / m["j_rot"], v1, (f_nut - f_flex) / m["m1"], v2,
                f_flex / m["m2"], dz]

    return rhs


#: Absolute tolerances of the reference per state (θ, ω, x1, v1, x2, v2, z), far below the
#: 0.1 nm bound in x2 (1e-17 m) and the matching scales of the others (θ = x/l_p).
ATOL = np.array([1e-14, 1e-11, 1e-17, 1e-14, 1e-17, 1e-14, 1e-15])


def replay(rhs, T: float, torque: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """States at the samples: Radau (rtol 1e-11) over each sample with the torque held."""
    x = np.array(x0, dtype=float)
    xs = [x]
    for uk in torque:
        sol = solve_ivp(rhs, (0.0, T), x, method="Radau", rtol=1e-11, atol=ATOL, args=(uk,))
        assert sol.success
        x = sol.y[:, -1]
        xs.append(x)
    return np.array(xs)


@pytest.fixture(scope="module")
def tb() -> tbmod.Testbed:
    return tbmod.Testbed.load()


def _replay_error(tb, two_mass, mech_raw, testbed_raw, reference, n):
    loop = ClosedLoop(two_mass, tb.smc(), tb.instruments)
    res = loop.run(n_steps=n, reference=reference)
    ref = replay(two_mass_rhs(mech_raw, testbed_raw), loop.T, res.u, res.x[0])
    return loop, res, float(np.max(np.abs(res.x[:, 4] - ref[:, 4])))


#: The margin the substep rule is sized with (integrators._OSC_HRHO): the standard cases stay
#: within a tenth of the requirement.
MARGIN_TOL = 0.1 * TOL

STANDARD_CASES = [Sine(1e-6, 2.0), Sine(5e-6, 5.0), Step(1e-6), Step(2.5e-6)]


@pytest.mark.parametrize("reference", STANDARD_CASES, ids=["sine1um2Hz", "sine5um5Hz",
                                                           "step1um", "step2.5um"])
def test_replay_of_the_applied_command(tb, two_mass, mech_raw, testbed_raw, reference):
    """The standard cases of the error study — the paper's sine (1 µm, 2 Hz), a faster one
    (5 µm, 5 Hz), steps of 1 µm and 2.5 µm — 0.1 s: the engine's own slide trajectory
    (default substeps, speed rule, refinement) within 0.01 nm of a Radau replay of the
    torque it applied, the margin the substep rule is sized for (a tenth of 0.1 nm)."""
    loop, res, err = _replay_error(tb, two_mass, mech_raw, testbed_raw, reference, 500)
    print(f"replay {reference!r}, {loop.last_substeps} substeps: {err / NM:.2e} nm")
    if isinstance(reference, Sine):
        assert loop.last_substeps < loop.substeps_worst  # the speed rule, not the worst case
    amplitude = reference.amplitude
    assert np.max(np.abs(res.x[:, 4])) > 0.3 * amplitude  # the slide moved
    assert err < MARGIN_TOL


@pytest.mark.slow
def test_replay_one_second(tb, two_mass, mech_raw, testbed_raw):
    """The same over the paper's 1 s run (4 velocity reversals of the reference, and the
    switching's)."""
    loop, _, err = _replay_error(tb, two_mass, mech_raw, testbed_raw, Sine(1e-6, 2.0), 5000)
    print(f"replay 1 s, {loop.last_substeps} substeps: {err / NM:.2e} nm")
    assert err < MARGIN_TOL


def scipy_loop(loop: ClosedLoop, rhs, reference, n: int) -> np.ndarray:
    """The loop of :mod:`smcdesign.sim.closedloop` sample by sample (no noise, no
    quantization), the plant by DOP853 at rtol 1e-12; slide positions at the samples."""
    plant, ctrl, ins, T = loop.plant, loop.controller, loop.instruments, loop.T
    ref = np.vstack(reference.evaluate(T * np.arange(n)))
    x = plant.initial_state()
    xc = ctrl.initial_state(float(x[4]))
    v_pend = 0.0
    out = [x[4]]
    for k in range(n):
        xc, v, _ = ctrl.step(xc, float(x[4]), ref[:, k])
        v = min(ins.u_max, max(-ins.u_max, v))
        v_app = v_pend if ins.delay == 1 else v
        v_pend = v
        sol = solve_ivp(rhs, (0.0, T), x, method="DOP853", rtol=1e-12, atol=ATOL * 1e-1,
                        args=(plant.actuator_gain * v_app,))
        assert sol.success
        x = sol.y[:, -1]
        out.append(x[4])
    return np.array(out)


def test_closed_loop_against_a_scipy_loop(tb, two_mass, mech_raw, testbed_raw):
    """Whole loop, 60 ms (300 samples) of the paper's sine, with a boundary layer
    (φ = 0.05 rad/s) and ideal instruments: within 0.1 nm of the same loop on DOP853."""
    ctrl = tb.smc(phi=0.05)
    ins = dataclasses.replace(tb.instruments, quantization=0.0, noise_std=0.0)
    loop = ClosedLoop(two_mass, ctrl, ins)
    reference = Sine(1e-6, 2.0)
    n = 300
    res = loop.run(n_steps=n, reference=reference)
    ref = scipy_loop(loop, two_mass_rhs(mech_raw, testbed_raw), reference, n)
    err = float(np.max(np.abs(res.x[:, 4] - ref)))
    print(f"closed loop vs DOP853 loop, {loop.last_substeps} substeps: {err / NM:.2e} nm")
    assert np.max(np.abs(ref)) > 1e-7  # the slide followed the sine
    assert err < TOL


def test_guard_reruns_a_run_beyond_the_rule_speed(two_mass):
    """A loop that drives the screw far faster than its reference asks (a PD loop on a
    saturating step: the steady speed at the actuator limit) exceeds the speed the rule's
    count supports; the guard re-runs it with the worst-case count, and the result is the
    run with that count given explicitly (bitwise: the same graph)."""
    from smcdesign.controllers import PIDController, PIDParams
    from smcdesign.sim.integrators import supported_speed
    from smcdesign.sim.references import Step

    ctrl = PIDController(PIDParams(kp=1e7, ki=0.0, kd=0.0, T=2e-4, u_max=10.0))
    ins = Instruments(delay=0)
    loop = ClosedLoop(two_mass, ctrl, ins)
    res = loop.run(n_steps=400, reference=Step(2e-3))
    assert loop.last_substeps == loop.substeps_worst > loop.substeps
    w_top = float(np.max(np.abs(res.x[:, two_mass.drive_velocity])))
    assert w_top > supported_speed(two_mass, loop.T, loop.substeps)
    fixed = ClosedLoop(two_mass, ctrl, ins, substeps=loop.substeps_worst)
    np.testing.assert_array_equal(res.x, fixed.run(n_steps=400, reference=Step(2e-3)).x)
