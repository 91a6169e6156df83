"""A closed-loop run as one C function: the loop's CasADi pieces plus a plain C driver loop.

``mapaccum`` over the loop step runs the step through CasADi's generic machinery: every
sample copies the state in and out of work vectors, the refinement switch is an MX
``Function.conditional`` with its own copies, and the accumulated outputs are copied
again. :class:`LoopKernel` instead generates the C of the step's parts,

* ``pre(X, w, P) -> (x, up, tail, out, level)``: instruments, controller, DAC, the plant's
  input and the refinement level of the sample (one SX function);
* ``coarse(x, up) -> x_next``: the plain ZOH step of the base substeps (SX);
* with refinement, the three pieces of a split substep with its length h as an input
  (:func:`~smcdesign.sim.integrators.split_parts`): one set for every level,

and a driver, appended to the same C file, that loops over the samples writing each state
and output row straight into the caller's arrays::

    for k in 0..N-1:  pre(X[k], W[k], P);  X[k+1][:nx] = level < 0 ? coarse : fine(level);
                      X[k+1][nx:] = tail
    fine(l):          n·2^l times: head(x, up, h); x = cross ? split(...) : plain(...)

The arithmetic is CasADi's own generated code for each part, called in the order the MX
graph calls them, so the run equals the graph's (tests/sim/test_cdriver.py checks it
against CasADi's virtual machine). The shared object is built and cached as
:mod:`smcdesign.sim.compiled` does (same folder, flags, atomic writes) and loaded with
``ctypes``; without a C compiler the engines keep the ``mapaccum`` on the VM.
"""

from __future__ import annotations

import atexit
import ctypes
import hashlib
import math
import os
import queue
import subprocess
import threading
from concurrent.futures import CancelledError, Future
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from smcdesign._core.io import atomic_write_text
from smcdesign.sim import compiled

__all__ = ["LoopKernel", "LoopParts", "kernel_source", "load_kernel", "wait_for_background",
           "vm_work", "recorded_work", "record_work", "flush_profile", "MAX_CACHED_KERNELS"]

FloatArray = NDArray[np.float64]

_DRIVER = r"""
/* ---- smcdesign driver: one closed-loop run (module smcdesign.sim.cdriver) ---- */
#include <stdlib.h>
FINE_STEP
CASADI_SYMBOL_EXPORT int smc_run(int n, const casadi_real* X0, const casadi_real* W,
                                 const casadi_real* P, casadi_real* Xs, casadi_real* out) {
  const casadi_real* arg[SZ_ARG];
  casadi_real* res[SZ_RES];
  casadi_int* iw = (casadi_int*) malloc(sizeof(casadi_int) * (SZ_IW + 1));
  casadi_real* w = (casadi_real*) malloc(sizeof(casadi_real) * (SZ_W + 1));
  casadi_real x[NX], up[NUP], level;
  int k, i, ret = 0;
  if (!iw || !w) { free(iw); free(w); return -1; }
  for (i = 0; i < NXX; ++i) Xs[i] = X0[i];
  for (k = 0; k < n && ret == 0; ++k) {
    casadi_real* Xk = Xs + (long long) k * NXX;
    casadi_real* Xn = Xk + NXX;
    casadi_int lv;
    arg[0] = Xk; arg[1] = W + (long long) k * NW; arg[2] = P;
    res[0] = x; res[1] = up; res[2] = Xn + NX; res[3] = out + (long long) k * NOUT;
    res[4] = &level;
    ret = PRE(arg, res, iw, w, 0);
    if (ret) break;
    lv = (casadi_int) level;
    if (lv < 0 || lv > NLEVELS) {
      arg[0] = x; arg[1] = up; res[0] = Xn;
      ret = COARSE(arg, res, iw, w, 0);
    } else {
      ret = smc_fine((int) lv, x, up, Xn, arg, res, iw, w);
    }
  }
  free(iw); free(w);
  return ret;
}
"""

#: The refined step of a level: NSUB·2^lv split substeps of h = TPER / (NSUB·2^lv), each
#: its head and then the plain or the split piece (the MX fold of
#: :func:`~smcdesign.sim.integrators._split_fold` and ``Function.conditional``: index 1 is
#: the split piece, anything else the plain one).
_FINE_STEP = r"""
static int smc_fine(int lv, const casadi_real* x0, const casadi_real* up, casadi_real* xn,
                    const casadi_real** arg, casadi_real** res, casadi_int* iw,
                    casadi_real* w) {
  long long m = (long long) NSUB << lv, j;
  casadi_real h = TPER / (casadi_real) m, y[NX], yn[NX], k1[NX], th, cr;
  int i, ret = 0;
  for (i = 0; i < NX; ++i) y[i] = x0[i];
  for (j = 0; j < m; ++j) {
    arg[0] = y; arg[1] = up; arg[2] = &h; res[0] = k1; res[1] = &th; res[2] = &cr;
    ret = HEAD(arg, res, iw, w, 0);
    if (ret) return ret;
    arg[2] = k1; arg[3] = &th; arg[4] = &h; res[0] = yn;
    ret = ((casadi_int) cr == 1) ? SPLIT(arg, res, iw, w, 0) : PLAIN(arg, res, iw, w, 0);
    if (ret) return ret;
    for (i = 0; i < NX; ++i) y[i] = yn[i];
  }
  for (i = 0; i < NX; ++i) xn[i] = y[i];
  return 0;
}
"""

_NO_FINE = r"""
static int smc_fine(int lv, const casadi_real* x0, const casadi_real* up, casadi_real* xn,
                    const casadi_real** arg, casadi_real** res, casadi_int* iw,
                    casadi_real* w) {
  (void) lv; (void) x0; (void) up; (void) xn; (void) arg; (void) res; (void) iw; (void) w;
  return -2;
}
"""


@dataclass(frozen=True, eq=False)
class LoopParts:
    """The pieces of a loop step, as :meth:`LoopGraph._parts
    <smcdesign.sim.loopgraph.LoopGraph._parts>` builds them.

    Attributes
    ----------
    pre : casadi.Function
        ``(X, w, P) -> (x, up, tail, out, level)`` (SX).
    coarse : casadi.Function
        ``(x, up) -> x_next``: the plain step of ``substeps`` RK4 substeps (SX).
    split : tuple of casadi.Function or None
        ``(head, plain, split)`` of :func:`~smcdesign.sim.integrators.split_parts`, or
        ``None`` without refinement.
    substeps : int
        Base substeps per sample.
    T : float
        Sample period [s].
    levels : int
        Highest refinement level the step holds (-1: none).
    """

    pre: ca.Function
    coarse: ca.Function
    split: tuple[ca.Function, ca.Function, ca.Function] | None
    substeps: int
    T: float
    levels: int


def kernel_source(parts: LoopParts) -> str:
    """The C of the parts and the driver (module docstring); the parts' names must be
    distinct C identifiers."""
    cg = ca.CodeGenerator("smc_kernel.c", {"with_header": False})
    fns = [parts.pre, parts.coarse, *(parts.split or ())]
    for f in fns:
        cg.add(f)
    pre, coarse = parts.pre, parts.coarse
    nx = coarse.size1_in(0)
    sizes = {
        "SZ_ARG": max(f.sz_arg() for f in fns), "SZ_RES": max(f.sz_res() for f in fns),
        "SZ_IW": max(f.sz_iw() for f in fns), "SZ_W": max(f.sz_w() for f in fns),
        "NX": nx, "NUP": coarse.size1_in(1), "NXX": pre.size1_in(0), "NW": pre.size1_in(1),
        "NOUT": pre.size1_out(3), "NLEVELS": parts.levels if parts.split else -1,
        "NSUB": parts.substeps,
    }
    if parts.split is not None:
        head, plain, split = parts.split
        fine = (_FINE_STEP.replace("HEAD", head.name()).replace("PLAIN", plain.name())
                .replace("SPLIT", split.name()).replace("TPER", repr(float(parts.T))))
    else:
        fine = _NO_FINE
    drv = _DRIVER.replace("FINE_STEP", fine)
    drv = drv.replace("PRE", pre.name()).replace("COARSE", coarse.name())
    for k in sorted(sizes, key=len, reverse=True):  # NXX before NX
        drv = drv.replace(k, str(int(sizes[k])))
    return str(cg.dump()) + drv


@dataclass(frozen=True, eq=False)
class LoopKernel:
    """A loaded run kernel: :meth:`run` does one closed-loop run (module docstring).

    Attributes
    ----------
    path : Path
        The shared object.
    n_state, n_w, n_par, n_out : int
        Sizes of the loop state X, the per-sample input w, the parameters P and the
        per-sample output.
    """

    path: Path
    n_state: int
    n_w: int
    n_par: int
    n_out: int
    _fn: object

    def run(self, X0: FloatArray, W: FloatArray, P: FloatArray
            ) -> tuple[FloatArray, FloatArray]:
        """States (N+1, n_state) from ``X0`` and outputs (n_out, N) for the inputs ``W``
        (4, N) and parameters ``P``; raises ``RuntimeError`` if a part reports an error."""
        n = W.shape[1]
        x0 = np.ascontiguousarray(X0, dtype=np.float64).ravel()
        wt = np.ascontiguousarray(W.T, dtype=np.float64)
        p = np.ascontiguousarray(P, dtype=np.float64).ravel()
        if x0.size != self.n_state or wt.shape[1] != self.n_w or p.size != self.n_par:
            raise ValueError(f"kernel inputs of sizes {x0.size}, {wt.shape[1]}, {p.size}; "
                             f"expected {self.n_state}, {self.n_w}, {self.n_par}")
        xs = np.empty((n + 1, self.n_state))
        out = np.empty((n, self.n_out))
        dp = ctypes.POINTER(ctypes.c_double)
        ret = self._fn(n, x0.ctypes.data_as(dp), wt.ctypes.data_as(dp),  # type: ignore
                       p.ctypes.data_as(dp), xs.ctypes.data_as(dp), out.ctypes.data_as(dp))
        if ret != 0:
            raise RuntimeError(f"the compiled loop kernel {self.path.name} failed ({ret})")
        return xs, out.T


#: Per process: loaded kernels by cache key, and cache keys by the caller's key. The cache
#: key hashes the caller's key (which determines the parts: plant structure, controller
#: content, instruments, T, substeps, levels) and the package's code, so neither the code
#: generator (~40 ms per loop graph) nor a serialization runs unless a kernel is compiled.
_KERNELS: dict[str, LoopKernel] = {}
_HASHES: dict[object, str] = {}


@lru_cache(maxsize=1)
def _code_fingerprint() -> str:
    """SHA-256 of the package's Python sources: the code that turns a graph key into parts
    (plants, friction models, controllers, the engine) is part of every cache key, so an
    edited or upgraded install never loads a kernel built by other code."""
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for f in sorted(root.rglob("*.py")):
        h.update(str(f.relative_to(root)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def _digest(key: object) -> str:
    digest = _HASHES.get(key)
    if digest is None:  # what determines the source: the caller's key and the code
        digest = _HASHES[key] = _hash(f"{key!r}|{_code_fingerprint()}")
    return digest


# ---- the usage profile: VM work per kernel across processes ------------------------------
#: Work (samples × substeps) run on the VM per kernel by earlier processes of this install
#: (read once per process from ``smc_profile_<digest>`` in the cache folder) and by this one
#: (the one count of it the JIT policy reads, added to the file at exit). A study run again
#: starts compiling in the background at once what earlier runs kept running on the VM;
#: the results are the same bits either way.
_RECORDED: dict[str, float] = {}
_ADDED: dict[str, float] = {}
_FLUSH_REGISTERED: list[bool] = []


def _profile_path(digest: str) -> Path:
    return compiled.cache_dir() / f"smc_profile_{digest}"


def _read_profile(path: Path) -> float:
    try:
        v = float(path.read_text(encoding="ascii").strip() or 0.0)
    except (OSError, ValueError):
        return 0.0
    return v if math.isfinite(v) and v > 0.0 else 0.0


def vm_work(key: object) -> float:
    """VM work of ``key``'s graph in this process (:func:`record_work`)."""
    return _ADDED.get(_digest(key), 0.0)


def recorded_work(key: object) -> float:
    """VM work of ``key``'s graph recorded by earlier processes (its profile file)."""
    d = _digest(key)
    if d not in _RECORDED:
        _RECORDED[d] = _read_profile(_profile_path(d))
    return _RECORDED[d]


def record_work(key: object, work: float) -> None:
    """Add ``work`` run on the VM by ``key``'s graph to this process's count (written to its
    profile at exit); nothing with compilation off (``SMCDESIGN_JIT=0``)."""
    if compiled.jit_setting() is False:
        return
    d = _digest(key)
    _ADDED[d] = _ADDED.get(d, 0.0) + float(work)
    if not _FLUSH_REGISTERED:
        _FLUSH_REGISTERED.append(True)
        atexit.register(flush_profile)


def flush_profile() -> None:
    """Write this process's additions to the profile files (atomically; a concurrent
    writer's addition may be lost, which only delays a compilation)."""
    for d, add in list(_ADDED.items()):
        path = _profile_path(d)
        try:  # no fsync: a lost profile only delays a compile
            atomic_write_text(path, f"{_read_profile(path) + add:.6g}\n", durable=False)
        except OSError:
            continue
        _RECORDED[d] = _RECORDED.get(d, 0.0) + add
        del _ADDED[d]


#: Most kernels kept in the cache folder: beyond it the least recently used (by the time
#: stamp a load refreshes) are removed with their profiles, down to three quarters.
MAX_CACHED_KERNELS = 256


def _evict(folder: Path) -> None:
    """Keep the folder bounded: at most :data:`MAX_CACHED_KERNELS` kernels and four times
    as many profiles (those of structures that never compiled too), least recent first."""
    def by_age(pattern: str) -> list[Path]:
        try:
            return sorted(folder.glob(pattern), key=lambda f: f.stat().st_mtime)
        except OSError:
            return []

    def unlink(f: Path) -> None:
        try:
            f.unlink()
        except OSError:
            pass

    sos = by_age("smc_kernel_*.so")
    if len(sos) > MAX_CACHED_KERNELS:
        for so in sos[: len(sos) - (3 * MAX_CACHED_KERNELS) // 4]:
            unlink(so)
            unlink(folder / f"smc_profile_{so.stem[len('smc_kernel_'):]}")
    profiles = by_age("smc_profile_*")
    if len(profiles) > 4 * MAX_CACHED_KERNELS:
        for f in profiles[: len(profiles) - 3 * MAX_CACHED_KERNELS]:
            unlink(f)


def _hash(src: str) -> str:
    """Cache key of a kernel determined by ``src``, the flags and CasADi's version."""
    tag = (f"{' '.join(compiled.COMPILE_FLAGS)}|casadi {compiled.CASADI_VERSION}|kernel|"
           f"{_DRIVER}\n")
    return hashlib.sha256((tag + src).encode("utf-8")).hexdigest()[:24]


#: Background compilations, by cache key (:func:`load_kernel` ``background``): one compiler
#: process at a time on a daemon worker thread, so an interactive study keeps running on
#: the VM meanwhile (another core compiles). At most :data:`MAX_QUEUED` wait; at exit the
#: queue is dropped and only a compile already running is waited for (its output is
#: written atomically, so an interrupted one leaves nothing half-written).
MAX_QUEUED = 4
_PENDING: dict[str, Future[None]] = {}
_FAILED: set[str] = set()
_QUEUE: queue.Queue[tuple[Future[None], str, str, Path] | None] = queue.Queue()
_WORKER: list[threading.Thread] = []


def _worker() -> None:
    while True:
        item = _QUEUE.get()
        if item is None:
            return
        fut, cc, src, so = item
        if not fut.set_running_or_notify_cancel():
            continue
        try:
            compiled.build_shared(cc, src, so)
        except BaseException as exc:  # noqa: BLE001 - handed to the caller via the future
            fut.set_exception(exc)
        else:
            fut.set_result(None)


def _at_exit() -> None:
    while True:  # drop what has not started
        try:
            item = _QUEUE.get_nowait()
        except queue.Empty:
            break
        if item is not None:
            item[0].cancel()
    if _WORKER:
        _QUEUE.put(None)
        _WORKER[0].join(timeout=30.0)


def _background(digest: str, cc: str, src: str, so: Path) -> None:
    if sum(not f.done() for f in _PENDING.values()) >= MAX_QUEUED:
        return  # asked again on a later run
    if not _WORKER:
        t = threading.Thread(target=_worker, name="smcdesign-cc", daemon=True)
        t.start()
        _WORKER.append(t)
        atexit.register(_at_exit)
    fut: Future[None] = Future()
    _PENDING[digest] = fut
    _QUEUE.put((fut, cc, src, so))


def wait_for_background() -> None:
    """Wait until the background compilations in flight have finished (tests, benchmarks)."""
    for fut in list(_PENDING.values()):
        try:
            fut.result()
        except (OSError, subprocess.CalledProcessError, CancelledError):
            pass


def load_kernel(key: object, parts: LoopParts, *, only_if_cached: bool = False,
                background: bool = False) -> LoopKernel | None:
    """The kernel of ``parts``, built and cached on disk (the
    folder of :func:`~smcdesign.sim.compiled.cache_dir`), or ``None``: compilation off or
    unavailable (:class:`~smcdesign.sim.compiled.CompileWarning` once), or not cached yet
    with ``only_if_cached``. With ``background`` (and ``only_if_cached``), a kernel that is
    not cached yet is compiled on a worker thread and ``None`` returned until it is ready.
    ``key`` (the caller's graph key, a tuple of strings and numbers with a stable ``repr``)
    must determine ``parts`` given the package's code; the C is generated only to
    compile."""
    if compiled.jit_setting() is False:
        return None
    digest = _digest(key)
    kern = _KERNELS.get(digest)
    if kern is not None:
        return kern
    so = compiled.cache_dir() / f"smc_kernel_{digest}.so"
    pending = _PENDING.get(digest)
    if pending is not None:
        if not pending.done():
            return None
        del _PENDING[digest]
        exc = None if pending.cancelled() else pending.exception()
        if exc is not None:  # the compiler failed: the VM, with the one warning, and no
            _FAILED.add(digest)  # second attempt in this process
            compiled.fallback_warning(f"background compile failed: "
                                      f"{compiled.compiler_error(exc)}")
            return None
    src = ""
    if not so.exists():
        if only_if_cached:
            if background and digest not in _FAILED:
                cc = compiled.compiler()
                if cc is not None:  # the source here (CasADi is not thread-safe), cc there
                    _background(digest, cc, kernel_source(parts), so)
            return None
        src = kernel_source(parts)
        cc = compiled.compiler()
        if cc is None:
            compiled.fallback_warning(compiled.NO_COMPILER)
            return None
        try:
            compiled.build_shared(cc, src, so)
        except (OSError, subprocess.CalledProcessError) as exc:
            compiled.fallback_warning(f"{cc} failed: {compiled.compiler_error(exc)}")
            return None
    if src:  # built here: keep the folder bounded
        _evict(so.parent)
    try:
        os.utime(so)  # recently used (eviction keeps it)
    except OSError:
        pass
    try:
        lib = ctypes.CDLL(str(so))
    except OSError:  # a corrupt or foreign object: rebuild once
        so.unlink(missing_ok=True)
        if only_if_cached:
            return None
        src = src or kernel_source(parts)
        cc = compiled.compiler()
        try:
            if cc is None:
                raise OSError("no C compiler")
            compiled.build_shared(cc, src, so)
            lib = ctypes.CDLL(str(so))
        except (OSError, subprocess.CalledProcessError) as exc:
            compiled.fallback_warning(f"cannot build/load {so}: {exc}")
            return None
    fn = lib.smc_run
    dp = ctypes.POINTER(ctypes.c_double)
    fn.restype = ctypes.c_int
    fn.argtypes = [ctypes.c_int, dp, dp, dp, dp, dp]
    pre = parts.pre
    kern = LoopKernel(path=so, n_state=pre.size1_in(0), n_w=pre.size1_in(1),
                      n_par=pre.size1_in(2), n_out=pre.size1_out(3), _fn=fn)
    _KERNELS[digest] = kern
    return kern


def _reset_for_tests() -> None:
    """Forget loaded kernels and memoised hashes (after the compilations in flight)."""
    wait_for_background()
    _PENDING.clear()
    _KERNELS.clear()
    _HASHES.clear()
    _RECORDED.clear()
    _ADDED.clear()
    _FAILED.clear()
