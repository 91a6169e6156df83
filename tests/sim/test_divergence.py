"""Hardening of the engines: divergence guard, bounded cost, references a loop can represent,
zero Coulomb friction (API and CLI).

Every engine checks its whole trajectory after the compiled run (no per-sample Python) and
raises :class:`NonFiniteStateError` naming the first offending step: a non-finite state, a
drive speed or measured position beyond its physical bound, a runaway command, or a loop that
has lost control (a full-scale relay at the DAC: the controllers clip their own command, so
absurd gains do not run away in the states).
"""

from __future__ import annotations

import math
import re
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from smcdesign import rig
from smcdesign.cli import main
from smcdesign.controllers import PIDController, PIDParams
from smcdesign.controllers.registry import ControllerContext, build_controller
from smcdesign.errors import ModelError, NonFiniteStateError
from smcdesign.friction import LuGreParams
from smcdesign.plants import BallScrewParams, reduced_order_model, two_mass_model
from smcdesign.sim import ClosedLoop, Instruments, Simulator, SubstepWarning, integrators
from smcdesign.sim.references import Sequence, Sine, Step, check_sampling, reference_from_dict

T = 2e-4
#: "... at step k (t = t_k s)": every divergence message names the step and its time.
STEP = re.compile(r"at step (\d+) \(t = ([0-9.e+-]+) s")

#: The diverging loops of the issue, as registry kinds and options.
DIVERGING = [
    pytest.param("pid", {"kp": 1e300}, id="pid-kp1e300"),
    pytest.param("pid", {"kp": 1e9, "kd": 1e7}, id="pid-kp1e9-kd1e7"),
    pytest.param("smc", {"lam": 1e12, "K": 1e9}, id="smc-lam1e12-K1e9"),
    pytest.param("vgsmc", {"lam": 1e12, "K_max": 1e9}, id="vgsmc-lam1e12"),
]


@pytest.fixture(scope="module")
def tb() -> rig.Testbed:
    return rig.Testbed.load()


@pytest.fixture(scope="module")
def ctx(tb: rig.Testbed) -> ControllerContext:
    return ControllerContext.from_design(tb.nominal_plant(), tb.T, delay=tb.instruments.delay,
                                         u_max=tb.instruments.u_max, design=tb.design)


def named_step(exc: BaseException, T_s: float = T) -> int:
    """The step k a divergence message names, checked against its time t_k = k T."""
    m = STEP.search(str(exc))
    assert m, str(exc)
    k = int(m.group(1))
    assert float(m.group(2)) == pytest.approx(k * T_s, abs=1e-12)
    return k


# --------------------------------------------------------------------------------------------
# diverging loops through the API
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("kind", "options"), DIVERGING)
def test_diverging_loop_raises_naming_the_step(tb, ctx, kind, options):
    ctrl = build_controller(kind, options, ctx)
    loop = ClosedLoop(tb.true_plant(), ctrl, tb.instruments)
    with pytest.raises(NonFiniteStateError, match="lost control") as info:
        loop.run(0.2, Sine(1e-6, 2.0))
    k = named_step(info.value)
    assert k <= 5  # saturated from the first samples on
    assert "±10 V" in str(info.value) and "relay" in str(info.value)
    assert "\n" not in str(info.value)


def test_the_named_step_is_where_the_relay_began(tb, ctx):
    """With the check off the run returns: the DAC command is at ±u_max from the named step
    on, for longer than relay_time, switching sign; before it, not."""
    ctrl = build_controller("pid", {"kp": 1e9, "kd": 1e7}, ctx)
    loop = ClosedLoop(tb.true_plant(), ctrl, tb.instruments)
    with pytest.raises(NonFiniteStateError) as info:
        loop.run(0.2, Sine(1e-6, 2.0))
    k = named_step(info.value)
    free = ClosedLoop(tb.true_plant(), ctrl, tb.instruments, relay_time=math.inf)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SubstepWarning)
        v = free.run(0.2, Sine(1e-6, 2.0)).signals["v_cmd"]
    n = int(round(loop.relay_time / T))
    stretch = v[k : k + n]
    assert np.all(np.abs(stretch) == tb.instruments.u_max)
    assert np.count_nonzero(np.diff(stretch)) >= 4
    assert k == 0 or abs(v[k - 1]) < tb.instruments.u_max


def test_a_working_loop_passes_the_guard(tb):
    res = tb.run(tb.smc(), Sine(1e-6, 2.0), 0.2)
    assert np.all(np.isfinite(res.x))


def test_a_short_saturated_transient_is_not_a_relay():
    """A saturated transient (here 40 ms of a huge gain on a 1 µm step) is below relay_time:
    the loop runs (the existing DAC-saturation test relies on it)."""
    plant = reduced_order_model(BallScrewParams(), LuGreParams(
        sigma0=1e-9, sigma1=0.0, sigma2=0.0, fc=1e-12, fs=1e-12, vs=1.0))
    ctrl = PIDController(PIDParams(kp=1e9, u_max=10.0, T=T))
    res = ClosedLoop(plant, ctrl, Instruments(u_max=2.0, delay=0)).run(
        n_steps=200, reference=Step(1e-6))
    assert np.max(np.abs(res.signals["v_cmd"])) == pytest.approx(2.0)


def test_runaway_command_before_the_dac(tb):
    """A controller whose own limit is far above the DAC's: its demand (1e300 V/m times a
    nanometre error) is beyond command_bound = 1000 x the DAC limit at the first step with an
    error."""
    ctrl = PIDController(PIDParams(kp=1e300, u_max=1e300, T=T))
    loop = ClosedLoop(tb.true_plant(), ctrl, tb.instruments)
    assert loop.command_bound == 1e3 * tb.instruments.u_max
    with pytest.raises(NonFiniteStateError, match=r"controller command \(before the DAC\) "
                       r"ran away at step \d+") as info:
        loop.run(0.05, Sine(1e-6, 2.0))
    assert named_step(info.value) <= 2


def test_position_bound_names_the_first_sample_beyond_it(tb):
    loop = ClosedLoop(tb.true_plant(), tb.smc(), tb.instruments, position_bound=5e-7)
    ref = Sine(1e-6, 2.0)
    with pytest.raises(NonFiniteStateError, match="measured position ran away") as info:
        loop.run(0.2, ref)
    k = named_step(info.value)
    pos = tb.run(tb.smc(), ref, 0.2).slide_position
    assert k == int(np.flatnonzero(np.abs(pos) > 5e-7)[0])
    assert "position_bound" in str(info.value)


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"position_bound": 0.0}, "position_bound"),
        ({"command_bound": -1.0}, "command_bound"),
        ({"reference_bound": math.nan}, "reference_bound"),
        ({"relay_time": "long"}, "relay_time"),
        ({"substeps": 10**6}, r"substeps must be an integer in \[1, 4096\]"),
    ],
)
def test_bad_guard_arguments(tb, kw, match):
    with pytest.raises(ValueError, match=match):
        ClosedLoop(tb.true_plant(), tb.smc(), tb.instruments, **kw)


# --------------------------------------------------------------------------------------------
# the open-loop engine
# --------------------------------------------------------------------------------------------
def test_runaway_speed_is_the_first_offending_sample(testbed_friction):
    """An unstable fixed step (h·|λ_nut| ≈ 2500): the screw speed is 7e35 rad/s at step 2,
    beyond 10 x the steady speed at the actuator limit, before any state overflows."""
    stiff = two_mass_model(BallScrewParams(k_nut=1e14), testbed_friction)
    sim = Simulator(stiff, T, 1, refine=False)
    with pytest.raises(NonFiniteStateError, match=r"state 'omega' ran away at step 2 ") as info:
        sim.simulate(np.full(200, 0.01))
    assert named_step(info.value) == 2
    w_max, why = integrators.runaway_speed(stiff, 1.0, 200 * T)
    assert f"±{w_max:.6g} rad/s" in str(info.value) and why in str(info.value)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SubstepWarning)
        r = sim.simulate(np.full(1, 0.01))  # one sample fewer: within the bounds
    assert np.all(np.isfinite(r.x))


def test_open_loop_position_bound(reduced):
    u = np.full(500, 1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SubstepWarning)
        pos = Simulator(reduced, T, position_bound=math.inf).simulate(u).slide_position
        with pytest.raises(NonFiniteStateError, match="measured position ran away") as info:
            Simulator(reduced, T, position_bound=1e-3).simulate(u)
    assert named_step(info.value) == int(np.flatnonzero(np.abs(pos) > 1e-3)[0])


def test_runaway_speed_fallback_without_viscous_friction():
    """σ2 = 0: the steady speed is infinite; the bound is 10 x the speed a free drive
    reaches in the run at full torque."""
    plant = reduced_order_model(friction=LuGreParams(sigma0=30.0, sigma1=0.04, sigma2=0.0,
                                                     fc=0.03, fs=0.04, vs=0.02))
    w, why = integrators.runaway_speed(plant, 1.0, 0.5)
    assert w == pytest.approx(10 * 1.0 * 0.5 / plant.drive_inertia)
    assert "free drive" in why
    w0, why0 = integrators.runaway_speed(plant, 1.0, 0.5, initial_speed=-1e6)
    assert w0 == 1e7 and "initial speed" in why0
    w_ss, why_ss = integrators.runaway_speed(reduced_order_model(friction=LuGreParams(
        sigma0=30.0, sigma1=0.04, sigma2=0.004, fc=0.03, fs=0.04, vs=0.02)), 1.0, 0.5)
    assert w_ss == pytest.approx(10 * (1.0 - 0.03) / 0.004)
    assert "steady speed" in why_ss


def test_huge_input_fails_fast(tb):
    """1e10 N·m (1e10 x the actuator range) once ran for more than 300 s: now refused before
    anything is built, naming the index and value."""
    sim = Simulator(tb.true_plant(), tb.T)
    t0 = time.perf_counter()
    with pytest.raises(ModelError, match=r"u\[0\] = 1e\+10 N·m is beyond 100 x the actuator "
                       r"range") as info:
        sim.simulate(np.full(5, 1e10))
    assert time.perf_counter() - t0 < 2.0
    assert "cannot produce it" in str(info.value)
    u = np.zeros(10)
    u[7] = -150.0
    with pytest.raises(ModelError, match=r"u\[7\] = -150"):
        sim.simulate(u)


def test_inputs_within_range_still_run(tb):
    """10 N·m (10 x the range) runs, with a bounded substep count."""
    r = Simulator(tb.true_plant(), tb.T).simulate(np.full(5, 10.0))
    assert r.substeps is not None and r.substeps <= integrators.MAX_SUBSTEPS
    assert np.all(np.isfinite(r.x))


def test_run_cost_is_capped_before_building(monkeypatch, reduced, tb):
    monkeypatch.setattr(integrators, "MAX_RUN_SUBSTEPS", 1000)
    sim = Simulator(reduced, T, 6)
    with pytest.raises(ModelError, match=r"200 samples x 6 RK4 substeps = 1\.2e\+03 "
                       r"substeps, beyond the limit of 1e\+03 \(MAX_RUN_SUBSTEPS\)"):
        sim.simulate(np.zeros(200))
    assert sim._runs == {}  # nothing was built
    sim.simulate(np.zeros(100))
    loop = tb.closed_loop(tb.smc())
    with pytest.raises(ModelError, match="this closed-loop run would cost 1000 samples"):
        loop.run(n_steps=1000)


def test_explicit_substeps_are_bounded(reduced):
    with pytest.raises(ValueError, match=r"substeps must be <= 4096"):
        Simulator(reduced, T, 5000)


def test_closed_loop_substeps_are_bounded(tb):
    """The DAC bounds the loop's torque, so its worst-case substeps (the guard's re-run) are
    those of the actuator limit and the speed rule's count is at most that; even a degenerate
    friction set (tiny Coulomb level and Stribeck velocity) stays within the caps, base and
    refined."""
    loop = tb.closed_loop(tb.smc())
    assert loop.substeps_worst == integrators.default_substeps(tb.true_plant(), tb.T)
    assert loop.substeps <= loop.substeps_worst
    for n in (loop.substeps, loop.substeps_worst):
        levels = loop.levels_for(n)
        assert levels is not None
        assert n * 2**levels <= integrators.MAX_REFINED_SUBSTEPS
    degenerate = two_mass_model(tb.mech, LuGreParams(sigma0=1e6, sigma1=0.04, sigma2=1e-9,
                                                     fc=1e-300, fs=0.04, vs=1e-9))
    n = integrators.default_substeps(degenerate, tb.T)
    assert n == integrators.MAX_SUBSTEPS
    levels = integrators.refine_levels(degenerate, tb.T, n, 1.0)
    assert n * 2**levels <= integrators.MAX_REFINED_SUBSTEPS


# --------------------------------------------------------------------------------------------
# references
# --------------------------------------------------------------------------------------------
def test_reference_above_nyquist_is_refused(tb):
    ghz = reference_from_dict({"kind": "sine", "amplitude": 1e-6, "frequency_hz": 1e9})
    assert ghz.frequencies() == (("frequency_hz", 1e9),)  # the class knows no sample time
    with pytest.raises(ValueError, match=r"reference \(sine\) frequency_hz = 1e\+09 Hz is at "
                       r"or above the Nyquist frequency 1/\(2T\) = 2500 Hz"):
        tb.run(tb.smc(), ghz, 0.01)
    with pytest.raises(ValueError, match="Nyquist"):
        check_sampling(Sine(1e-6, 2500.0), T)  # exactly at Nyquist
    check_sampling(Sine(1e-6, 2499.0), T)
    seq = Sequence([(0.0, Step(1e-6)), (0.1, Sine(1e-6, 3e3))])
    with pytest.raises(ValueError, match=r"segments\[1\]\.frequency_hz = 3000 Hz"):
        check_sampling(seq, T)


def test_reference_amplitude_beyond_physical_is_refused(tb):
    huge = reference_from_dict({"kind": "sine", "amplitude": 1e300, "frequency_hz": 2.0})
    with pytest.raises(ValueError, match=r"reference r = [0-9.e+]+ m at sample 1 \(t = 0\.0002 "
                       r"s\) is beyond ±1000 m"):
        tb.run(tb.smc(), huge, 0.01)
    with pytest.raises(ValueError, match=r"reference is not finite at sample 0 .*r_dot"):
        tb.run(tb.smc(), Sine(1e308, 2.0), 0.01)


# --------------------------------------------------------------------------------------------
# zero Coulomb friction: refused by the dynamic model (LuGreParams keeps it as a static map)
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("field", ["fc", "fc_neg"])
def test_zero_coulomb_friction_is_refused_by_the_plant(tb, field):
    kw = {"fc_neg": 0.0} if field == "fc_neg" else {"fc": 0.0, "fc_neg": 0.0}
    params = LuGreParams(**{**tb.friction.to_dict(), **kw})
    with pytest.raises(ModelError, match=rf"{field} = 0 cannot be simulated: .*unbounded"):
        two_mass_model(tb.mech, params)


# --------------------------------------------------------------------------------------------
# through the CLI: one line naming the step, exit 2, no CSV
# --------------------------------------------------------------------------------------------
def _toml_value(v: object) -> str:
    return repr(v) if isinstance(v, float) else str(v)


def _run_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str], body: str) -> tuple[int, str,
                                                                                     Path]:
    cfg = tmp_path / "run.toml"
    cfg.write_text(body)
    out = tmp_path / "run.csv"
    rc = main(["simulate", "--config", str(cfg), "--out", str(out)])
    return rc, capsys.readouterr().err, out


@pytest.mark.parametrize(("kind", "options"), DIVERGING[:3])
def test_cli_diverging_controller_exits_2_naming_the_step(tmp_path, capsys, kind, options):
    lines = "".join(f"{k} = {_toml_value(v)}\n" for k, v in options.items())
    rc, err, out = _run_cli(tmp_path, capsys,
                            f'duration = 0.2\n[controller]\nkind = "{kind}"\n{lines}')
    assert rc == 2
    assert err.count("\n") == 1, err
    assert err.startswith("smcdesign simulate: error: the loop lost control at step")
    named_step(RuntimeError(err))
    assert not out.exists()


def test_cli_ghz_reference_exits_2(tmp_path, capsys):
    rc, err, out = _run_cli(tmp_path, capsys, 'duration = 0.01\n[reference]\nkind = "sine"\n'
                                              'amplitude = 1e-6\nfrequency_hz = 1e9\n')
    assert rc == 2 and "Nyquist" in err and err.count("\n") == 1
    assert not out.exists()


def test_cli_zero_coulomb_friction_exits_2(tmp_path, capsys):
    rc, err, out = _run_cli(tmp_path, capsys, (
        "duration = 0.01\n[rig.friction]\nmodel = \"lugre\"\nsigma0 = 30.0\nsigma1 = 0.04\n"
        "sigma2 = 0.004\nfc = 0.0\nfs = 0.04\nvs = 0.02\n"))
    assert rc == 2 and "[rig.friction]" in err and "fc = 0 cannot be simulated" in err
    assert not out.exists()
