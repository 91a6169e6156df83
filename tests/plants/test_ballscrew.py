"""Ball-screw plant: dynamics, linearisation and modes against hand-built models.

The references here are written from the literal Table 1 numbers of ``conftest.py``: a plain
numpy right-hand side, and M, C, K matrices of the screw/nut/slide chain in translational
coordinates q = [s = l_p θ, x1, x2] (the screw inertia J_rot appears as J_rot/l_p², the motor
torque u as the force u/l_p on s).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from smcdesign.friction import LuGreParams
from smcdesign.plants import (
    BallScrewParams,
    rad_to_slide_um,
    reduced_order_model,
    slide_um_to_rad,
    torque_to_volts,
    two_mass_model,
    volts_to_torque,
)
from smcdesign.sim import Simulator


# ---------------------------------------------------------------------------------------
# independent references
# ---------------------------------------------------------------------------------------
def lugre_ref(z, v, p):
    if v >= 0:
        fc, fs, s2 = p["fc"], p["fs"], p["sigma2"]
    else:
        fc, fs, s2 = p.get("fc_neg", p["fc"]), p.get("fs_neg", p["fs"]), p["sigma2"]
    g = fc + (fs - fc) * math.exp(-((v / p["vs"]) ** 2))
    dz = v - abs(v) * p["sigma0"] * z / g
    return dz, p["sigma0"] * z + p["sigma1"] * dz + s2 * v


def reduced_rhs_ref(x, u, m, p):
    j = m["j_rot"] + (m["m1"] + m["m2"]) * m["lead"] ** 2
    dz, fr = lugre_ref(x[2], x[1], p)
    return np.array([x[1], (u - fr) / j, dz])


def two_mass_rhs_ref(x, u, m, p):
    th, w, x1, v1, x2, v2, z = x
    dz, fr = lugre_ref(z, w, p)
    lp = m["lead"]
    f_nut = m["k_nut"] * (lp * th - x1) + m["b_nut"] * (lp * w - v1)
    f_flex = m["k_f"] * (x1 - x2) + m["b_f"] * (v1 - v2)
    return np.array([
        w, (u - fr - lp * f_nut) / m["j_rot"], v1, (f_nut - f_flex) / m["m1"], v2,
        f_flex / m["m2"], dz,
    ])


def chain_matrices(m, screw_spring=0.0, screw_damper=0.0):
    """M, C, K of the 3-DOF chain in q = [l_p θ, x1, x2]; optional spring/damper from the
    screw to ground given in rotational units (N·m/rad, N·m·s/rad)."""
    lp2 = m["lead"] ** 2
    M = np.diag([m["j_rot"] / lp2, m["m1"], m["m2"]])

    def chain(k_nut, k_f, k_ground):
        return np.array([
            [k_nut + k_ground, -k_nut, 0.0],
            [-k_nut, k_nut + k_f, -k_f],
            [0.0, -k_f, k_f],
        ])

    K = chain(m["k_nut"], m["k_f"], screw_spring / lp2)
    C = chain(m["b_nut"], m["b_f"], screw_damper / lp2)
    return M, C, K


def first_order(M, C, K):
    n = M.shape[0]
    Minv = np.linalg.inv(M)
    return np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ C]])


def modal(ev):
    ev = ev[(np.abs(ev) > 1e-6 * np.max(np.abs(ev))) & (ev.imag > 0)]
    wn = np.abs(ev)
    order = np.argsort(wn)
    return wn[order] / (2 * np.pi), (-ev.real / wn)[order]


def nonzero_sorted(ev):
    """Eigenvalues of modulus > 1 rad/s (the modes are > 600 rad/s; rigid-body and
    conserved-quantity eigenvalues are 0 up to ~1e-5 of rounding), in a canonical order."""
    ev = ev[np.abs(ev) > 1.0]
    return ev[np.lexsort((ev.imag, np.round(ev.real, 6)))]


# ---------------------------------------------------------------------------------------
# parameters and helpers
# ---------------------------------------------------------------------------------------
def test_defaults_are_table_1(mech, mech_raw):
    assert mech.to_dict() == pytest.approx(mech_raw, rel=1e-15)


def test_reduced_inertia(mech, mech_raw):
    m = mech_raw
    expected = m["j_rot"] + (m["m1"] + m["m2"]) * m["lead"] ** 2
    assert mech.inertia == pytest.approx(expected, rel=1e-14)
    assert mech.inertia == pytest.approx(6.728e-5, rel=1e-4)


def test_unit_helpers(mech):
    theta = np.array([-3.0, 0.0, 1e-6, 2 * math.pi])
    assert_allclose(slide_um_to_rad(rad_to_slide_um(theta)), theta, rtol=1e-15)
    # one screw revolution is one lead of 7.958e-4 m/rad × 2π ≈ 5.000 mm
    assert float(rad_to_slide_um(2 * math.pi)) == pytest.approx(2 * math.pi * 795.8, rel=1e-14)
    assert float(slide_um_to_rad(1.0)) == pytest.approx(1e-6 / 7.958e-4, rel=1e-14)
    assert float(volts_to_torque(2.5)) == pytest.approx(0.25)
    assert float(torque_to_volts(volts_to_torque(-3.3))) == pytest.approx(-3.3)
    other = BallScrewParams(lead=1e-3, k_u=0.5)
    assert float(rad_to_slide_um(1.0, other)) == pytest.approx(1000.0)
    assert float(slide_um_to_rad(rad_to_slide_um(0.7, other), other)) == pytest.approx(0.7)
    assert float(volts_to_torque(2.0, other)) == pytest.approx(1.0)
    assert float(torque_to_volts(1.0, other)) == pytest.approx(2.0)


FIELDS = ["j_rot", "m1", "m2", "lead", "k_f", "b_f", "k_nut", "b_nut", "k_u", "u_max"]


@pytest.mark.parametrize("field", FIELDS)
@pytest.mark.parametrize("value", [-1.0, math.nan, math.inf, "big"])
def test_invalid_mech_params_name_field_and_value(field, value):
    if isinstance(value, str):
        match = rf"{field} must be a real number .*got 'big'"
    elif math.isnan(value):
        match = rf"{field} must be finite .*got nan"
    elif math.isinf(value):
        match = rf"{field} must be finite .*got inf"
    elif field in ("b_f", "b_nut"):
        match = rf"{field} must be >= 0 .*got -1\.0"
    else:
        match = rf"{field} must be > 0 .*got -1\.0"
    with pytest.raises(ValueError, match=match):
        BallScrewParams(**{field: value})


@pytest.mark.parametrize("field", FIELDS)
def test_zero_mech_params(field):
    if field in ("b_f", "b_nut"):
        assert getattr(BallScrewParams(**{field: 0.0}), field) == 0.0
    else:
        with pytest.raises(ValueError, match=rf"{field} must be > 0 .*got 0\.0"):
            BallScrewParams(**{field: 0.0})


def test_mech_dict_round_trip_and_errors(mech):
    assert BallScrewParams.from_dict(mech.to_dict()) == mech
    with pytest.raises(ValueError, match=r"unknown ball-screw parameter field\(s\): mass"):
        BallScrewParams.from_dict({"mass": 1.0})
    with pytest.raises(ValueError, match=r"lead must be a number, got 'x'"):
        BallScrewParams.from_dict({"lead": "x"})


def test_model_construction_errors(mech):
    with pytest.raises(ValueError, match="friction must be a friction model"):
        reduced_order_model(mech)
    # a config table is accepted, and checked like one
    with pytest.raises(ValueError, match="missing LuGre parameter field"):
        two_mass_model(mech, {"sigma0": 1.0})
    with pytest.raises(TypeError, match="friction must be a FrictionModel .* got object"):
        two_mass_model(mech, object())


# ---------------------------------------------------------------------------------------
# right-hand sides
# ---------------------------------------------------------------------------------------
@given(
    x=st.lists(st.floats(-1.0, 1.0), min_size=7, max_size=7),
    u=st.floats(-1.0, 1.0),
)
@settings(max_examples=60, deadline=None)
def test_rhs_match_hand_written_models(reduced, two_mass, mech_raw, testbed_raw, x, u):
    # scale the unit draws to physically sized states: θ, ω [rad, rad/s], x1, x2 [m], v [m/s]
    sc = np.array([10.0, 50.0, 8e-3, 4e-2, 8e-3, 4e-2, 1.5e-3])
    xs = np.asarray(x) * sc
    xs[2] = mech_raw["lead"] * xs[0] + 1e-6 * x[2]  # nut and slide near the screw position
    xs[4] = xs[2] + 1e-6 * x[4]
    xr = xs[[0, 1, 6]]
    assert_allclose(
        reduced.dynamics(0.0, xr, [u]), reduced_rhs_ref(xr, u, mech_raw, testbed_raw),
        rtol=1e-12, atol=1e-9,
    )
    assert_allclose(
        two_mass.dynamics(0.0, xs, [u]), two_mass_rhs_ref(xs, u, mech_raw, testbed_raw),
        rtol=1e-9, atol=1e-6,
    )
    y = two_mass.output(xs)
    assert y[0] == xs[4] and y[1] == xs[1]
    assert y[2] == pytest.approx(lugre_ref(xs[6], xs[1], testbed_raw)[1], rel=1e-12, abs=1e-15)
    assert reduced.output(xr)[0] == pytest.approx(mech_raw["lead"] * xr[0], rel=1e-15)


def test_initial_state_is_an_equilibrium(reduced, two_mass, mech_raw):
    for model in (reduced, two_mass):
        x0 = model.initial_state(1.2e-3)
        assert model.output(x0)[0] == pytest.approx(1.2e-3, rel=1e-14)
        assert_allclose(model.dynamics(0.0, x0, [0.0]), 0.0, atol=1e-9)
    x0 = two_mass.initial_state(1.2e-3)
    assert x0[0] == pytest.approx(1.2e-3 / mech_raw["lead"], rel=1e-15)
    with pytest.raises(ValueError, match=r"position must be finite \[m\], got nan"):
        reduced.initial_state(math.nan)


# ---------------------------------------------------------------------------------------
# linearisation and modes vs the hand-built mass-spring chain
# ---------------------------------------------------------------------------------------
def test_two_mass_modes_match_hand_mass_spring(two_mass, mech_raw):
    M, C, K = chain_matrices(mech_raw)
    f_hand, z_hand = modal(np.linalg.eigvals(first_order(M, C, K)))
    modes = two_mass.modes()
    assert_allclose(modes.frequency_hz, f_hand, rtol=1e-9)
    assert_allclose(modes.damping, z_hand, rtol=1e-6)
    # undamped generalised eigenproblem: the damping is light, so within 0.05 %
    w2 = scipy.linalg.eigh(K, M, eigvals_only=True)
    f_undamped = np.sqrt(np.sort(w2)[1:]) / (2 * np.pi)
    assert_allclose(modes.frequency_hz, f_undamped, rtol=5e-4)
    (f_flex, f_nut), (z_flex, z_nut) = modes.frequency_hz, modes.damping
    assert 126.0 <= f_flex <= 130.0
    assert z_flex == pytest.approx(0.002, abs=5e-4)
    assert f_nut == pytest.approx(1.9e3, rel=0.03)
    assert 0.005 < z_nut < 0.03
    assert modes.to_dict()["frequency_hz"] == list(modes.frequency_hz)


def test_reduced_model_has_no_flexible_modes(reduced):
    assert reduced.modes().frequency_hz.size == 0


def test_presliding_linearisation_matches_hand_model(reduced, two_mass, mech_raw, testbed_raw):
    s0 = testbed_raw["sigma0"]
    d = testbed_raw["sigma1"] + testbed_raw["sigma2"]
    # two-mass: the bristle acts as a spring σ0 and damper σ1 + σ2 from the screw to ground
    M, C, K = chain_matrices(mech_raw, screw_spring=s0, screw_damper=d)
    ev_hand = np.linalg.eigvals(first_order(M, C, K))
    lin = two_mass.linearize(friction="presliding")
    ev = np.linalg.eigvals(np.asarray(lin.A))
    # one extra zero: θ − z is conserved at rest (ż = θ̇), an uncontrollable mode
    assert np.sum(np.abs(ev) < 1e-6) == 1
    assert_allclose(nonzero_sorted(ev), nonzero_sorted(ev_hand), rtol=1e-8)
    # reduced: J s² + (σ1 + σ2) s + σ0
    j = mech_raw["j_rot"] + (mech_raw["m1"] + mech_raw["m2"]) * mech_raw["lead"] ** 2
    roots = np.roots([j, d, s0])
    ev_r = np.linalg.eigvals(np.asarray(reduced.linearize().A))
    assert_allclose(nonzero_sorted(ev_r), nonzero_sorted(roots), rtol=1e-10)
    # low-frequency gain torque -> slide position: quasi-static l_p/σ0 for both models
    for model in (reduced, two_mass):
        sys = model.linearize()
        A, B, Cm = (np.asarray(a) for a in (sys.A, sys.B, sys.C))
        s = 2j * np.pi * 0.05
        g = (Cm[0] @ np.linalg.solve(s * np.eye(A.shape[0]) - A, B))[0]
        assert abs(g) == pytest.approx(mech_raw["lead"] / s0, rel=1e-4)


def test_frictionless_linearisation(reduced, two_mass, mech_raw):
    j = mech_raw["j_rot"] + (mech_raw["m1"] + mech_raw["m2"]) * mech_raw["lead"] ** 2
    sys = reduced.linearize(friction="none")
    assert_allclose(np.asarray(sys.A), [[0.0, 1.0], [0.0, 0.0]], atol=1e-12)
    assert_allclose(np.asarray(sys.B).ravel(), [0.0, 1.0 / j], rtol=1e-14)
    assert_allclose(np.asarray(sys.C), [[mech_raw["lead"], 0.0], [0.0, 1.0]], rtol=1e-15)
    sys2 = two_mass.linearize(friction="none")
    assert list(sys2.state_labels) == ["theta", "omega", "x1", "v1", "x2", "v2"]
    M, C, K = chain_matrices(mech_raw)
    ev_hand = np.linalg.eigvals(first_order(M, C, K))
    assert_allclose(
        nonzero_sorted(np.linalg.eigvals(np.asarray(sys2.A))),
        nonzero_sorted(ev_hand),
        rtol=1e-8,
    )


def test_exact_linearisation_while_sliding(reduced, two_mass, mech_raw, testbed_raw):
    for model, rhs, w in ((reduced, reduced_rhs_ref, 2.0), (two_mass, two_mass_rhs_ref, -1.5)):
        x0 = model.initial_state(0.0)
        x0[model.states.index("omega")] = w
        z_ss = math.copysign(0.9 * 0.03 / testbed_raw["sigma0"], w)
        x0[model.states.index("z")] = z_ss
        if model.name == "two_mass":
            x0[3] = x0[5] = mech_raw["lead"] * w
        A = np.asarray(model.linearize(x0, 0.02, friction="exact").A)
        # central differences of the hand-written model, step relative to each state scale
        scale = np.maximum(np.abs(x0), 1e-3)
        h = 1e-6 * scale
        J = np.column_stack([
            (rhs(x0 + h[i] * e, 0.02, mech_raw, testbed_raw)
             - rhs(x0 - h[i] * e, 0.02, mech_raw, testbed_raw)) / (2 * h[i])
            for i, e in enumerate(np.eye(model.nx))
        ])
        assert_allclose(A, J, rtol=1e-5, atol=1e-6 * np.max(np.abs(J)))


def test_linearise_errors(reduced):
    x = reduced.initial_state()
    x[1] = 0.1
    with pytest.raises(ValueError, match=r"x0\[omega\] \(the drive velocity\) must be 0, got 0\.1"):
        reduced.linearize(x)
    with pytest.raises(ValueError, match=r"friction must be .*got 'coulomb'"):
        reduced.linearize(friction="coulomb")
    with pytest.raises(ValueError, match=r"x0 must have 3 entries"):
        reduced.linearize(np.zeros(7))
    with pytest.raises(ValueError, match=r"x0\[2\] \(z\) is not finite"):
        reduced.linearize(np.array([0.0, 0.0, math.nan]))


# ---------------------------------------------------------------------------------------
# reduced vs two-mass below the flexure mode
# ---------------------------------------------------------------------------------------
def test_reduced_and_two_mass_agree_at_low_frequency(reduced, two_mass):
    T = 2e-4
    t = T * np.arange(5000)
    cases = [
        # presliding: smooth 2 Hz torque below Fc. The two-mass slide differs from l_p θ by
        # the compliance, relative ~ (f/f_flex)² = (2/126)² = 2.5e-4; 5e-4 bound (measured
        # 1.5e-4).
        (0.01 * (1 - np.cos(2 * np.pi * 2.0 * t)), 5e-4),
        # sliding back and forth at 1 Hz (0.06 N·m > Fs): quasi-static (1/126)² = 6e-5 plus
        # ringing of the ζ = 0.002 flexure mode excited at each stick/slip transition
        # (measured 1.2e-4); 4e-4 still detects a 1 % error in the inertia (7.8e-4).
        (0.06 * np.sin(2 * np.pi * 1.0 * t) * np.minimum(1.0, t / 0.1), 4e-4),
    ]
    for u, rel in cases:
        a = Simulator(reduced, T).simulate(u)
        b = Simulator(two_mass, T).simulate(u)
        scale = np.max(np.abs(a.slide_position))
        assert np.max(np.abs(a.slide_position - b.slide_position)) < rel * scale
        assert_allclose(b.velocity, a.velocity, rtol=0, atol=5 * rel * np.max(np.abs(a.velocity)))


def test_friction_types_are_validated():
    with pytest.raises(ValueError, match=r"sigma0 must be > 0"):
        reduced_order_model(friction=LuGreParams(-1.0, 0.0, 0.0, 0.0, 1.0, 1.0))
