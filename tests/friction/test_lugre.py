"""LuGre friction: classic behaviours of de Wit et al. (1995) against independent references.

Every dynamic experiment is compared with a reference integrated here with
``scipy.integrate.solve_ivp(method="Radau")`` at rtol = 1e-10 on a plain-numpy LuGre model
written in this file from the literal parameters of ``conftest.py`` (it never calls
smcdesign). Physical features (creep, loop widths, break-away trend, stick-slip period) are
asserted on the reference *and* on smcdesign's result.
"""

from __future__ import annotations

import dataclasses
import json
import math
import warnings

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp

from smcdesign.friction import (
    DE_WIT_1995,
    LuGre,
    LuGreParams,
    LuGrePassivityWarning,
    lugre_rhs,
    validate_time_series,
)

RADAU_RTOL = 1e-10


# ---------------------------------------------------------------------------------------
# independent numpy reference (symmetric or direction-biased, δ = 2)
# ---------------------------------------------------------------------------------------
def side(v, p):
    """(Fc, Fs, vs, σ2) for the sign of v, from a raw dict (negative side optional)."""
    if v >= 0:
        return p["fc"], p["fs"], p["vs"], p["sigma2"]
    return (
        p.get("fc_neg", p["fc"]),
        p.get("fs_neg", p["fs"]),
        p.get("vs_neg", p["vs"]),
        p.get("sigma2_neg", p["sigma2"]),
    )


def g_ref(v, p):
    fc, fs, vs, _ = side(v, p)
    return fc + (fs - fc) * math.exp(-((v / vs) ** 2))


def zdot_ref(z, v, p):
    return v - abs(v) * p["sigma0"] * z / g_ref(v, p)


def force_ref(z, v, p):
    s2 = side(v, p)[3]
    return p["sigma0"] * z + p["sigma1"] * zdot_ref(z, v, p) + s2 * v


def mass_rhs(t, x, p, applied, mass=1.0):
    pos, v, z = x
    del pos
    return [v, (applied(t) - force_ref(z, v, p)) / mass, zdot_ref(z, v, p)]


def radau_mass_piecewise(p, knots_t, knots_f, t_out):
    """Mass on LuGre under a force linear between knots; one Radau solve per linear piece
    (no kinks inside a solve), output at ``t_out`` (which must include 0)."""
    out = np.zeros((t_out.size, 3))
    x = np.zeros(3)
    for a, b, fa, fb in zip(knots_t[:-1], knots_t[1:], knots_f[:-1], knots_f[1:], strict=True):

        def applied(t, a=a, b=b, fa=fa, fb=fb):
            return fa + (fb - fa) * (t - a) / (b - a)

        sel = (t_out > a) & (t_out <= b)
        sol = solve_ivp(
            mass_rhs, (a, b), x, method="Radau", rtol=RADAU_RTOL,
            atol=[1e-16, 1e-13, 1e-16], t_eval=t_out[sel], args=(p, applied),
        )
        assert sol.success
        out[sel] = sol.y.T
        x = sol.y[:, -1]
    return out


# ---------------------------------------------------------------------------------------
# parameter set and steady-state map
# ---------------------------------------------------------------------------------------
def test_de_wit_set_is_the_published_one(de_wit, de_wit_raw):
    for k, v in de_wit_raw.items():
        assert getattr(de_wit, k) == pytest.approx(v, rel=1e-15), k
    assert de_wit.delta == 2.0
    assert not de_wit.asymmetric


def test_steady_state_map_matches_closed_form(de_wit_model, de_wit_raw):
    p = de_wit_raw
    v = np.concatenate([-np.geomspace(1e-1, 1e-7, 61), [0.0], np.geomspace(1e-7, 1e-1, 61)])
    closed = np.sign(v) * (p["fc"] + (p["fs"] - p["fc"]) * np.exp(-((v / p["vs"]) ** 2)))
    closed += p["sigma2"] * v
    assert_allclose(de_wit_model.steady_state(v), closed, rtol=1e-14, atol=1e-15)
    # the classic shape: Fs at v -> 0+, Stribeck dip towards Fc, then viscous growth
    assert de_wit_model.steady_state(np.array([1e-9]))[0] == pytest.approx(1.5, rel=1e-9)
    assert de_wit_model.steady_state(np.array([1e-2]))[0] == pytest.approx(1.0 + 0.4e-2)


def test_steady_state_map_direction_biased(testbed_friction, testbed_raw):
    f = LuGre(testbed_friction)
    v = np.array([-1.0, -0.02, -1e-4, 1e-4, 0.02, 1.0])
    expected = [np.sign(x) * g_ref(x, testbed_raw) + testbed_raw["sigma2"] * x for x in v]
    assert_allclose(f.steady_state(v), expected, rtol=1e-14)
    assert f.steady_state(np.array([-1e-9]))[0] == pytest.approx(-0.028)
    assert f.steady_state(np.array([1e-9]))[0] == pytest.approx(0.04)


@pytest.mark.parametrize("v", [-1e-2, -3e-3, -1e-3, -5e-4, -1e-4, 1e-4, 5e-4, 1e-3, 3e-3, 1e-2])
def test_dynamic_model_settles_on_the_steady_state_map(de_wit_model, de_wit_raw, v):
    # at constant v, z relaxes at rate |v| σ0 / g(v) >= 6.7 1/s; 8 s is > 50 time constants
    r = de_wit_model.simulate_velocity(np.array([0.0, 8.0]), np.array([v, v]))
    p = de_wit_raw
    closed = math.copysign(g_ref(v, p), v) + p["sigma2"] * v
    assert r.force[-1] == pytest.approx(closed, rel=1e-8)


def test_lugre_rhs_matches_reference_formulas(testbed_friction, testbed_raw):
    for z in (-1e-3, 0.0, 4e-4):
        for v in (-0.5, -0.01, 0.0, 0.01, 0.5):
            dz, fr = lugre_rhs(z, v, testbed_friction)
            assert float(dz) == pytest.approx(zdot_ref(z, v, testbed_raw), rel=1e-13, abs=1e-16)
            assert float(fr) == pytest.approx(force_ref(z, v, testbed_raw), rel=1e-13, abs=1e-16)


# ---------------------------------------------------------------------------------------
# (b) presliding displacement, ramp to ±0.95 Fs and hold (creep)
# ---------------------------------------------------------------------------------------
PRESLIDING_KNOTS_T = np.array([0.0, 2.0, 4.0, 8.0, 10.0, 12.0])
PRESLIDING_KNOTS_F = 0.95 * 1.5 * np.array([0.0, 1.0, 1.0, -1.0, -1.0, 0.0])


@pytest.fixture(scope="module")
def presliding(de_wit_model, de_wit_raw):
    t = np.linspace(0.0, 12.0, 1201)
    ref = radau_mass_piecewise(de_wit_raw, PRESLIDING_KNOTS_T, PRESLIDING_KNOTS_F, t)
    res = de_wit_model.simulate_mass(t, np.interp(t, PRESLIDING_KNOTS_T, PRESLIDING_KNOTS_F))
    return t, ref, res


def test_presliding_matches_radau(presliding):
    # Tolerances: tightening the reference to rtol=1e-12 changes it by < 3e-14 m, so it is
    # exact at this scale. smcdesign's CVODES (rtol = atol = 1e-10 on O(1)-scaled states)
    # accumulates ~5e-12 m over the 1200 intervals. 1e-10 m is 20x that and 2e-6 of the
    # ~48 µm motion; a 1 % error in σ0 moves the curve by 5e-7 m.
    _, ref, res = presliding
    assert_allclose(res.position, ref[:, 0], rtol=0, atol=1e-10)
    assert_allclose(res.velocity, ref[:, 1], rtol=0, atol=1e-9)
    assert_allclose(res.z, ref[:, 2], rtol=0, atol=1e-12)


def test_presliding_features(presliding, de_wit_raw):
    t, ref, res = presliding
    zmax = de_wit_raw["fs"] / de_wit_raw["sigma0"]

    def at(arr, time):
        return arr[int(np.argmin(np.abs(t - time)))]

    for x, z in ((ref[:, 0], ref[:, 2]), (res.position, res.z)):
        # no gross sliding while |F| <= 0.95 Fs: displacement of a few Fs/σ0 only
        assert np.max(np.abs(x)) < 5 * zmax
        # moving forward the bristles lag the body (ż <= v): x > z at the end of the ramp
        assert at(x, 2.0) > at(z, 2.0) > 0
        # creep while the force is held: ~2.9 µm more, and it dies out within the hold
        creep = at(x, 4.0) - at(x, 2.0)
        assert creep > 1e-6
        assert abs(at(x, 4.0) - at(x, 3.0)) < 1e-6 * creep
        # at rest under the held force the bristle carries it: σ0 z = 0.95 Fs
        assert de_wit_raw["sigma0"] * at(z, 4.0) == pytest.approx(0.95 * 1.5, rel=1e-6)
        # hysteresis: at F = 0 on the way down the body is far from where it was on the way up
        assert at(x, 6.0) - at(x, 0.0) > 1e-5
        assert at(x, 10.0) < at(x, 8.0) < 0  # creep in the negative direction too


# ---------------------------------------------------------------------------------------
# (c) friction lag: v = 1e-3 (cos ωt + 1.5)
# ---------------------------------------------------------------------------------------
N_PER_PERIOD = 1600


@pytest.fixture(scope="module")
def friction_lag(de_wit_model, de_wit_raw):
    p = de_wit_raw
    out = {}
    for w in (1.0, 10.0, 25.0):
        period = 2 * np.pi / w
        t = np.linspace(0.0, 2 * period, 2 * N_PER_PERIOD + 1)

        def vel(tt, w=w):
            return 1e-3 * (np.cos(w * tt) + 1.5)

        v = vel(t)
        sol = solve_ivp(
            lambda tt, z: [zdot_ref(z[0], vel(tt), p)],  # noqa: B023
            (0.0, t[-1]), [0.0], method="Radau", rtol=RADAU_RTOL, atol=1e-16, t_eval=t,
            jac=lambda tt, z: [[-abs(vel(tt)) * p["sigma0"] / g_ref(vel(tt), p)]],  # noqa: B023
        )
        assert sol.success
        f_ref = np.array([force_ref(z, vv, p) for z, vv in zip(sol.y[0], v, strict=True)])
        res = de_wit_model.simulate_velocity(t, v)
        out[w] = (t, v, f_ref, res)
    return out


def _loop_width_and_area(t, v, force, w):
    """Force on the accelerating minus the decelerating branch at v = 1.5e-3 (cos ωt = 0),
    and the loop area ∮ F dv over the second period."""
    period = 2 * np.pi / w
    k_dec = int(np.argmin(np.abs(t - (period + period / 4))))  # ωt = 2π + π/2, v falling
    k_acc = int(np.argmin(np.abs(t - (period + 3 * period / 4))))  # ωt = 2π + 3π/2, v rising
    last = t >= period - 1e-12
    area = abs(np.trapezoid(force[last], v[last]))
    return force[k_acc] - force[k_dec], area


def test_friction_lag_matches_radau(friction_lag):
    # The reference uses the exact cosine; smcdesign holds v piecewise-linear between the
    # 1600 samples per period. Interpolation error of v: h²ω²·1e-3/8 = 1.9e-9 m/s, times
    # ∂F/∂v ≈ σ1 = 316 N·s/m gives ≈ 6e-7 N; the integrators contribute < 1e-8 N. 2e-6 N is
    # 1/600 of the narrowest loop width (1.2e-3 N at ω = 1).
    for t, v, f_ref, res in friction_lag.values():
        del t, v
        assert_allclose(res.force, f_ref, rtol=0, atol=2e-6)


def test_friction_lag_loops_widen_with_frequency(friction_lag):
    widths, areas = {}, {}
    for w, (t, v, f_ref, res) in friction_lag.items():
        w_ref, a_ref = _loop_width_and_area(t, v, f_ref, w)
        w_mod, a_mod = _loop_width_and_area(t, v, res.force, w)
        # friction is higher while accelerating than while decelerating at equal velocity
        assert w_ref > 1e-4 and w_mod > 1e-4
        assert w_mod == pytest.approx(w_ref, abs=1e-5)
        assert a_mod == pytest.approx(a_ref, rel=1e-3)
        widths[w], areas[w] = w_mod, a_mod
    assert widths[1.0] < widths[10.0] < widths[25.0]
    assert areas[1.0] < areas[10.0] < areas[25.0]
    # at ω = 1 the loop hugs the steady-state map; at ω = 25 it is ~30x wider
    assert widths[25.0] > 10 * widths[1.0]


# ---------------------------------------------------------------------------------------
# (d) break-away force against force rate
# ---------------------------------------------------------------------------------------
BREAKAWAY_RATES = (0.1, 1.0, 3.0, 10.0)  # N/s
V_BREAK = 1e-3  # detector: the velocity first exceeds vs (presliding speeds are < rate/σ0)


def _first_crossing(t, y, level):
    k = int(np.flatnonzero(y > level)[0])
    return t[k - 1] + (level - y[k - 1]) * (t[k] - t[k - 1]) / (y[k] - y[k - 1])


@pytest.fixture(scope="module")
def breakaway(de_wit_model, de_wit_raw):
    out = {}
    for rate in BREAKAWAY_RATES:
        t_end = 1.6 / rate
        t = np.linspace(0.0, t_end, 1601)  # 1 mN of applied force per sample

        def hit(tt, x, *args):
            return x[1] - V_BREAK

        hit.terminal = False
        sol = solve_ivp(
            mass_rhs, (0.0, t_end), [0.0, 0.0, 0.0], method="Radau", rtol=RADAU_RTOL,
            atol=[1e-16, 1e-13, 1e-16], t_eval=t, events=hit,
            args=(de_wit_raw, lambda tt, rate=rate: rate * tt),
        )
        assert sol.success
        f_event = rate * sol.t_events[0][0]
        f_grid_ref = rate * _first_crossing(t, sol.y[1], V_BREAK)
        res = de_wit_model.simulate_mass(t, rate * t)
        f_grid_mod = rate * _first_crossing(t, res.velocity, V_BREAK)
        out[rate] = (f_event, f_grid_ref, f_grid_mod)
    return out


def test_breakaway_force_matches_radau(breakaway):
    # Same detector on the same grid for both: the difference is the integration error of
    # v near the crossing (< 1e-10 m/s where dv/dt ~ 0.1-10 m/s²), i.e. < 1e-8 N; 1e-6 N leaves
    # margin. The grid interpolation itself is within 2 mN of the event-located crossing.
    for f_event, f_grid_ref, f_grid_mod in breakaway.values():
        assert f_grid_mod == pytest.approx(f_grid_ref, abs=1e-6)
        assert f_grid_ref == pytest.approx(f_event, abs=2e-3)


def test_breakaway_force_falls_as_force_rate_rises(breakaway):
    """What the LuGre physics gives (Radau reference, de Wit set, unit mass): with the
    velocity-threshold detector the break-away force *decreases* with the force rate, from
    ≈ Fs in the quasi-static limit (1.492 N at 0.1 N/s) to ≈ 0.87 Fs (1.307 N) at 10 N/s:
    the faster the ramp, the earlier the bristles let go relative to the applied force. This
    is the rate dependence reported by de Wit et al. (1995), Fig. 7."""
    ref = [breakaway[r][0] for r in BREAKAWAY_RATES]
    mod = [breakaway[r][2] for r in BREAKAWAY_RATES]
    for seq in (ref, mod):
        assert all(a > b for a, b in zip(seq[:-1], seq[1:], strict=True))
        assert seq[0] == pytest.approx(1.5, rel=0.01)  # slow ramp: static level Fs
        assert seq[0] <= 1.5
        assert seq[-1] < 0.9 * 1.5


# ---------------------------------------------------------------------------------------
# (e) stick-slip: unit mass pulled through a spring k = 2 N/m at 0.1 m/s
# ---------------------------------------------------------------------------------------
K_SPRING, V_PULL, T_STICK_SLIP = 2.0, 0.1, 21.0


@pytest.fixture(scope="module")
def stick_slip(de_wit_raw):
    p = de_wit_raw
    t = np.linspace(0.0, T_STICK_SLIP, 21001)

    def rhs(tt, x):
        pos, v, z = x
        return [v, K_SPRING * (V_PULL * tt - pos) - force_ref(z, v, p), zdot_ref(z, v, p)]

    sol = solve_ivp(
        rhs, (0.0, t[-1]), [0.0, 0.0, 0.0], method="Radau", rtol=RADAU_RTOL,
        atol=[1e-14, 1e-13, 1e-16], t_eval=t,
    )
    assert sol.success
    return t, sol.y.T


def _stick_slip_features(t, x, v):
    onsets = t[np.flatnonzero((v[:-1] < 0.01) & (v[1:] >= 0.01)) + 1]
    spring = K_SPRING * (V_PULL * t - x)
    k_on = np.searchsorted(t, onsets)
    peaks = [float(np.max(v[a:b])) for a, b in zip(k_on[:-1], k_on[1:], strict=True)]
    return onsets, np.diff(onsets), peaks, spring[k_on]


def _check_stick_slip_physics(t, x, v):
    onsets, periods, peaks, f_on = _stick_slip_features(t, x, v)
    assert onsets.size == 3  # slips at ≈ 7.46, 13.82, 20.18 s
    assert periods == pytest.approx([6.36, 6.36], abs=0.01)
    assert abs(periods[1] - periods[0]) < 2e-3  # on the limit cycle
    assert peaks == pytest.approx([0.37, 0.37], abs=0.005)  # slip velocity peaks
    # slips start when the spring force reaches the static level (slow loading, 0.2 N/s)
    assert f_on == pytest.approx(1.49, abs=0.01)
    # phases: slipping (|v| > 1 mm/s) for ≈ 2.83 s, then sticking for ≈ 3.54 s
    moving = np.abs(v) > 1e-3
    edges = t[np.flatnonzero(np.diff(moving.astype(int))) + 1]
    starts, ends = edges[0::2], edges[1::2]
    assert starts.size == 3 and ends.size == 2  # the run stops during the third slip
    slip = ends[:2] - starts[:2]
    stick = starts[1:] - ends[:2]
    assert slip == pytest.approx([2.83, 2.83], abs=0.02)
    assert stick == pytest.approx([3.54, 3.54], abs=0.02)
    for a, b in zip(ends[:2], starts[1:], strict=True):
        # stuck: the body only creeps (presliding), < 1e-4 m/s = 1/3700 of the slip peak
        inside = (t > a + 0.3) & (t < b - 0.3)
        assert np.max(np.abs(v[inside])) < 1e-4
    return onsets


def test_stick_slip_reference_physics(stick_slip):
    t, y = stick_slip
    _check_stick_slip_physics(t, y[:, 0], y[:, 1])


def test_stick_slip_with_lugre_rhs_matches_radau(stick_slip, de_wit):
    """An ad-hoc spring-pulled mass built on smcdesign's single CasADi definition of the model
    (``lugre_rhs``), integrated by CVODES, against the numpy/Radau reference."""
    t, y = stick_slip
    x = ca.SX.sym("x", 3)
    tt = ca.SX.sym("t")
    dz, fr = lugre_rhs(x[2], x[1], de_wit)
    ode = ca.vertcat(x[1], K_SPRING * (V_PULL * tt - x[0]) - fr, dz)
    integ = ca.integrator(
        "stick_slip", "cvodes", {"x": x, "t": tt, "ode": ode}, 0.0, list(t[1:]),
        {"abstol": 1e-14, "reltol": 1e-10, "max_num_steps": 10**6},
    )
    xs = np.hstack([np.zeros((3, 1)), np.asarray(integ(x0=[0.0, 0.0, 0.0])["xf"])]).T
    # Both integrators at rtol 1e-10: measured agreement ~2e-8 m / 3e-8 m/s (the Stribeck
    # instability amplifies errors while slipping). 1e-6 is 1e-6 of the 0.64 m slip length.
    assert_allclose(xs[:, 0], y[:, 0], rtol=0, atol=1e-6)
    assert_allclose(xs[:, 1], y[:, 1], rtol=0, atol=1e-6)
    onsets_ref = _check_stick_slip_physics(t, y[:, 0], y[:, 1])
    onsets = _check_stick_slip_physics(t, xs[:, 0], xs[:, 1])
    assert_allclose(onsets, onsets_ref, atol=1.5e-3)


def test_stick_slip_replayed_through_simulate_mass(stick_slip, de_wit_model):
    """simulate_mass takes an applied force, so the spring force of the reference,
    k (v_p t − x_ref(t)), is replayed open loop (linear between 1 ms samples)."""
    t, y = stick_slip
    applied = K_SPRING * (V_PULL * t - y[:, 0])
    res = de_wit_model.simulate_mass(t, applied)
    # The replayed force is exact at the samples; its linear interpolation errs by
    # dt²/8·k·|ẍ| <= 2.5e-7·|ẍ| N in between, amplified while slipping by the negative Stribeck
    # slope: measured 1e-6 m over the run, on a 0.64 m slip length; 1e-5 m leaves margin.
    assert_allclose(res.position, y[:, 0], rtol=0, atol=1e-5)
    assert_allclose(res.velocity, y[:, 1], rtol=0, atol=1e-5)
    _check_stick_slip_physics(t, res.position, res.velocity)


# ---------------------------------------------------------------------------------------
# accuracy does not depend on the sampling of the input
# ---------------------------------------------------------------------------------------
def test_coarse_and_fine_sampling_agree(de_wit_model, de_wit, de_wit_raw):
    tc = np.linspace(0.0, 0.04, 9)
    vc = 1e-3 * np.array([0.0, 2.0, -1.0, -3.0, 0.5, 4.0, 1.0, -2.0, 0.0])
    fc = 1.4 * np.array([0.0, 1.0, 0.9, -0.5, -1.0, 0.2, 1.05, 0.3, 0.0])
    tf = np.linspace(0.0, 0.04, 8 * 250 + 1)  # contains the coarse grid exactly
    common = np.arange(0, tf.size, 250)
    assert_allclose(tf[common], tc, rtol=0, atol=1e-15)
    # Each sample interval is a fresh CVODES solve, so the 2000-interval grid accumulates
    # more local error than the 8-interval one (measured: z 5.8e-13 vs 8e-14 m; position
    # 1.8e-12 vs 7e-14 m; velocity 1.7e-10 vs 3e-11 m/s), i.e. the coarse grid is *not* less
    # accurate. Both are checked against Radau references (exact to < 1e-14 m here) with
    # tolerances 5e-12 m on z (3e-7 of Fs/σ0), 1e-11 m and 1e-9 m/s (~3e-7 of the 37 µm,
    # 3.8 mm/s motion).
    zs = de_wit.fs / de_wit.sigma0
    z_ref = [0.0]
    for a, b, va, vb in zip(tc[:-1], tc[1:], vc[:-1], vc[1:], strict=True):
        sol = solve_ivp(
            lambda t, z, a=a, b=b, va=va, vb=vb: [
                zdot_ref(z[0], va + (vb - va) * (t - a) / (b - a), de_wit_raw)
            ],
            (a, b), [z_ref[-1]], method="Radau", rtol=RADAU_RTOL, atol=1e-18,
        )
        z_ref.append(sol.y[0, -1])
    rc = de_wit_model.simulate_velocity(tc, vc)
    rf = de_wit_model.simulate_velocity(tf, np.interp(tf, tc, vc))
    for z in (rc.z, rf.z[common]):
        assert_allclose(z, z_ref, rtol=0, atol=5e-12)
    assert_allclose(rf.force[common], rc.force, rtol=0, atol=1e-6)
    ref = radau_mass_piecewise(de_wit_raw, tc, fc, tc)
    mc = de_wit_model.simulate_mass(tc, fc)
    mf = de_wit_model.simulate_mass(tf, np.interp(tf, tc, fc))
    for m in (mc.position, mf.position[common]):
        assert_allclose(m, ref[:, 0], rtol=0, atol=1e-11)
    for m in (mc.velocity, mf.velocity[common]):
        assert_allclose(m, ref[:, 1], rtol=0, atol=1e-9)
    for m in (mc.z, mf.z[common]):
        assert_allclose(m, ref[:, 2], rtol=0, atol=5e-12)
    assert zs == pytest.approx(1.5e-5)


# ---------------------------------------------------------------------------------------
# diagnostics
# ---------------------------------------------------------------------------------------
def test_diagnostics_small_motion_numbers(de_wit_model, de_wit_raw):
    p = de_wit_raw
    with pytest.warns(LuGrePassivityWarning):
        d = de_wit_model.diagnostics(2.0)
    assert d.natural_frequency == pytest.approx(math.sqrt(1e5 / 2.0), rel=1e-14)
    assert d.damping_ratio == pytest.approx(
        (p["sigma1"] + p["sigma2"]) / (2 * math.sqrt(1e5 * 2.0)), rel=1e-14
    )
    assert d.presliding_range == pytest.approx(1.5e-5, rel=1e-14)
    assert d.presliding_range_negative == pytest.approx(1.5e-5, rel=1e-14)
    assert d.passivity_bound == pytest.approx(4 * 0.4 * 1.0 / 0.5)  # 3.2 N·s/m
    assert not d.passive
    assert d.to_dict()["natural_frequency"] == d.natural_frequency


def test_passivity_warning_only_when_violated(de_wit):
    with pytest.warns(LuGrePassivityWarning, match="sigma1"):
        LuGre(de_wit).diagnostics()  # σ1 = 316 >> 3.2
    ok = [
        dataclasses.replace(de_wit, sigma1=3.0),
        dataclasses.replace(de_wit, sigma1=3.2),  # on the bound: passive
        dataclasses.replace(de_wit, fs=1.0),  # Fs = Fc: no Stribeck dip, always passive
    ]
    for p in ok:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            assert LuGre(p).diagnostics().passive
    # direction-biased: the negative side has the tighter bound 4·0.4·0.5/1 = 0.8
    asym = dataclasses.replace(de_wit, sigma1=1.0, fc_neg=0.5, fs_neg=1.5)
    with pytest.warns(LuGrePassivityWarning):
        d = LuGre(asym).diagnostics()
    assert d.passivity_bound == pytest.approx(0.8)
    assert d.presliding_range_negative == pytest.approx(1.5e-5)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert not LuGre(asym).diagnostics(warn=False).passive


# ---------------------------------------------------------------------------------------
# bad input
# ---------------------------------------------------------------------------------------
GOOD = dict(sigma0=1e5, sigma1=300.0, sigma2=0.4, fc=1.0, fs=1.5, vs=1e-3)


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("sigma0", 0.0, r"sigma0 must be > 0 .*got 0\.0"),
        ("sigma0", -1.0, r"sigma0 must be > 0 .*got -1\.0"),
        ("sigma0", math.nan, r"sigma0 must be finite .*got nan"),
        ("sigma0", math.inf, r"sigma0 must be finite .*got inf"),
        ("sigma0", "1e5", r"sigma0 must be a real number .*got '1e5'"),
        ("sigma0", True, r"sigma0 must be a real number"),
        ("sigma1", -1.0, r"sigma1 must be >= 0 .*got -1\.0"),
        ("sigma1", math.nan, r"sigma1 must be finite"),
        ("sigma2", -0.1, r"sigma2 must be >= 0 .*got -0\.1"),
        ("sigma2", math.inf, r"sigma2 must be finite"),
        ("fc", -1.0, r"fc must be >= 0 .*got -1\.0"),
        ("fc", math.nan, r"fc must be finite"),
        ("fc", 2.0, r"fs must be >= fc .*fs=1\.5 < fc=2\.0"),
        ("fs", 0.0, r"fs must be > 0 .*got 0\.0"),
        ("fs", -1.5, r"fs must be > 0 .*got -1\.5"),
        ("fs", 0.5, r"fs must be >= fc .*fs=0\.5 < fc=1\.0"),
        ("fs", math.nan, r"fs must be finite"),
        ("vs", 0.0, r"vs must be > 0 .*got 0\.0"),
        ("vs", -1e-3, r"vs must be > 0"),
        ("vs", math.inf, r"vs must be finite"),
        ("delta", 0.0, r"delta must be > 0 .*got 0\.0"),
        ("delta", math.nan, r"delta must be finite"),
        ("fc_neg", -0.5, r"fc_neg must be >= 0 .*got -0\.5"),
        ("fc_neg", 2.0, r"fs_neg must be >= fc_neg .*fs_neg=1\.5 < fc_neg=2\.0"),
        ("fs_neg", 0.0, r"fs_neg must be > 0"),
        ("fs_neg", 0.5, r"fs_neg must be >= fc_neg .*fs_neg=0\.5 < fc_neg=1\.0"),
        ("fs_neg", math.nan, r"fs_neg must be finite"),
        ("vs_neg", -1.0, r"vs_neg must be > 0 .*got -1\.0"),
        ("sigma2_neg", -0.4, r"sigma2_neg must be >= 0 .*got -0\.4"),
        ("sigma2_neg", math.inf, r"sigma2_neg must be finite"),
    ],
)
def test_invalid_lugre_params_name_field_and_value(field, value, match):
    with pytest.raises(ValueError, match=match):
        LuGreParams(**{**GOOD, field: value})


def test_numpy_scalars_are_accepted_and_stored_as_float():
    p = LuGreParams(**{**GOOD, "sigma0": np.int64(100000), "fs": np.float32(1.5)})
    assert type(p.sigma0) is float and p.sigma0 == 1e5
    assert type(p.fs) is float and p.fs == 1.5


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({**GOOD, "mu": 0.3}, r"unknown LuGre parameter field\(s\): mu"),
        ({k: v for k, v in GOOD.items() if k != "vs"}, r"missing LuGre parameter .*vs"),
        ({**GOOD, "fc": "one"}, r"fc must be a number, got 'one'"),
        ({**GOOD, "sigma1": -2.0}, r"sigma1 must be >= 0 .*got -2\.0"),
    ],
)
def test_from_dict_errors(data, match):
    with pytest.raises(ValueError, match=match):
        LuGreParams.from_dict(data)


@pytest.mark.parametrize(
    ("t", "v", "match"),
    [
        ([0.0, 1.0, 2.0], [0.0, 1.0], r"v has 2 samples but t has 3"),
        ([0.0, 1.0, 1.0], [0.0, 1.0, 2.0], r"strictly increasing: t\[2\]=1\.0 <= t\[1\]=1\.0"),
        ([0.0, 2.0, 1.0], [0.0, 1.0, 2.0], r"strictly increasing: t\[2\]=1\.0 <= t\[1\]=2\.0"),
        ([0.0, math.nan, 2.0], [0.0, 1.0, 2.0], r"t\[1\] is not finite \(nan\)"),
        ([0.0, 1.0, math.inf], [0.0, 1.0, 2.0], r"t\[2\] is not finite \(inf\)"),
        ([0.0, 1.0, 2.0], [0.0, math.nan, 2.0], r"v\[1\] is not finite \(nan\)"),
        ([0.0, 1.0, 2.0], [0.0, 1.0, -math.inf], r"v\[2\] is not finite \(-inf\)"),
        ([0.0], [0.0], r"t must have at least 2 samples, got 1"),
        ([[0.0, 1.0]], [0.0, 1.0], r"t must be a 1-D array"),
        ([0.0, 1.0], [[0.0, 1.0]], r"v must be a 1-D array"),
    ],
)
def test_bad_time_series_for_simulate_velocity(de_wit_model, t, v, match):
    with pytest.raises(ValueError, match=match):
        de_wit_model.simulate_velocity(t, v)


def test_bad_inputs_for_simulate_mass(de_wit_model):
    t = np.array([0.0, 0.1, 0.2])
    with pytest.raises(ValueError, match=r"force has 2 samples but t has 3"):
        de_wit_model.simulate_mass(t, [0.0, 1.0])
    with pytest.raises(ValueError, match=r"force\[1\] is not finite \(inf\)"):
        de_wit_model.simulate_mass(t, [0.0, math.inf, 0.0])
    with pytest.raises(ValueError, match=r"mass must be > 0 \[kg\], got -1\.0"):
        de_wit_model.simulate_mass(t, [0.0, 1.0, 0.0], mass=-1.0)
    with pytest.raises(ValueError, match=r"mass must be finite \[kg\], got nan"):
        de_wit_model.simulate_mass(t, [0.0, 1.0, 0.0], mass=math.nan)
    for name in ("x0", "v0", "z0"):
        with pytest.raises(ValueError, match=rf"{name} must be finite .*got nan"):
            de_wit_model.simulate_mass(t, [0.0, 1.0, 0.0], **{name: math.nan})
    with pytest.raises(ValueError, match=r"z0 must be finite \[m\], got inf"):
        de_wit_model.simulate_velocity(t, [0.0, 1.0, 0.0], z0=math.inf)


def test_bad_model_construction(de_wit):
    with pytest.raises(TypeError, match="params must be a LuGreParams"):
        LuGre({"sigma0": 1.0})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"rtol must be > 0 .*got 0\.0"):
        LuGre(de_wit, rtol=0.0)
    with pytest.raises(ValueError, match=r"atol must be finite"):
        LuGre(de_wit, atol=math.nan)
    with pytest.raises(ValueError, match=r"mass must be > 0"):
        LuGre(de_wit).diagnostics(0.0, warn=False)


def test_validate_time_series_broadcasts_scalars():
    t, sig = validate_time_series([0.0, 1.0, 3.0], u=2.5)
    assert_allclose(sig["u"], [2.5, 2.5, 2.5])
    assert t.dtype == float


# ---------------------------------------------------------------------------------------
# serialisation and result objects
# ---------------------------------------------------------------------------------------
ROUND_TRIP_SETS = [
    DE_WIT_1995,
    LuGreParams(**{**GOOD, "delta": 1.5}),
    LuGreParams(**GOOD, fc_neg=0.8, fs_neg=1.2, vs_neg=2e-3, sigma2_neg=0.3),
    LuGreParams(sigma0=30.0, sigma1=0.04, sigma2=0.0, fc=0.0, fs=0.04, vs=0.02),
]


@pytest.mark.parametrize("p", ROUND_TRIP_SETS)
def test_round_trips(p):
    assert LuGreParams.from_dict(p.to_dict()) == p
    assert LuGreParams.from_json(p.to_json()) == p
    assert LuGreParams.from_toml(p.to_toml()) == p
    assert json.loads(p.to_json()) == p.to_dict()
    assert ("fc_neg" in p.to_dict()) == (p.fc_neg is not None)


@given(
    sigma0=st.floats(1e-3, 1e9),
    sigma1=st.floats(0.0, 1e4),
    fc=st.floats(0.0, 1e3),
    extra=st.floats(0.0, 1e3),
    vs=st.floats(1e-9, 1e3),
    delta=st.floats(0.1, 5.0),
    neg=st.booleans(),
)
@settings(max_examples=60, deadline=None)
def test_round_trip_property(sigma0, sigma1, fc, extra, vs, delta, neg):
    fs = fc + extra
    if fs <= 0:
        fs = 1e-3
    kw = dict(sigma0=sigma0, sigma1=sigma1, sigma2=0.1, fc=fc, fs=fs, vs=vs, delta=delta)
    if neg:
        kw.update(fc_neg=fc / 2, fs_neg=fs, vs_neg=2 * vs)
    p = LuGreParams(**kw)
    assert LuGreParams.from_toml(p.to_toml()) == p
    assert LuGreParams.from_json(p.to_json()) == p


def test_result_objects_export(tmp_path, de_wit_model):
    t = np.linspace(0.0, 0.01, 11)
    r = de_wit_model.simulate_velocity(t, 1e-3 * np.ones_like(t))
    r.to_csv(tmp_path / "v.csv")
    back = np.loadtxt(tmp_path / "v.csv", delimiter=",", skiprows=1)
    assert_allclose(back, np.column_stack([r.t, r.v, r.z, r.force]), rtol=1e-15)
    m = de_wit_model.simulate_mass(t, 0.5 * np.ones_like(t))
    d = m.to_dict()
    assert list(d) == ["t", "applied", "position", "velocity", "z", "force"]
    m.to_csv(tmp_path / "m.csv")
    assert (tmp_path / "m.csv").read_text().splitlines()[0] == "t,applied,position,velocity,z,force"


# ---------------------------------------------------------------------------------------
# model invariants (hypothesis)
# ---------------------------------------------------------------------------------------
params_strategy = st.builds(
    lambda s0, s1, s2, fc, dfs, vs: LuGreParams(
        sigma0=s0, sigma1=s1, sigma2=s2, fc=fc, fs=fc + dfs, vs=vs
    ),
    s0=st.floats(1.0, 1e7),
    s1=st.floats(0.0, 1e3),
    s2=st.floats(0.0, 10.0),
    fc=st.floats(1e-3, 10.0),
    dfs=st.floats(0.0, 10.0),
    vs=st.floats(1e-5, 1.0),
)


@given(p=params_strategy, v=st.lists(st.floats(-1e3, 1e3), min_size=1, max_size=20))
@settings(max_examples=100, deadline=None)
def test_steady_state_map_is_odd_for_symmetric_params(p, v):
    f = LuGre(p)
    vv = np.asarray(v)
    assert_allclose(f.steady_state(-vv), -f.steady_state(vv), rtol=1e-15, atol=0)


@given(p=params_strategy, v=st.lists(st.floats(0.0, 1e3), min_size=2, max_size=30))
@settings(max_examples=100, deadline=None)
def test_stribeck_curve_monotone_between_fc_and_fs(p, v):
    f = LuGre(p)
    vv = np.sort(np.asarray(v))
    g = f.stribeck(vv)
    assert np.all(g <= p.fs * (1 + 1e-15)) and np.all(g >= p.fc * (1 - 1e-15))
    assert np.all(np.diff(g) <= 1e-15 * p.fs)  # non-increasing in |v|
    assert_allclose(f.stribeck(-vv), g, rtol=1e-15)  # even
    assert f.stribeck(np.array([0.0]))[0] == pytest.approx(p.fs, rel=1e-15)


@given(p=params_strategy, v=st.floats(1e-6, 1e2) | st.floats(-1e2, -1e-6))
@settings(max_examples=100, deadline=None)
def test_steady_bristle_state_is_an_equilibrium(p, v):
    f = LuGre(p)
    g = f.stribeck(np.array([v]))[0]
    z_ss = math.copysign(g / p.sigma0, v)
    assert abs(f.bristle_rate(np.array([z_ss]), np.array([v]))[0]) <= 1e-12 * abs(v)
    # F = σ0 z + σ1 ż + σ2 v with ż = O(eps |v|): rounding of σ1 ż is the absolute slack
    assert f.force(np.array([z_ss]), np.array([v]))[0] == pytest.approx(
        f.steady_state(np.array([v]))[0], rel=1e-12, abs=1e-13 * p.sigma1 * abs(v)
    )


@given(
    s0=st.floats(1e2, 1e6),
    s1=st.floats(0.0, 10.0),
    fc=st.floats(0.1, 2.0),
    dfs=st.floats(0.0, 2.0),
    neg_scale=st.floats(0.5, 1.5),
    vs=st.floats(1e-4, 1e-2),
    z0_frac=st.floats(-1.0, 1.0),
    vel=st.lists(st.floats(-20.0, 20.0), min_size=3, max_size=8),
)
@settings(max_examples=25, deadline=None)
def test_bristle_state_stays_bounded(s0, s1, fc, dfs, neg_scale, vs, z0_frac, vel):
    """de Wit et al. (1995) Property 1: |z(0)| <= Fs/σ0 implies |z(t)| <= Fs/σ0 for any v
    (with direction-biased levels: max(Fs, Fs_neg)/σ0)."""
    p = LuGreParams(
        sigma0=s0, sigma1=s1, sigma2=0.1, fc=fc, fs=fc + dfs, vs=vs,
        fc_neg=fc * neg_scale, fs_neg=(fc + dfs) * neg_scale,
    )
    zmax = max(p.fs, p.fs_negative) / p.sigma0
    t = np.linspace(0.0, 0.05, len(vel))
    v = vs * np.asarray(vel)  # velocities up to 20 vs, with reversals
    r = LuGre(p).simulate_velocity(t, v, z0=z0_frac * zmax)
    assert np.all(np.abs(r.z) <= zmax * (1 + 1e-7))
