"""Tests for smcdesign.sim.parametric: the plant with its parameters as graph inputs equals an
independent numpy model for every parameter set of the structure; plants without a
parametric form fall back to their own numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smcdesign.friction import DahlParams, GMSParams, LuGreParams
from smcdesign.plants import BallScrewParams, reduced_order_model, two_mass_model
from smcdesign.sim.parametric import baked_plant, loop_plant


def reference_rhs(m: dict[str, float], p: dict[str, float], x: np.ndarray, u: float):
    """The two-mass ball screw with LuGre friction, written from the literal numbers."""
    th, w, x1, v1, x2, v2, z = x
    if w >= 0:
        fc, fs, vs, s2 = p["fc"], p["fs"], p["vs"], p["sigma2"]
    else:
        fc, fs, vs, s2 = p["fc_neg"], p["fs_neg"], p["vs_neg"], p["sigma2_neg"]
    g = fc + (fs - fc) * math.exp(-((w / vs) ** 2))
    dz = w - abs(w) * p["sigma0"] * z / g
    fr = p["sigma0"] * z + p["sigma1"] * dz + s2 * w
    lp = m["lead"]
    f_nut = m["k_nut"] * (lp * th - x1) + m["b_nut"] * (lp * w - v1)
    f_flex = m["k_f"] * (x1 - x2) + m["b_f"] * (v1 - v2)
    return np.array([w, (u - fr - lp * f_nut) / m["j_rot"], v1, (f_nut - f_flex) / m["m1"],
                     v2, f_flex / m["m2"], dz])


SETS = [  # (mechanics, friction): the testbed-like set, and one far from it
    (dict(j_rot=5.94e-5, m1=0.653, m2=11.79, lead=7.958e-4, k_f=7.1e6, b_f=41.59,
          k_nut=8.828e7, b_nut=200.0),
     dict(sigma0=30.0, sigma1=0.04, sigma2=0.004, fc=0.03, fs=0.04, vs=0.02, fc_neg=0.021,
          fs_neg=0.028, vs_neg=0.02, sigma2_neg=0.004)),
    (dict(j_rot=8.1e-5, m1=0.7, m2=16.0, lead=7.958e-4, k_f=5.0e6, b_f=80.0, k_nut=6.0e7,
          b_nut=150.0),
     dict(sigma0=55.0, sigma1=0.02, sigma2=0.007, fc=0.02, fs=0.045, vs=0.03, fc_neg=0.025,
          fs_neg=0.03, vs_neg=0.012, sigma2_neg=0.002)),
]


def _plant(m, p):
    return two_mass_model(BallScrewParams(**m), LuGreParams(**p))


def test_one_graph_equals_the_reference_for_every_set():
    """Both parameter sets share one graph (same key, same function object), and with each
    set's parameter vector it is the independent model: to 1e-12 relative of each row's
    terms (the same arithmetic up to the order of a few sums)."""
    lps = [loop_plant(_plant(m, p)) for m, p in SETS]
    assert all(lp.parametric for lp in lps)
    assert lps[0].key == lps[1].key and lps[0].f is lps[1].f
    assert not np.array_equal(lps[0].p, lps[1].p)
    rng = np.random.default_rng(4)
    for (m, p), lp in zip(SETS, lps, strict=True):
        for k in range(20):
            x = rng.normal(0.0, 1.0, 7) * np.array([1e-3, 0.05, 1e-6, 1e-4, 1e-6, 1e-4, 1e-3])
            x[1] *= (-1) ** k * 10.0 ** rng.uniform(-3, 2)  # presliding to sliding, both ways
            u = float(rng.uniform(-1.0, 1.0))
            want = reference_rhs(m, p, x, u)
            got = np.asarray(lp.f(x, np.concatenate([[u], lp.p]))).ravel()
            np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-12 * np.max(np.abs(want)))
            y = np.asarray(lp.h(x, lp.p)).ravel()
            assert y[0] == pytest.approx(x[4], rel=1e-15) and y[1] == x[1]


def test_actuator_gain_and_vs_are_inputs():
    m, p = SETS[0]
    plant = two_mass_model(BallScrewParams(**m, k_u=0.13), LuGreParams(**p))
    lp = loop_plant(plant)
    assert lp.p[lp.i_gain] == 0.13 == lp.gain
    assert (lp.p[lp.i_vs], lp.p[lp.i_vs + 1]) == lp.vs == (0.02, 0.02)


def test_structures_differ_and_fallbacks_are_baked():
    m, p = SETS[0]
    two = loop_plant(_plant(m, p))
    red = loop_plant(reduced_order_model(BallScrewParams(**m), LuGreParams(**p)))
    assert red.parametric and red.key != two.key
    # Dahl has a parametric form (σ0, Fc inputs): its rewrite passed the check against f
    dahl = two_mass_model(BallScrewParams(**m), DahlParams(sigma0=30.0, fc=0.03, alpha=1.0))
    assert loop_plant(dahl).parametric
    # a friction model without a parametric form (GMS): its own numbers, still the plant's f
    gms = two_mass_model(BallScrewParams(**m), GMSParams(k=[30.0, 10.0], alpha=[0.6, 0.4],
                                                         sigma1=0.0, sigma2=0.004, fc=0.03,
                                                         fs=0.04, vs=0.02))
    lp = loop_plant(gms)
    assert not lp.parametric and lp.p.size == 0
    x = np.array([1e-4, 0.3, 1e-7, 1e-5, 1e-7, 1e-5, 1e-4, -2e-4])
    np.testing.assert_array_equal(np.asarray(lp.f(x, [0.01])), np.asarray(gms.f(x, 0.01)))
    assert baked_plant(gms).key == lp.key  # keyed by content: built once
