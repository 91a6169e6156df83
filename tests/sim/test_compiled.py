"""Tests for smcdesign.sim.compiled: C compilation with an on-disk cache, the VM fallback,
the switches, and the compiled closed loop against the virtual machine."""

from __future__ import annotations

import multiprocessing as mp
import os
import warnings

import casadi as ca
import numpy as np
import pytest

from smcdesign.sim import ClosedLoop, compiled
from smcdesign.sim.references import Sine


@pytest.fixture()
def cache(tmp_path, monkeypatch):
    """A private cache folder and a fresh per-process memo (no effect on other tests)."""
    monkeypatch.setenv("SMCDESIGN_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("SMCDESIGN_JIT", raising=False)
    monkeypatch.delenv("SMCDESIGN_CC", raising=False)
    compiled._reset_for_tests()
    yield tmp_path
    compiled._reset_for_tests()


def _fn(tag: float = 1.0) -> ca.Function:
    x = ca.SX.sym("x", 3)
    u = ca.SX.sym("u")
    return ca.Function("cg_test", [x, u], [ca.sin(x) * u + tag, ca.sum1(x * x)])


def test_compiled_function_equals_the_vm_and_is_cached(cache):
    fn = _fn()
    ext = compiled.compile_function(fn)
    assert "External" in str(ext)
    x, u = np.array([0.1, -2.0, 3.0]), 0.7
    for a, b in zip(fn(x, u), ext(x, u), strict=True):
        # the same IEEE operations through the same libm: 1 ulp of room for a compiler's
        # different contraction of a multiply-add
        np.testing.assert_allclose(np.array(b), np.array(a), rtol=2e-16, atol=0)
    files = list(cache.rglob("*.so"))
    assert len(files) == 1 and not list(cache.rglob("*.tmp"))  # atomic: no leftovers
    # a new process (fresh memo) loads the object without a compiler
    compiled._reset_for_tests()
    os.environ["SMCDESIGN_CC"] = "/nonexistent/cc"
    try:
        again = compiled.compile_function(_fn())
    finally:
        del os.environ["SMCDESIGN_CC"]
    assert "External" in str(again)
    # another graph is another object
    compiled.compile_function(_fn(2.0))
    assert len(list(cache.rglob("*.so"))) == 2


def test_without_a_compiler_the_vm_is_used_with_one_warning(cache, monkeypatch):
    monkeypatch.setenv("SMCDESIGN_CC", "/nonexistent/cc")
    fn = _fn(3.0)
    with pytest.warns(compiled.CompileWarning, match="virtual machine"):
        assert compiled.compile_function(fn) is fn
    with warnings.catch_warnings():
        warnings.simplefilter("error", compiled.CompileWarning)  # once per process
        assert compiled.compile_function(_fn(4.0)) is not None


def test_switches(cache, monkeypatch):
    fn = _fn(5.0)
    assert compiled.compile_function(fn, only_if_cached=True) is fn  # not cached: no compile
    assert not list(cache.rglob("*.so"))
    monkeypatch.setenv("SMCDESIGN_JIT", "0")
    assert compiled.jit_setting() is False
    assert compiled.compile_function(fn) is fn
    monkeypatch.setenv("SMCDESIGN_JIT", "1")
    assert compiled.jit_setting() is True
    monkeypatch.setenv("SMCDESIGN_XDG_UNUSED", "x")
    monkeypatch.delenv("SMCDESIGN_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(cache / "xdg"))
    assert compiled.cache_dir().parent == cache / "xdg" / "smcdesign"


def _compile_in_child(folder: str, q) -> None:
    os.environ["SMCDESIGN_CACHE_DIR"] = folder
    ext = compiled.compile_function(_fn(6.0))
    q.put(float(np.array(ext(np.ones(3), 1.0)[1]).item()))


def test_parallel_processes_share_the_cache(cache):
    """Two processes compiling the same graph at once: both get a working object, one file."""
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    procs = [ctx.Process(target=_compile_in_child, args=(str(cache), q)) for _ in range(2)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(120)
    assert [p.exitcode for p in procs] == [0, 0]
    assert [q.get(timeout=5), q.get(timeout=5)] == [3.0, 3.0]
    assert len(list(cache.rglob("*.so"))) == 1 and not list(cache.rglob(".*"))


def test_compiled_loop_equals_the_vm_loop(cache, two_mass):
    """The paper's controller on the two-mass plant, 60 ms with noise and quantization:
    the compiled loop and the VM loop give the same trajectory (the same operations in the
    same order; 1e-12 relative leaves room for a compiler's contraction of multiply-adds,
    which could flip a quantization count only by landing within 1e-12 of a rounding
    boundary)."""
    from smcdesign.rig import Testbed
    from smcdesign.sim import cdriver, loopgraph

    loopgraph._COMPILED.data.clear()  # compile into this test's cache folder
    loopgraph._KERNELS.data.clear()
    cdriver._reset_for_tests()
    tb = Testbed.load()
    ctrl = tb.smc()
    ref = Sine(1e-6, 2.0)
    fast = ClosedLoop(two_mass, ctrl, tb.instruments, jit=True).run(n_steps=300, reference=ref)
    slow = ClosedLoop(two_mass, ctrl, tb.instruments, jit=False).run(n_steps=300, reference=ref)
    scale = np.max(np.abs(slow.x), axis=0)
    np.testing.assert_array_less(np.max(np.abs(fast.x - slow.x), axis=0),
                                 1e-12 * scale + 1e-300)
    np.testing.assert_array_equal(fast.signals["y"], slow.signals["y"])
    assert list(cache.rglob("smc_kernel_*.so"))  # the run kernel (sim/cdriver.py)
