"""Dahl friction (shape exponent α) against independent references.

References written here from the literal parameters below (they never call smcdesign):
``scipy.integrate.solve_ivp(method="Radau")`` at rtol = 1e-10 on a plain-math Dahl ODE, and
the closed-form hysteresis branches of dF/dx = σ0 φ(1 − F sgn(v)/Fc) along monotone motion.

The canonical experiments hold the velocity piecewise-linear between samples, so the position
they integrate is the cumulative trapezoid rule of the samples, exactly. Dahl friction is
rate-independent (F depends on the path of x only), so the closed forms are evaluated on that
exact sample path and the comparison measures integration error only. The CVODES result
(rtol = atol = 1e-10 on the state scaled by Fc/σ0, restarted at every sample) accumulates up
to 8e-8 N over the 4000-6000 intervals used here; with rtol = atol = 1e-12 the same
comparisons agree to 1e-9 N, so that is integration error, not a model difference.
"""

from __future__ import annotations

import json
import math

import casadi as ca
import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp

from smcdesign.friction import (
    MODELS,
    Dahl,
    DahlParams,
    as_friction_model,
    friction_from_dict,
)
from smcdesign.friction.dahl import SHAPE_BAND

RADAU_RTOL = 1e-10
S0, FC = 1e5, 1.0  # N/m, N: the de Wit et al. (1995) stiffness and Coulomb level
XC = FC / S0  # presliding range, 1e-5 m
#: integration error of the canonical experiments (module docstring): up to 8e-8 N measured;
#: 2e-7 N leaves a factor 2.5 and is 2e-7 of Fc.
F_TOL = 2e-7


def model(alpha: float) -> Dahl:
    return Dahl(DahlParams(sigma0=S0, fc=FC, alpha=alpha))


# ---------------------------------------------------------------------------------------
# independent references
# ---------------------------------------------------------------------------------------
def zdot_ref(z, v, alpha, sigma0=S0):
    """dz/dt = v |1 − σ0 z sgn(v)/Fc|^α sgn(1 − σ0 z sgn(v)/Fc) (plain math)."""
    if v == 0.0:
        return 0.0
    u = 1.0 - math.copysign(1.0, v) * sigma0 * z / FC
    return v * math.copysign(abs(u) ** alpha, u)


def zdot_jac_ref(z, v, alpha, sigma0=S0):
    """(∂ż/∂z, ∂ż/∂v) of :func:`zdot_ref` away from v = 0 (Radau's Newton iteration)."""
    if v == 0.0:
        return 0.0, 1.0
    u = 1.0 - math.copysign(1.0, v) * sigma0 * z / FC
    return -abs(v) * sigma0 / FC * alpha * abs(u) ** (alpha - 1), math.copysign(abs(u) ** alpha, u)


def branch_alpha1(xi, s, f_r):
    """α = 1 from a turning point with force F_r, after |x − x_r| = ξ in direction s."""
    return s * FC - (s * FC - f_r) * math.exp(-S0 * xi / FC)


def branch_alpha2(xi, s, f_r):
    """α = 2: dF/dx = σ0 (1 − sF/Fc)² (|F| <= Fc). With w = sFc − F (s w >= 0),
    dw/dξ = −σ0 w|w|/Fc², so 1/|w| = 1/|w_r| + σ0 ξ/Fc² and
    F = sFc − (sFc − F_r) / (1 + σ0 ξ |sFc − F_r| / Fc²)."""
    w_r = s * FC - f_r
    return s * FC - w_r / (1.0 + S0 * xi * abs(w_r) / FC**2)


def branch_general(xi, s, f_r, alpha):
    """Any α: with u = 1 − sF/Fc, du/dξ̃ = −u^α (ξ̃ = σ0 ξ/Fc), so
    u^(1−α) = u_r^(1−α) − (1−α) ξ̃ (α != 1), clipped at u = 0 for α < 1."""
    u_r = 1.0 - s * f_r / FC
    y = S0 * xi / FC
    if alpha < 1:
        u = max(0.0, u_r ** (1 - alpha) - (1 - alpha) * y) ** (1 / (1 - alpha))
    else:
        u = (u_r ** (1 - alpha) + (alpha - 1) * y) ** (1 / (1 - alpha))
    return s * FC * (1.0 - u)


def closed_form_on_samples(t, v, branch):
    """Force at the samples for the piecewise-linear velocity (v, t), from rest at F = 0.

    The position is the exact trapezoid integral; the velocity must change sign only at
    samples (turning points where v = 0 or changes sign)."""
    x = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(t) * (v[:-1] + v[1:]))])
    out = np.zeros_like(x)
    x_r, f_r, s = 0.0, 0.0, 0.0
    for k in range(1, x.size):
        step = np.sign(x[k] - x[k - 1])
        if step != 0 and step != s:  # a turning point at sample k-1
            x_r, f_r, s = x[k - 1], out[k - 1], step
        out[k] = f_r if s == 0 else branch(abs(x[k] - x_r), s, f_r)
    return x, out


# a sine velocity with a varying amplitude: reversals at 0.3...2.3 Fc/σ0 from the last
# turning point, so most branches start from an unsaturated F_r (tests the memory of the
# turning point); its zeros (cos ωt = 0) fall on samples.
W = 2 * np.pi  # rad/s
N_PER_PERIOD = 2000
T_SINE = np.linspace(0.0, 3.0, 3 * N_PER_PERIOD + 1)


def sine_velocity(t):
    return 1.2 * XC * W * np.cos(W * t) * (1.0 + 0.8 * np.sin(W * t / 3.0))


# ---------------------------------------------------------------------------------------
# (a) prescribed sine velocity against Radau, α = 1 and 2
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("alpha", [1.0, 2.0])
def test_simulate_velocity_matches_radau(alpha):
    """Radau integrates the exact sine v(t) = V cos ωt. The model integrates the samples
    held piecewise-linear, i.e. the position x_k = λ x(t_k) with λ = (ωh/2) cot(ωh/2)
    (the trapezoid rule on a cosine, exactly; 1 − λ = 8.2e-7 at 2000 samples per period).
    A path scaled by λ is, for rate-independent Dahl friction, the same as σ0 scaled by λ:
    the reference uses λσ0, so what remains is integration error (F_TOL). Without the
    correction the difference is bounded by (1 − λ)|σ0 ∂F/∂σ0| <= (1 − λ) Fc."""
    t = np.linspace(0.0, 2.0, 2 * N_PER_PERIOD + 1)
    h = t[1] - t[0]
    vamp = 5 * XC * W  # ±5 Fc/σ0: each branch runs 10 Fc/σ0, the loop saturates
    v = vamp * np.cos(W * t)
    lam = (W * h / 2) / math.tan(W * h / 2)
    assert 1 - lam == pytest.approx((W * h) ** 2 / 12, rel=1e-6)
    res = model(alpha).simulate_velocity(t, v)
    refs = {}
    for s0 in (S0, lam * S0):
        sol = solve_ivp(
            lambda tt, z, s0=s0: [zdot_ref(z[0], vamp * math.cos(W * tt), alpha, s0)],
            (0.0, t[-1]), [0.0], method="Radau", rtol=RADAU_RTOL, atol=1e-20, t_eval=t,
            jac=lambda tt, z, s0=s0: [[zdot_jac_ref(z[0], vamp * math.cos(W * tt), alpha, s0)[0]]],
        )
        assert sol.success
        refs[s0] = s0 * sol.y[0]
    assert_allclose(res.force, refs[lam * S0], rtol=0, atol=F_TOL)
    assert_allclose(res.force, refs[S0], rtol=0, atol=(1 - lam) * FC + F_TOL)
    # the correction matters: without it the difference is 5-20x larger
    err = {s0: np.max(np.abs(res.force - f)) for s0, f in refs.items()}
    assert err[S0] > 4 * err[lam * S0]
    assert_allclose(res.z, res.force / S0, rtol=1e-15)
    # the loop: bounded by ±Fc, reaching it (α = 1) or close to it (α = 2: 1/(1 + 10) short)
    assert np.max(np.abs(res.force)) <= FC
    assert np.max(res.force) > (1 - 1e-4 if alpha == 1 else 0.9) * FC


# ---------------------------------------------------------------------------------------
# (b), (c) hysteresis branches against the closed forms
# ---------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def sine_path():
    v = sine_velocity(T_SINE)
    v[np.abs(v) < 1e-12 * np.max(np.abs(v))] = 0.0  # the zeros of cos ωt, exactly
    return T_SINE, v


@pytest.mark.parametrize(
    ("alpha", "branch"),
    [
        (1.0, branch_alpha1),
        (2.0, branch_alpha2),
        (3.0, lambda xi, s, f: branch_general(xi, s, f, 3.0)),
        (0.5, lambda xi, s, f: branch_general(xi, s, f, 0.5)),
    ],
    ids=["alpha1", "alpha2", "alpha3", "alpha0.5"],
)
def test_hysteresis_branches_match_closed_form(sine_path, alpha, branch):
    # α = 0.5: the model replaces |u|^α by a secant for |u| < SHAPE_BAND, which changes F only
    # while |F − Fc sgn v| < SHAPE_BAND·Fc (1e-6 N); that is added to the tolerance.
    t, v = sine_path
    x, f_ref = closed_form_on_samples(t, v, branch)
    res = model(alpha).simulate_velocity(t, v)
    tol = F_TOL + (SHAPE_BAND * FC if alpha < 1 else 0.0)
    assert_allclose(res.force, f_ref, rtol=0, atol=tol)
    # the turning points are not saturated: most branches start from |F_r| < 0.99 Fc
    turns = np.flatnonzero(v[1:-1] == 0.0) + 1
    assert turns.size == 6
    assert np.sum(np.abs(f_ref[turns]) < 0.99 * FC) >= 3
    # consistency of the two α = 2 forms (explicit and general)
    if alpha == 2.0:
        for xi, s, fr in ((3e-6, 1.0, -0.4), (2e-5, -1.0, 0.7), (0.0, 1.0, 0.2)):
            assert branch_alpha2(xi, s, fr) == pytest.approx(
                branch_general(xi, s, fr, 2.0), rel=1e-14, abs=1e-15
            )


def test_alpha2_closed_form_solves_its_ode():
    # dF/dξ (central difference, h = 1e-9 m) = s σ0 (1 − sF/Fc)² along the explicit form
    # (truncation ~ h² F'''/6 ~ 1e-8 relative, rounding ~ 1e-16/(h·σ0) ~ 1e-12), and F(0) = F_r
    h = 1e-9
    for s, fr in ((1.0, -0.9), (1.0, 0.3), (-1.0, 0.5), (-1.0, -0.2)):
        assert branch_alpha2(0.0, s, fr) == pytest.approx(fr, rel=1e-15)
        for xi in (1e-7, 2e-6, 3e-5):
            dfdxi = (branch_alpha2(xi + h, s, fr) - branch_alpha2(xi - h, s, fr)) / (2 * h)
            f = branch_alpha2(xi, s, fr)
            assert s * dfdxi == pytest.approx(S0 * (1 - s * f / FC) ** 2, rel=1e-6)


# ---------------------------------------------------------------------------------------
# (d) steady state
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("alpha", [0.5, 1.0, 2.0])
def test_steady_state_is_plus_minus_fc(alpha):
    f = model(alpha)
    vv = np.array([-1.0, -1e-3, -1e-9, 0.0, 1e-9, 1e-3, 1.0])
    assert_allclose(f.steady_state(vv), FC * np.sign(vv), rtol=0, atol=0)
    assert f.peak_force() == FC
    assert f.steady_speeds(0.5 * FC) == (0.0, 0.0)
    assert f.steady_speeds(2 * FC) == (math.inf, math.inf)
    for v in (-3e-3, 1e-4, 2e-2):
        # run 40 Fc/σ0 (α = 1: e^-40 short; α = 0.5: there after 2 Fc/σ0), or 1e5 Fc/σ0 for
        # α = 2, where the approach is algebraic: F = Fc(1 − 1/(1 + ξ̃)) from rest
        dist = (1e5 if alpha == 2 else 40.0) * XC
        r = f.simulate_velocity(np.array([0.0, dist / abs(v)]), np.array([v, v]))
        expected = math.copysign(FC, v) * (1 - 1 / (1 + 1e5)) if alpha == 2 else math.copysign(
            FC, v
        )
        assert r.force[-1] == pytest.approx(expected, rel=1e-9)


def test_interface_quantities():
    for alpha in (0.5, 1.0, 2.0, 3.0):
        f = model(alpha)
        assert f.kind == "dahl" and f.state_names == ("z",) and f.nz == 1
        assert f.stiffness() == S0
        assert f.damping() == 0.0
        assert_allclose(f.deflection_scale(), [XC])
        # placeholder Stribeck velocity: Fc/sqrt(σ0·1 kg)
        assert f.velocity_scale() == pytest.approx(FC / math.sqrt(S0), rel=1e-15)
        assert f.sliding_rate(0.0) == 0.0
    # the largest |∂ż/∂z| over u ∈ [0, 2] (checked against the CasADi Jacobian)
    zs, vs = ca.SX.sym("z"), ca.SX.sym("v")
    for alpha in (1.0, 1.5, 2.0, 3.0, 0.5):
        f = model(alpha)
        dz, _ = f.rhs(zs, vs)
        jac = ca.Function("j", [zs, vs], [ca.jacobian(dz, zs)])
        v = 2e-3
        u = np.linspace(0.0, 2.0, 20001)
        z = (1 - u) * XC
        rates = -np.asarray(jac(z[None, :], v)).ravel()
        assert np.all(rates >= 0)
        assert np.max(rates) <= f.sliding_rate(v) * (1 + 1e-12)
        expected = {1.0: 1.0, 1.5: 1.5 * 2**0.5, 2.0: 4.0, 3.0: 12.0, 0.5: SHAPE_BAND**-0.5}
        assert f.sliding_rate(-v) == pytest.approx(expected[alpha] * S0 * v / FC, rel=1e-14)
        if alpha >= 1:
            assert np.max(rates) == pytest.approx(f.sliding_rate(v), rel=1e-12)


def test_rhs_matches_reference_and_is_finite_everywhere():
    zs, vs = ca.SX.sym("z"), ca.SX.sym("v")
    for alpha in (0.3, 0.5, 1.0, 1.5, 2.0, 3.0):
        dz, fr = model(alpha).rhs(zs, vs)
        fn = ca.Function("f", [zs, vs], [dz, fr, ca.jacobian(dz, zs), ca.jacobian(dz, vs)])
        for z in (-1.5 * XC, -XC, -0.3 * XC, 0.0, 0.7 * XC, XC, 1.2 * XC):
            for v in (-1e-2, -1e-6, 0.0, 1e-6, 1e-2):
                d, f, jz, jv = (float(x) for x in fn(z, v))
                assert all(map(math.isfinite, (d, f, jz, jv))), (alpha, z, v)
                u = 1 - math.copysign(1.0, v) * S0 * z / FC if v else 1.0
                if alpha >= 1 or abs(u) >= SHAPE_BAND:
                    assert d == pytest.approx(zdot_ref(z, v, alpha), rel=1e-13, abs=1e-20)
                assert f == pytest.approx(S0 * z, rel=1e-15)


# ---------------------------------------------------------------------------------------
# observer: exact solution for the held velocity
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("alpha", [0.5, 1.0, 2.0, 3.0])
def test_observer_update_is_the_held_velocity_solution(alpha):
    f = model(alpha)
    for z0 in (-XC, -0.4 * XC, 0.0, 0.9 * XC):
        for v in (-5e-3, 1e-4, 0.0, 2e-2):
            for T in (1e-5, 2e-4, 1e-2):
                zn, fh = f.observer_update(z0, v, T)
                zn, fh = float(zn), float(fh)
                r = f.simulate_velocity(np.array([0.0, T]), np.array([v, v]), z0=z0)
                tol = F_TOL + (SHAPE_BAND * FC if alpha < 1 else 0.0)
                assert S0 * zn == pytest.approx(S0 * r.z[-1], abs=tol), (z0, v, T)
                assert fh == pytest.approx(S0 * zn, rel=1e-15)
    # α = 1: the LuGre exponential with g = Fc
    f1 = model(1.0)
    v, T, z0 = 3e-3, 2e-4, -0.2 * XC
    a = S0 * v / FC
    expected = z0 * math.exp(-a * T) + XC * (1 - math.exp(-a * T))
    assert float(f1.observer_update(z0, v, T)[0]) == pytest.approx(expected, rel=1e-14)


@pytest.mark.parametrize("alpha", [0.2, 0.5, 1.0, 2.0])
def test_observer_is_stable_and_monotone_for_huge_samples(alpha):
    # c·T = σ0|v|T/Fc = 1e4 per sample: the estimate approaches sgn(v) Fc/σ0 without
    # overshoot (up to rounding, 4 ulp of Fc/σ0), from either side; 20 samples of T are one
    # sample of 20 T (the update is the exact flow, a semigroup)
    f = model(alpha)
    ulp4 = 4 * np.spacing(XC)
    for z0 in (-XC, 0.0, 0.99 * XC, 1.5 * XC):
        z = z0
        for _ in range(20):
            zn = float(f.observer_update(z, 0.1, 1.0)[0])
            assert abs(zn - XC) <= abs(z - XC) + ulp4
            assert (zn - XC) * np.sign(z0 - XC) >= -ulp4  # same side as the start
            z = zn
        assert z == pytest.approx(float(f.observer_update(z0, 0.1, 20.0)[0]), rel=1e-12)
        # α <= 1 converge (α = 1: e^-2e5; α < 1: in finite time); α = 2 algebraically:
        # u = u0/(1 + 2e5 u0), i.e. within Fc/σ0 · 2/(1 + 4e5) for u0 <= 2
        assert z == pytest.approx(XC, rel=1e-14 if alpha <= 1 else 1e-5)


# ---------------------------------------------------------------------------------------
# (f) mass simulation against Radau
# ---------------------------------------------------------------------------------------
KNOTS_T = np.array([0.0, 0.05, 0.15, 0.25, 0.35, 0.40, 0.50, 0.60])
KNOTS_F = FC * np.array([0.0, 0.8, 0.8, -1.2, -1.2, 0.0, 0.0, 0.5])


def radau_mass(alpha, t_out, mass=1.0):
    """Unit mass on Dahl friction, one Radau solve per linear piece of the force."""
    out = np.zeros((t_out.size, 3))
    x = np.zeros(3)
    for a, b, fa, fb in zip(KNOTS_T[:-1], KNOTS_T[1:], KNOTS_F[:-1], KNOTS_F[1:], strict=True):

        def rhs(tt, y, a=a, b=b, fa=fa, fb=fb):
            applied = fa + (fb - fa) * (tt - a) / (b - a)
            return [y[1], (applied - S0 * y[2]) / mass, zdot_ref(y[2], y[1], alpha)]

        def jac(tt, y):
            dzz, dzv = zdot_jac_ref(y[2], y[1], alpha)
            return [[0.0, 1.0, 0.0], [0.0, 0.0, -S0 / mass], [0.0, dzv, dzz]]

        inner = (t_out > a) & (t_out < b)
        sol = solve_ivp(  # b is appended: the next piece starts from the state at b
            rhs, (a, b), x, method="Radau", rtol=RADAU_RTOL, jac=jac,
            atol=[1e-16, 1e-14, 1e-18], t_eval=np.append(t_out[inner], b),
        )
        assert sol.success
        out[inner] = sol.y[:, :-1].T
        x = sol.y[:, -1]
        out[t_out == b] = x
    return out


@pytest.mark.parametrize("alpha", [1.0, 2.0])
def test_simulate_mass_matches_radau(alpha):
    # Presliding under ±0.8 Fc (undamped oscillation at sqrt(σ0) = 316 rad/s, dissipated only
    # by the hysteresis), gross sliding under −1.2 Fc, then deceleration and rest. Tightening
    # the reference to rtol = 1e-12 changes it by < 5e-13 m, 1e-11 m/s, 2e-14 m (z). CVODES
    # on the scaled states accumulates up to 4e-11 m, 4e-10 m/s and 1.4e-12 m (z) over the
    # 600 intervals; the tolerances are 12-15x that (5e-10 m is 2e-7 of the 2-3 mm travel).
    t = np.linspace(0.0, 0.6, 601)
    ref = radau_mass(alpha, t)
    res = model(alpha).simulate_mass(t, np.interp(t, KNOTS_T, KNOTS_F))
    assert_allclose(res.position, ref[:, 0], rtol=0, atol=5e-10)
    assert_allclose(res.velocity, ref[:, 1], rtol=0, atol=5e-9)
    assert_allclose(res.z, ref[:, 2], rtol=0, atol=2e-11)
    # physics: presliding below Fc, gross sliding beyond it. The static deflection under
    # 0.8 Fc is ln(5) Fc/σ0 (α = 1) or 4 Fc/σ0 (α = 2, u = 1/(1 + ξ̃) = 0.2); the ramp (over
    # 2.5 periods of the presliding oscillation) overshoots it by a factor 2.0 / 2.6, while
    # the 0.2 N of net force under −1.2 Fc moves the mass by ~1 mm.
    k_hold = int(np.searchsorted(t, 0.15))
    static = math.log(5.0) * XC if alpha == 1 else 4.0 * XC
    for x in (ref[:, 0], res.position):
        assert static < np.max(np.abs(x[:k_hold])) < 3 * static
        assert x[int(np.searchsorted(t, 0.40))] < -5e-4
    assert ref[int(np.searchsorted(t, 0.35)), 1] < -1e-2
    assert np.max(np.abs(S0 * ref[:, 2])) <= FC * (1 + 1e-9)


# ---------------------------------------------------------------------------------------
# (e) parameters: validation and serialisation
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"sigma0": 0.0}, r"sigma0 must be > 0 \[N/m.*\], got 0\.0"),
        ({"sigma0": -1.0}, r"sigma0 must be > 0 \[N/m.*\], got -1\.0"),
        ({"sigma0": math.nan}, r"sigma0 must be finite \[N/m.*\], got nan"),
        ({"sigma0": "1e5"}, r"sigma0 must be a real number .*got '1e5'"),
        ({"sigma0": True}, r"sigma0 must be a real number"),
        ({"fc": 0.0}, r"fc must be > 0 \[N\], got 0\.0"),
        ({"fc": -2.0}, r"fc must be > 0 \[N\], got -2\.0"),
        ({"fc": math.inf}, r"fc must be finite \[N\], got inf"),
        ({"alpha": 0.0}, r"alpha must be > 0 \[-\], got 0\.0"),
        ({"alpha": -1.0}, r"alpha must be > 0 \[-\], got -1\.0"),
        ({"alpha": math.nan}, r"alpha must be finite \[-\], got nan"),
    ],
)
def test_invalid_params_name_field_value_and_unit(kw, match):
    with pytest.raises(ValueError, match=match):
        DahlParams(**{"sigma0": S0, "fc": FC, **kw})


def test_numpy_scalars_are_stored_as_float():
    p = DahlParams(sigma0=np.int64(100000), fc=np.float32(1.0), alpha=2)
    assert all(type(getattr(p, n)) is float for n in ("sigma0", "fc", "alpha"))
    assert p == DahlParams(1e5, 1.0, 2.0)


@pytest.mark.parametrize("p", [DahlParams(S0, FC), DahlParams(30.0, 0.03, 2.5)])
def test_round_trips(p):
    assert DahlParams.from_dict(p.to_dict()) == p
    assert DahlParams.from_json(p.to_json()) == p
    assert DahlParams.from_toml(p.to_toml()) == p
    assert json.loads(p.to_json()) == {"sigma0": p.sigma0, "fc": p.fc, "alpha": p.alpha}
    f = Dahl(p)
    assert f.to_dict() == {"model": "dahl", **p.to_dict()}
    assert friction_from_dict(f.to_dict()) == f
    assert as_friction_model(p) == f
    assert MODELS["dahl"] is Dahl


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"model": "dahl", "sigma0": S0}, r"missing Dahl parameter field\(s\): fc"),
        ({"model": "dahl", "sigma0": S0, "fc": FC, "fs": 1.5}, r"unknown Dahl .*: fs"),
        ({"model": "dahl", "sigma0": S0, "fc": "one"}, r"fc must be a number, got 'one'"),
        ({"model": "dahl", "sigma0": S0, "fc": FC, "alpha": -1}, r"alpha must be > 0"),
    ],
)
def test_from_dict_errors(data, match):
    with pytest.raises(ValueError, match=match):
        friction_from_dict(data)


def test_bad_model_construction():
    with pytest.raises(TypeError, match="params must be a DahlParams"):
        Dahl({"sigma0": S0, "fc": FC})  # type: ignore[arg-type]


@pytest.mark.parametrize("sigma0,fc,alpha", [(1e4, 1.0, 1.0), (3.7e5, 0.4, 2.0)])
def test_parametric_form_equals_the_formula(sigma0, fc, alpha):
    """Dahl's parametric form (σ0, Fc as inputs, α structural) against the literal
    dz/dt = v φ(1 − σ0 z sgn(v)/Fc), F = σ0 z, for α = 1 and 2 (φ(u) = u, u|u|): to 1e-13
    relative of the terms (the same arithmetic in another order)."""
    from smcdesign.friction import Dahl, DahlParams

    m = Dahl(DahlParams(sigma0=sigma0, fc=fc, alpha=alpha))
    other = Dahl(DahlParams(sigma0=2 * sigma0, fc=1.5 * fc, alpha=alpha))
    assert m.parametric_key() == other.parametric_key()
    z, v, p = ca.SX.sym("z"), ca.SX.sym("v"), ca.SX.sym("p", 2)
    fn = ca.Function("d", [z, v, p], list(m.parametric_rhs(z, v, p)))
    rng = np.random.default_rng(8)
    for model in (m, other):
        s0, f_c = model.params.sigma0, model.params.fc
        for _ in range(20):
            zz = rng.uniform(-1.0, 1.0) * f_c / s0
            vv = rng.normal(0.0, 1e-2)
            u = 1.0 - s0 * zz * np.sign(vv) / f_c
            want = vv * (u if alpha == 1.0 else u * abs(u))
            dz, f = (float(o) for o in fn(zz, vv, model.parameter_vector()))
            assert abs(dz - want) <= 1e-13 * abs(vv) * 4
            assert abs(f - s0 * zz) <= 1e-15 * f_c
