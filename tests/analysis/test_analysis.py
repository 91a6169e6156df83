"""Linear analysis (smcdesign.analysis) against hand-derived results and the nonlinear loop."""

from __future__ import annotations

import dataclasses
import math

import control
import numpy as np
import pytest

from smcdesign.analysis import (
    SETTLING_2PCT,
    boundary_layer_loop,
    discrete_loop,
    error_dynamics,
    frozen_gain,
    linearize_controller,
    loop_margins,
    presliding_plant,
    reaching_dynamics,
    stability_map,
)
from smcdesign.controllers import SlidingModeController, SMCParams, design_kalman
from smcdesign.friction import LuGreParams
from smcdesign.plants import BallScrewParams, reduced_order_model, two_mass_model
from smcdesign.sim import ClosedLoop, Instruments
from smcdesign.sim.references import Step

T = 2e-4
NOMINAL = LuGreParams(sigma0=25.0, sigma1=0.03, sigma2=0.004, fc=0.025, fs=0.033, vs=0.02)


@pytest.fixture(scope="module")
def setup(testbed_friction):
    mech = BallScrewParams()
    plant = two_mass_model(mech, testbed_friction)
    kf = design_kalman(two_mass_model(mech, NOMINAL), T, process_noise_torque=5e-3,
                       measurement_noise=1e-9)
    params = SMCParams(lam=150.0, j_hat=mech.inertia, k_u=0.1, lead=mech.lead, gain="fixed",
                       K=0.13, phi=0.1, eta=0.01, friction=NOMINAL, kalman=kf, T=T)
    return mech, plant, params


# ---------------------------------------------------------------------------------------
# error dynamics and reaching
# ---------------------------------------------------------------------------------------
def test_error_dynamics_transfer_function_coefficients():
    lam, jh, pr = 150.0, 6.7e-5, 400.0
    ed = error_dynamics(lam, jh, reaching_pole=pr)
    # hand-derived: s² + 2λs + λ² (eq. 18); exact in floating point for these numbers
    assert ed.characteristic_polynomial.tolist() == [1.0, 300.0, 22500.0]
    np.testing.assert_allclose(ed.poles, [-150.0, -150.0], rtol=1e-7)  # double root: √eps
    num = np.asarray(ed.surface_to_error.num[0][0])
    den = np.asarray(ed.surface_to_error.den[0][0])
    np.testing.assert_allclose(num / den[0], [1.0, 0.0], rtol=1e-15)
    np.testing.assert_allclose(den / den[0], [1.0, 300.0, 22500.0], rtol=1e-15)
    d2e = ed.disturbance_to_error
    np.testing.assert_allclose(np.asarray(d2e.num[0][0]) / d2e.den[0][0][0], [-1.0 / jh],
                               rtol=1e-15)
    # boundary layer: −s / (Ĵ (s+λ)² (s+p)) = −s / (Ĵ (s³ + (2λ+p)s² + (λ²+2λp)s + λ²p))
    bl = ed.disturbance_to_error_bl
    den_bl = np.asarray(bl.den[0][0])
    np.testing.assert_allclose(den_bl / den_bl[0],
                               [1.0, 2 * lam + pr, lam**2 + 2 * lam * pr, lam**2 * pr],
                               rtol=1e-15)
    np.testing.assert_allclose(np.asarray(bl.num[0][0]) / den_bl[0], [-1.0 / jh, 0.0],
                               rtol=1e-15)
    d = ed.to_dict()
    assert d["lambda"] == lam
    assert d["poles"][0] == pytest.approx([-150.0, 0.0], rel=1e-7)


def test_disturbance_step_responses_match_closed_forms():
    lam, jh, pr = 120.0, 7e-5, 300.0
    ed = error_dynamics(lam, jh, reaching_pole=pr)
    t = np.linspace(0.0, 0.3, 3001)
    _, e = ed.disturbance_step(t, amplitude=0.01)
    closed = -(0.01 / (jh * lam**2)) * (1.0 - (1.0 + lam * t) * np.exp(-lam * t))
    # lsim of a 2nd-order system by matrix exponential: agreement to ~1e-10 of the peak
    np.testing.assert_allclose(e, closed, rtol=0, atol=1e-9 * np.max(np.abs(closed)))
    # with the boundary layer: partial fractions of 1/((s+λ)²(s+p))
    _, ebl = ed.disturbance_step(t, amplitude=0.01, boundary_layer=True)
    A = 1.0 / (lam - pr) ** 2
    C = 1.0 / (pr - lam)
    closed_bl = -(0.01 / jh) * (A * np.exp(-pr * t) - A * np.exp(-lam * t)
                                + C * t * np.exp(-lam * t))
    np.testing.assert_allclose(ebl, closed_bl, rtol=0, atol=1e-9 * np.max(np.abs(closed_bl)))
    assert abs(ebl[-1]) < 1e-9 * np.max(np.abs(ebl))  # integral action: λt = 36 → e^-36
    # the 2 % settling constant: (1 + x) e^{-x} = 0.02
    x = SETTLING_2PCT
    assert (1 + x) * math.exp(-x) == pytest.approx(0.02, rel=1e-12)
    assert ed.settling_time_2pct == pytest.approx(x / lam, rel=1e-15)


def test_reaching_time_bound_holds_in_simulation():
    S0, K, eta, dmax = 2e-6, 0.022, 0.005, 0.015  # N·m·s, N·m
    ra = reaching_dynamics(S0, K, eta, dmax, lam=150.0, j_hat=6.7e-5)
    assert ra.sliding_condition
    assert ra.reaching_time_bound == pytest.approx(S0 / eta, rel=1e-15)
    assert ra.reaching_time_tight == pytest.approx(S0 / (K - dmax), rel=1e-15)
    # Ṡ = Δ(t) − K sgn(S) with the worst Δ (+Δmax while S > 0): reaches 0 at S0/(K − Δmax)
    dt = 1e-8
    s, t = S0, 0.0
    while s > 0:
        s += dt * (dmax * math.copysign(1.0, s) - K)
        t += dt
    assert t == pytest.approx(ra.reaching_time_tight, abs=2 * dt)  # Euler: exact slope
    assert t <= ra.reaching_time_bound


def test_boundary_layer_envelope_bounds_the_surface():
    S0, K, eta, dmax, phi, jh = 5e-6, 0.02, 0.005, 0.015, 0.05, 6.7e-5
    ra = reaching_dynamics(S0, K, eta, dmax, lam=150.0, j_hat=jh, phi=phi)
    assert ra.reaching_pole == pytest.approx(K / (jh * phi))
    assert ra.ultimate_surface == pytest.approx(jh * phi * dmax / K)
    assert ra.ultimate_error == pytest.approx(2 * phi * (dmax / K) / (math.e * 150.0))
    # integrate Ṡ = Δ(t) − K sat(S/(Ĵφ)) with an adversarial and a random Δ
    rng = np.random.default_rng(1)
    dt = 1e-6
    n = 20000
    t = dt * np.arange(n)
    env = ra.surface_bound(t)
    for kind in ("worst", "random"):
        s = S0
        hist = np.empty(n)
        for k in range(n):
            hist[k] = s
            d = dmax if kind == "worst" else dmax * rng.uniform(-1, 1)
            s += dt * (d - K * max(-1.0, min(1.0, s / (jh * phi))))
        # explicit Euler, step dt·K/(Ĵφ) ≈ 6e-3: discretisation error well below 1 %
        assert np.all(np.abs(hist) <= env * (1 + 1e-2) + 1e-15)
    # the worst case converges to the ultimate bound
    assert hist[-1] <= ra.ultimate_surface * 1.01


def test_l1_error_bound_is_the_l1_norm_of_s_over_s_plus_lambda_squared():
    lam = 80.0
    t = np.linspace(0, 2.0, 400001)
    h = (1 - lam * t) * np.exp(-lam * t)  # impulse response of s/(s+λ)²
    l1 = np.trapezoid(np.abs(h), t)
    assert l1 == pytest.approx(2 / (math.e * lam), rel=1e-6)  # trapezoid on a fine grid


# ---------------------------------------------------------------------------------------
# margins of textbook loops (closed forms)
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("K", [0.5, 2.0, 10.0])
def test_margins_of_k_over_s_s_plus_1(K):
    L = control.tf([K], [1.0, 1.0, 0.0])
    m = loop_margins(L)
    wc = math.sqrt((-1 + math.sqrt(1 + 4 * K * K)) / 2)  # ω²(ω²+1) = K²
    pm = 90.0 - math.degrees(math.atan(wc))
    # polished by Brent's method on the exact response: 1e-9 relative
    assert m.gain_crossover == pytest.approx(wc, rel=1e-9)
    assert m.phase_margin_deg == pytest.approx(pm, rel=1e-9)
    assert math.isinf(m.gain_margin)  # phase never reaches −180°
    gm_c, pm_c, sm_c, _, wc_c, _ = control.stability_margins(L)
    assert pm_c == pytest.approx(pm, rel=1e-9)  # python-control's polynomial method agrees
    assert m.stability_margin == pytest.approx(sm_c, rel=1e-7)
    # bandwidth of K/(s²+s+K): ω⁴ − (2K−1)ω² − K² = 0
    wb = math.sqrt(((2 * K - 1) + math.sqrt((2 * K - 1) ** 2 + 4 * K * K)) / 2)
    assert m.bandwidth == pytest.approx(wb, rel=1e-9)
    # sensitivity peak against a brute-force grid
    w = np.geomspace(1e-3, 1e3, 200001)
    Lw = K / (1j * w * (1j * w + 1))
    assert m.sensitivity_peak == pytest.approx(np.max(np.abs(1 / (1 + Lw))), rel=1e-6)


@pytest.mark.parametrize("K,tau", [(20.0, 0.01), (5.0, 0.1)])
def test_margins_of_integrator_with_delay(K, tau):
    m = loop_margins(lambda w: K * np.exp(-1j * w * tau) / (1j * w),
                     np.geomspace(1e-2, 1e4, 3000))
    # |L| = K/ω → ω_c = K; ∠L = −90° − ωτ → PM = 90° − Kτ, ω_180 = π/(2τ), GM = π/(2Kτ)
    assert m.gain_crossover == pytest.approx(K, rel=1e-10)
    assert m.phase_margin_deg == pytest.approx(90.0 - math.degrees(K * tau), rel=1e-10)
    assert m.phase_crossover == pytest.approx(math.pi / (2 * tau), rel=1e-10)
    assert m.gain_margin == pytest.approx(math.pi / (2 * K * tau), rel=1e-10)
    assert m.delay_margin == pytest.approx(math.radians(90 - math.degrees(K * tau)) / K)


@pytest.mark.parametrize("as_ss", [False, True])
def test_margins_of_sampled_integrator_with_one_sample_delay(as_ss):
    K, Ts = 300.0, 2e-4
    L = control.tf([K * Ts], [1.0, -1.0, 0.0], dt=Ts)  # K T z⁻¹/(z − 1)
    if as_ss:
        L = control.ss(L)
    m = loop_margins(L)
    # |L| = KT/(2 sin(ωT/2)), ∠L = −π/2 − 3ωT/2 (the "1.5 ωT" lag of ZOH + delay)
    wc = (2 / Ts) * math.asin(K * Ts / 2)
    assert m.gain_crossover == pytest.approx(wc, rel=1e-9)
    assert m.phase_margin_deg == pytest.approx(math.degrees(math.pi / 2 - 1.5 * wc * Ts),
                                               rel=1e-9)
    assert m.phase_crossover == pytest.approx(math.pi / (3 * Ts), rel=1e-9)
    assert m.gain_margin == pytest.approx(1.0 / (K * Ts), rel=1e-9)


# ---------------------------------------------------------------------------------------
# plant and boundary-layer loop
# ---------------------------------------------------------------------------------------
def test_presliding_plant_of_reduced_model_is_the_hand_derived_tf(testbed_raw, mech_raw):
    fp = LuGreParams(**testbed_raw)
    mech = BallScrewParams(**mech_raw)
    P = presliding_plant(reduced_order_model(mech, fp))
    J = mech_raw["j_rot"] + (mech_raw["m1"] + mech_raw["m2"]) * mech_raw["lead"] ** 2
    s12 = testbed_raw["sigma1"] + testbed_raw["sigma2"]
    # x2/u = l_p / (J s² + (σ1+σ2) s + σ0)
    np.testing.assert_allclose(np.sort_complex(control.poles(P)),
                               np.sort_complex(np.roots([J, s12, testbed_raw["sigma0"]])),
                               rtol=1e-12)
    assert control.dcgain(P) == pytest.approx(mech_raw["lead"] / testbed_raw["sigma0"],
                                              rel=1e-12)


@pytest.mark.parametrize("measurement", ["screw", "slide"])
def test_boundary_layer_loop_recovers_error_dynamics_and_reaching_pole(measurement):
    # exact model (reduced plant, F̂ = F, Ĵ = J, K̂_u = K_u): the closed loop is
    # J s³ + (2λJ + g) s² + (Jλ² + 2λg) s + λ² g = (s+λ)² (J s + g), g = K/φ
    fp = LuGreParams(sigma0=30.0, sigma1=0.04, sigma2=0.004, fc=0.03, fs=0.04, vs=0.02)
    mech = BallScrewParams()
    plant = reduced_order_model(mech, fp)
    p = SMCParams(lam=150.0, j_hat=mech.inertia, k_u=mech.k_u, lead=mech.lead, gain="fixed",
                  K=0.05, phi=0.2, friction=fp)
    bl = boundary_layer_loop(plant, p, measurement=measurement)
    g = 0.05 * 0.1 / 0.2
    assert bl.kp == pytest.approx(mech.inertia * 150**2 + 2 * 150 * g - 30.0, rel=1e-14)
    assert bl.kd == pytest.approx(2 * 150 * mech.inertia + g - 0.044, rel=1e-14)
    assert bl.ki == pytest.approx(150**2 * g, rel=1e-14)
    poles = np.sort_complex(bl.closed_loop_poles)
    expect = np.sort_complex(np.array([-150.0, -150.0, -g / mech.inertia], complex))
    # double pole: perturbation ~ √eps relative
    np.testing.assert_allclose(poles, expect, rtol=1e-6)
    assert bl.stable


def test_boundary_layer_loop_on_two_mass_plant(setup):
    mech, plant, params = setup
    bl = boundary_layer_loop(plant, params)
    assert bl.measurement == "screw"
    assert bl.stable
    assert bl.margins.phase_margin_deg > 30
    f_ol, z_ol = bl.flexure_open_loop
    assert f_ol == pytest.approx(126.06, rel=1e-3)
    # the loop damps the flexure mode beyond its structural ζ ≈ 0.0022
    assert bl.flexure_closed_loop[1] > 2 * z_ol
    # non-collocated feedback of the slide through an ideal derivative destabilises it
    assert not boundary_layer_loop(plant, params, measurement="slide").stable


# ---------------------------------------------------------------------------------------
# sampled-data loop
# ---------------------------------------------------------------------------------------
def test_linear_prediction_of_small_step_matches_closed_loop_engine(setup):
    mech, plant, params = setup
    dl = discrete_loop(plant, params)
    assert dl.stable and dl.conserved == 0
    A, N = 1e-9, 1000
    t, y_lin, v_lin = dl.small_signal_step(A, N)
    res = ClosedLoop(plant, SlidingModeController(params), Instruments(delay=1)).run(
        n_steps=N, reference=Step(A))
    # linear region of the boundary layer
    assert np.max(np.abs(res.signals["S"])) < params.j_hat * params.phi
    # presliding: the bristle deflection is ~1e-6 rad, σ0|z|/g ≈ 1e-3 of the linear terms,
    # so the nonlinear loop may differ from the linear one by ~1e-3 of the step (the RK4
    # substeps contribute < 1e-8); measured 6e-5
    assert np.max(np.abs(res.signals["y"] - y_lin)) < 1e-3 * A
    assert np.max(np.abs(res.signals["v_cmd"] - v_lin)) < 1e-2 * np.max(np.abs(v_lin))
    assert np.max(np.abs(y_lin)) > 0.9 * A  # the step was actually followed


def test_gain_margin_is_where_the_discrete_loop_becomes_marginal(setup):
    mech, plant, params = setup
    dl = discrete_loop(plant, params)
    gm = dl.margins.gain_margin
    # scaling the actuator gain by GM puts a closed-loop pole on the unit circle
    hot = two_mass_model(dataclasses.replace(mech, k_u=mech.k_u * gm), plant.friction)
    assert discrete_loop(hot, params).max_pole_modulus == pytest.approx(1.0, abs=1e-7)
    d = dl.to_dict()
    assert d["max_pole_modulus"] == pytest.approx(dl.max_pole_modulus)
    assert all(len(p) == 2 for p in d["poles"])


def test_first_difference_controller_has_a_conserved_mode(setup):
    mech, plant, params = setup
    p = dataclasses.replace(params, kalman=None, phi=1.0)
    dl = discrete_loop(plant, p)
    # ẑ − θ_prev is conserved (observer and velocity use the same difference)
    assert dl.conserved == 1
    assert np.max(np.abs(dl.poles)) == pytest.approx(1.0, abs=1e-8)
    assert dl.max_pole_modulus < 1.0


def test_stability_map_and_controller_linearisation_errors(setup):
    mech, plant, params = setup
    sm = stability_map(plant, params, [100.0, 150.0], [0.02, 0.2])
    assert sm.max_pole_modulus.shape == (2, 2)
    assert not sm.stable[1, 0] and sm.stable[1, 1]  # a thin layer (high gain) is unstable
    assert np.isnan(sm.gain_margin_db[1, 0]) and np.isfinite(sm.gain_margin_db[1, 1])
    assert sm.to_dict()["stable"] == sm.stable.tolist()
    with pytest.raises(ValueError, match="phi"):
        linearize_controller(SlidingModeController(dataclasses.replace(params, phi=0.0)))
    with pytest.raises(ValueError, match="frozen_gain"):
        linearize_controller(SlidingModeController(dataclasses.replace(params,
                                                                       gain="variable")))
    lc = linearize_controller(SlidingModeController(frozen_gain(
        dataclasses.replace(params, gain="variable"), 0.05)))
    assert lc.sys.ninputs == 4 and lc.sys.noutputs == 1
