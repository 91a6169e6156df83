"""Convergence of the dynamic (σ0, σ1) fit: no NaN evaluations, and no chattering to the
iteration limit.

* The benchmark's 1 kHz presliding record (≈ 2 000 samples) from the virtual rig's
  experiment: IPOPT's first steps used to run the RK4 into overflow ("NaN detected for
  output g", twice), because the shooting nodes started from the data with large gaps.
* The stop rule for a solve that only chatters (the problem is non-smooth at rest),
  checked on sequences of iterates made here.
"""

from __future__ import annotations

import numpy as np
import pytest

from smcdesign.identification import DynamicFrictionFit, StaticFrictionParams
from smcdesign.identification.dynamic import _StallStop


def test_dynamic_fit_of_2000_samples_has_no_nan_evaluations(capfd):
    # the benchmark's 1 kHz presliding record (≈ 2 000 samples): IPOPT's first steps used
    # to run the RK4 into overflow ("NaN detected for output g", twice), because the
    # shooting nodes started from the data with large gaps; they start from a simulation
    # of the guessed parameters now
    from smcdesign.friction import LuGreParams
    from smcdesign.plants import reduced_order_model
    from smcdesign.rig.experiments import Instrument, presliding_experiment

    true = LuGreParams(sigma0=30.0, sigma1=0.04, sigma2=0.004, fc=0.03, fs=0.04, vs=0.02,
                       fc_neg=0.021, fs_neg=0.028)
    plant = reduced_order_model(friction=true)
    pre = presliding_experiment(plant, 1e-3, Instrument(seed=0), hold=0.15, ramp_time=0.5)
    capfd.readouterr()
    fit = DynamicFrictionFit(StaticFrictionParams.from_lugre(true), plant.mech.inertia).fit(pre)
    out, err = capfd.readouterr()
    assert "NaN detected" not in out + err
    assert fit.result_.success
    # the tolerances (σ0 within 10 %, σ1 within 30 %)
    assert fit.params_.sigma0 == pytest.approx(true.sigma0, rel=0.10)
    assert fit.params_.sigma1 == pytest.approx(true.sigma1, rel=0.30)


def _feed(stop: _StallStop, objs, xis, gap=0.0):
    out = []
    for f, xi in zip(objs, xis, strict=True):
        x = np.concatenate([np.atleast_1d(xi), np.zeros(3)])
        ret = stop.call({"x": x, "f": f, "g": np.full(2, gap), "lam_x": np.zeros(x.size),
                         "lam_g": np.zeros(2), "lam_p": np.zeros(0)})
        out.append(int(ret["ret"]))
    return out


def test_stall_stop_ends_a_chattering_solve_only():
    w = _StallStop.WINDOW
    # chattering: objective flat to 4e-8 relative, parameters moving by 1e-5 → stop at the
    # first iterate that completes a flat window
    objs = [1e3, 30.0, 26.1] + [26.045852 + 1e-6 * (k % 2) for k in range(8)]
    xis = [[0.5, 0.1], [0.2, 0.0], [0.1, 0.01]] + [[0.1, 0.01 + 1e-5 * (k % 2)]
                                                   for k in range(8)]
    stop = _StallStop(5, 2, 2)
    ret = _feed(stop, objs, xis)
    assert ret.index(1) == 3 + w - 1 and stop.stalled
    # still descending (objective falls by 1e-5 relative per iteration): no stop
    stop = _StallStop(5, 2, 2)
    assert not any(_feed(stop, [26.0 * (1 - 1e-5 * k) for k in range(12)], [[0.1, 0.0]] * 12))
    # a flat objective while a parameter still moves by 1e-3 (a flat valley): no stop
    stop = _StallStop(5, 2, 2)
    assert not any(_feed(stop, [26.0] * 12, [[0.1 + 1e-3 * k, 0.0] for k in range(12)]))
    # flat, but the trajectory is not continuous (shooting gaps 1e-4): no stop
    stop = _StallStop(5, 2, 2)
    assert not any(_feed(stop, [26.0] * 12, [[0.1, 0.0]] * 12, gap=1e-4))
