"""Smooth generalised Maxwell-slip (GMS) friction against independent references.

References written here from the literal parameters below (never calling smcdesign):
``scipy.integrate.solve_ivp(method="Radau")`` at rtol = 1e-10 on a plain-numpy N-element
model, the Stribeck curve in closed form, and, for rate-independent parameter sets
(Fs = Fc, σ1 = σ2 = 0), the closed-form element branches
z_i = sΔ_i − (sΔ_i − z_r) exp(−|x − x_r|/Δ_i), Δ_i = α_i Fc/k_i, along monotone motion.
"""

from __future__ import annotations

import dataclasses
import json
import math

import casadi as ca
import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from smcdesign.friction import (
    GMS,
    MODELS,
    GMSParams,
    LuGre,
    LuGreParams,
    as_friction_model,
    friction_from_dict,
)

RADAU_RTOL = 1e-10

#: Three elements, de Wit-like static terms (SI units, unit mass).
GMS3_RAW = {
    "k": (1e5, 3e4, 1e4),  # N/m
    "alpha": (0.5, 0.3, 0.2),  # -
    "sigma1": (50.0, 20.0, 10.0),  # N·s/m
    "sigma2": 0.4,  # N·s/m
    "fc": 1.0,  # N
    "fs": 1.5,  # N
    "vs": 1e-3,  # m/s
}
K3 = np.array(GMS3_RAW["k"])
A3 = np.array(GMS3_RAW["alpha"])
S13 = np.array(GMS3_RAW["sigma1"])


@pytest.fixture(scope="module")
def gms3() -> GMS:
    return GMS(GMSParams(**GMS3_RAW))


# ---------------------------------------------------------------------------------------
# independent numpy reference
# ---------------------------------------------------------------------------------------
def g_ref(v, p=GMS3_RAW):
    return p["fc"] + (p["fs"] - p["fc"]) * math.exp(-((v / p["vs"]) ** 2))


def zdot_ref(z, v, p=GMS3_RAW):
    return v - abs(v) * np.asarray(p["k"]) / np.asarray(p["alpha"]) * z / g_ref(v, p)


def force_ref(z, v, p=GMS3_RAW):
    zd = zdot_ref(z, v, p)
    return float(np.dot(p["k"], z) + np.dot(p["sigma1"], zd) + p["sigma2"] * v)


def jac_z_ref(v, p=GMS3_RAW):
    return np.diag(-abs(v) * np.asarray(p["k"]) / np.asarray(p["alpha"]) / g_ref(v, p))


def jac_v_ref(z, v, p=GMS3_RAW):
    """∂ż/∂v (v != 0), with g'(v) = −2 v (Fs − Fc) exp(−(v/vs)²)/vs²."""
    g = g_ref(v, p)
    dg = -2 * v * (p["fs"] - p["fc"]) * math.exp(-((v / p["vs"]) ** 2)) / p["vs"] ** 2
    r = np.asarray(p["k"]) / np.asarray(p["alpha"]) * z
    return 1 - math.copysign(1.0, v) * r / g + abs(v) * r * dg / g**2


# ---------------------------------------------------------------------------------------
# (a) prescribed velocity against Radau, N = 3
# ---------------------------------------------------------------------------------------
def test_simulate_velocity_matches_radau(gms3):
    """v = V (cos ωt + 0.5): two reversals per period, peak 2.25 vs. Radau integrates the
    exact cosine; the model holds the 3200 samples per period piecewise-linear, so the
    position it integrates is the trapezoid rule of v, off by δx = h²|v'(t) − v'(0)|/12
    <= h²Vω/6 = 9.6e-12 m (h = 2e-4 s, ω = 10 rad/s, V = 1.5e-3 m/s). Elements follow x with
    slope dz_i/dx = 1 − sgn(v) z_i/Δ_i ∈ [0, 2], so δz_i <= 2δx = 2e-11 m and
    δF ≈ Σ k_i δz_i <= 2.7e-6 N. Measured: 1.3e-6 N and 2e-11 m, halving (h²) when the
    samples are doubled and unchanged when both integrators are tightened to 1e-12."""
    w, vamp = 10.0, 1.5e-3
    period = 2 * np.pi / w
    t = np.linspace(0.0, period, 3200 + 1)

    def vel(tt):
        return vamp * (math.cos(w * tt) + 0.5)

    sol = solve_ivp(
        lambda tt, z: zdot_ref(z, vel(tt)), (0.0, t[-1]), np.zeros(3), method="Radau",
        rtol=RADAU_RTOL, atol=1e-18, t_eval=t, jac=lambda tt, z: jac_z_ref(vel(tt)),
    )
    assert sol.success
    v = np.array([vel(x) for x in t])
    f_ref = np.array([force_ref(z, vv) for z, vv in zip(sol.y.T, v, strict=True)])
    res = gms3.simulate_velocity(t, v)
    assert res.z.shape == (t.size, 3)
    assert_allclose(res.force, f_ref, rtol=0, atol=3e-6)
    assert_allclose(res.z, sol.y.T, rtol=0, atol=3e-11)
    # hysteresis: between the reversals the force spans most of ±(Fs + σ2 v)
    assert np.max(res.force) > 1.0 and np.min(res.force) < -1.0


# ---------------------------------------------------------------------------------------
# (b) steady-state map
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("v", [-2e-2, -3e-3, -1e-3, -2e-4, 1e-4, 5e-4, 1e-3, 2e-3, 1e-2])
def test_settles_on_the_stribeck_curve(gms3, v):
    """After a constant-velocity run of 45 time constants of the slowest element
    (a_min = min_i k_i |v|/(α_i g(v))) the transient left is e^-45 ≈ 3e-20 of Fs; CVODES
    (rtol = 1e-10 per element) leaves < 1e-10 relative. rel = 1e-8 is what the LuGre test
    uses and is 100x the integration error."""
    p = GMS3_RAW
    a_min = float(np.min(K3 / A3)) * abs(v) / g_ref(v)
    r = gms3.simulate_velocity(np.array([0.0, 45.0 / a_min]), np.array([v, v]))
    closed = math.copysign(
        p["fc"] + (p["fs"] - p["fc"]) * math.exp(-((v / p["vs"]) ** 2)), v
    ) + p["sigma2"] * v
    assert r.force[-1] == pytest.approx(closed, rel=1e-8)
    assert gms3.steady_state(np.array([v]))[0] == pytest.approx(closed, rel=1e-14)
    # each element carries its share α_i of the Stribeck force
    assert_allclose(K3 * r.z[-1], math.copysign(g_ref(v), v) * A3, rtol=1e-8)


def test_steady_state_map_and_interface(gms3):
    p = GMS3_RAW
    v = np.array([-1.0, -1e-3, -1e-9, 0.0, 1e-9, 1e-3, 1.0])
    closed = np.sign(v) * (p["fc"] + (p["fs"] - p["fc"]) * np.exp(-((v / p["vs"]) ** 2)))
    assert_allclose(gms3.steady_state(v), closed + p["sigma2"] * v, rtol=1e-14, atol=0)
    assert gms3.kind == "gms" and gms3.state_names == ("z1", "z2", "z3") and gms3.nz == 3
    assert gms3.stiffness() == pytest.approx(1.4e5, rel=1e-15)
    assert gms3.damping() == pytest.approx(80.4, rel=1e-15)
    assert_allclose(gms3.deflection_scale(), A3 * p["fs"] / K3, rtol=1e-15)
    assert gms3.peak_force() == 1.5 and gms3.velocity_scale() == 1e-3
    assert gms3.sliding_rate(0.0) == 0.0
    # sliding rate = the largest |eigenvalue| of ∂ż/∂z (diagonal)
    for vv in (-0.3, -1e-3, 2e-4, 5e-2):
        assert gms3.sliding_rate(vv) == pytest.approx(
            np.max(np.abs(np.diag(jac_z_ref(vv)))), rel=1e-14
        )
    zs, vs = ca.SX.sym("z", 3), ca.SX.sym("v")
    dz, fr = gms3.rhs(zs, vs)
    fn = ca.Function("f", [zs, vs], [dz, fr])
    for z in (np.zeros(3), np.array([-7e-6, 1e-5, 3e-5])):
        for vv in (-0.5, -1e-3, 0.0, 4e-4, 0.5):
            d, f = fn(z, vv)
            assert_allclose(np.asarray(d).ravel(), zdot_ref(z, vv), rtol=1e-13, atol=1e-18)
            assert float(f) == pytest.approx(force_ref(z, vv), rel=1e-13, abs=1e-15)
            # numeric (non-symbolic) inputs give the same numbers
            d2, f2 = gms3.rhs(z, vv)
            assert_allclose(np.asarray(d2).ravel(), np.asarray(d).ravel(), rtol=1e-15)
            assert float(f2) == pytest.approx(float(f), rel=1e-15, abs=1e-18)


# ---------------------------------------------------------------------------------------
# (c) non-local memory of presliding hysteresis
# ---------------------------------------------------------------------------------------
#: Inner loop of the memory experiment: from X = 1 mm (gross sliding, every element
#: saturated) back by D to the reversal point x_B, forward by d (inner loop), back to x_B and
#: beyond by D2. D = 10 µm is 2.5 presliding ranges Fs/σ0 of the equivalent LuGre.
MEM_X, MEM_D, MEM_d, MEM_D2 = 1e-3, 1e-5, 3e-6, 1e-5
MEM_SPEED = 1e-4  # m/s; irrelevant for these rate-independent sets


def memory_set(n):
    """N elements with break-away deflections Δ_i spread geometrically over 1-100 µm, equal
    weights, Fs = Fc = 1 N, no damping: rate-independent."""
    delta = np.geomspace(1e-6, 1e-4, n)
    alpha = np.full(n, 1.0 / n)
    return {"k": tuple(alpha / delta), "alpha": tuple(alpha), "delta_i": delta}


def memory_path():
    """Triangular velocity pulses, one per monotone segment, so that the position at the
    end of every pulse is exactly the planned one (the trapezoid of a triangle)."""
    segs = [MEM_X, -MEM_D, MEM_d, -MEM_d, -MEM_D2]
    t, v, x = [0.0], [0.0], [0.0]
    for length in segs:
        dur = abs(length) / MEM_SPEED
        t += [t[-1] + dur, t[-1] + 2 * dur]
        v += [math.copysign(MEM_SPEED, length), 0.0]
        x.append(x[-1] + length)
    return np.array(t), np.array(v), np.array(x)


def closed_form_path(x_knots, k, delta_i):
    """Element deflections and force at the segment ends (reference for Fs = Fc)."""
    z = np.zeros(len(k))
    out = [0.0]
    for a, b in zip(x_knots[:-1], x_knots[1:], strict=True):
        s = math.copysign(1.0, b - a)
        z = s * delta_i - (s * delta_i - z) * np.exp(-abs(b - a) / delta_i)
        out.append(float(np.dot(k, z)))
    return np.array(out)


def memory_errors(n):
    """(return-point miss, inner-loop amplitude, force at the segment ends) for GMS with n
    elements and for the LuGre state with the same total stiffness, simulated by smcdesign,
    after checking both against the closed form."""
    ms = memory_set(n)
    k = np.array(ms["k"])
    gms = GMS(GMSParams(k=ms["k"], alpha=ms["alpha"], sigma1=0.0, sigma2=0.0,
                        fc=1.0, fs=1.0, vs=1e-3))
    lugre = LuGre(LuGreParams(sigma0=float(k.sum()), sigma1=0.0, sigma2=0.0,
                              fc=1.0, fs=1.0, vs=1e-3))
    t, v, x = memory_path()
    out = {}
    for name, model, kk, dd in (
        ("gms", gms, k, ms["delta_i"]),
        ("lugre", lugre, np.array([k.sum()]), np.array([1.0 / k.sum()])),
    ):
        f = model.simulate_velocity(t, v).force[0::2]  # at the segment ends
        # CVODES over 10 intervals: < 1e-9 N from the closed form (1e-8 N asserted)
        assert_allclose(f, closed_form_path(x, kk, dd), rtol=0, atol=1e-8)
        f_b, f_c, f_b_return = f[2], f[3], f[4]
        out[name] = (f_b_return - f_b, f_c - f_b, f)
    return out


def test_inner_loop_return_point_memory_gms_vs_lugre():
    """Wiping-out / return-point memory: after the inner loop x_B -> x_B + d -> x_B, the
    force should be the one of the first visit of x_B. With N = 10 elements the miss is
    14 % of the inner loop's force amplitude (0.094 N of 0.65 N); a single LuGre state with
    the same total stiffness misses by 38 % (0.37 N of 0.96 N), 4x more in absolute terms.
    Tolerances: 0.2 and 0.3 of the amplitude bracket the two with margin. Wiping-out, 10 µm
    past x_B: GMS is 0.013 N from the branch without the loop, LuGre 0.031 N. Neither closes
    exactly, and the advantage depends on the loop (for loops of 0.1 D it shrinks, and far
    outside LuGre's presliding range LuGre closes better): the smooth element is a Dahl
    element, not a stick/slip one (see the GMS module docstring)."""
    e = memory_errors(10)
    miss_g, amp_g, f_g = e["gms"]
    miss_l, amp_l, f_l = e["lugre"]
    assert amp_g > 0.5 and amp_l > 0.5  # a real inner loop for both
    assert abs(miss_g) < 0.2 * abs(amp_g)
    assert abs(miss_l) > 0.3 * abs(amp_l)
    assert abs(miss_l) > 3 * abs(miss_g)
    # wiping out: 10 µm past x_B the force is close to that of the path without the loop
    ms = memory_set(10)
    k = np.array(ms["k"])
    no_loop = closed_form_path(np.array([0.0, MEM_X, MEM_X - MEM_D, MEM_X - MEM_D - MEM_D2]),
                               k, ms["delta_i"])[-1]
    no_loop_l = closed_form_path(np.array([0.0, MEM_X, MEM_X - MEM_D, MEM_X - MEM_D - MEM_D2]),
                                 np.array([k.sum()]), np.array([1.0 / k.sum()]))[-1]
    assert abs(f_g[-1] - no_loop) < 0.03  # N, of the 1 N scale
    assert abs(f_g[-1] - no_loop) < abs(f_l[-1] - no_loop_l)


def test_return_point_miss_does_not_vanish_with_more_elements():
    """The smooth variant's miss is set by the element shape, not by N: 30 elements over
    the same range miss by about as much as 10 (16 % vs 14 % of the amplitude)."""
    m10, a10, _ = memory_errors(10)["gms"]
    m30, a30, _ = memory_errors(30)["gms"]
    assert abs(m30 / a30) > 0.8 * abs(m10 / a10)


# ---------------------------------------------------------------------------------------
# (d) mass simulation against Radau
# ---------------------------------------------------------------------------------------
KNOTS_T = np.array([0.0, 0.15, 0.3, 0.6, 0.8, 1.0])
KNOTS_F = np.array([0.0, 0.8, 0.8, -1.6, -1.6, 0.0])  # N: below Fc, then beyond Fs


def radau_mass(t_out, mass=1.0):
    out = np.zeros((t_out.size, 5))
    x = np.zeros(5)
    for a, b, fa, fb in zip(KNOTS_T[:-1], KNOTS_T[1:], KNOTS_F[:-1], KNOTS_F[1:], strict=True):

        def rhs(tt, y, a=a, b=b, fa=fa, fb=fb):
            applied = fa + (fb - fa) * (tt - a) / (b - a)
            return [y[1], (applied - force_ref(y[2:], y[1])) / mass, *zdot_ref(y[2:], y[1])]

        def jac(tt, y):
            z, v = y[2:], y[1]
            jzz, jzv = jac_z_ref(v), jac_v_ref(z, v)
            out = np.zeros((5, 5))
            out[0, 1] = 1.0
            out[1, 1] = -(S13 @ jzv + GMS3_RAW["sigma2"]) / mass
            out[1, 2:] = -(K3 + S13 * np.diag(jzz)) / mass
            out[2:, 1] = jzv
            out[2:, 2:] = jzz
            return out

        inner = (t_out > a) & (t_out < b)
        sol = solve_ivp(  # b is appended: the next piece starts from the state at b
            rhs, (a, b), x, method="Radau", rtol=RADAU_RTOL, jac=jac,
            atol=[1e-16, 1e-13, 1e-17, 1e-17, 1e-17], t_eval=np.append(t_out[inner], b),
        )
        assert sol.success
        out[inner] = sol.y[:, :-1].T
        x = sol.y[:, -1]
        out[t_out == b] = x
    return out


def test_simulate_mass_matches_radau(gms3):
    # Tightening the reference to rtol = 1e-12 changes it by < 1e-12 m, 1e-12 m/s, 4e-15 m
    # (z). The model's differences are CVODES error (they drop 100x or more at
    # rtol = atol = 1e-12): up to 1.6e-9 m, 4.8e-9 m/s and 3.3e-13 m (z) over the 600
    # intervals. Tolerances are 3-6x that; 5e-9 m is 1.2e-7 of the 42 mm travel.
    t = np.linspace(0.0, 1.0, 601)
    ref = radau_mass(t)
    res = gms3.simulate_mass(t, np.interp(t, KNOTS_T, KNOTS_F))
    assert_allclose(res.position, ref[:, 0], rtol=0, atol=5e-9)
    assert_allclose(res.velocity, ref[:, 1], rtol=0, atol=2e-8)
    assert_allclose(res.z, ref[:, 2:], rtol=0, atol=2e-12)
    # physics: under 0.8 N < Fc no steady sliding exists, the mass stays within a few times
    # the quasi-static virgin deflection (Σ α_i Fs (1 − exp(−x/Δ_i)) = 0.8 N, x = 8.9 µm);
    # under −1.6 N > Fs it slides
    delta_i = A3 * 1.5 / K3
    x_static = brentq(lambda x: np.sum(A3 * 1.5 * (1 - np.exp(-x / delta_i))) - 0.8, 0, 1e-3)
    assert x_static == pytest.approx(8.91e-6, rel=1e-3)
    k1 = int(np.searchsorted(t, 0.3))
    for x in (ref[:, 0], res.position):
        assert x_static < np.max(np.abs(x[:k1])) < 3 * x_static
    assert ref[int(np.searchsorted(t, 0.8)), 1] < -0.01


# ---------------------------------------------------------------------------------------
# observer: exact per element
# ---------------------------------------------------------------------------------------
def test_observer_update_is_exact_for_held_velocity(gms3):
    z0s = (np.zeros(3), np.array([-7.5e-6, 1e-5, -3e-5]))
    for z0 in z0s:
        for v in (-5e-3, 0.0, 2e-4, 3e-2):
            for T in (1e-5, 2e-4, 1e-2):
                zn, fh = gms3.observer_update(z0, v, T)
                zn = np.asarray(zn).ravel()
                r = gms3.simulate_velocity(np.array([0.0, T]), np.array([v, v]), z0=z0)
                # CVODES on z_i/Δ_i (Δ_i >= 7.5e-6 m), a_i T up to 60: measured <= 3e-14 m
                assert_allclose(zn, r.z[-1], rtol=0, atol=1e-13)
                assert float(fh) == pytest.approx(force_ref(zn, v), rel=1e-12, abs=1e-14)
    # symbolic use and stability for a·T >> 1 (the explicit Euler step would diverge)
    zs, vs = ca.SX.sym("z", 3), ca.SX.sym("v")
    zn_sym, _ = gms3.observer_update(zs, vs, 2e-4)
    fn = ca.Function("obs", [zs, vs], [zn_sym])
    z = np.array([3e-5, -3e-5, 0.0])
    for _ in range(5):
        z = np.asarray(fn(z, 1.0)).ravel()  # a_i T = 1e5...4e5 / 1.0 N
    assert_allclose(K3 * z, A3 * g_ref(1.0), rtol=1e-12)


# ---------------------------------------------------------------------------------------
# (e) validation, (f) serialisation
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"k": 1e5}, r"k must be a sequence of numbers, one per element \[N/m.*\], got 100000\.0"),
        ({"k": "1e5"}, r"k must be a sequence of numbers"),
        ({"k": ()}, r"k must have at least one element"),
        ({"k": (1e5, -3e4, 1e4)}, r"k\[1\] must be > 0 \[N/m.*\], got -30000\.0"),
        ({"k": (1e5, 3e4, 0.0)}, r"k\[2\] must be > 0 .*got 0\.0"),
        ({"k": (1e5, math.nan, 1e4)}, r"k\[1\] must be finite"),
        ({"k": (1e5, "a", 1e4)}, r"k\[1\] must be a real number"),
        ({"alpha": (0.5, 0.5)}, r"alpha has 2 entries but k has 3: one per element"),
        ({"alpha": (0.5, 0.3, 0.3)}, r"alpha must sum to 1 \[-\] .*got sum 1\.1"),
        ({"alpha": (0.5, 0.3, 0.2 - 2e-9)}, r"alpha must sum to 1"),
        ({"alpha": (0.7, 0.5, -0.2)}, r"alpha\[2\] must be > 0 \[-\], got -0\.2"),
        ({"alpha": (1.0, 0.0, 0.0)}, r"alpha\[1\] must be > 0"),
        ({"sigma1": -1.0}, r"sigma1 must be >= 0 \[N·s/m\], got -1\.0"),
        ({"sigma1": (1.0, -1.0, 0.0)}, r"sigma1\[1\] must be >= 0 \[N·s/m\], got -1\.0"),
        ({"sigma1": (1.0, 2.0)}, r"sigma1 has 2 entries but k has 3"),
        ({"sigma2": -0.1}, r"sigma2 must be >= 0 \[N·s/m\], got -0\.1"),
        ({"fc": 0.0}, r"fc must be > 0 \[N\], got 0\.0"),
        ({"fc": 2.0}, r"fs must be >= fc \[N\]: got fs=1\.5 < fc=2\.0"),
        ({"fs": 0.5}, r"fs must be >= fc \[N\]: got fs=0\.5 < fc=1\.0"),
        ({"fs": math.inf}, r"fs must be finite \[N\]"),
        ({"vs": 0.0}, r"vs must be > 0 \[m/s\], got 0\.0"),
        ({"delta": -2.0}, r"delta must be > 0 \[-\], got -2\.0"),
    ],
)
def test_invalid_params_name_field_value_and_unit(kw, match):
    with pytest.raises(ValueError, match=match):
        GMSParams(**{**GMS3_RAW, **kw})


def test_normalisation_and_tolerance_of_the_weights():
    p = GMSParams(**{**GMS3_RAW, "k": [1e5, 3e4, 1e4], "sigma1": 2.0,
                     "alpha": np.array([0.5, 0.3, 0.2 + 5e-10])})
    assert p.k == (1e5, 3e4, 1e4) and type(p.k) is tuple
    assert p.sigma1 == (2.0, 2.0, 2.0)
    assert all(type(x) is float for x in p.k + p.alpha + p.sigma1)
    assert p.n_elements == 3
    assert hash(p) == hash(GMSParams(**{**GMS3_RAW, "sigma1": (2.0, 2.0, 2.0),
                                        "alpha": (0.5, 0.3, 0.2 + 5e-10)}))


ROUND_TRIP_SETS = [
    GMSParams(**GMS3_RAW),
    GMSParams(k=(30.0,), alpha=(1.0,), sigma1=0.0, sigma2=0.0, fc=0.03, fs=0.04, vs=0.02,
              delta=1.5),
    GMSParams(**{**GMS3_RAW, "sigma1": 0.5}),
]


@pytest.mark.parametrize("p", ROUND_TRIP_SETS)
def test_round_trips(p):
    assert GMSParams.from_dict(p.to_dict()) == p
    assert GMSParams.from_json(p.to_json()) == p
    assert GMSParams.from_toml(p.to_toml()) == p
    assert json.loads(p.to_json())["k"] == list(p.k)
    f = GMS(p)
    d = f.to_dict()
    assert d["model"] == "gms"
    g = friction_from_dict(d)
    assert g == f and hash(g) == hash(f)
    assert friction_from_dict(json.loads(json.dumps(d))) == f
    assert as_friction_model(p) == f
    assert MODELS["gms"] is GMS


def test_friction_from_dict_config_table():
    cfg = {"model": "gms", "k": [1e5, 3e4, 1e4], "alpha": [0.5, 0.3, 0.2],
           "sigma1": 0.0, "sigma2": 0.4, "fc": 1.0, "fs": 1.5, "vs": 1e-3}
    f = friction_from_dict(cfg)
    assert isinstance(f, GMS) and f.nz == 3
    assert f.params == dataclasses.replace(GMSParams(**GMS3_RAW), sigma1=(0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match=r"missing GMS parameter field\(s\): alpha"):
        friction_from_dict({k: v for k, v in cfg.items() if k != "alpha"})
    with pytest.raises(ValueError, match=r"unknown GMS parameter field\(s\): sigma0"):
        friction_from_dict({**cfg, "sigma0": 1e5})
    with pytest.raises(ValueError, match=r"alpha must sum to 1"):
        friction_from_dict({**cfg, "alpha": [0.5, 0.5, 0.5]})
    with pytest.raises(TypeError, match="params must be a GMSParams"):
        GMS(cfg)  # type: ignore[arg-type]
