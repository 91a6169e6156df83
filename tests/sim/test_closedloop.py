"""Tests for smcdesign.sim.closedloop: instruments (quantization, seeded noise, delay,
saturation), the compiled loop against a plain per-sample Python loop, an exact discrete-time
recursion, and reproducibility."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.linalg import expm

from smcdesign.controllers import (
    PIDController,
    PIDParams,
    SlidingModeController,
    SMCParams,
)
from smcdesign.friction import LuGreParams
from smcdesign.plants import BallScrewParams, reduced_order_model
from smcdesign.rig import testbed as tbmod
from smcdesign.sim import ClosedLoop, Instruments, Simulator, refined_step
from smcdesign.sim.references import Sine, Step

#: Friction small enough to be irrelevant: |F| <= fs = 1e-12 N·m against control torques
#: of ~1e-4 N·m (relative 1e-8), and σ0|v|/g = 1e3|v| keeps the bristle ODE non-stiff.
NEGLIGIBLE_FRICTION = LuGreParams(sigma0=1e-9, sigma1=0.0, sigma2=0.0, fc=1e-12, fs=1e-12,
                                  vs=1.0)


@pytest.fixture(scope="module")
def tb() -> tbmod.Testbed:
    return tbmod.Testbed.load()


def python_loop(loop: ClosedLoop, reference, n: int, seed: int) -> dict[str, np.ndarray]:
    """The loop of :mod:`smcdesign.sim.closedloop` written out sample by sample in Python.

    Same noise draw (``default_rng(seed).normal(0, std, n)``), same quantizer, the numeric
    ``controller.step`` and the plant's ZOH step with the substeps and refinement levels of
    the loop's last run (:func:`refined_step` on the plant's own ``f``; the loop integrates
    its parametric rewrite of the same dynamics).
    """
    plant, ctrl, ins = loop.plant, loop.controller, loop.instruments
    n_sub = loop.last_substeps or loop.substeps
    levels = loop.levels_for(n_sub)
    step = (Simulator(plant, loop.T, substeps=n_sub).step if levels is None
            else refined_step(plant, loop.T, n_sub, levels))
    tk = loop.T * np.arange(n)
    ref = np.vstack(reference.evaluate(tk))
    rng = np.random.default_rng(seed)
    noise = rng.normal(0.0, ins.noise_std, n) if ins.noise_std > 0 else np.zeros(n)
    x = plant.initial_state()
    xc = ctrl.initial_state(float(plant.output(x)[0]))
    v_pend = 0.0
    xs, ys, vc, va = [x], [], [], []
    for k in range(n):
        y_raw = float(plant.output(x)[0]) + noise[k]
        q = ins.quantization
        y = q * np.floor(y_raw / q + 0.5) if q > 0 else y_raw
        xc, v, _ = ctrl.step(xc, y, ref[:, k])
        v_sat = min(ins.u_max, max(-ins.u_max, v))
        v_app = v_pend if ins.delay == 1 else v_sat
        v_pend = v_sat
        x = np.asarray(step(x, plant.actuator_gain * v_app)).ravel()
        xs.append(x)
        ys.append(y)
        vc.append(v_sat)
        va.append(v_app)
    return {"x": np.array(xs), "y": np.array(ys), "v_cmd": np.array(vc),
            "v_applied": np.array(va), "noise": noise}


# --------------------------------------------------------------------------------------------
# the compiled loop is the per-sample loop
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("delay", [0, 1])
def test_compiled_loop_matches_python_loop(tb, delay):
    """Two-mass testbed plant, VGSMC + Kalman, noise and quantization on: same trajectory.

    Both evaluate the same CasADi expressions in the same order, so they agree to rounding;
    1e-12 relative leaves room for a different evaluation order inside mapaccum. A
    quantization decision flipped by rounding would show up as a whole count (1.24 nm), far
    above that.
    """
    ins = dataclasses.replace(tb.instruments, delay=delay)
    tbd = dataclasses.replace(tb, instruments=ins)
    loop = tbd.closed_loop(tbd.smc())
    ref = Sine(1e-6, 2.0)
    n = 250  # 50 ms: long enough for noise, quantization and switching to matter
    res = loop.run(n_steps=n, reference=ref, seed=7)
    py = python_loop(loop, ref, n, seed=7)
    scale = np.max(np.abs(res.x), axis=0)
    np.testing.assert_array_less(np.max(np.abs(res.x - py["x"]), axis=0), 1e-12 * scale + 1e-300)
    np.testing.assert_allclose(res.signals["y"], py["y"], rtol=1e-12, atol=0)
    np.testing.assert_allclose(res.signals["v_cmd"], py["v_cmd"], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(res.signals["v_applied"], py["v_applied"], rtol=1e-12, atol=1e-15)


def test_linear_loop_matches_exact_discrete_recursion():
    """Frictionless reduced plant J θ̈ = u under u = J(λ²e + 2λė), ė by backward difference.

    The ZOH discretisation (matrix exponential) of the double integrator gives the exact
    sampled response; the RK4 engine is exact for polynomial (here linear-in-t) inputs on a
    double integrator up to rounding, and the friction left in (1e-12 N·m) is 1e-8 of the
    control torque, so 1e-7 relative is a generous bound.
    """
    mech = BallScrewParams()
    plant = reduced_order_model(mech, NEGLIGIBLE_FRICTION)
    lam, T, e0 = 150.0, 2e-4, 1e-7
    J = mech.inertia
    ctrl = SlidingModeController(SMCParams(lam=lam, j_hat=J, k_u=mech.k_u, lead=mech.lead,
                                           gain="fixed", K=0.0, delay=0, T=T))
    res = ClosedLoop(plant, ctrl, Instruments(delay=0)).run(n_steps=300, reference=Step(e0))
    M = expm(np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0 / J], [0.0, 0.0, 0.0]]) * T)
    Ad, Bd = M[:2, :2], M[:2, 2]
    x, th_prev, th_d = np.zeros(2), 0.0, e0 / mech.lead
    out = []
    for _ in range(301):
        out.append(mech.lead * x[0])
        w = (x[0] - th_prev) / T
        u = J * (lam**2 * (th_d - x[0]) - 2 * lam * w)
        th_prev = x[0]
        x = Ad @ x + Bd * u
    np.testing.assert_allclose(res.slide_position, out, rtol=0, atol=1e-7 * e0)


# --------------------------------------------------------------------------------------------
# instruments
# --------------------------------------------------------------------------------------------
def test_quantization_gives_multiples_of_q(tb):
    """y = q·round((x2 + n)/q): an integer number of counts (to the rounding of y/q, a few
    ulp of counts ~ 1e6), and within q/2 + 6σ_n of the true slide position (6σ: the chance
    that any of 1000 Gaussian draws exceeds it is ~2e-6)."""
    loop = tb.closed_loop(tb.smc())
    res = loop.run(n_steps=1000, reference=Sine(1e-6, 2.0))
    q = tb.instruments.quantization
    counts = res.signals["y"] / q
    np.testing.assert_allclose(counts, np.round(counts), rtol=0, atol=1e-6)
    assert np.unique(np.round(counts)).size > 10  # really moving through counts
    dev = np.abs(res.signals["y"] - res.slide_position[:-1])
    assert dev.max() <= q / 2 + 6 * tb.instruments.noise_std


def test_quantizer_rounds_to_nearest_count(tb):
    """Without noise y is the nearest count to x2: |y − x2| <= q/2 (a truncating quantizer
    would reach q), and the error is spread over (−q/2, q/2] (mean ~ 0, not −q/2)."""
    ins = dataclasses.replace(tb.instruments, noise_std=0.0)
    tbq = dataclasses.replace(tb, instruments=ins)
    res = tbq.closed_loop(tbq.smc()).run(n_steps=1000, reference=Sine(1e-6, 2.0))
    q = ins.quantization
    x2 = res.slide_position[:-1]
    err = res.signals["y"] - x2
    assert np.max(np.abs(err)) <= 0.5 * q * (1 + 1e-9)
    np.testing.assert_allclose(res.signals["y"], q * np.round(x2 / q), rtol=0, atol=1e-6 * q)
    assert abs(np.mean(err)) < 0.1 * q  # uniform error: |mean| ~ q/sqrt(12 n) << 0.1 q


def test_noise_is_the_seeded_gaussian_draw():
    """Without quantization y − x2 is exactly the documented draw default_rng(seed).normal."""
    mech = BallScrewParams()
    plant = reduced_order_model(mech, NEGLIGIBLE_FRICTION)
    ctrl = PIDController(PIDParams(kp=1e4, T=2e-4))
    ins = Instruments(noise_std=1e-9, seed=11, delay=1)
    res = ClosedLoop(plant, ctrl, ins).run(n_steps=400)
    noise = np.random.default_rng(11).normal(0.0, 1e-9, 400)
    # y = x2 + n in floating point: error <= ulp of the sum, |x2| and |n| ~ 1e-9
    np.testing.assert_allclose(res.signals["y"] - res.slide_position[:-1], noise,
                               rtol=0, atol=1e-22)


@pytest.mark.parametrize("delay", [0, 1])
def test_one_sample_delay(tb, delay):
    """delay=1: the value applied over [t_k, t_k+1) is the command of sample k−1 (0 at k=0);
    delay=0: the command itself. The torque is the true K_u (the plant's actuator gain,
    which the rig may set off the data sheet's) times the applied voltage."""
    ins = dataclasses.replace(tb.instruments, delay=delay)
    tbd = dataclasses.replace(tb, instruments=ins)
    res = tbd.closed_loop(tbd.smc()).run(n_steps=300, reference=Sine(1e-6, 2.0))
    vc, va = res.signals["v_cmd"], res.signals["v_applied"]
    assert np.any(vc != 0)
    if delay == 1:
        assert va[0] == 0.0
        np.testing.assert_array_equal(va[1:], vc[:-1])
    else:
        np.testing.assert_array_equal(va, vc)
    np.testing.assert_array_equal(res.u, tb.true_plant().actuator_gain * va)


def test_dac_saturation():
    """A huge proportional gain on a 1 µm step demands ~1e3 V; the DAC clips to ±u_max.

    The controller's own limit (10 V) is above the instruments' (2 V), so it is the loop's
    DAC model that must clip; and the plant must see the clipped value."""
    mech = BallScrewParams()
    plant = reduced_order_model(mech, NEGLIGIBLE_FRICTION)
    ctrl = PIDController(PIDParams(kp=1e9, u_max=10.0, T=2e-4))
    ins = Instruments(u_max=2.0, delay=0)
    res = ClosedLoop(plant, ctrl, ins).run(n_steps=200, reference=Step(1e-6))
    v = res.signals["v_cmd"]
    assert np.max(np.abs(v)) <= 2.0
    assert np.isclose(np.max(np.abs(v)), 2.0)  # it did saturate
    assert np.max(np.abs(res.u)) <= 2.0 * mech.k_u


# --------------------------------------------------------------------------------------------
# reproducibility
# --------------------------------------------------------------------------------------------
def test_same_seed_is_bitwise_identical_and_other_seed_differs(tb):
    loop = tb.closed_loop(tb.smc())
    ref = Sine(1e-6, 2.0)
    a = loop.run(n_steps=500, reference=ref)
    b = tb.closed_loop(tb.smc()).run(n_steps=500, reference=ref)  # fresh build, same seed
    np.testing.assert_array_equal(a.x, b.x)
    assert a.signals.keys() == b.signals.keys()
    for k in a.signals:
        np.testing.assert_array_equal(a.signals[k], b.signals[k], err_msg=k)
    # run(seed=...) overrides the instruments' seed; the instruments' seed is the default
    c = loop.run(n_steps=500, reference=ref, seed=tb.instruments.seed)
    np.testing.assert_array_equal(a.x, c.x)
    d = loop.run(n_steps=500, reference=ref, seed=tb.instruments.seed + 1)
    noise_a = a.signals["y"] - a.slide_position[:-1]
    noise_d = d.signals["y"] - d.slide_position[:-1]
    # different measurement errors on most samples (equal only where both round to the
    # same count offset), hence a different closed-loop trajectory
    assert np.mean(noise_a != noise_d) > 0.5
    assert not np.array_equal(a.x, d.x)


# --------------------------------------------------------------------------------------------
# argument checking
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"quantization": -1e-9}, "quantization"),
        ({"quantization": float("nan")}, "quantization"),
        ({"noise_std": -1.0}, "noise_std"),
        ({"noise_std": float("inf")}, "noise_std"),
        ({"delay": 2}, "delay"),
        ({"delay": -1}, "delay"),
        ({"u_max": 0.0}, "u_max"),
        ({"u_max": float("nan")}, "u_max"),
        ({"seed": 1.5}, "seed"),
        ({"seed": True}, "seed"),
        ({"quantization": "1e-9"}, "quantization"),
    ],
)
def test_instruments_reject_bad_values(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Instruments(**kwargs)


def test_closed_loop_rejects_bad_arguments(tb):
    ctrl = tb.pid(kp=1e4)
    with pytest.raises(TypeError, match="plant"):
        ClosedLoop("plant", ctrl)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="controller"):
        ClosedLoop(tb.true_plant(), object())  # type: ignore[arg-type]
    loop = tb.closed_loop(ctrl)
    for bad in (0.0, -1.0, float("nan"), None):
        with pytest.raises(ValueError, match="t_final"):
            loop.run(bad)
    with pytest.raises(ValueError, match="n_steps"):
        loop.run(n_steps=0)
    with pytest.raises(ValueError, match="x0"):
        loop.run(n_steps=10, x0=np.zeros(3))


def test_result_as_python_control_time_response():
    """SimResult -> control.TimeResponseData: signals aligned on the sample instants."""
    from smcdesign.rig import Testbed
    from smcdesign.sim.references import Sine

    tb = Testbed.load()
    res = tb.run(tb.smc(gain="fixed", K=0.02, kalman=False), Sine(1e-6, 5.0), 0.01)
    tr = res.to_timeresponse()
    n = res.u.size
    assert tr.time.shape == (n,) and np.array_equal(tr.time, res.sample_times)
    assert list(tr.output_labels[:3]) == ["position", "velocity", "friction"]
    k = list(tr.output_labels).index("y")
    assert np.array_equal(tr.outputs[k], res.signals["y"])
    assert np.array_equal(tr.inputs[0] if tr.inputs.ndim == 2 else tr.inputs, res.u)
    assert tr.states.shape == (len(res.states), n)
