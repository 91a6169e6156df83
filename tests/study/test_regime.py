"""The regime map's model errors are what they say (closed form), and its headline is
generated from the numbers."""

from __future__ import annotations

import numpy as np
import pytest

from smcdesign.friction.lugre import LuGre
from smcdesign.rig import Testbed
from smcdesign.study.claims import _claims
from smcdesign.study.regime import _condition, _ideal, headline, scaled_friction, true_inertia


@pytest.fixture(scope="module")
def tb() -> Testbed:
    return Testbed.load()


@pytest.mark.parametrize("factor", [0.5, 1.5, 2.0])
def test_scaled_friction_scales_the_force_at_every_state(tb: Testbed, factor: float) -> None:
    """F̂ = factor × F exactly, also in presliding: the LuGre state z is invariant when σ0
    and g scale together, so the force along any velocity history scales by factor."""
    t = np.linspace(0.0, 0.2, 2001)
    w = 2e-3 * np.sin(2 * np.pi * 5 * t)  # screw speed [rad/s], through zero twice
    f = LuGre(tb.friction).simulate_velocity(t, w).force
    fs = LuGre(scaled_friction(tb.friction, factor)).simulate_velocity(t, w).force
    # rounding of the stiff integration only: 1e-9 of the force scale
    assert np.allclose(fs, factor * f, rtol=1e-6, atol=1e-9 * np.max(np.abs(f)))
    with pytest.raises(ValueError, match="factor"):
        scaled_friction(tb.friction, -1.0)


def test_conditions_change_only_the_swept_error(tb: Testbed) -> None:
    ideal = _ideal(tb)
    assert ideal.j_hat == pytest.approx(true_inertia(ideal), rel=1e-15)
    assert ideal.friction_hat == ideal.friction
    assert ideal.effects.is_off
    c = _condition(ideal, "inertia_ratio", 1.3, 0.5)
    assert c.j_hat == pytest.approx(1.3 * true_inertia(ideal), rel=1e-15)
    assert c.friction_hat == ideal.friction
    d = _condition(ideal, "drift_amplitude", 0.2, 0.5)
    assert d.effects.drift_amplitude == 0.2 and d.effects.drift_period == pytest.approx(2.0)
    assert d.j_hat == ideal.j_hat
    with pytest.raises(ValueError, match="unknown sweep"):
        _condition(ideal, "bogus", 1.0, 0.5)


def _doc(v: list[float], s: list[float], s2: list[float]) -> dict:
    runs = {c: {"rms_error_nm": list(x)} for c, x in (
        ("vgsmc", v), ("smc", s), ("smc2x", s2), ("vgsmc_bl", v), ("smc_bl", s))}
    return {"sweeps": {"friction_scale": {"levels": [0.5, 1.0, 2.0], "label": "F̂ / F",
                                          "runs": runs}}, "realistic": None}


def test_headline_names_the_levels_where_vgsmc_wins() -> None:
    lines = headline(_doc([1.0, 3.0, 2.0], [2.0, 1.0, 4.0], [1.0, 2.0, 1.0]))
    assert len(lines) == 1
    assert "at 0.5, 2 (rms VGSMC/SMC 0.50–3.00)" in lines[0]
    assert "2K beats K at 2 of 3 levels" in lines[0]


def test_claims_verdicts_follow_the_numbers() -> None:
    base = {"rms_error_nm": 5.0, "tracking_lag_s": 1e-4, "steady_state_error_nm": 1.0,
            "overshoot_pct": 2.0, "chatter_amplitude_V": 0.01, "chatter_frequency_hz": 800.0,
            "chatter_vibration_nm": 0.3, "chatter_tv_V_per_s": 50.0}
    m = {k: dict(base) for k in ("vgsmc_sine_1um_2hz", "smc_sine_1um_2hz",
                                 "smc2x_sine_1um_2hz", "vgsmc_step_1um", "vgsmc_step_2p5um",
                                 "smc_step_1um", "smc_step_2p5um")}
    extra = {"instruments": {"quantization_m": 1.24e-9}, "step_integral_preset": True}
    verdict = {c["claim"].split(" (")[0]: c["reproduced"] for c in _claims(m, extra)}
    assert list(verdict.values()) == ["yes", "yes", "yes", "no", "yes"]
    m["vgsmc_step_2p5um"] = dict(base, overshoot_pct=6.0, steady_state_error_nm=-6.0)
    m["smc_sine_1um_2hz"] = dict(base, rms_error_nm=7.0)
    m["vgsmc_sine_1um_2hz"] = dict(base, chatter_amplitude_V=0.02, chatter_vibration_nm=2.0)
    out = [c["reproduced"] for c in _claims(m, extra)]
    # chatter: band twice the conventional's; steps: 6 % > 5 %, 6 nm > 5 nm; SMC 40 % worse;
    # 2K (5 nm) now beats K (7 nm) by more than 20 %
    assert out == ["no", "no", "no", "yes", "no"]
