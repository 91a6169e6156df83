"""The rig's unmodelled effects ([rig.effects]): each is off at 0, and on it changes the rig
by the stated amount — against closed forms and an independent Radau integration of the
two-mass ball screw written out in numpy here (not the code's CasADi model)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from smcdesign.config import config_from_dict, load_config
from smcdesign.errors import ConfigError
from smcdesign.friction import LuGre, LuGreParams
from smcdesign.friction.modulated import ModulatedFriction, Modulation, modulate
from smcdesign.plants import BallScrewParams, reduced_order_model, two_mass_model
from smcdesign.rig import Rig, RigEffects, residual_disturbance
from smcdesign.rig.testbed import Testbed as RigTestbed
from smcdesign.sim import ClosedLoop, Instruments
from smcdesign.sim.references import Sine

FRICTION = LuGreParams(sigma0=30.0, sigma1=0.04, sigma2=0.004, fc=0.03, fs=0.04, vs=0.04,
                       delta=1.0, fc_neg=0.021, fs_neg=0.028)
MECH = BallScrewParams(j_rot=6.4e-5)
ALL_ON = RigEffects(position_friction_amplitude=0.1, position_friction_period=5e-3,
                    drift_amplitude=0.1, drift_period=40.0, payload_kg=2.0,
                    amplifier_gain_error=0.05)


@pytest.fixture(scope="module")
def tb() -> RigTestbed:
    return RigTestbed.load()


def _states(plant, rng, n=20):
    """Random states of typical magnitude (µrad-mrad, mm/s, µm, bristle ~ Fs/σ0, τ ~ s)."""
    scale = {"theta": 1e-2, "omega": 0.5, "x1": 1e-5, "v1": 1e-3, "x2": 1e-5, "v2": 1e-3,
             "z": 1e-3, "tau": 10.0}
    return rng.standard_normal((n, plant.nx)) * np.array([scale[s] for s in plant.states])


# --------------------------------------------------------------------------------------------
# off at 0
# --------------------------------------------------------------------------------------------
def test_all_off_is_the_plant_itself():
    base = two_mass_model(MECH, FRICTION)
    assert RigEffects.off().apply(base) is base
    assert RigEffects.off().is_off and not ALL_ON.is_off
    assert modulate(base.friction, Modulation()) is base.friction


@pytest.mark.parametrize("field", ["position_friction_amplitude", "drift_amplitude",
                                   "payload_kg", "amplifier_gain_error"])
def test_each_effect_off_at_zero_bitwise(field):
    """Every other effect on, this one 0: the plant equals the one built with this effect
    never mentioned (the same other effects applied to the base by hand), bitwise on random
    states, and has the base's states where the effect would add one."""
    base = two_mass_model(MECH, FRICTION)
    eff = dataclasses.replace(ALL_ON, **{field: 0.0})
    plant = eff.apply(base)
    # built by hand from the parts, without this effect
    hand = base.with_payload(eff.payload_kg) if eff.payload_kg else base
    mod = Modulation(eff.position_friction_amplitude, 5e-3 / MECH.lead, eff.drift_amplitude,
                     40.0)
    hand = hand.with_friction(ModulatedFriction(hand.friction, mod))
    gain = 1.0 + eff.amplifier_gain_error
    assert plant.states == hand.states
    assert plant.actuator_gain == hand.actuator_gain * gain
    rng = np.random.default_rng(3)
    for x in _states(plant, rng):
        np.testing.assert_array_equal(plant.dynamics(0, x, [0.01]), hand.dynamics(0, x, [0.01]))
        np.testing.assert_array_equal(plant.output(x), hand.output(x))
    if field == "drift_amplitude":
        assert "tau" not in plant.states
    if field == "position_friction_amplitude":
        x = _states(plant, rng, 1)[0]
        x2 = x.copy()
        x2[0] += 1.234  # another screw angle: no position dependence
        assert plant.output(x)[2] == plant.output(x2)[2]


def test_config_zero_effects_give_the_base_plant():
    cfg = config_from_dict({"rig": {"effects": {k: 0.0 for k in ALL_ON.to_dict()
                                                if not k.endswith("period")}}})
    assert cfg.effects.is_off and cfg.plant is cfg.base_plant
    rng = np.random.default_rng(1)
    ref = two_mass_model(cfg.base_plant.mech, cfg.base_plant.friction)
    for x in _states(cfg.plant, rng):
        np.testing.assert_array_equal(cfg.plant.dynamics(0, x, [0.02]), ref.dynamics(0, x, [0.02]))


# --------------------------------------------------------------------------------------------
# on: the stated amount (closed forms)
# --------------------------------------------------------------------------------------------
def test_position_term_differs_by_the_amplitude_a_quarter_period_apart():
    """F(p)/F_base = 1 + a cos(2π p/P): at p = 0 it is 1 + a, at p = P/4 it is 1 (difference
    a F_base, to rounding), at P/2 1 − a; P in m of slide = 5 mm, i.e. P/l_p rad of screw."""
    base = two_mass_model(MECH, FRICTION)
    a, P = 0.1, 5e-3
    plant = RigEffects(position_friction_amplitude=a, position_friction_period=P).apply(base)
    x = base.initial_state()
    x[1], x[6] = 0.3, 1e-3  # sliding, some bristle deflection
    f_base = base.output(x)[2]
    for p, factor in ((0.0, 1 + a), (P / 4, 1.0), (P / 2, 1 - a), (P, 1 + a)):
        xp = x.copy()
        xp[0] = p / MECH.lead
        assert plant.output(xp)[2] == pytest.approx(factor * f_base, rel=1e-12)


def test_drift_term_follows_the_clock():
    """F(τ)/F_base = 1 + a sin(2π τ/P); τ is a state with dτ/dt = 1 (the plant stays
    autonomous) that starts at 0."""
    base = two_mass_model(MECH, FRICTION)
    a, P = 0.1, 40.0
    plant = RigEffects(drift_amplitude=a, drift_period=P).apply(base)
    assert plant.states[-1] == "tau" and plant.initial_state()[-1] == 0.0
    x = np.concatenate([base.initial_state(), [0.0]])
    x[1], x[6] = -0.2, -5e-4
    f_base = base.output(x[:-1])[2]
    for tau, factor in ((0.0, 1.0), (P / 4, 1 + a), (P / 2, 1.0), (3 * P / 4, 1 - a)):
        x[-1] = tau
        assert plant.output(x)[2] == pytest.approx(factor * f_base, rel=1e-12)
        assert plant.dynamics(0.0, x, [0.0])[-1] == 1.0


def test_payload_adds_inertia_and_gain_error_scales_the_actuator():
    base = two_mass_model(MECH, FRICTION)
    p = RigEffects(payload_kg=2.0).apply(base)
    assert p.mech.m2 == MECH.m2 + 2.0
    assert p.rigid_inertia == pytest.approx(MECH.inertia + 2.0 * MECH.lead**2, rel=1e-15)
    g = RigEffects(amplifier_gain_error=0.05).apply(base)
    assert g.actuator_gain == pytest.approx(1.05 * MECH.k_u, rel=1e-15)
    # rebuilds keep the gain error (e.g. an inertia variation of the Monte Carlo)
    assert g.with_rigid_inertia(7e-5).actuator_gain == pytest.approx(1.05 * MECH.k_u)
    assert g.with_friction(FRICTION).actuator_gain == pytest.approx(1.05 * MECH.k_u)


def test_gain_error_changes_the_steady_sliding_speed_by_closed_form():
    """Reduced plant, 0.5 V held for 0.5 s (≥ 25 time constants J/σ2 = 18 ms): the steady
    speed solves Fc + σ2 ω = K_u (1 + e) V on the viscous branch (the Stribeck term
    e^{−ω/vs} < 1e-100 there), i.e. ω = (K_u (1 + e) V − Fc)/σ2. Tolerance 1e-6 relative:
    the transient's remainder e^{−25} ≈ 1e-11 and the integrator's error."""
    base = reduced_order_model(MECH, FRICTION)
    for err in (0.0, 0.05, -0.1):
        rig = Rig(config_from_dict({"rig": {"effects": {"amplifier_gain_error": err,
                                                        "position_friction_amplitude": 0.0,
                                                        "drift_amplitude": 0.0,
                                                        "payload_kg": 0.0}}}))
        plant = RigEffects(amplifier_gain_error=err).apply(base)
        rig.plant = plant  # the reduced model: the closed form is exact for it
        res = rig.open_loop(np.full(int(round(0.5 / rig.T)), 0.5))
        w_cf = (MECH.k_u * (1 + err) * 0.5 - FRICTION.fc) / FRICTION.sigma2
        assert res.state("omega")[-1] == pytest.approx(w_cf, rel=1e-6)


def _breakaway_volts(plant, T=2e-4, rate=0.1):
    """Open-loop ramp of ``rate`` V/s; the command when the drive first exceeds 10 vs."""
    n = int(round(1.0 / rate / T))
    volts = np.linspace(0.0, 1.0, n)
    from smcdesign.sim import Simulator

    res = Simulator(plant, T).simulate(plant.actuator_gain * volts)
    k = int(np.flatnonzero(res.velocity[:-1] > 10 * FRICTION.vs)[0])
    return float(volts[k])


def test_measured_breakaway_shifts_by_the_position_term_and_the_gain():
    """The open-loop breakaway on a slow ramp (0.1 V/s) scales with the friction factor at
    the start of the travel (1 + a_p: the cosine's maximum) and inversely with the gain
    (1 + e): ratios 1.1 and 1/1.05 within 1 % (the LuGre creep before breakaway scales with
    the levels; the ramp rate relative to them changes by the same 10 % resp. 5 %, which
    moves the ratios by < 1 %). The breakaway itself is below Fs = 0.4 V: LuGre creeps on a
    ramp and g(v) drops as it does (measured 0.36 V at 0.1 V/s; 0.375 V with δ = 2)."""
    base = reduced_order_model(MECH, FRICTION)
    v0 = _breakaway_volts(base)
    assert 0.33 < v0 < 0.42  # calibration: breakaway near +0.4 V (Fig. 2)
    vp = _breakaway_volts(RigEffects(position_friction_amplitude=0.1).apply(base))
    vg = _breakaway_volts(RigEffects(amplifier_gain_error=0.05).apply(base))
    assert vp / v0 == pytest.approx(1.1, rel=0.01)
    assert vg / v0 == pytest.approx(1 / 1.05, rel=0.01)


# --------------------------------------------------------------------------------------------
# the whole realistic rig against an independent Radau integration
# --------------------------------------------------------------------------------------------
def _rig_rhs(mech: BallScrewParams, fr: LuGreParams, eff: RigEffects):
    """Two-mass ball screw (Fig. 1), asymmetric LuGre with exponent δ, the position and drift
    factor, the payload on M2 and the true gain K_u (1 + e), in numpy."""
    lp, jr, m1, m2 = mech.lead, mech.j_rot, mech.m1, mech.m2 + eff.payload_kg
    ku = mech.k_u * (1 + eff.amplifier_gain_error)

    def rhs(t, x, volts):
        th, w, x1, v1, x2, v2, z, tau = x
        pos = w >= 0
        fc, fs = (fr.fc, fr.fs) if pos else (fr.fc_negative, fr.fs_negative)
        vs, s2 = (fr.vs, fr.sigma2) if pos else (fr.vs_negative, fr.sigma2_negative)
        g = fc + (fs - fc) * math.exp(-abs(w / vs) ** fr.delta)
        dz = w - abs(w) * fr.sigma0 * z / g
        m = (1 + eff.position_friction_amplitude
             * math.cos(2 * math.pi * th * lp / eff.position_friction_period)
             + eff.drift_amplitude * math.sin(2 * math.pi * tau / eff.drift_period))
        F = m * (fr.sigma0 * z + fr.sigma1 * dz + s2 * w)
        fn = mech.k_nut * (lp * th - x1) + mech.b_nut * (lp * w - v1)
        ff = mech.k_f * (x1 - x2) + mech.b_f * (v1 - v2)
        return [w, (ku * volts - F - lp * fn) / jr, v1, (fn - ff) / m1, v2, ff / m2, dz, 1.0]

    return rhs


def _radau(tb: RigTestbed, volts: np.ndarray) -> np.ndarray:
    rhs = _rig_rhs(tb.mech, tb.friction, tb.effects)
    x = np.zeros(8)
    out = [x]
    atol = [1e-12, 1e-9, 1e-15, 1e-12, 1e-15, 1e-12, 1e-12, 1e-9]
    for k, vk in enumerate(volts):  # zero-order hold: one solve per sample
        sol = solve_ivp(rhs, (k * tb.T, (k + 1) * tb.T), x, method="Radau", rtol=1e-10,
                        atol=atol, args=(float(vk),))
        x = sol.y[:, -1]
        out.append(x)
    return np.array(out)


@pytest.fixture(scope="module")
def fig3(tb):
    """Fig. 3 on the realistic rig: 100 mV from 20 ms, 0.3 s; engine and Radau."""
    n = int(round(0.3 / tb.T))
    volts = np.where(np.arange(n) * tb.T >= 0.02, 0.1, 0.0)
    return tb.open_loop(volts), _radau(tb, volts)


def test_realistic_rig_matches_radau(tb, fig3):
    """The default rig (every effect on, δ = 1) against Radau at rtol 1e-10: slide position
    within 1e-4 of its peak (measured 2e-8: the engine's own error bound is far below),
    τ = t."""
    assert not tb.effects.is_off
    res, X = fig3
    x2 = res.slide_position
    assert np.max(np.abs(x2 - X[:, 4])) <= 1e-4 * np.max(np.abs(X[:, 4]))
    np.testing.assert_allclose(res.state("tau"), res.t, rtol=0, atol=1e-9)


def test_fig3_calibration_is_what_the_config_comment_says(fig3):
    """default.toml's σ0/σ1 comments: on the rig 100 mV deflects the slide by 0.40 µm at rest
    (0.57 µm peak), ringing near 110 Hz with ζ ≈ 0.07 (the slide's flexure mode next to the
    presliding one). From the Radau reference: final value within 5 %, peak within 5 %
    (the comment's two digits), ringing 100-120 Hz, ζ (log decrement of successive peaks)
    in 0.04-0.12."""
    _, X = fig3
    t = np.arange(X.shape[0]) * 2e-4
    x = X[:, 4] * 1e6
    after = t >= 0.02
    xs, ts = x[after], t[after] - 0.02
    final = float(np.mean(xs[ts > 0.25]))
    assert final == pytest.approx(0.40, rel=0.05)
    assert float(np.max(xs)) == pytest.approx(0.57, rel=0.05)
    y = xs - final
    pk = [i for i in range(1, y.size - 1) if y[i] > y[i - 1] and y[i] >= y[i + 1] and y[i] > 0]
    f = 1.0 / float(np.mean(np.diff(ts[pk[:4]])))
    dec = math.log(y[pk[0]] / y[pk[1]])
    zeta = dec / math.sqrt(4 * math.pi**2 + dec**2)
    assert 100.0 < f < 120.0
    assert 0.04 < zeta < 0.12


# --------------------------------------------------------------------------------------------
# residual disturbance
# --------------------------------------------------------------------------------------------
def test_residual_disturbance_is_the_inertia_and_gain_error_by_closed_form():
    """Reduced plant (K_u v = J θ̈ + F holds exactly over each sample: J (ω[k+1] − ω[k])/T
    = K_u v[k] − mean F), the controller told the true friction law, Ĵ = 0.8 J and
    K̂_u = K_u/1.05: d = v − (Ĵθ̈ + F̂)/K̂_u = ((J − Ĵ)θ̈ + (F − F̂) − (K_u − K̂_u)v)/K̂_u, with
    F̂ = F (same model, same velocity), so the friction part is only the difference of F̂
    driven by the velocity linear between samples against F on the true path (≤ 5 % of the
    total; measured 2 %) and rms d equals the rms of the inertia and gain parts' sum within
    1 % (measured 0.5 %)."""
    true = reduced_order_model(MECH, LuGre(FRICTION))
    true = RigEffects(amplifier_gain_error=0.05).apply(true)
    nominal = reduced_order_model(dataclasses.replace(MECH, k_u=MECH.k_u), LuGre(FRICTION))
    nominal = nominal.with_rigid_inertia(0.8 * MECH.inertia)
    from smcdesign.controllers import build_controller
    from smcdesign.controllers.registry import ControllerContext

    ctrl = build_controller("smc", {"K": 0.02}, ControllerContext(nominal, T=2e-4, kalman=False))
    res = ClosedLoop(true, ctrl, Instruments(delay=1)).run(0.3, Sine(1e-6, 2.0))
    out = residual_disturbance(true, nominal, res)
    v = res.signals["v_applied"]
    w = res.state("omega")
    acc = np.diff(w) / 2e-4
    expected = (0.2 * MECH.inertia * acc - 0.05 * MECH.k_u * v) / MECH.k_u
    assert out["rms_V"] == pytest.approx(float(np.sqrt(np.mean(expected**2))), rel=0.01)
    assert out["friction_rms_V"] <= 0.05 * out["rms_V"]
    assert out["gain_rms_V"] == pytest.approx(0.05 * float(np.sqrt(np.mean(v**2))), rel=1e-9)
    assert out["max_V"] >= out["rms_V"] > 0


def test_residual_disturbance_on_the_realistic_rig_is_real(tb):
    """On the default rig with the config's hand-estimated nominal model, the residual is
    not small: the friction part alone is > 10 mV rms (the levels differ by 10-25 %: 0.03-
    0.1 V of friction; measured ≈ 0.05 V)."""
    rig = Rig(load_config())
    res = rig.run(duration=0.3)
    out = residual_disturbance(rig, rig.nominal_plant, res)
    assert out["friction_rms_V"] > 0.01
    assert np.isfinite(out["rms_V"]) and out["n"] == res.signals["v_applied"].size


# --------------------------------------------------------------------------------------------
# config
# --------------------------------------------------------------------------------------------
def test_bundled_default_is_the_realistic_rig():
    cfg = load_config()
    assert not cfg.effects.is_off
    assert all(v != 0 for k, v in cfg.effects.to_dict().items())
    assert cfg.plant.friction.params.delta != 2.0  # outside the fitted (δ = 2) family
    rig = Rig(cfg)
    assert rig.effects == cfg.effects and rig.base_plant is cfg.base_plant
    assert RigEffects.from_dict(cfg.effects.to_dict()) == cfg.effects


def test_own_rig_gets_no_default_effects():
    cfg = config_from_dict({"rig": {"friction": FRICTION.to_dict()}})
    assert cfg.effects.is_off


@pytest.mark.parametrize(("effects", "match"), [
    ({"payload": 1.0}, r"\[rig\.effects\] unknown key\(s\): payload"),
    ({"payload_kg": -1.0}, r"\[rig\.effects\] payload_kg.*>= 0"),
    ({"drift_period": 0.0}, r"\[rig\.effects\] drift_period.*> 0"),
    ({"amplifier_gain_error": -1.0}, r"\[rig\.effects\] amplifier_gain_error.*> -1"),
    ({"position_friction_amplitude": 0.6, "drift_amplitude": 0.5},
     r"\[rig\.effects\].*< 1"),
    ({"payload_kg": "2"}, r"\[rig\.effects\] payload_kg"),
])
def test_bad_effects_are_named(effects, match):
    with pytest.raises(ConfigError, match=match):
        config_from_dict({"rig": {"effects": effects}})


def test_modulated_friction_round_trips_and_scales():
    fm = ModulatedFriction(LuGre(FRICTION), Modulation(0.1, 6.28, 0.1, 40.0))
    from smcdesign.friction import friction_from_dict

    assert friction_from_dict(fm.to_dict()) == fm
    assert hash(fm) != hash(LuGre(FRICTION)) and fm != LuGre(FRICTION)
    s = fm.scaled({"fc": 0.5, "sigma0": 2.0})
    assert isinstance(s, ModulatedFriction) and s.modulation == fm.modulation
    assert s.params.fc == 0.5 * FRICTION.fc and s.stiffness() == 60.0
    assert fm.peak_force() == pytest.approx(1.2 * FRICTION.fs)
    np.testing.assert_array_equal(fm.steady_state([0.1, -0.1]),
                                  LuGre(FRICTION).steady_state([0.1, -0.1]))
    with pytest.raises(ValueError, match="< 1"):
        Modulation(0.5, 1.0, 0.5, 1.0)
