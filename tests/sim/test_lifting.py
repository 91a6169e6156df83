"""Tests for smcdesign.sim.lifting: a controller's numbers as graph inputs.

The references are the controllers' own (unlifted) step functions, evaluated numerically by
``DiscreteController.step`` — a different CasADi function than the lifted one — and, for the
loop, the controller re-run sample by sample on the loop's own measured positions.
"""

from __future__ import annotations

import numpy as np
import pytest

from smcdesign.rig import testbed as tbmod
from smcdesign.rig.drive_controllers import CommandSchedule
from smcdesign.sim import ClosedLoop, closedloop, lifting, loopgraph
from smcdesign.sim.references import Sine


@pytest.fixture(scope="module")
def tb():
    return tbmod.Testbed.load()


def test_controllers_differing_in_numbers_share_a_structure(tb):
    """Fixed-gain SMCs with different K (including values CasADi shares with other constants,
    which changes its work-vector layout), VGSMCs with another nominal inertia: one key per
    law; a boundary layer is another structure."""
    fixed = [lifting.lift(tb.smc(gain="fixed", K=k).step_function())
             for k in (0.01, 0.02, 0.0337)]
    assert len({f.key for f in fixed}) == 1
    assert all(f.function is fixed[0].function for f in fixed)
    assert not np.array_equal(fixed[0].values, fixed[1].values)
    vg = [lifting.lift(t.smc().step_function())
          for t in (tb, tb.with_nominal(j_hat=7e-5), tb.with_nominal(j_hat=6e-5))]
    assert len({v.key for v in vg}) == 1
    bl = lifting.lift(tb.smc(phi=0.05).step_function())
    assert bl.key not in {vg[0].key, fixed[0].key}


@pytest.mark.parametrize("make", [
    lambda tb: tb.smc(gain="fixed", K=0.02),
    lambda tb: tb.smc(),
    lambda tb: tb.smc(phi=0.07),
    lambda tb: tb.with_nominal(j_hat=7e-5).smc(preset_integral=True),
])
def test_lifted_step_gives_the_controllers_bits(tb, make):
    """Along 300 samples of a driven state sequence (a sine measured with noise), the lifted
    step with the controller's values gives exactly the controller's own step: states,
    command and logs."""
    ctrl = make(tb)
    lf = lifting.lift(ctrl.step_function())
    rng = np.random.default_rng(5)
    xa = xb = np.asarray(ctrl.initial_state(0.0), float)
    for k in range(300):
        t = 2e-4 * k
        ref = np.array([1e-6 * np.sin(4 * np.pi * t), 4e-6 * np.pi * np.cos(4 * np.pi * t),
                        -16e-6 * np.pi**2 * np.sin(4 * np.pi * t)])
        y = 0.98 * ref[0] + rng.normal(0.0, 2e-9)
        xa, va, la = ctrl.step(xa, y, ref)
        out = lf.function(xb, y, ref, lf.values)
        xb = np.asarray(out[0], float).ravel()
        np.testing.assert_array_equal(xb, xa)
        assert float(out[1]) == va
        np.testing.assert_array_equal(np.asarray(out[2], float).ravel(), la)


def test_a_step_with_a_call_is_refused_and_the_loop_keeps_it_baked(tb):
    """CommandSchedule looks its command up in an interpolant (a call): lift refuses it with
    a clear error, and ClosedLoop runs it as it is (its own key, no numbers to pass)."""
    sched = CommandSchedule(2e-4, np.linspace(0.0, 0.5, 100))
    with pytest.raises(ValueError, match="cannot be replayed"):
        lifting.lift(sched.step_function())
    loop = ClosedLoop(tb.true_plant(), sched, tb.instruments, jit=False)
    res = loop.run(n_steps=100)
    assert loop._graph_key(loop.substeps)[2].startswith("baked:")
    np.testing.assert_array_equal(res.signals["v_cmd"], np.linspace(0.0, 0.5, 100))


def test_a_replay_that_changes_the_results_is_refused(tb, monkeypatch):
    """The bit-for-bit check is real: a replay that perturbs one constant is refused."""
    fn = tb.smc(gain="fixed", K=0.0123).step_function()
    real = lifting._replay

    def broken(f, nodes, outs, n_const):
        g = real(f, nodes, outs, n_const)
        import casadi as ca

        ins = [ca.SX.sym(f"i{j}", g.sparsity_in(j)) for j in range(g.n_in())]
        c = ins[-1]
        res = g(*ins[:-1], ca.vertcat(c[0] * (1 + 1e-9), c[1:]))
        return ca.Function("broken", ins, list(res))

    monkeypatch.setattr(lifting, "_replay", broken)
    monkeypatch.setattr(lifting, "_BY_KEY", {})
    monkeypatch.setattr(lifting, "_BY_FN", {})
    with pytest.raises(ValueError, match="changed its results"):
        lifting.lift(fn)


def test_loops_with_different_gains_share_one_graph_and_match_the_controller(tb):
    """Two loops whose SMCs differ only in K build one graph; each run's command sequence is
    what the controller's own step gives on that run's measured positions (re-run sample
    by sample outside the loop graph)."""
    ref = Sine(1e-6, 2.0)
    built = closedloop.graph_stats()["built"]
    runs = []
    for K in (0.013, 0.029):
        ctrl = tb.smc(gain="fixed", K=K)
        loop = ClosedLoop(tb.true_plant(), ctrl, tb.instruments, jit=False)
        runs.append((ctrl, loop.run(n_steps=400, reference=ref)))
    assert closedloop.graph_stats()["built"] - built <= 1
    assert not np.array_equal(runs[0][1].signals["v_cmd"], runs[1][1].signals["v_cmd"])
    for ctrl, res in runs:
        r = np.vstack(ref.evaluate(res.t[:-1]))
        xc = ctrl.initial_state(0.0)
        v = np.empty(res.signals["y"].size)
        for k, y in enumerate(res.signals["y"]):
            xc, v[k], _ = ctrl.step(xc, y, r[:, k])
        np.testing.assert_array_equal(v, res.signals["v_cmd"])


def test_vm_chunks_equal_one_mapaccum(tb, monkeypatch):
    """The VM runs a loop in chunks of VM_CHUNK samples (one mapaccum length per graph):
    the states and outputs equal one mapaccum over the whole run, also with a padded last
    chunk."""
    from smcdesign.sim.compiled import evaluate

    monkeypatch.setattr(loopgraph, "VM_CHUNK", 128)
    loop = ClosedLoop(tb.true_plant(), tb.smc(), tb.instruments, jit=False)
    n_sub = loop.substeps
    n = 300  # two full chunks and a padded one
    t = loop.T * np.arange(n)
    W = np.vstack([np.vstack(Sine(1e-6, 2.0).evaluate(t)),
                   np.random.default_rng(2).normal(0.0, 1e-9, n)[None, :]])
    X0 = np.concatenate([loop.plant.initial_state(), loop.controller.initial_state(0.0),
                         [0.0]])
    P = loop.graph_parameters(n_sub)
    step = loop.step_function(n_sub)
    xs, out = loopgraph._vm_run(step, X0, W, P)
    Xf, out1 = evaluate(step.mapaccum("whole", n), X0, W, P)
    np.testing.assert_array_equal(xs, np.vstack([X0[None, :], np.asarray(Xf).T]))
    np.testing.assert_array_equal(out, out1)
