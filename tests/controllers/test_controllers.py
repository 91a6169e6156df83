"""Tests for smcdesign.controllers: the sliding-mode law against an independent numpy
implementation, the closed-loop error dynamics of eq. (18), boundedness of the variable gain
(causal pairing) and the wind-up of the as-printed (literal) pairing, the LuGre observer's
exact update, the Kalman filter, and argument checking."""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import control
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from smcdesign.controllers import (
    FirstDifference,
    FrictionObserver,
    KalmanEstimator,
    KalmanFrontEnd,
    PIDController,
    PIDParams,
    SlidingModeController,
    SMCParams,
    design_kalman,
    lugre_observer_update,
    sliding_surface,
)
from smcdesign.friction import LuGre, LuGreParams
from smcdesign.friction.gms import GMSParams
from smcdesign.plants import BallScrewParams, reduced_order_model
from smcdesign.rig import testbed as tbmod
from smcdesign.sim import ClosedLoop, Instruments
from smcdesign.sim.references import Sine, Step

MECH = BallScrewParams()
#: |F| <= fs = 1e-12 N·m: 1e-8 of the control torques below; σ0|v|/g = 1e3|v| is not stiff.
NEGLIGIBLE_FRICTION = LuGreParams(sigma0=1e-9, sigma1=0.0, sigma2=0.0, fc=1e-12, fs=1e-12,
                                  vs=1.0)
#: A direction-biased set in torque units (testbed-like) for the observer tests.
BIASED = LuGreParams(sigma0=30.0, sigma1=0.04, sigma2=0.004, fc=0.03, fs=0.04, vs=0.02,
                     fc_neg=0.021, fs_neg=0.028, vs_neg=0.015, sigma2_neg=0.005)


@pytest.fixture(scope="module")
def tb() -> tbmod.Testbed:
    """The bundled rig's plant and friction law without its [rig.effects]: these tests check
    the controllers' mechanics against the friction error alone (the effects are tested in
    tests/rig/test_effects.py; how the controllers fare on the realistic rig is the
    study's)."""
    from smcdesign.rig import RigEffects

    return dataclasses.replace(tbmod.Testbed.load(), effects=RigEffects.off())


def _params(**kw) -> SMCParams:
    base = {"lam": 150.0, "j_hat": MECH.inertia, "k_u": MECH.k_u, "lead": MECH.lead}
    base.update(kw)
    return SMCParams(**base)


# --------------------------------------------------------------------------------------------
# one step of the law against an independent numpy implementation
# --------------------------------------------------------------------------------------------
def _g(v: float, p: LuGreParams) -> float:
    if v >= 0:
        return p.fc + (p.fs - p.fc) * math.exp(-abs(v / p.vs) ** p.delta)
    return p.fc_negative + (p.fs_negative - p.fc_negative) * math.exp(
        -abs(v / p.vs_negative) ** p.delta)


def _observer(z: float, v: float, p: LuGreParams, T: float) -> tuple[float, float]:
    g = _g(v, p)
    a = p.sigma0 * abs(v) / g
    zn = z * math.exp(-a * T) + math.copysign(1.0, v) * (g / p.sigma0) * (1 - math.exp(-a * T)) \
        if v != 0 else z
    s2 = p.sigma2 if v >= 0 else p.sigma2_negative
    return zn, p.sigma0 * zn + p.sigma1 * (v - a * zn) + s2 * v


def reference_step(p: SMCParams, xc: np.ndarray, y: float, ref: np.ndarray):
    """The module docstring's law, written out with numpy (no Kalman filter)."""
    T = p.T
    th_p, w_p, e_int, z, u1, u2, u3, um_p, f_p = xc
    th = y / p.lead
    w = (th - th_p) / T
    acc = (w - w_p) / T
    e = ref[0] / p.lead - th
    ed = ref[1] / p.lead - w
    e_int_n = e_int + T * e
    S = p.j_hat * (ed + 2 * p.lam * e + p.lam**2 * e_int_n)
    zn, fh = _observer(z, w, p.friction.params, T) if p.friction is not None else (z, 0.0)
    u_eq = p.j_hat * ref[2] / p.lead + fh + p.j_hat * (2 * p.lam * ed + p.lam**2 * e)
    if p.gain == "fixed":
        K, um = p.K * p.k_u, p.j_hat * acc + fh
    elif p.pairing == "literal":
        K, um = abs(u1 - um_p) + p.eta * p.k_u, p.j_hat * acc + fh
    else:
        applied = [u1, u2, u3]
        um = p.j_hat * acc + 0.5 * (fh + f_p)
        K = abs(0.5 * (applied[p.delay] + applied[p.delay + 1]) - um) + p.eta * p.k_u
    if p.K_max is not None and p.gain == "variable":
        K = min(K, p.K_max * p.k_u)
    sw = max(-1.0, min(1.0, S / (p.j_hat * p.phi))) if p.phi > 0 else float(np.sign(S))
    v = max(-p.u_max, min(p.u_max, (u_eq + K * sw) / p.k_u))
    xn = np.array([th, w, e_int_n, zn, v * p.k_u, u1, u2, um, fh])
    return xn, v, {"S": S, "K": K / p.k_u, "F_hat": fh / p.k_u, "u_eq": u_eq / p.k_u,
                   "e": e * p.lead, "omega_hat": w, "u_m": um / p.k_u}


@pytest.mark.parametrize(
    "kw",
    [
        {"gain": "fixed", "K": 0.05},
        {"gain": "fixed", "K": 0.05, "phi": 0.3},
        {"gain": "variable", "pairing": "literal", "eta": 0.01},
        {"gain": "variable", "pairing": "causal", "eta": 0.01, "delay": 1},
        {"gain": "variable", "pairing": "causal", "eta": 0.01, "delay": 0},
        {"gain": "variable", "pairing": "causal", "eta": 0.0, "K_max": 0.02},
        {"gain": "variable", "pairing": "causal", "eta": 0.0, "friction": None},
        {"gain": "fixed", "K": 3.0, "u_max": 0.5},  # saturating
    ],
)
def test_step_matches_numpy_law(kw):
    """Random states (sliding in both directions, all signs of S): same command, next state
    and logs as the numpy transcription of the docstring, to 1e-12 relative (rounding; the
    values span ~1e-6..1e4)."""
    kw.setdefault("friction", BIASED)
    p = _params(**kw)
    c = SlidingModeController(p)
    rng = np.random.default_rng(3)
    for _ in range(40):
        th_p = rng.normal(0, 1e-3)
        xc = np.array([th_p, rng.normal(0, 0.05), rng.normal(0, 1e-5), rng.normal(0, 5e-4),
                       *rng.normal(0, 0.03, 5)])
        y = (th_p + rng.normal(0, 2e-5)) * p.lead
        ref = np.array([rng.normal(0, 1e-6), rng.normal(0, 1e-5), rng.normal(0, 1e-4)])
        xn, v, log = c.step(xc, y, ref)
        xr, vr, logr = reference_step(p, xc, y, ref)
        np.testing.assert_allclose(v, vr, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(xn, xr, rtol=1e-12, atol=1e-18)
        for i, name in enumerate(c.log_names):
            np.testing.assert_allclose(log[i], logr[name], rtol=1e-12, atol=1e-18, err_msg=name)


def test_sliding_surface_value():
    """S = Ĵ(ė + 2λe + λ²∫e), eq. (5)."""
    assert sliding_surface(1.0, 2.0, 3.0, 10.0, 0.5) == pytest.approx(0.5 * (2 + 20 + 300))


def test_controller_at_rest_commands_zero(tb):
    c = tb.smc()
    xc = c.initial_state(0.0)
    _, v, _ = c.step(xc, 0.0, [0.0, 0.0, 0.0])
    assert v == 0.0


# --------------------------------------------------------------------------------------------
# eq. (18): perfect model -> critically damped error
# --------------------------------------------------------------------------------------------
def _perturbation(t: np.ndarray, lam: float, T: float, e0: float) -> np.ndarray:
    """First-order effect of sampling on e(t) = e0(1 + λt)e^{−λt}.

    The sampled law lags the continuous one: the position term by T/2 (ZOH), the velocity
    term by T (backward difference T/2 + ZOH T/2). Expanding u(t − τ) ≈ u − τu̇ turns
    ë + 2λė + λ²e = 0 into ë + 2λė + λ²e = 2λT ë₀ + λ²(T/2) ė₀ (e₀ the continuous solution),
    solved here with zero initial conditions.
    """
    def rhs(tt, s):
        ed = -e0 * lam**2 * tt * math.exp(-lam * tt)
        edd = e0 * lam**2 * (lam * tt - 1) * math.exp(-lam * tt)
        return [s[1], -2 * lam * s[1] - lam**2 * s[0] + 2 * lam * T * edd + lam**2 * T / 2 * ed]

    sol = solve_ivp(rhs, (0.0, t[-1]), [0.0, 0.0], t_eval=t, rtol=1e-10, atol=1e-12 * e0)
    return sol.y[0]


@pytest.mark.parametrize("gain", ["variable", "fixed"])
def test_perfect_model_gives_critically_damped_error(gain):
    """Ĵ = J, F̂ = F ≈ 0, η = 0, no noise/quantization, delay 0, 0.1 µm step.

    The error must follow eq. (18): ë + 2λė + λ²e = 0 with e(0) = e0, ė(0) = 0, i.e.
    e(t) = e0(1 + λt)e^{−λt}. With λT = 0.03 the sampled loop deviates at first order in λT:
    the perturbation of :func:`_perturbation` peaks at 0.314 λT e0, so |e − e_cf| <= 0.4 λT e0
    (0.314 plus room for the O((λT)²) rest); after subtracting the first-order term the rest
    must be O((λT)²): measured 0.17 (λT)² e0, bound (λT)² e0. No overshoot: e stays >= 0 and
    decreases monotonically (as e_cf does) over 40/λ.

    The causal variable gain sees a perfect model, so K = |u_bar − u_m| must vanish to
    rounding (the second difference of θ is exactly the ZOH-averaged acceleration of the
    double integrator; what is left is the 1e-12 N·m friction): K < 1e-6 of the peak
    command.
    """
    plant = reduced_order_model(MECH, NEGLIGIBLE_FRICTION)
    lam, T, e0 = 150.0, 2e-4, 1e-7
    p = _params(lam=lam, gain=gain, K=0.0, eta=0.0, delay=0, T=T, friction=None)
    res = ClosedLoop(plant, SlidingModeController(p), Instruments(delay=0)).run(
        40 / lam, Step(e0))
    e = e0 - res.slide_position
    t = res.t
    n = int(round(10 / lam / T)) + 1  # the transient: e_cf(10/λ) = 5e-4 e0
    e_cf = e0 * (1 + lam * t) * np.exp(-lam * t)
    lt = lam * T
    assert np.max(np.abs(e[:n] - e_cf[:n])) <= 0.4 * lt * e0
    first = _perturbation(t[:n], lam, T, e0)
    assert np.max(np.abs(e[:n] - e_cf[:n] - first)) <= lt**2 * e0
    assert np.min(e) >= 0.0
    assert np.all(np.diff(e) <= 0.0)
    v_peak = np.max(np.abs(res.signals["v_cmd"]))
    assert v_peak > 1e-3  # the loop did work: Jλ²e0/(l_p K_u) = 1.9 mV
    assert np.max(res.signals["K"]) < 1e-6 * v_peak


def test_sampling_error_is_first_order_in_lambda_T():
    """Halving T halves the deviation from eq. (18) (ratio 2 ± 5 %, the O((λT)²) share)."""
    plant = reduced_order_model(MECH, NEGLIGIBLE_FRICTION)
    lam, e0 = 150.0, 1e-7
    devs = []
    for T in (2e-4, 1e-4):
        p = _params(lam=lam, gain="variable", eta=0.0, delay=0, T=T, friction=None)
        res = ClosedLoop(plant, SlidingModeController(p), Instruments(delay=0)).run(
            10 / lam, Step(e0))
        e_cf = e0 * (1 + lam * res.t) * np.exp(-lam * res.t)
        devs.append(np.max(np.abs(e0 - res.slide_position - e_cf)))
    assert devs[0] / devs[1] == pytest.approx(2.0, rel=0.05)


# --------------------------------------------------------------------------------------------
# the variable gain: bounded with the causal pairing, wound up with the literal one
# --------------------------------------------------------------------------------------------
def _reduced_run(tb, pairing: str, instruments: Instruments | None = None):
    plant = reduced_order_model(tb.mech, tb.friction)
    ctrl = tb.smc(pairing=pairing, kalman=False)
    return ClosedLoop(plant, ctrl, instruments or tb.instruments).run(1.0, Sine(1e-6, 2.0))


def _two_mass_run(tb, pairing: str, instruments: Instruments | None = None):
    ctrl = tb.smc(pairing=pairing, kalman=True)
    return ClosedLoop(tb.true_plant(), ctrl, instruments or tb.instruments).run(
        1.0, Sine(1e-6, 2.0))


@pytest.fixture(scope="module")
def sine_runs(tb):
    """1 µm, 2 Hz, 1 s on the testbed instruments, both plants, both pairings."""
    return {(plant, pairing): run(tb, pairing)
            for plant, run in (("reduced", _reduced_run), ("two_mass", _two_mass_run))
            for pairing in ("causal", "literal")}


@pytest.mark.parametrize("plant", ["reduced", "two_mass"])
def test_causal_variable_gain_stays_bounded(tb, sine_runs, plant):
    """K max < 1 V. K estimates |J̃θ̈ + F̃| + η (eq. 13): the friction error is at most
    ~|Fs − F̂s| + |σ̃0 z| ≈ 0.1 V for the testbed sets, and the noise of the second
    difference of a 1.24 nm count adds Ĵ·√6·0.6 nm/(T² l_p) ≈ 0.03 V; 1 V leaves a factor
    > 7 (measured 0.12–0.14 V) and is 10 % of the DAC range. The tracking error stays
    sub-0.1 µm RMS (measured 10–30 nm)."""
    res = sine_runs[(plant, "causal")]
    K = res.signals["K"]
    assert np.all(np.isfinite(K))
    assert np.max(K) < 1.0
    assert np.min(K) >= tb.design.eta - 1e-15  # K = |.| + η
    e = res.signals["r"] - res.slide_position[:-1]
    assert np.sqrt(np.mean(e**2)) < 0.1e-6


@pytest.mark.parametrize("plant", ["reduced", "two_mass"])
def test_literal_pairing_winds_up(tb, sine_runs, plant):
    """Documented finding: eq. (15) as printed pairs u[k−1] with an acceleration that has
    not yet seen it, so K[k] ≈ 2K[k−2] + … at every sign change of S: K winds up past the
    DAC range (10 V), the command saturates, and K max is > 50× the causal one (measured
    140–190×) while tracking degrades by > 10× (measured 70–80× in RMS error)."""
    lit, cau = sine_runs[(plant, "literal")], sine_runs[(plant, "causal")]
    u_max = tb.instruments.u_max
    assert np.max(lit.signals["K"]) > u_max
    assert np.max(np.abs(lit.signals["v_cmd"])) == pytest.approx(u_max)
    assert np.max(lit.signals["K"]) > 50 * np.max(cau.signals["K"])

    def rms(r):
        return np.sqrt(np.mean((r.signals["r"] - r.slide_position[:-1]) ** 2))

    assert rms(lit) > 10 * rms(cau)


@pytest.mark.parametrize("plant", ["reduced", "two_mass"])
def test_variable_gain_is_comparable_to_friction_error(tb, plant):
    """Ideal instruments (no noise, no quantization) so K − η is not masked by measurement
    noise: its mean must be within a factor 2 of mean |F − F̂| (measured 1.0 reduced, 1.2
    two-mass). The inertia error contributes |J̃θ̈| ≈ 5e-6 kg·m² × 0.2 rad/s² ≈ 1e-5 V,
    negligible, so K − η ≈ |F̃| (eq. 13)."""
    ideal = dataclasses.replace(tb.instruments, quantization=0.0, noise_std=0.0)
    run = _reduced_run if plant == "reduced" else _two_mass_run
    res = run(tb, "causal", ideal)
    K = res.signals["K"] - tb.design.eta
    f_err = np.abs(res.friction[:-1] / tb.k_u_hat - res.signals["F_hat"])
    ratio = np.mean(K[2:]) / np.mean(f_err[2:])
    assert 0.5 < ratio < 2.0


def test_causal_gain_tracks_true_disturbance_sample_by_sample(tb):
    """Reduced plant, ideal instruments, delay 1. The causal K[k] − η must be the true
    |(u[k−2] + u[k−3])/2 − Ĵ θ̈̄ − (F̂[k] + F̂[k−1])/2| over [k−2, k), with θ̈̄ the exact mean
    acceleration (ω[k] − ω[k−2])/(2T) and the torques ZOH-applied with one sample delay,
    i.e. |J̃ θ̈̄ + F̄ − F̂̄| with F̄ = mean applied torque − Jθ̈̄. The only difference is the
    second difference of θ against the exact mean acceleration, which differ by the
    within-sample variation of friction: correlation > 0.99 and mean deviation < 10 % of
    the mean (measured 1.000 and ~2 %)."""
    ideal = dataclasses.replace(tb.instruments, quantization=0.0, noise_std=0.0)
    res = _reduced_run(tb, "causal", ideal)
    J, T = tb.mech.inertia, tb.T
    w, u, fh = res.state("omega"), res.u, res.signals["F_hat"] * tb.k_u_hat
    k = np.arange(3, u.size)
    acc = (w[k] - w[k - 2]) / (2 * T)
    f_bar = 0.5 * (u[k - 2] + u[k - 1]) - J * acc
    truth = np.abs((J - tb.j_hat) * acc + f_bar - 0.5 * (fh[k] + fh[k - 1])) / tb.k_u_hat
    K = res.signals["K"][k] - tb.design.eta
    assert np.corrcoef(K, truth)[0, 1] > 0.99
    assert np.mean(np.abs(K - truth)) < 0.1 * np.mean(truth)


# --------------------------------------------------------------------------------------------
# LuGre observer: exact exponential update
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("v", [1e-4, 0.01, 0.5, 20.0, -1e-3, -0.3, -20.0])
@pytest.mark.parametrize("z0", [0.0, 1e-3, -1.2e-3])
@pytest.mark.parametrize("T", [2e-4, 1e-2])
def test_observer_update_is_exact_solution_for_held_velocity(v, z0, T):
    """ẑ[k+1] must equal z(T) of dz/dt = v − σ0|v|z/g(v) with v held (solve_ivp at rtol
    1e-12: agreement to 1e-9 relative of the presliding range Fs/σ0), including the stiff
    cases σ0|v|T/g >> 2 (v = 20 rad/s, T = 10 ms: 300) where explicit Euler diverges, and the
    negative-velocity branch of the direction-biased set; F̂ = σ0ẑ + σ1ż + σ2v at the end."""
    p = BIASED
    g = _g(v, p)
    a = p.sigma0 * abs(v) / g
    sol = solve_ivp(lambda t, z: v - a * z, (0.0, T), [z0], method="Radau",
                    rtol=1e-12, atol=1e-16)
    z_exact = sol.y[0, -1]
    zn, fh = lugre_observer_update(z0, v, p, T)
    zn, fh = float(zn), float(fh)
    scale = p.fs / p.sigma0
    assert zn == pytest.approx(z_exact, abs=1e-9 * scale)
    assert abs(zn) <= max(abs(z0), g / p.sigma0) + 1e-15  # never overshoots the bound
    s2 = p.sigma2 if v >= 0 else p.sigma2_negative
    assert fh == pytest.approx(p.sigma0 * zn + p.sigma1 * (v - a * zn) + s2 * v, rel=1e-12)


def test_observer_holds_state_at_zero_velocity():
    zn, fh = lugre_observer_update(4e-4, 0.0, BIASED, 2e-4)
    assert float(zn) == 4e-4
    assert float(fh) == pytest.approx(BIASED.sigma0 * 4e-4, rel=1e-15)


# --------------------------------------------------------------------------------------------
# Kalman filter
# --------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def kalman(tb) -> KalmanEstimator:
    return design_kalman(tb.nominal_plant(), tb.T,
                         process_noise_torque=tb.design.kalman_process_noise,
                         measurement_noise=tb.design.kalman_measurement_noise)


def test_kalman_model_is_zoh_of_frictionless_two_mass(tb, kalman):
    lin = tb.nominal_plant().linearize(friction="none")
    sysd = control.c2d(control.ss(lin.A, lin.B, lin.C[0:1, :], 0), tb.T, method="zoh")
    np.testing.assert_allclose(kalman.A, sysd.A, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(kalman.B, sysd.B, rtol=1e-12, atol=1e-20)
    assert kalman.states[:2] == ("theta", "omega")
    assert kalman.states.index("x2") == int(np.argmax(np.abs(kalman.C.ravel())))


def test_kalman_estimator_is_stable(kalman):
    """Corrector x̂ = x̂⁻ + L(y − Cx̂⁻), predictor x̂⁻ = Ax̂ + Bu: the error obeys
    e[k+1] = (A − LCA) e[k]; its spectral radius must be < 1 (margin 1e-3)."""
    A, C, L = kalman.A, kalman.C, kalman.L
    rho = np.max(np.abs(np.linalg.eigvals(A - L @ C @ A)))
    assert rho < 1 - 1e-3


def test_kalman_gain_is_the_filter_gain(tb, kalman):
    """The corrector form needs the *filter* gain M = P Cᵀ(CPCᵀ + R)⁻¹ (P the a-priori
    steady-state covariance of the DARE), not the one-step-predictor gain A·M that
    ``control.dlqe`` returns for x̂[k+1] = Ax̂[k] + Bu + L(y − Cx̂[k]). Consequence check:
    a filter never moves the estimate of the measured output past the measurement,
    0 < CM < 1 (with dlqe's gain C·L = 1.25 on the testbed: the correction overshoots)."""
    A, B, C, L = kalman.A, kalman.B, kalman.C, kalman.L
    Q = B @ B.T * tb.design.kalman_process_noise**2
    R = np.array([[tb.design.kalman_measurement_noise**2]])
    P = control.dare(A.T, C.T, Q, R)[0]
    M = P @ C.T @ np.linalg.inv(C @ P @ C.T + R)
    np.testing.assert_allclose(L, M, rtol=1e-6)
    cl = float((C @ L)[0, 0])
    assert 0.0 < cl < 1.0


def test_kalman_tracks_true_speed_given_true_input(tb, kalman):
    """Run the filter's own CasADi corrector/predictor offline on a recorded closed-loop run
    (ideal instruments), fed the torque the screw really felt (u − F, true friction). The
    model differs from the plant only by the nominal J_rot (−7 %), so θ̂̇ must follow the
    true screw speed: RMS error < 10 % of the RMS speed (measured 6 %).

    (Fed u − F̂ instead, as inside the controller, the friction error enters as an unknown
    torque the frictionless model has no state for, and biases θ̂̇ by ~60 % RMS at this
    1 µm, 2 Hz motion; that is a tuning/design property, not checked here.)"""
    ideal = dataclasses.replace(tb.instruments, quantization=0.0, noise_std=0.0)
    res = _two_mass_run(tb, "causal", ideal)
    y, torque = res.signals["y"], res.u - res.friction[:-1]
    xs, ys, us = ca.SX.sym("x", kalman.A.shape[0]), ca.SX.sym("y"), ca.SX.sym("u")
    xh = kalman.correct_expr(xs, ys)
    step = ca.Function("kf", [xs, ys, us], [xh[1], kalman.predict_expr(xh, us)])
    x_pred, w_hat = np.zeros(kalman.A.shape[0]), []
    for k in range(y.size):
        w, x_pred = step(x_pred, y[k], torque[k])
        w_hat.append(float(w))
        x_pred = np.asarray(x_pred).ravel()
    w_true = res.velocity[:-1]
    err = np.sqrt(np.mean((np.array(w_hat[100:]) - w_true[100:]) ** 2))
    assert err < 0.1 * np.sqrt(np.mean(w_true[100:] ** 2))


# --------------------------------------------------------------------------------------------
# estimation front ends and the state layout of the composed controllers
# --------------------------------------------------------------------------------------------
def test_first_difference_in_drive_and_measured_units():
    """θ = y/l, θ̇ = (θ − θ_prev)/T (drive) or ((y − y_prev)/T)/l (measured); the next state is
    the current position in the same units; the rest and linearisation states are consistent
    (the difference of the linearisation state at y = 0 is the requested velocity)."""
    lead, T = MECH.lead, 2e-4
    fd = FirstDifference(lead, T)
    assert fd.state_names == ("theta_prev",)
    xn, th, w = fd.step_expr(np.array([1e-3]), 2e-6, None)
    assert float(th) == 2e-6 / lead
    assert float(w) == (2e-6 / lead - 1e-3) / T
    assert float(xn) == float(th)
    np.testing.assert_array_equal(fd.initial_state(2e-6), [2e-6 / lead])
    est = fd.estimate_expr(fd.linearization_state(0.3), 0.0)
    assert float(est.velocity) == pytest.approx(0.3, rel=1e-15)
    fm = FirstDifference(lead, T, coordinate="measured")
    assert fm.state_names == ("y_prev",)
    est = fm.estimate_expr(np.array([1e-6]), 3e-6)
    assert float(est.measured_velocity) == (3e-6 - 1e-6) / T
    assert float(est.velocity) == (3e-6 - 1e-6) / T / lead
    assert float(fm.advance_expr(est, None)) == 3e-6
    est = fm.estimate_expr(fm.linearization_state(0.3), 0.0)
    assert float(est.velocity) == pytest.approx(0.3, rel=1e-14)
    with pytest.raises(ValueError, match="coordinate"):
        FirstDifference(lead, T, coordinate="slide")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="transmission"):
        FirstDifference(0.0, T)


def test_kalman_front_end_rest_state_and_step(tb, kalman):
    """At rest at y0 every body of the two-mass model is at y0 (θ = y0/l_p), velocities 0:
    the plant's own rest state; a measurement equal to the rest output is no innovation, so
    the step from rest at y0 stays there. θ̂, θ̂̇ are read at the filter's drive indices."""
    fe = KalmanFrontEnd(kalman, tb.mech.lead)
    assert fe.state_names == ("theta_prev",) + tuple(f"xhat_{i}" for i in range(kalman.nx))
    y0 = 3e-6
    x0 = fe.initial_state(y0)
    plant_rest = tb.nominal_plant().initial_state(y0)[: kalman.nx]
    np.testing.assert_allclose(x0[1:], plant_rest, rtol=1e-15, atol=0.0)
    assert x0[0] == y0 / tb.mech.lead
    est = fe.estimate_expr(x0, float((kalman.C @ x0[1:])[0]))
    assert float(est.position) == pytest.approx(y0 / tb.mech.lead, rel=1e-12)
    assert float(est.velocity) == pytest.approx(0.0, abs=1e-12)
    xn = np.asarray(ca.DM(fe.advance_expr(est, 0.0))).ravel()
    np.testing.assert_allclose(xn, x0, rtol=1e-9, atol=1e-12)  # velocities ~1e-15 (rounding)
    xl = fe.linearization_state(0.2)
    assert xl[1 + kalman.drive_velocity] == 0.2
    bad = dataclasses.replace(kalman, drive_velocity=kalman.nx)
    with pytest.raises(ValueError, match="drive_velocity"):
        KalmanFrontEnd(bad, tb.mech.lead)


@pytest.mark.parametrize("v", [0.0, 1e-3, -0.4])
def test_friction_observer_is_the_models_observer(v):
    obs = FrictionObserver(BIASED, 2e-4)
    z, f = obs.step_expr(2e-4, v)
    zr, fr = LuGre(BIASED).observer_update(2e-4, v, 2e-4)
    assert float(z) == float(zr) and float(f) == float(fr)
    none = FrictionObserver(None, 2e-4)
    assert none.state_names == ("z_hat",) and none.model is None
    z, f = none.step_expr(1.0, v)
    assert float(z) == 1.0 and float(f) == 0.0


def test_composed_layouts(tb, kalman):
    """The state vector: the front end's first state, ω_prev, ∫e, the observer's states, the
    input history, then the front end's others (the Kalman filter's)."""
    hist = ("u1", "u2", "u3", "um_prev", "f_prev")
    c = SlidingModeController(_params(friction=BIASED))
    assert c.state_names == ("theta_prev", "omega_prev", "e_int", "z_hat") + hist
    assert isinstance(c.front_end, FirstDifference)
    gms = GMSParams(k=(10.0, 20.0, 30.0), alpha=(0.2, 0.3, 0.5), sigma1=0.01, sigma2=0.004,
                    fc=0.025, fs=0.033, vs=0.02)
    c = SlidingModeController(_params(friction=gms, T=tb.T, kalman=kalman))
    assert isinstance(c.front_end, KalmanFrontEnd)
    assert c.state_names == (("theta_prev", "omega_prev", "e_int", "z_hat_1", "z_hat_2",
                              "z_hat_3") + hist + tuple(f"xhat_{i}" for i in range(kalman.nx)))
    xl = c.linearization_state(0.2)
    assert xl[c.state_names.index("xhat_1")] == 0.2
    pid = PIDController(PIDParams(kp=1e4, friction=gms))
    assert pid.state_names == ("y_prev", "e_int", "ed_f", "z_hat_1", "z_hat_2", "z_hat_3")


# --------------------------------------------------------------------------------------------
# argument checking
# --------------------------------------------------------------------------------------------
NAN, INF = float("nan"), float("inf")


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"lam": 0.0}, "lam"),
        ({"lam": -150.0}, "lam"),
        ({"lam": NAN}, "lam"),
        ({"lam": INF}, "lam"),
        ({"lam": "150"}, "lam"),
        ({"lam": True}, "lam"),
        ({"j_hat": 0.0}, "j_hat"),
        ({"j_hat": NAN}, "j_hat"),
        ({"k_u": -0.1}, "k_u"),
        ({"lead": 0.0}, "lead"),
        ({"eta": -0.01}, "eta"),
        ({"eta": NAN}, "eta"),
        ({"K": -1.0}, "K"),
        ({"K": NAN}, "K"),
        ({"phi": -0.1}, "phi"),
        ({"phi": INF}, "phi"),
        ({"K_max": 0.0}, "K_max"),
        ({"K_max": NAN}, "K_max"),
        ({"u_max": 0.0}, "u_max"),
        ({"T": 0.0}, "T"),
        ({"T": -2e-4}, "T"),
        ({"gain": "adaptive"}, "gain"),
        ({"gain": None}, "gain"),
        ({"pairing": "exact"}, "pairing"),
        ({"pairing": "CAUSAL"}, "pairing"),
        ({"delay": 2}, "delay"),
        ({"delay": -1}, "delay"),
        ({"delay": 0.5}, "delay"),
        ({"friction": {"sigma0": 1.0}}, "friction"),
        ({"kalman": "kalman"}, "kalman"),
    ],
)
def test_smc_params_reject_bad_values(kw, match):
    with pytest.raises(ValueError, match=match):
        _params(**kw)


def test_smc_params_reject_kalman_with_other_period(tb, kalman):
    with pytest.raises(ValueError, match="kalman.T"):
        _params(T=1e-4, kalman=kalman)


def test_controllers_reject_wrong_param_types():
    with pytest.raises(TypeError, match="SMCParams"):
        SlidingModeController({"lam": 1.0})  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="PIDParams"):
        PIDController(_params())  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"kp": 0.0}, "kp"),
        ({"kp": -1.0}, "kp"),
        ({"kp": NAN}, "kp"),
        ({"ki": -1.0}, "ki"),
        ({"kd": -1.0}, "kd"),
        ({"kd": INF}, "kd"),
        ({"tf": -1e-4}, "tf"),
        ({"u_max": 0.0}, "u_max"),
        ({"T": 0.0}, "T"),
        ({"k_u": 0.0}, "k_u"),
        ({"lead": -1.0}, "lead"),
    ],
)
def test_pid_params_reject_bad_values(kw, match):
    base = {"kp": 1e4}
    base.update(kw)
    with pytest.raises(ValueError, match=match):
        PIDParams(**base)


def test_error_messages_give_value_and_unit():
    with pytest.raises(ValueError, match=r"lam must be > 0 \[1/s\], got -1\.0"):
        _params(lam=-1.0)
    with pytest.raises(ValueError, match=r"eta must be >= 0 \[V\], got -0\.5"):
        _params(eta=-0.5)
