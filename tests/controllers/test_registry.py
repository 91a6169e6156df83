"""Tests for smcdesign.controllers.registry: the registry builds the same controllers as the
testbed's hand-written constructors, from the nominal plant only; rejects unknown kinds,
unknown option keys and options of the wrong type by name; and builds for a plant that is not
a ball screw (a linear motor stage, transmission 1)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from smcdesign.controllers import (
    CONTROLLERS,
    ControllerContext,
    DiscreteController,
    FirstDifference,
    KalmanFrontEnd,
    PIDController,
    SlidingModeController,
    build_controller,
    controller_options,
)
from smcdesign.friction import LuGreParams
from smcdesign.plants import linear_stage
from smcdesign.rig import testbed as tbmod
from smcdesign.sim import ClosedLoop, Instruments
from smcdesign.sim.references import Step

STAGE_FRICTION = LuGreParams(sigma0=2e6, sigma1=900.0, sigma2=40.0, fc=3.0, fs=4.0, vs=2e-3)


@pytest.fixture(scope="module")
def tb() -> tbmod.Testbed:
    return tbmod.Testbed.load()


@pytest.fixture(scope="module")
def ctx(tb: tbmod.Testbed) -> ControllerContext:
    """The context the testbed's controllers are built from: nominal plant, T, delay and DAC
    limit of the instruments, the design defaults."""
    return ControllerContext.from_design(
        tb.nominal_plant(), tb.T, delay=tb.instruments.delay, u_max=tb.instruments.u_max,
        design=tb.design)


@pytest.fixture(scope="module")
def stage():
    return linear_stage(mass=2.5, friction=STAGE_FRICTION, force_constant=8.0)


#: Spread of random controller states per state name (typical magnitudes of a 1 µm move,
#: several times larger, so that S, the gain and the saturation take every branch).
_SCALE = {"theta_prev": 1e-3, "omega_prev": 0.05, "e_int": 1e-5, "u1": 0.03, "u2": 0.03,
          "u3": 0.03, "um_prev": 0.03, "f_prev": 0.03, "y_prev": 1e-6, "ed_f": 1e-5}


def _random_inputs(c: DiscreteController, rng: np.random.Generator, n: int = 40):
    scale = np.array([_SCALE.get(s, 5e-4 if s.startswith("z_hat") else 1e-6)
                      for s in c.state_names])
    for _ in range(n):
        y0 = rng.normal(0.0, 1e-6)
        xc = c.initial_state(y0) + rng.normal(0.0, 1.0, c.nc) * scale
        y = y0 + rng.normal(0.0, 2e-8)
        ref = rng.normal(0.0, [1e-6, 1e-5, 1e-4])
        yield xc, y, ref


def _assert_same_controller(a: DiscreteController, b: DiscreteController) -> None:
    """Same type, name, layout, rest and linearisation states, description, and the same
    step (next state, command, logs) on random inputs.

    Tolerance 1e-15 relative, atol 0: both controllers are built by the same code from the
    same numbers except one, Ĵ, which the registry reads from the nominal plant
    (``rigid_inertia`` = j_rot + (m1 + m2) l_p², j_rot itself derived from the testbed's
    j_hat) and the testbed from j_hat directly; the round trip can cost one ulp. For the
    bundled values it is exact (checked below), and the steps are in fact bitwise equal.
    """
    assert type(a) is type(b)
    assert a.name == b.name
    assert a.state_names == b.state_names
    assert a.log_names == b.log_names
    assert a.T == b.T
    np.testing.assert_array_equal(a.initial_state(3e-6), b.initial_state(3e-6))
    np.testing.assert_array_equal(a.linearization_state(1e-9), b.linearization_state(1e-9))
    assert a.describe() == b.describe()
    rng = np.random.default_rng(11)
    n_inside = 0
    for xc, y, ref in _random_inputs(a, rng):
        xa, va, la = a.step(xc, y, ref)
        xb, vb, lb = b.step(xc, y, ref)
        np.testing.assert_allclose(va, vb, rtol=1e-15, atol=0.0)
        np.testing.assert_allclose(xa, xb, rtol=1e-15, atol=0.0)
        np.testing.assert_allclose(la, lb, rtol=1e-15, atol=0.0)
        n_inside += abs(va) < 10.0
    assert n_inside >= 10  # the law was exercised, not only the DAC clip


def test_nominal_plant_carries_the_testbed_nominal_values(tb):
    """What the registry reads from the nominal plant is what the testbed passes by hand
    (bitwise for the bundled values; see _assert_same_controller)."""
    plant = tb.nominal_plant()
    assert plant.rigid_inertia == tb.j_hat
    assert plant.actuator_gain == tb.k_u_hat
    assert plant.transmission == tb.mech.lead
    assert plant.friction is not None and plant.friction.params == tb.friction_hat


CASES = [
    ("vgsmc", {}, {"gain": "variable"}),
    ("vgsmc", {"pairing": "literal"}, {"gain": "variable", "pairing": "literal"}),
    ("vgsmc", {"kalman": False, "K_max": 0.5, "eta": 0.02},
     {"kalman": False, "K_max": 0.5, "eta": 0.02}),
    ("vgsmc", {"disturbance_noise": 1e-4, "lam": 120.0, "phi": 0.3, "name": "vg_ds"},
     {"disturbance_noise": 1e-4, "lam": 120.0, "phi": 0.3, "name": "vg_ds"}),
    ("vgsmc", {"kalman": True, "disturbance_noise": 0.0}, {"disturbance_noise": 0.0}),
    ("smc", {"K": 0.05}, {"gain": "fixed", "K": 0.05}),
    ("smc", {"K": 0.05, "kalman": False, "phi": 0.3}, {"gain": "fixed", "K": 0.05,
                                                        "kalman": False, "phi": 0.3}),
]


@pytest.mark.parametrize(("kind", "options", "testbed_kw"), CASES)
def test_smc_kinds_equal_testbed_constructors(tb, ctx, kind, options, testbed_kw):
    """build_controller(kind, options, ctx) == tb.smc(**testbed_kw), step by step."""
    c = build_controller(kind, options, ctx)
    assert isinstance(c, SlidingModeController)
    _assert_same_controller(c, tb.smc(**testbed_kw))


def test_vgsmc_default_is_the_causal_variable_gain_with_kalman(ctx):
    c = build_controller("vgsmc", {}, ctx)
    assert isinstance(c, SlidingModeController)
    assert c.params.gain == "variable" and c.params.pairing == "causal"
    assert isinstance(c.front_end, KalmanFrontEnd)
    assert c.name == "vgsmc"
    c = build_controller("vgsmc", {"kalman": False}, ctx)
    assert isinstance(c, SlidingModeController)
    assert isinstance(c.front_end, FirstDifference)


@pytest.mark.parametrize(
    ("options", "args", "kwargs"),
    [
        ({"kp": 1e4, "ki": 1e5, "kd": 10.0, "tf": 1e-3}, (1e4, 1e5, 10.0, 1e-3), {}),
        ({"kp": 2e4, "feedforward": True}, (2e4,), {"feedforward": True}),
        ({"kp": np.float64(2e4), "kd": np.int64(5)}, (2e4, 0.0, 5.0), {}),
    ],
)
def test_pid_kind_equals_testbed_constructor(tb, ctx, options, args, kwargs):
    c = build_controller("pid", options, ctx)
    assert isinstance(c, PIDController)
    _assert_same_controller(c, tb.pid(*args, **kwargs))


def test_registry_lists_the_paper_controllers():
    assert {"vgsmc", "smc", "pid"} <= set(CONTROLLERS)
    assert "pairing" in {o.name for o in controller_options("vgsmc")}
    assert "K" in {o.name for o in controller_options("smc")}
    assert "kp" in {o.name for o in controller_options("pid")}


# --------------------------------------------------------------------------------------------
# errors
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["VGSMC", "vgsmc ", "lqr", "", None, 3])
def test_unknown_kind_lists_the_known_ones(ctx, kind):
    with pytest.raises(ValueError, match=r"unknown controller kind .*known kinds: pid, smc, "
                                         r"vgsmc"):
        build_controller(kind, {}, ctx)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("kind", "options", "key"),
    [
        ("vgsmc", {"Kmax": 1.0}, "'Kmax'"),
        ("vgsmc", {"K": 0.05}, "'K'"),  # a fixed gain is the "smc" kind's
        ("vgsmc", {"gain": "fixed"}, "'gain'"),  # the kind says it
        ("smc", {"pairing": "causal"}, "'pairing'"),
        ("smc", {"k": 0.05}, "'k'"),
        ("pid", {"kp": 1e4, "Kp": 1e4}, "'Kp'"),
        ("pid", {"kp": 1e4, "lam": 150.0}, "'lam'"),
        ("vgsmc", {1: 2.0}, "1"),
    ],
)
def test_unknown_option_names_key_and_allowed(ctx, kind, options, key):
    allowed = ", ".join(sorted(o.name for o in controller_options(kind)))
    with pytest.raises(ValueError) as info:
        build_controller(kind, options, ctx)
    msg = str(info.value)
    assert f"controller kind {kind!r}: unknown option {key};" in msg
    assert msg.endswith(f"allowed options: {allowed}")


@pytest.mark.parametrize(
    ("kind", "options", "name"),
    [
        ("vgsmc", {"lam": True}, "lam"),  # bool where a number belongs
        ("vgsmc", {"lam": "150"}, "lam"),
        ("vgsmc", {"eta": [0.01]}, "eta"),
        ("vgsmc", {"K_max": "1"}, "K_max"),
        ("vgsmc", {"kalman": "yes"}, "kalman"),  # a string where a bool belongs
        ("vgsmc", {"kalman": 1}, "kalman"),
        ("vgsmc", {"pairing": 1}, "pairing"),
        ("vgsmc", {"pairing": "exact"}, "pairing"),
        ("vgsmc", {"pairing": None}, "pairing"),
        ("vgsmc", {"disturbance_noise": False}, "disturbance_noise"),
        ("vgsmc", {"name": 3}, "name"),
        ("smc", {"K": None}, "K"),
        ("smc", {"K": np.bool_(True)}, "K"),
        ("pid", {"kp": True}, "kp"),
        ("pid", {"kp": 1e4, "feedforward": "no"}, "feedforward"),
        ("pid", {"kp": 1e4, "tf": None}, "tf"),
    ],
)
def test_wrong_type_names_the_option(ctx, kind, options, name):
    with pytest.raises(ValueError, match=rf"controller kind '{kind}': option '{name}' must"):
        build_controller(kind, options, ctx)


@pytest.mark.parametrize(
    ("kind", "options", "match"),
    [
        ("vgsmc", {"lam": -1.0}, r"'vgsmc': lam must be > 0 \[1/s\]"),
        ("vgsmc", {"eta": float("nan")}, "eta"),
        ("vgsmc", {"K_max": 0.0}, "K_max"),
        ("vgsmc", {"disturbance_noise": -1e-4}, "disturbance_noise"),
        ("smc", {"K": -0.1}, r"'smc': K must be >= 0"),
        ("smc", {"phi": float("inf")}, "phi"),
        ("pid", {"kp": 0.0}, r"'pid': kp must be > 0"),
        ("pid", {}, "missing required option 'kp'"),
    ],
)
def test_out_of_range_or_missing_options_are_named(ctx, kind, options, match):
    with pytest.raises(ValueError, match=match):
        build_controller(kind, options, ctx)


def test_options_must_be_a_mapping_and_context_a_context(tb, ctx):
    with pytest.raises(ValueError, match="options must be a mapping"):
        build_controller("vgsmc", [("eta", 0.01)], ctx)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="ControllerContext"):
        build_controller("vgsmc", {}, tb)  # type: ignore[arg-type]


def test_feedforward_needs_nominal_friction():
    ctx = ControllerContext(linear_stage(mass=2.5, force_constant=8.0), 2e-4)
    with pytest.raises(ValueError, match="feedforward"):
        build_controller("pid", {"kp": 1e4, "feedforward": True}, ctx)
    pid = build_controller("pid", {"kp": 1e4}, ctx)
    assert isinstance(pid, PIDController) and pid.friction_observer.model is None
    smc = build_controller("vgsmc", {}, ctx)
    assert isinstance(smc, SlidingModeController) and smc.params.friction is None


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"T": 0.0}, "T"),
        ({"T": True}, "T"),
        ({"delay": 2}, "delay"),
        ({"delay": True}, "delay"),
        ({"u_max": 0.0}, "u_max"),
        ({"lam": 0.0}, "lam"),
        ({"eta": -0.01}, "eta"),
        ({"phi": float("nan")}, "phi"),
        ({"kalman": "yes"}, "kalman"),
        ({"kalman_process_noise": 0.0}, "kalman_process_noise"),
        ({"kalman_measurement_noise": -1e-9}, "kalman_measurement_noise"),
        ({"kalman_disturbance_noise": -1.0}, "kalman_disturbance_noise"),
    ],
)
def test_context_rejects_bad_values(tb, kw, match):
    base = {"nominal_plant": tb.nominal_plant(), "T": tb.T}
    base.update(kw)
    with pytest.raises(ValueError, match=match):
        ControllerContext(**base)


def test_context_needs_a_plant_model(tb):
    with pytest.raises(ValueError, match="nominal_plant must be a PlantModel"):
        ControllerContext(tb.mech, tb.T)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="lacks"):
        ControllerContext.from_design(tb.nominal_plant(), tb.T, design=tb.instruments)


def test_context_u_max_defaults_to_the_plants(stage):
    assert ControllerContext(stage, 2e-4).u_max == stage.u_max
    assert ControllerContext(stage, 2e-4, u_max=5.0).dac_limit == 5.0
    # a config's "no disturbance state" may be written as None
    ctx = ControllerContext(stage, 2e-4, kalman_disturbance_noise=None)  # type: ignore[arg-type]
    assert ctx.kalman_disturbance_noise == 0.0


# --------------------------------------------------------------------------------------------
# a plant that is not a ball screw: linear motor, transmission 1
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("kalman", [True, False])
@pytest.mark.parametrize(
    ("kind", "options"),
    [("vgsmc", {}), ("vgsmc", {"pairing": "literal"}), ("smc", {"K": 0.05}),
     ("pid", {"kp": 2e5, "kd": 500.0, "feedforward": True})],
)
def test_linear_stage_builds_and_steps(stage, kind, options, kalman):
    """The declared quantities of the linear stage are what the controller uses (mass, force
    constant, transmission 1, its friction); at rest the command is 0 and random steps are
    finite."""
    ctx = ControllerContext(stage, T=2e-4, delay=1, u_max=10.0, kalman=kalman)
    c: Any = build_controller(kind, options, ctx)
    p = c.params
    assert p.lead == 1.0 and p.k_u == 8.0
    assert p.friction is not None and p.friction.params == STAGE_FRICTION
    if kind != "pid":
        assert p.j_hat == 2.5
        assert isinstance(c.front_end, KalmanFrontEnd if kalman else FirstDifference)
        if kalman:
            assert p.kalman.states == ("x", "v")
    x0 = c.initial_state(2e-6)
    xn, v, _ = c.step(x0, 2e-6, [2e-6, 0.0, 0.0])
    assert v == 0.0
    np.testing.assert_array_equal(xn, x0)  # rest is a fixed point
    for xc, y, ref in _random_inputs(c, np.random.default_rng(5), 20):
        xn, v, log = c.step(xc, y, ref)
        assert np.all(np.isfinite(xn)) and np.isfinite(v) and np.all(np.isfinite(log))
        assert abs(v) <= 10.0


@pytest.mark.parametrize("kalman", [True, False])
def test_linear_stage_vgsmc_tracks_a_step(stage, kalman):
    """Closed loop on the stage (nominal = true here, 1 nm quantization, delay 1): a 1 µm
    step settles; RMS error over the last 40 ms < 50 nm (measured 5–6 nm), the command stays
    well inside the DAC range (measured 0.26 V)."""
    ctx = ControllerContext(stage, T=2e-4, kalman=kalman, kalman_process_noise=0.3)
    c = build_controller("vgsmc", {}, ctx)
    res = ClosedLoop(stage, c, Instruments(quantization=1e-9, delay=1)).run(0.2, Step(1e-6))
    e = 1e-6 - res.slide_position
    assert np.sqrt(np.mean(e[-200:] ** 2)) < 0.05e-6
    assert np.max(np.abs(res.signals["v_cmd"])) < 5.0
