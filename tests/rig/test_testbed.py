"""Tests for smcdesign.rig.testbed: the bundled rig config, controllers built from nominal values
only, the open-loop behaviour the config is calibrated to (paper Figs. 2 and 3), and
configuration errors."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from smcdesign.errors import ConfigError
from smcdesign.friction import LuGreParams
from smcdesign.rig import testbed as tbmod

T_RAMP, T_HOLD = 2.0, 0.5  # slow ramp (see _ramp_hold), then hold [s]


@pytest.fixture(scope="module")
def tb() -> tbmod.Testbed:
    return tbmod.Testbed.load()


@pytest.fixture(scope="module")
def tb0(tb) -> tbmod.Testbed:
    """The bundled rig without its [rig.effects]: the friction law's own calibration (the
    effects are tested in test_effects.py)."""
    from smcdesign.rig import RigEffects

    return dataclasses.replace(tb, effects=RigEffects.off())


@pytest.fixture(scope="module")
def cfg() -> dict[str, Any]:
    from smcdesign._core.tomlconfig import read_toml

    return read_toml(tbmod.default_testbed_path())


# --------------------------------------------------------------------------------------------
# the bundled config
# --------------------------------------------------------------------------------------------
def test_bundled_config_loads(tb, cfg):
    assert tb.T == cfg["rig"]["sample_time"] == 2e-4
    assert tb.mech.j_rot == cfg["rig"]["plant"]["j_rot"]
    assert tb.friction.asymmetric  # the direction bias of Fig. 2
    assert tb.friction.fs_negative < tb.friction.fs
    assert not tb.friction_hat.asymmetric  # the controller's hand estimate is symmetric
    assert tb.instruments.delay == 1
    assert tb.j_hat == pytest.approx(cfg["nominal"]["inertia"], rel=1e-15)


def test_former_testbed_file_still_loads_the_same_rig(tb0):
    """tests/data/legacy_testbed.toml is the former bundled testbed.toml (same numbers, but
    the Gaussian Stribeck curve, δ = 2 with vs = 0.02, and no [rig.effects]: a file with its
    own plant)."""
    old = tbmod.Testbed.load(Path(__file__).resolve().parents[1] / "data" / "legacy_testbed.toml")
    assert old.effects.is_off
    assert old == dataclasses.replace(tb0, friction=dataclasses.replace(tb0.friction, delta=2.0,
                                                                        vs=0.02))


def test_nominal_mechanics_have_the_nominal_inertia(tb):
    nm = tb.nominal_mech()
    assert nm.inertia == pytest.approx(tb.j_hat, rel=1e-12)
    assert nm.k_u == tb.k_u_hat
    assert tb.true_plant().name == "two_mass"
    assert tb.true_plant().friction.params == tb.friction  # the base law (modulated)
    assert tb.true_plant().actuator_gain == pytest.approx(tb.true_k_u, rel=1e-15)
    assert tb.true_plant().rigid_inertia == pytest.approx(tb.true_inertia, rel=1e-15)
    assert tb.nominal_plant().friction.params == tb.friction_hat


def test_controllers_are_built_from_nominal_values_only(tb):
    c = tb.smc()
    p = c.params
    assert p.j_hat == tb.j_hat != tb.mech.inertia
    assert p.friction.params == tb.friction_hat != tb.friction
    assert p.k_u == tb.k_u_hat
    assert (p.delay, p.u_max, p.T) == (tb.instruments.delay, tb.instruments.u_max, tb.T)
    assert p.kalman is not None and p.kalman.T == tb.T
    # the Kalman model is the nominal plant (nominal J_rot), not the true one
    from smcdesign.controllers import design_kalman

    kf_nom = design_kalman(tb.nominal_plant(), tb.T)
    kf_true = design_kalman(tb.true_plant(), tb.T)
    np.testing.assert_allclose(p.kalman.A, kf_nom.A, rtol=1e-12, atol=1e-14)
    assert not np.allclose(p.kalman.A, kf_true.A, rtol=1e-6, atol=0)
    pid = tb.pid(kp=1e4, feedforward=True)
    assert pid.params.friction.params == tb.friction_hat


def test_with_nominal_replaces_only_the_controller_side(tb):
    ident = LuGreParams(sigma0=29.0, sigma1=0.04, sigma2=0.004, fc=0.029, fs=0.039, vs=0.02)
    tb2 = tb.with_nominal(j_hat=7.0e-5, friction_hat=ident)
    assert tb2.j_hat == 7.0e-5 and tb2.friction_hat == ident
    assert tb2.mech == tb.mech and tb2.friction == tb.friction
    assert tb2.smc(kalman=False).params.friction.params == ident


# --------------------------------------------------------------------------------------------
# open loop (Figs. 2 and 3)
# --------------------------------------------------------------------------------------------
def _ramp_hold(tb, volts: float, t_ramp: float, t_hold: float, t_down: float = 0.0,
               t_rest: float = 0.0) -> np.ndarray:
    n = [int(round(d / tb.T)) for d in (t_ramp, t_hold, t_down, t_rest)]
    return np.concatenate([np.linspace(0.0, volts, n[0]), np.full(n[1], volts),
                           np.linspace(volts, 0.0, n[2]), np.zeros(n[3])])


def test_100mV_step_is_a_spring_like_sub_micrometre_displacement(tb0):
    """Fig. 3: 100 mV for 0.5 s then 0 V for 0.5 s. The slide moves forward by less than a
    micrometre (the linear spring 0.01 N·m / σ0 = 3.3e-4 rad is 0.27 µm; the LuGre creep
    (1 − σ0z/g) adds to it and the slide rings through its lightly damped flexure mode; the
    numbers of the config comment are checked in test_effects.py), comes to rest (speed
    < 1e-3 µm/s), and springs back part of the way when the input is removed."""
    tb = tb0
    n = int(round(0.5 / tb.T))
    res = tb.open_loop(np.concatenate([np.full(n, 0.1), np.zeros(n)]))
    x, v2 = res.slide_position, res.state("v2")
    assert 0.0 < x[n] < 1e-6
    assert np.max(x) < 1e-6
    assert abs(v2[n]) < 1e-9
    assert x[-1] < 0.75 * x[n]  # springs back > 25 %: not a plastic (sliding) displacement
    assert x[-1] > 0.0  # LuGre presliding is hysteretic: some displacement remains


def test_quasi_static_100mV_matches_lugre_presliding_closed_form(tb0):
    """A 0.5 s ramp to 100 mV, 0.5 s hold, 0.5 s ramp down, 0.5 s rest: slow against the
    105 Hz presliding mode and with creep speeds << vs, so g(v) ≈ Fs and the LuGre bristle
    law ż = θ̇(1 − σ0z/Fs) integrates in closed form. At rest the nut and flexure carry no
    force, so x2 = l_p θ:

        loading:   x_hold = l_p (Fs/σ0) (−ln(1 − u/Fs))
        unloading: Δx = −l_p (Fs⁻/σ0) ln(1 + u/Fs⁻)   (negative-side level Fs⁻ on the way back)

    Tolerances 2 % and 5 %: the neglected σ1ż + σ2v and Stribeck drop at the creep speed
    (~1e-3 rad/s = 0.05 vs) are O(1e-3) (measured 0.2 % and 0.7 %). It returns mostly:
    (x_hold − x_end)/x_hold = 74 % predicted."""
    tb = tb0
    volts = _ramp_hold(tb, 0.1, 0.5, 0.5, 0.5, 0.5)
    res = tb.open_loop(volts)
    n_hold = int(round(1.0 / tb.T))
    fr, lp = tb.friction, tb.mech.lead
    u = 0.1 * tb.mech.k_u
    x_hold = lp * fr.fs / fr.sigma0 * -math.log(1 - u / fr.fs)
    back = lp * fr.fs_negative / fr.sigma0 * math.log(1 + u / fr.fs_negative)
    assert res.slide_position[n_hold] == pytest.approx(x_hold, rel=0.02)
    assert res.slide_position[-1] == pytest.approx(x_hold - back, rel=0.05)
    assert res.slide_position[-1] < 0.35 * res.slide_position[n_hold]


def test_half_volt_step_slides(tb):
    """0.5 V > the 0.40 V breakaway of Fig. 2: gross sliding, hundreds of µm in 0.2 s
    (steady speed where Fc + σ2v = 0.05 N·m is ~4 mm/s; > 100 µm and still > 100 µm/s)."""
    res = tb.open_loop(np.full(int(round(0.2 / tb.T)), 0.5))
    assert res.slide_position[-1] > 100e-6
    assert res.state("v2")[-1] > 100e-6


@pytest.fixture(scope="module")
def ramps(tb0):
    """Slow ramps (2 s) to ±0.35 V, then 0.5 s hold (the friction law without the effects)."""
    tb = tb0
    return {s: tb.open_loop(_ramp_hold(tb, s * 0.35, T_RAMP, T_HOLD)) for s in (1, -1)}


def test_direction_bias_negative_slides_positive_sticks(tb0, ramps):
    """Fig. 2's direction bias: between the thresholds (0.28 V negative, 0.40 V positive),
    0.35 V slides backwards but sticks forwards.

    Ramped, not stepped: the thresholds are quasi-static ones, and a step overshoots through
    the underdamped presliding mode (a +0.35 V step breaks away on this rig). With the 2 s
    ramp the creep speed stays ~0.2 vs, where g has dropped by < 1 % of Fs.

    Forward: the LuGre creep displacement l_p(Fs/σ0)(−ln(1 − u/Fs)) = 2.2 µm, bound 3 µm,
    and the slide is at rest (< 1e-3 µm/s). Backward: > 100 µm, still moving > 100 µm/s."""
    pos, neg = ramps[1], ramps[-1]
    tb = tb0
    fr = tb.friction
    x_creep = tb.mech.lead * fr.fs / fr.sigma0 * -math.log(1 - 0.35 * tb.mech.k_u / fr.fs)
    assert x_creep < 3e-6
    assert 0.0 < pos.slide_position[-1] < 3e-6
    assert np.max(np.abs(pos.slide_position)) < 3e-6
    assert abs(pos.state("v2")[-1]) < 1e-9
    assert neg.slide_position[-1] < -100e-6
    assert neg.state("v2")[-1] < -100e-6


def test_open_loop_clips_to_dac_range(tb):
    res = tb.open_loop(np.full(50, 50.0))
    np.testing.assert_array_equal(res.signals["v_cmd"], tb.instruments.u_max)
    np.testing.assert_allclose(res.u, tb.true_k_u * tb.instruments.u_max)


# --------------------------------------------------------------------------------------------
# configuration errors
# --------------------------------------------------------------------------------------------
def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(v)


def _dump_toml(cfg: dict[str, Any]) -> str:
    """Minimal TOML writer for nested tables of scalars and lists (enough for default.toml)."""
    lines: list[str] = []

    def table(node: dict[str, Any], prefix: str) -> None:
        scalars = {k: v for k, v in node.items() if not isinstance(v, dict)}
        if prefix and (scalars or not any(isinstance(v, dict) for v in node.values())):
            lines.append(f"[{prefix}]")
        lines.extend(f"{k} = {_toml_value(v)}" for k, v in scalars.items())
        for k, v in node.items():
            if isinstance(v, dict):
                table(v, f"{prefix}.{k}" if prefix else k)

    table(cfg, "")
    return "\n".join(lines) + "\n"


def _write(tmp_path: Path, cfg: dict[str, Any]) -> Path:
    p = tmp_path / "rig.toml"
    p.write_text(_dump_toml(cfg), encoding="utf-8")
    return p


def _edit(cfg: dict[str, Any], key: str, value: Any) -> dict[str, Any]:
    """Deep copy with ``key`` ('a.b.c') set to ``value`` (or removed for ``...``)."""
    out = json.loads(json.dumps(cfg))
    *path, last = key.split(".")
    node = out
    for part in path:
        node = node[part]
    if value is ...:
        del node[last]
    else:
        node[last] = value
    return out


def test_dumped_config_round_trips(tmp_path, tb, cfg):
    assert tbmod.Testbed.load(_write(tmp_path, cfg)) == tb


@pytest.mark.parametrize(
    ("key", "value", "fragments"),
    [
        ("rig", 5, ["[rig] must be a table"]),
        ("rig.plant", 5, ["[rig.plant] must be a table"]),
        ("rig.plant.k_f", -1.0, ["[rig.plant]", "k_f"]),
        ("rig.plant.k_f", "stiff", ["[rig.plant]", "k_f"]),
        ("rig.plant.k_f", True, ["[rig.plant]", "k_f"]),
        ("rig.plant.k_rotor", 1.0, ["[rig.plant]", "k_rotor"]),
        ("rig.plant.kind", "ballscrew", ["[rig.plant]", "ballscrew"]),
        ("rig.plant.kind", ..., ["[rig.plant]", "kind"]),
        ("rig.friction.fs", 0.01, ["[rig.friction]", "fs"]),
        ("rig.friction.sigma0", ..., ["[rig.friction]", "sigma0"]),
        ("rig.friction.sigma0", "30", ["[rig.friction]", "sigma0"]),
        ("rig.friction.model", "coulomb", ["[rig.friction]", "coulomb"]),
        ("nominal.friction.sigma3", 1.0, ["[nominal.friction]", "sigma3"]),
        ("rig.instruments.delay", 2, ["[rig.instruments]", "delay"]),
        ("rig.instruments.delay", True, ["[rig.instruments]", "delay"]),
        ("rig.instruments.noise_std", -1e-9, ["[rig.instruments]", "noise_std"]),
        ("rig.instruments.gain", 1.0, ["[rig.instruments]", "gain"]),
        ("rig.instruments.seed", "abc", ["[rig.instruments]", "seed"]),
        ("rig.sample_time", 0.0, ["[rig]", "sample_time"]),
        ("rig.sample_time", True, ["[rig]", "sample_time"]),
        ("rig.sample_tme", 2e-4, ["[rig]", "sample_tme"]),
        ("nominal.inertia", "x", ["[nominal]", "inertia"]),
        ("nominal.k_u", -0.1, ["[nominal]", "k_u"]),
        ("nominal.kind", "linear_stage", ["[nominal]", "kind"]),
        ("controller.lam", -1.0, ["[controller]", "lam"]),
        ("controller.eta", -0.01, ["[controller]", "eta"]),
        ("controller.kalman_process_noise", 0.0, ["[controller]", "kalman_process_noise"]),
        ("controller.kalman", "false", ["[controller]", "kalman"]),
        ("controller.kind", 5, ["[controller]", "kind"]),
        ("controller.name", "my controller", ["[controller]", "name"]),
        ("controller.lamda", 150.0, ["[controller]", "lamda"]),
        ("samplng", {"T": 1.0}, ["unknown", "samplng"]),
        ("duration", True, ["duration"]),
        ("duration", 1e308, ["duration"]),
        ("seed", 1.5, ["seed"]),
        ("reference.kind", "ramp", ["[reference]", "ramp"]),
    ],
)
def test_config_errors_name_file_table_and_key(tmp_path, cfg, key, value, fragments):
    path = _write(tmp_path, _edit(cfg, key, value))
    with pytest.raises(ConfigError) as info:
        tbmod.Testbed.load(path)
    msg = str(info.value)
    assert str(path) in msg
    for frag in fragments:
        assert frag in msg, msg
    assert isinstance(info.value, ValueError)


def test_invalid_toml_and_missing_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[sampling\nT = 1\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="invalid TOML"):
        tbmod.Testbed.load(bad)
    with pytest.raises(ConfigError, match="not found"):
        tbmod.Testbed.load(tmp_path / "nope.toml")
