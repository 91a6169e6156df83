"""The parametric form of ModulatedFriction (one graph for every draw of the realistic rig):
equal to the model's own ``rhs`` and to an independent numpy formula for two parameter sets."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from smcdesign.friction import LuGre, LuGreParams
from smcdesign.friction.modulated import ModulatedFriction, Modulation

SETS = [  # (LuGre fields, modulation): the bundled rig's numbers, and a set far from them
    (dict(sigma0=30.0, sigma1=0.04, sigma2=0.004, fc=0.03, fs=0.04, vs=0.04, fc_neg=0.021,
          fs_neg=0.028, delta=1.0), Modulation(0.1, 2 * math.pi, 0.1, 40.0)),
    (dict(sigma0=55.0, sigma1=0.02, sigma2=0.007, fc=0.02, fs=0.045, vs=0.03, fc_neg=0.025,
          fs_neg=0.03, vs_neg=0.012, sigma2_neg=0.002, delta=1.0),
     Modulation(0.25, 3.7, 0.3, 11.0)),
]


def reference(fields: dict[str, float], mod: Modulation, z: float, tau: float, v: float,
              pos: float) -> tuple[float, float, float]:
    """(dz/dt, dτ/dt, F) written from the literal equations (LuGre, δ = 1, times m(p, τ))."""
    side = "" if v >= 0 else "_neg"
    fc = fields.get("fc" + side, fields["fc"])
    fs = fields.get("fs" + side, fields["fs"])
    vs = fields.get("vs" + side, fields["vs"])
    s2 = fields.get("sigma2" + side, fields["sigma2"])
    g = fc + (fs - fc) * math.exp(-abs(v / vs) ** fields["delta"])
    dz = v - abs(v) * fields["sigma0"] * z / g
    f = fields["sigma0"] * z + fields["sigma1"] * dz + s2 * v
    m = (1.0 + mod.position_amplitude * math.cos(2 * math.pi * pos / mod.position_period)
         + mod.drift_amplitude * math.sin(2 * math.pi * tau / mod.drift_period))
    return dz, 1.0, m * f


def _states(rng: np.random.Generator, fields: dict[str, float]) -> list[tuple[float, ...]]:
    zmax = fields["fs"] / fields["sigma0"]
    out = []
    for k in range(24):  # both directions, rest, presliding and sliding speeds
        v = (-1) ** k * fields["vs"] * rng.uniform(0.0, 20.0) * (k % 6 != 0)
        out.append((zmax * rng.uniform(-1, 1), rng.uniform(0.0, 80.0), v,
                    rng.uniform(-20.0, 20.0)))
    return out


@pytest.mark.parametrize("fields,mod", SETS)
def test_parametric_equals_rhs_and_the_formula(fields, mod):
    """Both parameter sets through one parametric expression: equal to the model's own rhs
    and to :func:`reference` to 1e-13 relative (the same arithmetic in another order: a
    few ulps of each term; the force terms are O(Fs))."""
    fm = ModulatedFriction(LuGre(LuGreParams(**fields)), mod)
    p = fm.parameter_vector()
    assert p is not None and p.size == fm.base.parameter_vector().size + 4
    z, v, pos = ca.SX.sym("z", 2), ca.SX.sym("v"), ca.SX.sym("pos")
    ps = ca.SX.sym("p", p.size)
    dz_p, f_p = fm.parametric_rhs(z, v, ps, position=pos)
    dz_r, f_r = fm.rhs(z, v, position=pos)
    fn = ca.Function("pf", [z, v, pos, ps], [dz_p, f_p, dz_r, f_r])
    for zz, tau, vv, xx in _states(np.random.default_rng(7), fields):
        got_dz, got_f, own_dz, own_f = (np.array(o, dtype=float).ravel()
                                        for o in fn([zz, tau], vv, xx, p))
        want = reference(fields, mod, zz, tau, vv, xx)
        scale = abs(vv) + 1e-30
        assert abs(got_dz[0] - want[0]) <= 1e-13 * scale * 10 + 1e-300
        assert got_dz[1] == 1.0
        fscale = fields["fs"] * 3 + fields["sigma1"] * abs(vv) * 10
        assert abs(got_f[0] - want[2]) <= 1e-13 * fscale
        assert abs(got_f[0] - own_f[0]) <= 1e-13 * fscale
        assert abs(got_dz[0] - own_dz[0]) <= 1e-13 * scale * 10 + 1e-300


def test_structure_not_numbers_in_the_key():
    """Both sets share a key (amplitudes and periods are inputs); switching a term off is a
    different structure (no τ state, or no position input)."""
    a = ModulatedFriction(LuGre(LuGreParams(**SETS[0][0])), SETS[0][1])
    b = ModulatedFriction(LuGre(LuGreParams(**SETS[1][0])), SETS[1][1])
    assert a.parametric_key() == b.parametric_key()
    c = ModulatedFriction(LuGre(LuGreParams(**SETS[0][0])), Modulation(0.1, 1.0, 0.0, 1.0))
    assert c.parametric_key() != a.parametric_key()
    assert c.parameter_vector().size == a.parameter_vector().size
