"""Friction models under hostile but valid input: only the project's typed errors escape.

* Zero Coulomb friction: :class:`LuGreParams` accepts ``fc = 0`` (a static description, it
  round-trips), the dynamic model :class:`LuGre` refuses it with the reason (g(v) -> 0 at high
  speed makes the bristle rate σ0|v|/g unbounded).
* An integrator failure of the canonical experiments is a :class:`SolverError` naming the
  model, the interval and its inputs, not CasADi's bare ``RuntimeError``.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from smcdesign.errors import ModelError, SmcDesignError, SolverError
from smcdesign.friction import LuGre, LuGreParams, friction_from_dict

#: Found by hypothesis: a denormal Coulomb level (> 0, so accepted) and vs = 1e-9 make g(v)
#: underflow while sliding; CVODES fails (an infinite Jacobian, then CV_CONV_FAILURE).
DEGENERATE = LuGreParams(sigma0=31148940.3093624, sigma1=5789.587471039697,
                         sigma2=848.0261020412695, fc=2.2250738585e-313,
                         fs=317.42560509690315, vs=1e-09, delta=0.46796328196065573)
T_GRID = np.linspace(0.0, 0.1, 51)
V_PROFILE = 848.0 * np.sin(2 * np.pi * 10 * T_GRID)
INTERVAL = re.compile(r"failed on interval (\d+) \(t = ([0-9.e+-]+) to ([0-9.e+-]+) s")


# ---------------------------------------------------------------------------------------
# zero Coulomb friction
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize(("kw", "field"), [({"fc": 0.0}, "fc"),
                                           ({"fc_neg": 0.0, "fs_neg": 1.0}, "fc_neg")])
def test_zero_coulomb_friction_is_a_static_description_only(kw, field):
    base = {"sigma0": 1e5, "sigma1": 316.0, "sigma2": 0.4, "fc": 1.0, "fs": 1.5, "vs": 1e-3}
    p = LuGreParams(**{**base, **kw})
    assert LuGreParams.from_dict(p.to_dict()) == p  # accepted and round-trips
    with pytest.raises(ModelError, match=rf"LuGre friction with {field} = 0 cannot be "
                       r"simulated: .*sigma0\*\|v\|/g\(v\) is unbounded") as info:
        LuGre(p)
    assert f"give {field} > 0" in str(info.value)
    with pytest.raises(ModelError, match=field):
        friction_from_dict({"model": "lugre", **p.to_dict()})


def test_a_small_coulomb_level_is_accepted():
    p = LuGreParams(sigma0=1e5, sigma1=316.0, sigma2=0.4, fc=1e-6, fs=1.5, vs=1e-3)
    r = LuGre(p).simulate_velocity([0.0, 1e-3, 2e-3], [0.0, 1e-2, 1e-2])
    assert np.all(np.isfinite(r.force))


# ---------------------------------------------------------------------------------------
# integrator failures are SolverError naming the interval
# ---------------------------------------------------------------------------------------
def test_integrator_failure_names_model_interval_and_inputs():
    model = LuGre(DEGENERATE)
    with pytest.raises(SolverError) as info:
        model.simulate_velocity(T_GRID, V_PROFILE)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith("LuGre(LuGreParams(sigma0=31148940.3093624")
    assert ".simulate_velocity: the CVODES integrator failed on interval" in msg
    assert "CVODES returned CV_" in msg  # CVODES's own reason
    m = INTERVAL.search(msg)
    assert m, msg
    k = int(m.group(1))
    assert float(m.group(2)) == pytest.approx(T_GRID[k], rel=1e-5)
    assert float(m.group(3)) == pytest.approx(T_GRID[k + 1], rel=1e-5)
    assert f"v = {V_PROFILE[k]:.6g} to {V_PROFILE[k + 1]:.6g}" in msg
    # the named interval is the first that fails: the samples before it integrate
    if k > 0:
        model.simulate_velocity(T_GRID[: k + 1], V_PROFILE[: k + 1])
    with pytest.raises(SolverError, match=rf"failed on interval {k} "):
        model.simulate_velocity(T_GRID[: k + 2], V_PROFILE[: k + 2])


def test_the_failing_interval_is_found_late_in_a_run():
    """Quiet first (v = 0: nothing to integrate), sliding from sample 30 on: the failure is
    located at the first sliding interval, after the run up to it succeeded."""
    v = np.where(np.arange(T_GRID.size) >= 30, V_PROFILE.max(), 0.0)
    with pytest.raises(SolverError) as info:
        LuGre(DEGENERATE).simulate_velocity(T_GRID, v)
    m = INTERVAL.search(str(info.value))
    assert m, str(info.value)
    k = int(m.group(1))
    assert k == 29
    LuGre(DEGENERATE).simulate_velocity(T_GRID[: k + 1], v[: k + 1])


def test_mass_experiment_failure_is_a_solver_error():
    with pytest.raises(SolverError, match=r"\.simulate_mass: the CVODES integrator failed on "
                       r"interval \d+ \(t = .* force = .* mass = 1,") as info:
        LuGre(DEGENERATE).simulate_mass(T_GRID, 1e3 * np.sin(2 * np.pi * 10 * T_GRID))
    assert isinstance(info.value, RuntimeError)  # SolverError is a RuntimeError too


positive = st.floats(1e-9, 1e9, allow_subnormal=False)


@st.composite
def lugre_params(draw: st.DrawFn) -> LuGreParams:
    """Any parameter set LuGreParams accepts, over wide ranges (zeros and extremes too)."""
    fc = draw(st.floats(0.0, 1e3))
    kw = {
        "sigma0": draw(st.floats(1e-3, 1e9)),
        "sigma1": draw(st.floats(0.0, 1e4)),
        "sigma2": draw(st.floats(0.0, 1e3)),
        "fc": fc,
        "fs": max(fc + draw(st.floats(0.0, 1e3)), 1e-3),
        "vs": draw(st.floats(1e-9, 1e3)),
        "delta": draw(st.floats(0.1, 5.0)),
    }
    if draw(st.booleans()):
        fcn = draw(st.floats(0.0, 1e3))
        kw.update(fc_neg=fcn, fs_neg=max(fcn + draw(st.floats(0.0, 1e3)), 1e-3),
                  vs_neg=draw(st.floats(1e-9, 1e3)), sigma2_neg=draw(st.floats(0.0, 1e3)))
    return LuGreParams(**kw)


@given(p=lugre_params(), v_amp=st.floats(1e-6, 1e3), f_amp=st.floats(1e-6, 1e4),
       mass=st.floats(1e-3, 1e3))
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
def test_only_typed_errors_escape(p, v_amp, f_amp, mass):
    """Valid parameters and inputs: each experiment succeeds or raises one of the project's
    typed errors (SolverError, ModelError, NonFiniteStateError), never a bare CasADi
    ``RuntimeError``. Success is not required."""
    t = np.linspace(0.0, 0.02, 11)
    wave = np.sin(2 * np.pi * 50 * t)
    for run in (lambda m: m.simulate_velocity(t, v_amp * wave),
                lambda m: m.simulate_mass(t, f_amp * wave, mass)):
        try:
            run(LuGre(p))
        except SmcDesignError as exc:
            assert isinstance(exc, (SolverError, ModelError, FloatingPointError)), exc
            if isinstance(exc, SolverError):
                assert "failed on interval" in str(exc) and repr(p) in str(exc)
            if isinstance(exc, ModelError):
                assert 0.0 in (p.fc, p.fc_negative)
