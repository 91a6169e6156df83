"""The integral preset (integral sliding mode): S = 0 at the start and at each reference
jump, so that the error of a step follows eq. (18), e0 (1 + λt) e^{−λt}, on the ideal plant;
without the preset the reaching phase (S(t0) = 2Ĵλe0 ≠ 0) makes it overshoot. Registry and
config plumbing of the options."""

from __future__ import annotations

import numpy as np
import pytest

from smcdesign.config import config_from_dict
from smcdesign.controllers import SlidingModeController, SMCParams, build_controller
from smcdesign.controllers.registry import ControllerContext
from smcdesign.errors import ConfigError
from smcdesign.friction import LuGreParams
from smcdesign.plants import BallScrewParams, reduced_order_model
from smcdesign.sim import ClosedLoop, Instruments
from smcdesign.sim.references import Step

MECH = BallScrewParams()
#: |F| <= 1e-12 N·m: 1e-9 of the switching torque K K_u = 1e-3 N·m below (the ideal plant).
NEGLIGIBLE = LuGreParams(sigma0=1e-9, sigma1=0.0, sigma2=0.0, fc=1e-12, fs=1e-12, vs=1.0)
LAM, T, E0, T0 = 150.0, 2e-4, 1e-6, 0.02


def _run(preset: bool, gain: str, **kw):
    """Ideal plant (rigid, Ĵ = J, no friction error, delay 0, exact measurement), a 1 µm step
    at t0 = 20 ms (so the preset fires at a jump, not only at the first sample)."""
    p = SMCParams(lam=LAM, j_hat=MECH.inertia, k_u=MECH.k_u, lead=MECH.lead, gain=gain,
                  K=0.01, eta=0.01, delay=0, T=T, friction=None, preset_integral=preset, **kw)
    plant = reduced_order_model(MECH, NEGLIGIBLE)
    return ClosedLoop(plant, SlidingModeController(p), Instruments(delay=0)).run(
        T0 + 15 / LAM, Step(E0, t0=T0))


def _error_vs_eq18(res):
    """e(t) after the step against e0 (1 + λτ) e^{−λτ}, τ = t − t0: max deviation / e0."""
    t = res.t[:-1]
    e = res.signals["r"] - res.slide_position[:-1]
    after = t >= T0
    tau = t[after] - T0
    e_cf = E0 * (1 + LAM * tau) * np.exp(-LAM * tau)
    return float(np.max(np.abs(e[after] - e_cf)) / E0), e, after


@pytest.mark.parametrize("gain", ["fixed", "variable"])
def test_preset_gives_eq18_and_no_preset_does_not(gain):
    """K = η = 10 mV (fixed K, resp. the variable gain's η; the model is perfect, so the
    variable gain is η). With the preset the error follows eq. (18) within 5 % of e0 (the
    brief's bound; the sampled loop's own first-order deviation is ≤ 0.4 λT e0 = 1.2 %, see
    test_controllers, plus the switching chatter K K_u T²/Ĵ ≈ 0.6 nm). Without it, S(t0) =
    2Ĵλe0/l_p > 0 and K pushes the slide at K K_u/Ĵ until S reaches 0: the deviation is
    several times larger (the reaching phase of the issue; > 20 %, far outside 5 %), and
    the error overshoots (goes negative by > 10 % of e0), while with the preset it does
    not (e(t) ≥ −1 % e0: eq. (18) is monotone, 1 % for the chatter and the sampling)."""
    dev_on, e_on, after = _error_vs_eq18(_run(True, gain))
    dev_off, e_off, _ = _error_vs_eq18(_run(False, gain))
    assert dev_on <= 0.05
    assert dev_off > 0.2
    assert np.min(e_on[after]) >= -0.01 * E0
    assert np.min(e_off[after]) < -0.1 * E0
    # S = 0 at the sample of the jump with the preset (to rounding of Ĵ·(2λe) ~ 1e-4 N·m·s)
    res = _run(True, gain)
    k = int(np.flatnonzero(res.t[:-1] >= T0)[0])
    assert abs(res.signals["S"][k]) < 1e-12


def test_preset_without_jump_keeps_integrating():
    """A jump threshold above the step (1 mm > 1 µm): only the first sample presets (at rest,
    ∫e = 0), so the run equals the one without the preset to rounding."""
    on = _run(True, "fixed", preset_jump=1e-3)
    off = _run(False, "fixed")
    np.testing.assert_allclose(on.slide_position, off.slide_position, rtol=0, atol=1e-15)


def test_preset_states_and_layout():
    c = SlidingModeController(SMCParams(lam=LAM, j_hat=MECH.inertia, k_u=MECH.k_u,
                                        lead=MECH.lead, preset_integral=True))
    assert c.state_names[-2:] == ("r_prev", "preset_armed")
    x0 = c.initial_state(0.0)
    assert x0[-1] == 1.0 and x0[-2] == 0.0
    assert c.linearization_state(0.1)[-1] == 0.0
    off = SlidingModeController(SMCParams(lam=LAM, j_hat=MECH.inertia, k_u=MECH.k_u,
                                          lead=MECH.lead))
    assert "preset_armed" not in off.state_names
    assert c.describe()["preset_integral"] is True


@pytest.mark.parametrize(("kw", "match"), [({"preset_integral": "yes"}, "preset_integral"),
                                           ({"preset_jump": 0.0}, "preset_jump"),
                                           ({"preset_jump": float("nan")}, "preset_jump")])
def test_preset_params_rejected(kw, match):
    with pytest.raises(ValueError, match=match):
        SMCParams(lam=LAM, j_hat=MECH.inertia, k_u=MECH.k_u, lead=MECH.lead, **kw)


def test_registry_and_config_options():
    plant = reduced_order_model(MECH, NEGLIGIBLE)
    ctx = ControllerContext(plant, T=T, kalman=False)
    for kind in ("smc", "vgsmc"):
        c = build_controller(kind, {"preset_integral": True, "preset_jump": 2e-7}, ctx)
        assert isinstance(c, SlidingModeController)
        assert c.params.preset_integral and c.params.preset_jump == 2e-7
        assert not build_controller(kind, {}, ctx).params.preset_integral
    cfg = config_from_dict({"controller": {"kind": "smc", "K": 0.01, "preset_integral": True}})
    assert cfg.controller["preset_integral"] is True
    with pytest.raises(ConfigError, match=r"\[controller\].*preset_integral"):
        config_from_dict({"controller": {"kind": "smc", "preset_integral": 1}})
