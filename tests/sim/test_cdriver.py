"""Tests for smcdesign.sim.cdriver: the closed-loop run as one C function (the loop's CasADi
parts and a C driver loop) equals the loop step mapped on CasADi's virtual machine; the
split substep that skips its zero-length half equals the substep that computes it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from smcdesign.rig import testbed as tbmod
from smcdesign.sim import ClosedLoop, cdriver, compiled, loopgraph
from smcdesign.sim.compiled import evaluate
from smcdesign.sim.integrators import _split_substep, rk4_step
from smcdesign.sim.references import Sine, Step


@pytest.fixture()
def cache(tmp_path, monkeypatch):
    """A private cache folder and fresh per-process memos."""
    monkeypatch.setenv("SMCDESIGN_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("SMCDESIGN_JIT", raising=False)
    monkeypatch.delenv("SMCDESIGN_CC", raising=False)
    for memo in (loopgraph._KERNELS, loopgraph._COMPILED):
        memo.data.clear()
    compiled._reset_for_tests()
    cdriver._reset_for_tests()
    yield tmp_path
    for memo in (loopgraph._KERNELS, loopgraph._COMPILED):
        memo.data.clear()
    compiled._reset_for_tests()
    cdriver._reset_for_tests()


@pytest.fixture(scope="module")
def tb():
    return tbmod.Testbed.load()


def _vm_run(loop: ClosedLoop, n_sub: int, X0, W):
    """The loop step mapped over the run by CasADi's virtual machine (no C)."""
    step = loop.step_function(n_sub)
    Xf, out = evaluate(step.mapaccum("vm", W.shape[1]), X0, W, loop.graph_parameters(n_sub))
    return np.vstack([X0[None, :], Xf.T]), out


def _kernel_and_vm(loop: ClosedLoop, kern, n_sub: int, W):
    """The run from rest by the kernel and by the VM: ``(xs, out, xs_vm, out_vm)``."""
    X0 = np.concatenate([loop.plant.initial_state(), loop.controller.initial_state(0.0),
                         [0.0]])
    xs, out = kern.run(X0, W, loop.graph_parameters(n_sub))
    return (xs, out, *_vm_run(loop, n_sub, X0, W))


@pytest.mark.parametrize("refine", [True, False])
@pytest.mark.parametrize("reference", [Sine(1e-6, 2.0), Step(2.5e-6)])
def test_kernel_equals_the_vm(cache, tb, refine, reference):
    """The bundled rig's true plant (modulated friction, payload, gain error), the paper's
    controller, noise and quantization, 0.1 s: the kernel's states and outputs equal the VM
    run of the same graph bit for bit (the same generated code of each part, called in the
    order the graph calls them; the VM's instructions are the same IEEE operations)."""
    loop = ClosedLoop(tb.true_plant(), tb.smc(), tb.instruments, jit=True, refine=refine)
    n_sub = loop.substeps
    kern = loop.kernel(n_sub)
    assert kern is not None and kern.path.parent == compiled.cache_dir()
    n = 500
    t = loop.T * np.arange(n)
    W = np.vstack([np.vstack(reference.evaluate(t)),
                   np.random.default_rng(1).normal(0.0, 5e-10, n)[None, :]])
    xs, out, xs_vm, out_vm = _kernel_and_vm(loop, kern, n_sub, W)
    assert np.max(np.abs(xs[:, 4])) > 1e-7  # the slide moved
    np.testing.assert_array_equal(xs, xs_vm)
    np.testing.assert_array_equal(out, out_vm)


def test_runs_use_the_kernel_and_without_a_compiler_the_vm(cache, tb, monkeypatch):
    """``ClosedLoop.run`` with ``jit=True`` runs the kernel (one shared object in the cache,
    its source generated once per graph in a process); without a compiler it warns once and
    gives the VM's numbers."""
    calls = []
    real = cdriver.kernel_source
    monkeypatch.setattr(cdriver, "kernel_source", lambda *a: calls.append(1) or real(*a))
    loop = ClosedLoop(tb.true_plant(), tb.smc(), tb.instruments, jit=True)
    ref = Sine(1e-6, 2.0)
    a = loop.run(n_steps=200, reference=ref)
    loopgraph._KERNELS.data.clear()
    cdriver._KERNELS.clear()  # a "new process" that still knows the source's hash
    b = loop.run(n_steps=200, reference=ref)
    assert len(calls) == 1 and len(list(cache.rglob("smc_kernel_*.so"))) == 1
    np.testing.assert_array_equal(a.x, b.x)
    # a short run (jit=None) of a graph not compiled yet: the VM, and no C generated for it
    short = ClosedLoop(tb.true_plant(), tb.smc(), dataclasses.replace(tb.instruments,
                                                                      quantization=0.0))
    assert short.kernel(work=1.0) is None
    short.run(n_steps=50, reference=ref)
    assert len(calls) == 1
    loopgraph._KERNELS.data.clear()
    cdriver._reset_for_tests()
    monkeypatch.setenv("SMCDESIGN_CC", "/nonexistent/cc")
    monkeypatch.setenv("SMCDESIGN_CACHE_DIR", str(cache / "empty"))
    other = dataclasses.replace(tb.instruments, delay=0)  # another graph: not cached
    with pytest.warns(compiled.CompileWarning, match="virtual machine"):
        c = ClosedLoop(tb.true_plant(), tb.smc(), other, jit=True).run(n_steps=200,
                                                                        reference=ref)
    d = ClosedLoop(tb.true_plant(), tb.smc(), other, jit=False).run(n_steps=200,
                                                                     reference=ref)
    np.testing.assert_array_equal(c.x, d.x)


def test_split_substep_skips_only_a_zero_length_step(tb):
    """The conditional split substep equals the split substep of ``rk4_step`` (which always
    computes the second, possibly zero-length RK4 step) bit for bit, on states with and
    without a predicted velocity reversal in the substep."""
    loop = ClosedLoop(tb.true_plant(), tb.smc(), tb.instruments, jit=False)
    lp = loop.loop_plant
    h = loop.T / 9
    new = _split_substep(lp.f, lp.nx, h, lp.drive_velocity)
    old = rk4_step(lp.f, lp.nx, h, 1, kink_index=lp.drive_velocity)
    rng = np.random.default_rng(3)
    crossings = 0
    for k in range(200):
        x = tb.true_plant().initial_state()
        x[lp.drive_velocity] = rng.normal(0.0, 1e-4) * (k % 4 != 0)
        x[-2] = rng.uniform(-1e-3, 1e-3)  # bristle deflection: forces of either sign
        u = np.concatenate([[rng.uniform(-0.05, 0.05)], lp.p])
        k1 = np.array(lp.f(x, u)).ravel()
        w0 = x[lp.drive_velocity]
        crossings += w0 * (w0 + h * k1[lp.drive_velocity]) < 0
        np.testing.assert_array_equal(np.array(new(x, u)).ravel() + 0.0,
                                      np.array(old(x, u)).ravel() + 0.0)
    assert 10 < crossings < 190  # both branches were exercised


def test_baked_plant_with_refinement_runs_and_equals_the_vm(cache, tb):
    """A plant with no parametric form (GMS friction) is baked into the graph: the loop has no
    plant parameters, only the refinement cap, and must still build (a regression: an empty
    parameter slice was once counted as a row of the plant input) and equal the VM."""
    from smcdesign.friction.gms import GMS, GMSParams
    from smcdesign.sim.parametric import loop_plant

    gms = GMS(GMSParams(k=(20.0, 10.0), alpha=(0.6, 0.4), sigma1=0.02, sigma2=0.004,
                        fc=0.03, fs=0.04, vs=0.02))
    plant = tb.true_plant().with_friction(gms)
    assert not loop_plant(plant).parametric
    loop = ClosedLoop(plant, tb.smc(), tb.instruments, jit=True, refine=True)
    n_sub = loop.substeps
    kern = loop.kernel(n_sub)
    assert kern is not None
    n = 300
    t = loop.T * np.arange(n)
    W = np.vstack([np.vstack(Sine(1e-6, 2.0).evaluate(t)), np.zeros((1, n))])
    xs, out, xs_vm, out_vm = _kernel_and_vm(loop, kern, n_sub, W)
    assert np.max(np.abs(xs[:, 4])) > 1e-9  # the slide moved
    np.testing.assert_array_equal(xs, xs_vm)
    np.testing.assert_array_equal(out, out_vm)


def test_jit_none_compiles_in_the_background_after_reuse(cache, tb, monkeypatch):
    """``jit=None``: a structure's first runs are on the VM; once its VM work reaches
    JIT_BACKGROUND_WORK its kernel is compiled on the worker thread, later runs use it, and
    every run gives the same bits (VM and kernel are the same arithmetic)."""
    monkeypatch.setattr(loopgraph, "JIT_BACKGROUND_WORK", 2_000)
    # a structure of its own (delay 0), so no other test's kernel is in the private cache
    ins = dataclasses.replace(tb.instruments, delay=0)
    ref = Sine(1e-6, 2.0)
    results, used = [], []
    for k in range(6):
        loop = ClosedLoop(tb.true_plant(), tb.smc(gain="fixed", K=0.01 + 0.001 * k), ins)
        n_sub = loop.run_substeps(ref.evaluate(loop.T * np.arange(200))[1])
        used.append(loopgraph._KERNELS.get(loop._graph_key(n_sub)) is not None)
        results.append(loop.run(n_steps=200, reference=ref))
        if k == 1:
            cdriver.wait_for_background()
    assert not used[0] and used[-1]  # VM first, the kernel once compiled
    assert len(list(cache.rglob("smc_kernel_*.so"))) == 1
    for k, res in enumerate(results):
        ref_loop = ClosedLoop(tb.true_plant(), tb.smc(gain="fixed", K=0.01 + 0.001 * k), ins,
                              jit=False)
        np.testing.assert_array_equal(res.x, ref_loop.run(n_steps=200, reference=ref).x)


def test_the_usage_profile_carries_vm_work_to_the_next_process(cache, tb, monkeypatch):
    """VM work is recorded per kernel and written to the cache folder at exit
    (flush_profile); a later process (memos cleared) that runs the same structure starts
    its background compile on the first run, and the kernel it then uses gives the VM's
    bits."""
    monkeypatch.setattr(loopgraph, "JIT_BACKGROUND_WORK", 1_000)
    ins = dataclasses.replace(tb.instruments, delay=0, quantization=2e-9)  # own structure
    ref = Sine(1e-6, 2.0)
    first = ClosedLoop(tb.true_plant(), tb.smc(gain="fixed", K=0.01), ins)
    n = 150  # 150 samples x 6 substeps = 900 < 1 000: no compile in this "process"
    a = first.run(n_steps=n, reference=ref)
    key = first._graph_key(first.last_substeps)
    assert cdriver.vm_work(key) == pytest.approx(n * first.last_substeps)
    assert not cdriver._PENDING
    cdriver.flush_profile()
    assert list(cache.rglob("smc_profile_*"))
    # a new process: nothing in memory, the profile on disk
    loopgraph._KERNELS.data.clear()
    cdriver._HASHES.clear()
    cdriver._RECORDED.clear()
    second = ClosedLoop(tb.true_plant(), tb.smc(gain="fixed", K=0.012), ins)
    second.run(n_steps=n, reference=ref)  # recorded 900 + 900 >= 1 000: compile starts
    assert cdriver.recorded_work(key) == pytest.approx(n * first.last_substeps)
    assert cdriver._PENDING
    cdriver.wait_for_background()
    b = ClosedLoop(tb.true_plant(), tb.smc(gain="fixed", K=0.01), ins).run(n_steps=n,
                                                                             reference=ref)
    assert loopgraph._KERNELS.get(key) is not None  # the kernel ran
    np.testing.assert_array_equal(a.x, b.x)


def test_the_kernel_cache_is_bounded(cache, monkeypatch):
    """Beyond MAX_CACHED_KERNELS shared objects the least recently used are removed (with
    their profiles) down to three quarters; the most recent stay."""
    import os

    monkeypatch.setattr(cdriver, "MAX_CACHED_KERNELS", 8)
    folder = cache / "k"
    folder.mkdir()
    for i in range(12):
        so = folder / f"smc_kernel_{i:04d}.so"
        so.write_bytes(b"x")
        (folder / f"smc_profile_{i:04d}").write_text("1\n")
        os.utime(so, (1_000_000 + i, 1_000_000 + i))
    cdriver._evict(folder)
    left = sorted(p.name for p in folder.glob("smc_kernel_*.so"))
    assert left == [f"smc_kernel_{i:04d}.so" for i in range(6, 12)]
    assert sorted(p.name for p in folder.glob("smc_profile_*")) == [
        f"smc_profile_{i:04d}" for i in range(6, 12)]
    # profiles of structures that never compiled are bounded too (4x, down to 3x)
    for i in range(40):
        f = folder / f"smc_profile_x{i:03d}"
        f.write_text("1\n")
        os.utime(f, (2_000_000 + i, 2_000_000 + i))
    cdriver._evict(folder)
    left = sorted(p.name for p in folder.glob("smc_profile_*"))
    assert len(left) == 24 and left[-1] == "smc_profile_x039"


def test_a_failing_background_compile_warns_once_and_is_not_retried(cache, tb, monkeypatch):
    """A compiler that fails in the background: the runs stay on the VM with their numbers,
    one CompileWarning, and no second compile of that kernel in the process."""
    import subprocess

    monkeypatch.setattr(loopgraph, "JIT_BACKGROUND_WORK", 500)
    calls = []

    def failing(cc, src, so):
        calls.append(so)
        raise subprocess.CalledProcessError(1, [cc], stderr="cc: fatal error: no space")

    monkeypatch.setattr(compiled, "build_shared", failing)
    ins = dataclasses.replace(tb.instruments, delay=0, quantization=3e-9)  # own structure
    ref = Sine(1e-6, 2.0)
    vm = ClosedLoop(tb.true_plant(), tb.smc(), ins, jit=False).run(n_steps=100, reference=ref)
    with pytest.warns(compiled.CompileWarning, match="background compile failed"):
        for _ in range(4):
            res = ClosedLoop(tb.true_plant(), tb.smc(), ins).run(n_steps=100, reference=ref)
            cdriver.wait_for_background()
            np.testing.assert_array_equal(res.x, vm.x)
    assert len(calls) == 1
