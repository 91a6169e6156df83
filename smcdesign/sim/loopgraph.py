"""The loop graphs of :class:`~smcdesign.sim.ClosedLoop`: built once per structure, run in C.

A loop's sample step ``(X, w, P) -> (X_next, out)`` is built from its parts
(:class:`~smcdesign.sim.cdriver.LoopParts`: instruments, controller and refinement level,
the plant's coarse RK4 step, the split-substep pieces) with the plant's numbers
(:mod:`smcdesign.sim.parametric`) and the controller's (:mod:`smcdesign.sim.lifting`) as
the input ``P``, so loops that differ only in their numbers share one graph, cached per
process by what determines it (plant structure, controller structure, instruments, T,
substeps, refinement levels). A run is then one C function
(:mod:`smcdesign.sim.cdriver`, compiled once per structure and install) or, without a
compiler, a ``mapaccum`` on CasADi's virtual machine in chunks of :data:`VM_CHUNK`
samples; both give the same bits.

When to compile (``ClosedLoop(jit=None)``): once the VM work of a structure in the
process reaches :data:`JIT_MIN_WORK` (ski rental: the VM has then cost what the compiler
would); from :data:`JIT_BACKGROUND_WORK` on (counting what earlier processes recorded,
:func:`~smcdesign.sim.cdriver.recorded_work`) on a worker thread while the runs go on on
the VM.

:class:`LoopGraph` holds these methods for :class:`~smcdesign.sim.ClosedLoop` (its loop
semantics, checks and results stay there).
"""

from __future__ import annotations

import math
from collections import OrderedDict
from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from smcdesign.sim.cdriver import (
    LoopKernel,
    LoopParts,
    load_kernel,
    record_work,
    recorded_work,
    vm_work,
)
from smcdesign.sim.compiled import compile_function, evaluate, jit_setting
from smcdesign.sim.integrators import (
    _cached_step,
    _split_fold,
    max_refine_levels,
    refine_index_expr,
    split_parts,
)
from smcdesign.sim.lifting import Lifted, lift_controller

__all__ = ["LoopGraph", "JIT_MIN_WORK", "JIT_BACKGROUND_WORK", "VM_CHUNK", "graph_stats"]

FloatArray = NDArray[np.float64]


#: Samples per call of the VM's ``mapaccum`` (:func:`_vm_run`): building a ``mapaccum`` of
#: the loop step costs ~80 ms whatever its length, so one length per graph serves runs of
#: every duration (the last chunk's padding samples are computed and dropped).
VM_CHUNK = 1024


@lru_cache(maxsize=32)
def _mapped(step: ca.Function, n: int) -> ca.Function:
    return step.mapaccum("closed_loop", n)


def _vm_run(step: ca.Function, X0: FloatArray, W: FloatArray, P: FloatArray
            ) -> tuple[FloatArray, FloatArray]:
    """The run on CasADi's VM in chunks of :data:`VM_CHUNK` samples: states (N+1, nX) and
    outputs (n_out, N), the same numbers as one ``mapaccum`` over all N samples (the step
    is applied in the same order; chunking only passes the state on)."""
    n = W.shape[1]
    m = min(n, VM_CHUNK)
    fn = _mapped(step, m)
    xs, outs = [X0[None, :]], []
    x = X0
    for k0 in range(0, n, m):
        w = W[:, k0 : k0 + m]
        k = w.shape[1]
        if k < m:  # pad with the last column: computed, then dropped
            w = np.hstack([w, np.repeat(w[:, -1:], m - k, axis=1)])
        Xf, out = evaluate(fn, x, w, P)
        xs.append(Xf[:, :k].T)
        outs.append(out[:, :k])
        x = Xf[:, k - 1]
    return np.vstack(xs), np.hstack(outs)


#: Work of a run, samples × substeps, from which ``jit=None`` compiles a loop that is not in
#: the cache yet: about the work CasADi's virtual machine does in the time the C compiler
#: takes for the paper's loop step (≈ 1.3 s at 6.5e5 substep-samples per second).
JIT_MIN_WORK = 800_000

#: Work of a graph (this run's plus what its structure already ran on the VM in the process)
#: from which ``jit=None`` compiles its kernel in the background: the calling thread only
#: generates the C (~40 ms) and keeps running on the VM until the kernel is ready, the
#: compiler runs on a worker thread. Measured on this 2-vCPU machine, the compiler still
#: slows the calling thread (the second make demo after an edit: 21.7 s cold, 14.8 s with
#: the kernels cached, against 17.9 s without background compilation), so it starts only
#: for a structure that has run about 0.2 s on the VM (several runs): one-off runs (most
#: tests) never start it.
JIT_BACKGROUND_WORK = 100_000

class _LRU:
    """A small per-process cache of built loop graphs, keyed by what determines them."""

    def __init__(self, size: int):
        self.size = size
        self.data: OrderedDict[Any, Any] = OrderedDict()
        self.puts = 0  # entries ever stored (builds), for tests and benchmarks

    def get(self, key: Any) -> Any:
        hit = self.data.get(key)
        if hit is not None:
            self.data.move_to_end(key)
        return hit

    def put(self, key: Any, value: Any) -> Any:
        self.puts += 1
        self.data[key] = value
        self.data.move_to_end(key)
        while len(self.data) > self.size:
            self.data.popitem(last=False)
        return value


#: Loop graphs by (plant structure, controller, instruments, T, substeps, levels) and their
#: compiled versions: equal loops built twice in one process share one graph.
_GRAPHS = _LRU(64)
_COMPILED = _LRU(64)
#: The parts of each graph (:meth:`LoopGraph._parts`) and their loaded C run kernels.
_PARTS = _LRU(64)
_KERNELS = _LRU(64)


def graph_stats() -> dict[str, int]:
    """Numbers of loop graphs and compiled versions held in this process (``graphs``,
    ``compiled``) and ever built/loaded (``built``, ``loaded``)."""
    return {"graphs": len(_GRAPHS.data), "compiled": len(_COMPILED.data),
            "built": _GRAPHS.puts, "loaded": _COMPILED.puts}



class LoopGraph:
    """The graph, compile and run methods of :class:`~smcdesign.sim.ClosedLoop` (module
    docstring); the loop supplies the attributes below and :meth:`levels_for`."""

    T: float
    jit: bool | None
    refine: bool
    controller: Any
    instruments: Any
    loop_plant: Any
    substeps: int
    _lifted: Lifted | None

    def levels_for(self, n: int) -> int | None:  # pragma: no cover - ClosedLoop's
        raise NotImplementedError

    def graph_levels(self, n: int) -> int | None:
        """Levels the graph of ``n`` base substeps holds (``None``: no refinement): the
        structural maximum :func:`~smcdesign.sim.integrators.max_refine_levels`; the run's
        own cap (:meth:`levels_for`, which depends on the plant's numbers) is an input, so
        draws of one structure share the graph and each selects exactly its own levels."""
        return max_refine_levels(n) if self.refine else None

    def graph_parameters(self, n: int) -> FloatArray:
        """The ``P`` input of the graph of ``n`` base substeps: the plant's parameters, the
        controller's numbers (:func:`~smcdesign.sim.lifting.lift`), then the run's
        refinement cap (:meth:`levels_for`) when refining."""
        lv = self.levels_for(n)
        parts = [self.loop_plant.p, self._ctrl().values]
        if lv is not None:
            parts.append(np.array([float(lv)]))
        return np.concatenate(parts)

    def _ctrl(self) -> Lifted:
        """The controller's step with its numbers as inputs (memoised per loop)."""
        if self._lifted is None:
            self._lifted = lift_controller(self.controller)
        return self._lifted

    def _graph_key(self, n: int) -> tuple[Any, ...]:
        ins = self.instruments
        lp = self.loop_plant
        baked = () if lp.parametric else (lp.gain, lp.vs)  # numbers in the graph, not in P
        return (lp.key, baked, self._ctrl().key, self.controller.nc,
                ins.quantization, ins.delay, ins.u_max, self.T, n, self.graph_levels(n))

    def step_function(self, substeps: int | None = None) -> ca.Function:
        """The loop's sample step ``(X, w, P) -> (X_next, out)`` for ``substeps`` (default
        :attr:`substeps`), P = :meth:`graph_parameters`, from the per-process cache of
        graphs (built once per structure)."""
        n = self.substeps if substeps is None else int(substeps)
        key = self._graph_key(n)
        fn = _GRAPHS.get(key)
        if fn is None:
            fn = _GRAPHS.put(key, self._build_step(n, self.graph_levels(n)))
        return fn

    def compiled_step(self, substeps: int | None = None, *, work: float = math.inf
                      ) -> ca.Function:
        """:meth:`step_function`, compiled to C as the ``jit`` option says for a run of
        ``work`` samples × substeps (module :mod:`smcdesign.sim.compiled`)."""
        n = self.substeps if substeps is None else int(substeps)
        fn = self.step_function(n)
        jit = self.jit if self.jit is not None else jit_setting()
        if jit is False:
            return fn
        key = self._graph_key(n)
        hit = _COMPILED.get(key)
        if hit is not None:
            return hit
        out = compile_function(fn, only_if_cached=jit is None and work < JIT_MIN_WORK)
        if out is not fn:
            _COMPILED.put(key, out)
        return out

    def _parts(self, n: int, levels: int | None) -> LoopParts:
        """The loop step's parts (:class:`~smcdesign.sim.cdriver.LoopParts`): ``pre(X, w,
        P) -> (x, up, tail, out, level)`` (SX), the coarse ZOH step of ``n`` substeps (SX)
        and, with refinement, the split-substep pieces of levels 0..``levels``
        (:func:`~smcdesign.sim.integrators.split_parts`; without refinement level is -1)."""
        lp, ctrl, ins = self.loop_plant, self.controller, self.instruments
        nx, nc, n_plant = lp.nx, max(ctrl.nc, 1), lp.p.size
        lifted = self._ctrl()
        n_ctrl = lifted.values.size
        # [plant parameters; controller numbers; refinement cap]
        npar = n_plant + n_ctrl + (levels is not None)
        X = ca.SX.sym("X", nx + nc + 1)
        x, xc, v_pend = X[:nx], X[nx : nx + nc], X[nx + nc]
        w = ca.SX.sym("w", 4)  # r, r_dot, r_ddot [m...], noise [m]
        Pa = ca.SX.sym("P", npar)
        # a baked plant has no parameters: Pa[:0] is 1-by-0 in CasADi and vertcat would then
        # count it as a row, so use an explicit 0-by-1 column
        P = Pa[:n_plant] if n_plant else ca.SX(0, 1)
        hx = lp.h(x, P)  # measured position, drive velocity, friction at the sample start
        y_raw = hx[0] + w[3]
        q = ins.quantization
        y = q * ca.floor(y_raw / q + 0.5) if q > 0 else y_raw
        xc_n, v_cmd, log = lifted.function(xc, y, w[:3], Pa[n_plant : n_plant + n_ctrl])
        v_sat = ca.fmax(-ins.u_max, ca.fmin(ins.u_max, v_cmd))
        v_app = v_pend if ins.delay == 1 else v_sat
        out = ca.vertcat(y, v_sat, v_app, log, v_cmd, hx)
        up = ca.vertcat(lp.gain_expr(P, 0) * v_app, P)
        iw = lp.drive_velocity
        if levels is None:
            level: Any = ca.SX(-1.0)
        else:
            level = refine_index_expr(lp.f(x, up)[iw], x[iw], self.T, n, Pa[npar - 1],
                                      *lp.vs_expr(up, 1))
        pre = ca.Function("smc_pre", [X, w, Pa], [x, up, ca.vertcat(xc_n, v_sat), out, level],
                          ["X", "w", "P"], ["x", "up", "tail", "out", "level"])
        xs = ca.SX.sym("x", nx)
        us = ca.SX.sym("up", up.numel())
        coarse = ca.Function("smc_coarse", [xs, us],
                             [_cached_step(lp.f, nx, self.T, n, None)(xs, us)])
        split = None if levels is None else split_parts(lp.f, nx, iw)
        return LoopParts(pre, coarse, split, n, self.T, -1 if levels is None else levels)

    def _build_step(self, n: int, levels: int | None) -> ca.Function:
        """The parts of :meth:`_parts` as one step ``(X, w, P) -> (X_next, out)`` (the
        refinement a ``Function.conditional`` that evaluates only the selected branch: the
        split substeps of level l folded over n·2^l substeps, as the C driver loops them)."""
        parts = self._parts(n, levels)
        pre, coarse = parts.pre, parts.coarse
        Xm = ca.MX.sym("X", pre.size1_in(0))
        wm = ca.MX.sym("w", pre.size1_in(1))
        Pm = ca.MX.sym("P", pre.size1_in(2))
        xm, upm, tail, outm, lvl = pre(Xm, wm, Pm)
        if parts.split is not None:
            lp = self.loop_plant
            fines = [_split_fold(lp.f, lp.nx, self.T, n * 2**lv, lp.drive_velocity)
                     for lv in range(parts.levels + 1)]
            x_n = ca.Function.conditional("refine", fines, coarse)(lvl, xm, upm)
        else:
            x_n = coarse(xm, upm)
        return ca.Function("loop_step", [Xm, wm, Pm], [ca.vertcat(x_n, tail), outm],
                           ["X", "w", "P"], ["X_next", "out"])

    def kernel(self, substeps: int | None = None, *, work: float = math.inf
               ) -> LoopKernel | None:
        """The run kernel (:mod:`smcdesign.sim.cdriver`) for ``substeps`` as the ``jit``
        option says for a run of ``work`` samples × substeps, or ``None`` (CasADi's VM)."""
        n = self.substeps if substeps is None else int(substeps)
        jit = self.jit if self.jit is not None else jit_setting()
        if jit is False:
            return None
        key = self._graph_key(n)
        hit = _KERNELS.get(key)
        if hit is not None:
            return hit
        parts = _PARTS.get(key)
        if parts is None:
            parts = _PARTS.put(key, self._parts(n, self.graph_levels(n)))
        # jit=None compiles once the VM work of this graph in this process (its structure:
        # every controller and plant of it) plus this run's reaches JIT_MIN_WORK; from
        # JIT_BACKGROUND_WORK on, it compiles on a worker thread while the VM runs
        total = vm_work(key) + work
        background = jit is None and (total >= JIT_BACKGROUND_WORK or recorded_work(key)
                                      + total >= JIT_BACKGROUND_WORK)
        kern = load_kernel(key, parts, only_if_cached=jit is None and total < JIT_MIN_WORK,
                           background=background)
        if kern is not None:
            _KERNELS.put(key, kern)
        return kern

    def _evaluate(self, n_sub: int, X0: FloatArray,
                  W: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The run's trajectory (N+1, nX) and outputs (n_out, N) with ``n_sub`` substeps."""
        n_steps = W.shape[1]
        kern = self.kernel(n_sub, work=float(n_steps * n_sub))
        if kern is not None:
            return kern.run(X0, W, self.graph_parameters(n_sub))
        step = self.step_function(n_sub)  # the VM: no compiler, jit off or not cached yet
        key = self._graph_key(n_sub)
        record_work(key, float(n_steps * n_sub))
        return _vm_run(step, X0, W, self.graph_parameters(n_sub))

