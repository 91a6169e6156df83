"""Sampled-data engine: error study against a tight Radau reference of the same ZOH problem.

The reference integrates each sample interval with ``solve_ivp(method="Radau", rtol=1e-11)``
with the torque held, on plant models written here in plain numpy from the literal numbers
of ``conftest.py`` (never calling smcdesign). Tightening it to rtol = 1e-12 moves the slide
position by < 1e-6 nm on these cases, so it is exact at the 0.1 nm scale of the requirement.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp

from smcdesign.plants import BallScrewParams, two_mass_model
from smcdesign.sim import (
    NonFiniteStateError,
    SimResult,
    Simulator,
    SubstepWarning,
    default_substeps,
    max_steady_speed,
    rk4_step,
)

T = 2e-4
NM = 1e-9


# ---------------------------------------------------------------------------------------
# independent reference
# ---------------------------------------------------------------------------------------
def lugre_ref(z, v, p):
    if v >= 0:
        fc, fs = p["fc"], p["fs"]
    else:
        fc, fs = p["fc_neg"], p["fs_neg"]
    g = fc + (fs - fc) * math.exp(-((v / p["vs"]) ** 2))
    dz = v - abs(v) * p["sigma0"] * z / g
    return dz, p["sigma0"] * z + p["sigma1"] * dz + p["sigma2"] * v


def make_rhs(name, m, p):
    lp = m["lead"]
    if name == "reduced":
        j = m["j_rot"] + (m["m1"] + m["m2"]) * lp**2

        def rhs(t, x, u):
            dz, fr = lugre_ref(x[2], x[1], p)
            return [x[1], (u - fr) / j, dz]

        return rhs, np.array([1e-14, 1e-12, 1e-15])

    def rhs(t, x, u):
        th, w, x1, v1, x2, v2, z = x
        dz, fr = lugre_ref(z, w, p)
        f_nut = m["k_nut"] * (lp * th - x1) + m["b_nut"] * (lp * w - v1)
        f_flex = m["k_f"] * (x1 - x2) + m["b_f"] * (v1 - v2)
        return [w, (u - fr - lp * f_nut) / m["j_rot"], v1, (f_nut - f_flex) / m["m1"], v2,
                f_flex / m["m2"], dz]

    return rhs, np.array([1e-14, 1e-11, 1e-17, 1e-14, 1e-17, 1e-14, 1e-15])


def zoh_reference(name, m, p, u):
    """Slide position [m] at the samples: Radau over each sample with the torque held."""
    rhs, atol = make_rhs(name, m, p)
    x = np.zeros(7 if name == "two_mass" else 3)
    pos = np.zeros(u.size + 1)
    for k, uk in enumerate(u):
        sol = solve_ivp(rhs, (0.0, T), x, method="Radau", rtol=1e-11, atol=atol, args=(uk,))
        assert sol.success
        x = sol.y[:, -1]
        pos[k + 1] = m["lead"] * x[0] if name == "reduced" else x[4]
    return pos


def case_input(case, n):
    k = np.arange(n)
    t = T * k
    return {
        # 0.1 V-equivalent torque step (K_u = 0.1 N·m/V): presliding, below Fc
        "presliding": np.full(n, 0.1 * 0.1),
        # 0.5 V step: 0.05 N·m > Fs = 0.04 N·m, breaks away and slides at up to 5 rad/s
        "breakaway": np.full(n, 0.1 * 0.5),
        # ±0.6 V sine at 20 Hz: slides back and forth, four fast velocity reversals
        "sine": 0.1 * 0.6 * np.sin(2 * np.pi * 20.0 * t),
        # ±1 V square wave at 10 Hz: torque reversals while sliding
        "square": 0.1 * np.where(np.sin(2 * np.pi * 10.0 * t + 1e-9) >= 0, 1.0, -1.0),
        # full actuator torque (-10 V): 245 rad/s, the stiffest bristle mode
        "saturated": np.full(n, -0.1 * 10.0),
    }[case]


# ---------------------------------------------------------------------------------------
# the error study
# ---------------------------------------------------------------------------------------
CASES = ["presliding", "breakaway", "sine", "square", "saturated"]


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("name", ["reduced", "two_mass"])
def test_error_study_default_substeps(name, case, reduced, two_mass, mech_raw, testbed_raw,
                                      record_property):
    """Slide position within 0.1 nm of the reference over 0.1 s (500 samples at 5 kHz)."""
    model = {"reduced": reduced, "two_mass": two_mass}[name]
    u = case_input(case, 500)
    ref = zoh_reference(name, mech_raw, testbed_raw, u)
    with warnings.catch_warnings():
        warnings.simplefilter("error", SubstepWarning)
        res = Simulator(model, T).simulate(u)
    err = float(np.max(np.abs(res.slide_position - ref)))
    record_property("error_nm", err / NM)
    record_property("substeps", res.substeps)
    print(f"{name:8s} {case:10s} base substeps {res.substeps:3d}: error {err / NM:.2e} nm")
    assert err < 0.1 * NM
    assert np.max(np.abs(ref)) > 0  # the case moves the slide


@pytest.mark.slow
@pytest.mark.parametrize("case", ["sine", "square"])
@pytest.mark.parametrize("name", ["reduced", "two_mass"])
def test_error_study_one_second(name, case, reduced, two_mass, mech_raw, testbed_raw):
    """The same over 1 s (20-40 reversals, where plain RK4 accumulates nm-level drift)."""
    model = {"reduced": reduced, "two_mass": two_mass}[name]
    u = case_input(case, 5000)
    ref = zoh_reference(name, mech_raw, testbed_raw, u)
    res = Simulator(model, T).simulate(u)
    err = float(np.max(np.abs(res.slide_position - ref)))
    print(f"{name:8s} {case:10s} 1 s: error {err / NM:.2e} nm")
    assert err < 0.1 * NM


def test_plain_rk4_misses_the_reversals(reduced, mech_raw, testbed_raw):
    """Why the engine refines near velocity reversals: plain RK4 with the former default of
    4 substeps errs by > 0.1 nm on the square-wave case (the kink of |v| and the Stribeck
    curve are crossed inside a substep), the default engine by < 1e-3 nm."""
    u = case_input("square", 500)
    ref = zoh_reference("reduced", mech_raw, testbed_raw, u)
    plain = Simulator(reduced, T, 4, refine=False).simulate(u)
    refined = Simulator(reduced, T, 4).simulate(u)
    assert np.max(np.abs(plain.slide_position - ref)) > 0.1 * NM
    assert np.max(np.abs(refined.slide_position - ref)) < 1e-3 * NM


def test_too_few_substeps_for_the_speed_warns(reduced, mech_raw, testbed_raw):
    """At full torque the bristle mode (σ0 ω / g ≈ 3.5e5 1/s) is beyond RK4's stability with
    4 substeps of 50 µs: the run stays finite but is wrong by far more than 1 µm, and says so."""
    u = case_input("saturated", 500)
    ref = zoh_reference("reduced", mech_raw, testbed_raw, u)
    with pytest.warns(SubstepWarning, match=r"use substeps >= \d+"):
        res = Simulator(reduced, T, 4, refine=False).simulate(u)
    assert np.max(np.abs(res.slide_position - ref)) > 1e-6
    with warnings.catch_warnings():
        warnings.simplefilter("error", SubstepWarning)
        Simulator(reduced, T).simulate(u)


def test_default_substeps_rules(reduced, two_mass, mech_raw, testbed_raw):
    p = testbed_raw
    # steady speed at the actuator limit 10 V × 0.1 N·m/V on the weaker (negative) side
    w_max = (1.0 - p["fc_neg"]) / p["sigma2"]
    assert max_steady_speed(reduced) == pytest.approx(w_max, rel=1e-14)
    rate = p["sigma0"] * w_max / p["fc_neg"]  # g(ω_max) = Fc: exp(-(245/0.02)²) = 0
    for model in (reduced, two_mass):
        n = default_substeps(model, T)
        assert (T / n) * rate <= 2.0 < (T / (n - 1)) * rate  # RK4 stability with margin
    # without the sliding term: accuracy of the modes, h ρ <= 0.45 (the error study of
    # integrators._OSC_HRHO), at least MIN_SUBSTEPS = 6
    j = mech_raw["j_rot"] + (mech_raw["m1"] + mech_raw["m2"]) * mech_raw["lead"] ** 2
    assert T * math.sqrt(p["sigma0"] / j) / 0.45 < 6
    assert default_substeps(reduced, T, max_speed=0.0) == 6
    # two-mass: the nut mode, |λ| ≈ 2π·1.93 kHz, needs ceil(T |λ| / 0.45) = 6
    need = math.ceil(T * 2 * np.pi * 1929.5 / 0.45)
    assert need == 6 and default_substeps(two_mass, T, max_speed=0.0) == need
    # an explicit speed bound
    w = 100.0
    n = default_substeps(reduced, T, max_speed=w)
    assert n == max(6, math.ceil(T * p["sigma0"] * w / p["fc_neg"] / 2.0))


def test_automatic_substeps_follow_the_input(reduced):
    sim = Simulator(reduced, T)
    assert sim.substeps == default_substeps(reduced, T)  # actuator-limit value
    small = case_input("presliding", 200)
    r = sim.simulate(small)
    assert r.substeps == 6 < sim.substeps
    r_fixed = Simulator(reduced, T, 6).simulate(small)
    assert_allclose(r.x, r_fixed.x, rtol=0, atol=0)
    assert sim.simulate(case_input("saturated", 10)).substeps == sim.substeps


def test_step_is_plain_rk4(reduced):
    """``Simulator.step`` is one sample of plain RK4 (for embedding in other loops); the
    refined default run agrees with it away from velocity reversals."""
    sim = Simulator(reduced, T, 6)
    step = rk4_step(reduced.f, reduced.nx, T, 6)
    x = np.array([0.1, 0.5, 1e-3])
    assert_allclose(np.asarray(sim.step(x, 0.05)), np.asarray(step(x, 0.05)), rtol=0, atol=0)
    u = np.full(50, 0.05)
    r = Simulator(reduced, T, 6, refine=False).simulate(u, x0=x)
    xk = x
    for uk in u:
        xk = np.asarray(step(xk, uk)).ravel()
    assert_allclose(r.x[-1], xk, rtol=1e-15)


def test_split_step_handles_a_reversal_better(reduced, mech_raw, testbed_raw):
    """One sample containing a fast velocity reversal: splitting the substeps at the predicted
    zero crossing reduces the error of the speed by an order of magnitude."""
    rhs, atol = make_rhs("reduced", mech_raw, testbed_raw)
    z0 = testbed_raw["fc"] / testbed_raw["sigma0"]
    x0 = np.array([0.0, 0.05, z0])  # sliding forward, bristles deflected
    u = -0.1  # strong reverse torque: ω̇ ≈ -1900 rad/s², ω crosses 0 early in the sample
    sol = solve_ivp(rhs, (0.0, T), x0, method="Radau", rtol=1e-12, atol=atol * 1e-2, args=(u,))
    w_ref = sol.y[1, -1]
    assert w_ref < 0
    plain = np.asarray(rk4_step(reduced.f, 3, T, 4)(x0, u)).ravel()
    split = np.asarray(rk4_step(reduced.f, 3, T, 4, kink_index=1)(x0, u)).ravel()
    assert abs(split[1] - w_ref) < 0.1 * abs(plain[1] - w_ref)


# ---------------------------------------------------------------------------------------
# failures
# ---------------------------------------------------------------------------------------
def test_non_finite_state_names_the_step(testbed_friction):
    stiff = two_mass_model(BallScrewParams(k_nut=1e14), testbed_friction)
    sim = Simulator(stiff, T, 1, refine=False)  # h·|λ_nut| ≈ 2500: violently unstable
    u = np.full(200, 0.01)
    # the divergence guard names the first sample whose state is non-finite or beyond its
    # physical bound (here the drive speed runs away one sample before it overflows)
    with pytest.raises(NonFiniteStateError,
                       match=r"state '\w+' (?:became non-finite|ran away) at step (\d+)") as exc:
        sim.simulate(u)
    k = int(str(exc.value).split("at step ")[1].split()[0])
    assert 1 <= k <= 200
    assert f"t = {k * T:.6g} s" in str(exc.value)
    # the named step is the first bad one: one sample fewer is still finite
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SubstepWarning)
        r = sim.simulate(u[: k - 1])
    assert np.all(np.isfinite(r.x))


@pytest.mark.parametrize(
    ("u", "match"),
    [
        ([0.0, math.nan, 0.0], r"u\[1\] is not finite \(nan\)"),
        ([0.0, 0.0, math.inf], r"u\[2\] is not finite \(inf\)"),
        ([], r"u must be a non-empty 1-D array"),
        ([[0.0, 1.0]], r"u must be a non-empty 1-D array, got shape \(1, 2\)"),
    ],
)
def test_bad_input_signal(reduced, u, match):
    with pytest.raises(ValueError, match=match):
        Simulator(reduced, T, 4).simulate(u)


def test_bad_simulator_arguments(reduced):
    with pytest.raises(TypeError, match="model must be a PlantModel"):
        Simulator("reduced")  # type: ignore[arg-type]
    for bad in (0.0, -2e-4, math.nan, math.inf, True):
        with pytest.raises(ValueError, match=r"T must be a finite sample period > 0 \[s\]"):
            Simulator(reduced, bad)
    for bad in (0, -3, 2.5, True):
        with pytest.raises(ValueError, match=r"substeps must be an integer >= 1, got"):
            Simulator(reduced, T, bad)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"refine must be True or False, got 1"):
        Simulator(reduced, T, refine=1)  # type: ignore[arg-type]
    sim = Simulator(reduced, T, 4)
    with pytest.raises(ValueError, match=r"x0 must have 3 entries"):
        sim.simulate([0.0], x0=np.zeros(7))
    with pytest.raises(ValueError, match=r"x0\[1\] \(omega\) is not finite"):
        sim.simulate([0.0], x0=[0.0, math.nan, 0.0])
    with pytest.raises(ValueError, match=r"t0 must be a finite time \[s\], got nan"):
        sim.simulate([0.0], t0=math.nan)
    with pytest.raises(ValueError, match=r"max_speed must be finite and >= 0 .*got -1\.0"):
        default_substeps(reduced, T, max_speed=-1.0)
    with pytest.raises(ValueError, match=r"T must be a finite sample period"):
        default_substeps(reduced, -1.0)


# ---------------------------------------------------------------------------------------
# results
# ---------------------------------------------------------------------------------------
def test_sim_result_contents(tmp_path, reduced, mech_raw, testbed_raw):
    u = np.linspace(0.0, 0.05, 40)
    r = Simulator(reduced, T).simulate(u, t0=1.0)
    assert isinstance(r, SimResult)
    assert r.t[0] == 1.0 and r.t[-1] == pytest.approx(1.0 + 40 * T)
    assert r.x.shape == (41, 3) and r.u.shape == (40,)
    assert_allclose(r.slide_position, mech_raw["lead"] * r.state("theta"), rtol=1e-15)
    assert_allclose(r.velocity, r.state("omega"), rtol=0)
    fr = [lugre_ref(z, w, testbed_raw)[1] for z, w in zip(r.state("z"), r.state("omega"),
                                                          strict=True)]
    assert_allclose(r.friction, fr, rtol=1e-12, atol=1e-15)
    with pytest.raises(KeyError, match="no state 'x2'"):
        r.state("x2")
    d = r.to_dict()
    assert d["x_theta"] == r.x[:, 0].tolist()
    path = r.to_csv(tmp_path / "run.csv")
    back = np.loadtxt(path, delimiter=",", skiprows=1)
    assert back.shape == (40, 1 + 3 + 3)
    assert_allclose(back[:, -1], u, rtol=1e-11)


def test_jit_matches_the_virtual_machine(reduced):
    """The optional C compilation gives the same numbers (skipped without a C compiler)."""
    import shutil

    if shutil.which("gcc") is None and shutil.which("cc") is None:
        pytest.skip("no C compiler")
    u = case_input("square", 60)
    a = Simulator(reduced, T, refine=False).simulate(u)
    b = Simulator(reduced, T, refine=False, jit=True).simulate(u)
    assert_allclose(b.x, a.x, rtol=1e-13, atol=1e-18)
