"""Numbers of an SX function as inputs: one loop graph for every controller of a structure.

A controller bakes its numbers (λ, K, η, φ, the nominal inertia and friction, the Kalman
matrices) into its step ``(xc, y, ref) -> (xc_next, v, log)``. Every controller of a design
study, a regime map or a gain table would then need its own loop graph (built, and on the VM
mapped, per controller) and its own C compilation. :func:`lift` rewrites the step as
``(xc, y, ref, c) -> ...`` with every numeric constant of the function an entry of ``c``:

* the *structure* is the function's expression graph without the constants' values
  (operation codes and operands, in a canonical depth-first order: :attr:`Lifted.key`);
  controllers that differ only in their numbers share it, and so share one loop graph and
  one compiled kernel;
* ``c`` (:attr:`Lifted.values`) holds this controller's constants, one entry per use, in
  that order.

The rewrite replays the function's expression graph node by node (``SX.unary``/``SX.binary``
of the same operation codes on the same operands), so the lifted function evaluates the
same IEEE operations on the same values as the original: :func:`lift` checks that both
give the same bits at test inputs and raises if not (an operation the replay does not
know, say). A value that changes the
structure (a gain of exactly 0 that CasADi folds away, a boundary layer switched on) gives
another key: correct by construction, only not shared.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

__all__ = ["Lifted", "lift", "lift_controller"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Lifted:
    """An SX function with its constants as the last input.

    Attributes
    ----------
    key : str
        Structure key (SHA-256 of the instruction sequence without constant values).
    function : casadi.Function
        ``(inputs..., c) -> outputs``, shared by every function of this key.
    values : ndarray
        This function's constants, the ``c`` that reproduces it.
    """

    key: str
    function: ca.Function
    values: FloatArray


#: Lifted functions by structure key (the shared graph) and lifts by function identity (the
#: function object is kept alive beside its lift, so its id is not reused).
_BY_KEY: dict[str, ca.Function] = {}
_BY_FN: dict[int, tuple[ca.Function, Lifted]] = {}
_MAX_MEMO = 512


_Ref = tuple  # ("i", input, nz) | ("c", k) | ("n", node)

#: Scalar operations the replay reproduces (``SX.unary``/``SX.binary``): the arithmetic,
#: comparison, logic and elementary functions; calls (interpolants, nested functions) and
#: anything else make :func:`lift` refuse.
_SCALAR_OPS = frozenset(range(ca.OP_ADD, ca.OP_ATAN2 + 1)) | {
    ca.OP_LOG1P, ca.OP_EXPM1, ca.OP_HYPOT, ca.OP_REMAINDER}


def _canonical(fn: ca.Function) -> tuple[str, list[tuple[int, tuple[_Ref, ...]]],
                                         list[list[_Ref]], list[float]]:
    """The expression DAG of ``fn`` in a canonical form: ``(key, nodes, outputs, values)``.

    The instruction list is turned into SSA (which instruction produced each operand), then
    walked depth-first from the outputs; ``nodes`` are the operations in post-order with
    their operands as references (an input nonzero, a constant use, an earlier node), every
    *use* of a constant its own entry of ``values`` (CasADi shares equal constants, so
    which constants share a node depends on the values). The key hashes the shapes, the
    operations and the references: it depends on the dataflow only, not on the numbers nor
    on how CasADi allocated its work vector for them."""
    n_instr = fn.n_instructions()
    op = [fn.instruction_id(k) for k in range(n_instr)]
    args: list[tuple[int, ...]] = [()] * n_instr
    producer: dict[int, int] = {}  # work index -> instruction that last wrote it
    outputs_at: list[tuple[int, int, int]] = []  # (output, nz, instruction of the value)
    for k in range(n_instr):
        a = fn.instruction_input(k)
        o = fn.instruction_output(k)
        if op[k] == ca.OP_OUTPUT:
            outputs_at.append((o[0], o[1], producer[a[0]]))
            continue
        if op[k] == ca.OP_PARAMETER:
            raise ValueError(f"function {fn.name()!r} has free symbols: nothing to lift")
        if op[k] not in (ca.OP_INPUT, ca.OP_CONST):
            if op[k] not in _SCALAR_OPS:
                raise ValueError(f"function {fn.name()!r}: operation {op[k]} (a call or a "
                                 "matrix operation) cannot be replayed")
            if len(a) not in (1, 2):
                raise ValueError(f"function {fn.name()!r}: operation {op[k]} with {len(a)} "
                                 "operands cannot be replayed")
            args[k] = tuple(producer[i] for i in a)
        else:
            args[k] = tuple(a)
        producer[o[0]] = k
    node_of: dict[int, int] = {}
    nodes: list[tuple[int, tuple[_Ref, ...]]] = []
    values: list[float] = []

    def ref(k: int) -> _Ref:
        if op[k] == ca.OP_INPUT:
            return ("i", args[k][0], args[k][1])
        if op[k] == ca.OP_CONST:  # every use its own entry
            values.append(float(fn.instruction_constant(k)))
            return ("c", len(values) - 1)
        return ("n", node_of[k])

    for _, _, top in outputs_at:
        stack = [(top, False)]
        while stack:  # iterative post-order (long dependency chains)
            k, expanded = stack.pop()
            if k in node_of or op[k] in (ca.OP_INPUT, ca.OP_CONST):
                continue
            if not expanded:
                stack.append((k, True))
                stack.extend((c, False) for c in reversed(args[k]))
                continue
            node_of[k] = len(nodes)
            nodes.append((op[k], tuple(ref(c) for c in args[k])))
    outs: list[list[_Ref]] = [[] for _ in range(fn.n_out())]
    out_refs = {(j, i): ref(top) for j, i, top in outputs_at}
    for j in range(fn.n_out()):
        outs[j] = [out_refs.get((j, i), ("z",)) for i in range(fn.sparsity_out(j).nnz())]
    h = hashlib.sha256()
    for j in range(fn.n_in()):
        h.update(f"in{fn.sparsity_in(j).serialize()}".encode())
    for j in range(fn.n_out()):
        h.update(f"out{fn.sparsity_out(j).serialize()}".encode())
    h.update(repr((nodes, outs)).encode())
    return h.hexdigest()[:24], nodes, outs, values


def _replay(fn: ca.Function, nodes: list[tuple[int, tuple[_Ref, ...]]],
            outs: list[list[_Ref]], n_const: int) -> ca.Function:
    """The canonical DAG of ``fn`` (:func:`_canonical`) rebuilt on SX symbols, its constants
    read from a new last input ``c``."""
    ins = [ca.SX.sym(fn.name_in(j), fn.sparsity_in(j)) for j in range(fn.n_in())]
    c = ca.SX.sym("c", n_const)
    built: list[ca.SX] = []

    def get(r: _Ref) -> ca.SX:
        if r[0] == "i":
            return ins[r[1]].nz[r[2]]
        if r[0] == "c":
            return c[r[1]]
        if r[0] == "z":
            return ca.SX(0.0)
        return built[r[1]]

    for o, operands in nodes:
        if len(operands) == 1:
            built.append(ca.SX.unary(o, get(operands[0])))
        else:
            built.append(ca.SX.binary(o, get(operands[0]), get(operands[1])))
    res = []
    for j, refs in enumerate(outs):
        m = ca.SX(fn.sparsity_out(j))
        for i, r in enumerate(refs):
            m.nz[i] = get(r)
        res.append(m)
    return ca.Function(f"{fn.name()}_lifted", [*ins, c], res,
                       [*[fn.name_in(j) for j in range(fn.n_in())], "c"],
                       [fn.name_out(j) for j in range(fn.n_out())])


def _test_inputs(fn: ca.Function, seed: int) -> list[FloatArray]:
    rng = np.random.default_rng(seed)
    return [rng.normal(0.0, 1.0, fn.sparsity_in(j).nnz()) * 10.0 ** rng.uniform(-6, 1)
            for j in range(fn.n_in())]


def _same(a: object, b: object) -> bool:
    x = np.asarray(a, dtype=float).ravel()
    y = np.asarray(b, dtype=float).ravel()
    return bool(np.array_equal(x, y, equal_nan=True))


def lift(fn: ca.Function) -> Lifted:
    """``fn`` (an SX function) with its constants as a last input (module docstring).

    Raises
    ------
    ValueError
        ``fn`` is not an SX function, has free symbols or a call (an interpolant, a nested
        function), or its replay does not give the same bits as ``fn`` at the test inputs
        (the rewrite is checked, not trusted).
    """
    hit = _BY_FN.get(id(fn))
    if hit is not None and hit[0] is fn:
        return hit[1]
    if fn.class_name() != "SXFunction":
        raise ValueError(f"lift needs an SX function, got {fn.class_name()} {fn.name()!r}")
    key, nodes, outs, consts = _canonical(fn)
    known = _BY_KEY.get(key)
    fresh = known is None
    shared = _replay(fn, nodes, outs, len(consts)) if known is None else known
    values = np.array(consts, dtype=float)
    # the same bits at test inputs: several the first time a structure is seen, one for
    # every further function of it (are its numbers in the right places?)
    for seed in range(4 if fresh else 1):
        args = _test_inputs(fn, seed)
        r0, g0 = fn(*args), shared(*args, values)
        ref = list(r0) if isinstance(r0, (list, tuple)) else [r0]
        got = list(g0) if isinstance(g0, (list, tuple)) else [g0]
        if not all(_same(r, g) for r, g in zip(ref, got, strict=True)):
            raise ValueError(f"lifting the constants of {fn.name()!r} changed its results "
                             "(an operation the replay does not reproduce)")
    if fresh:
        if len(_BY_KEY) >= _MAX_MEMO:
            _BY_KEY.clear()
        _BY_KEY[key] = shared
    out = Lifted(key=key, function=shared, values=values)
    if len(_BY_FN) >= _MAX_MEMO:
        _BY_FN.clear()
    _BY_FN[id(fn)] = (fn, out)
    return out


#: Baked controller steps (those :func:`lift` refuses) by the id of
#: the step function, kept alive beside their entry so the id is not reused.
_BAKED: dict[int, tuple[ca.Function, Lifted]] = {}
#: Lifted controller steps also checked at the controller's own rest state, likewise.
_CHECKED: dict[int, tuple[ca.Function, Lifted]] = {}


def lift_controller(ctrl: Any) -> Lifted:
    """A controller's step (``ctrl.step_function()``, a
    :class:`~smcdesign.controllers.base.DiscreteController`) with its numbers as an input
    (:func:`lift`, memoised per step function): controllers that differ only in their
    numbers share a structure key and so one loop graph. The lifted step must also give
    the controller's bits at its own rest state and near it. A step that cannot be lifted
    (a table lookup, say) is used as it is, with no numbers to pass, keyed by its
    serialization: one graph per controller."""
    fn = ctrl.step_function()
    try:
        lifted = lift(fn)
    except ValueError:
        lifted = None
    if lifted is not None:
        hit = _CHECKED.get(id(fn))
        if hit is not None and hit[0] is fn:
            return lifted
        # lift's own check uses random inputs; here the controller's own rest state and a
        # small tracking error as well (states where every branch is finite)
        xc = np.asarray(ctrl.initial_state(1e-7), dtype=float)
        xc = xc if xc.size else np.zeros(1)
        ok = True
        for y, ref in ((1e-7, (1e-7, 0.0, 0.0)), (1.3e-7, (1e-7, 2e-6, -3e-5))):
            a = fn(xc, y, np.array(ref))
            b = lifted.function(xc, y, np.array(ref), lifted.values)
            ok = ok and all(np.array_equal(np.asarray(u, float), np.asarray(v, float),
                                           equal_nan=True) for u, v in zip(a, b, strict=True))
        if ok:
            if len(_CHECKED) > 256:
                _CHECKED.clear()
            _CHECKED[id(fn)] = (fn, lifted)
            return lifted
    hit = _BAKED.get(id(fn))
    if hit is not None and hit[0] is fn:
        return hit[1]
    ins = [ca.SX.sym(fn.name_in(j), fn.sparsity_in(j)) for j in range(fn.n_in())]
    c = ca.SX.sym("c", 0)
    res = fn(*ins)
    wrapped = ca.Function(f"{fn.name()}_baked", [*ins, c],
                          list(res) if isinstance(res, (list, tuple)) else [res],
                          [*fn.name_in(), "c"], fn.name_out())
    key = "baked:" + hashlib.sha256(fn.serialize().encode()).hexdigest()[:24]
    out = Lifted(key=key, function=wrapped, values=np.zeros(0))
    if len(_BAKED) > 256:
        _BAKED.clear()
    _BAKED[id(fn)] = (fn, out)
    return out
