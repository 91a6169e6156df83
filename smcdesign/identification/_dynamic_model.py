"""The model and the solver pieces of the dynamic fit: the CasADi sample step of the LuGre
drive (:func:`_step_function`) and the IPOPT stop for a solve that only chatters
(:class:`_StallStop`).

Used by :mod:`smcdesign.identification.dynamic`.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from smcdesign.friction.lugre import PARAM_VECTOR_ORDER, lugre_rhs
from smcdesign.sim.integrators import rk4

__all__: list[str] = []

FloatArray = NDArray[np.float64]


def _rk4(f: ca.Function, x: Any, u: Any, h: Any, p: Any, n: int) -> Any:
    """``n`` substeps of the engine's RK4 (:func:`smcdesign.sim.integrators.rk4`) over ``h``
    with the input ``u`` held and the parameters ``p`` symbolic."""
    hs = h / n
    for _ in range(n):
        x = rk4(lambda xx: f(xx, u, p), x, hs)
    return x


def _step_function(inertia: float, substeps: int, delta: float | None) -> ca.Function:
    """CasADi ``step(x, u, h, p)``: one sample of ``J θ̈ = u − F(θ̇, z)`` with the LuGre
    state, ``x = (θ, θ̇, z)`` [rad, rad/s, rad], torque ``u`` [N·m] held over ``h`` [s],
    ``p`` in the order of :data:`~smcdesign.friction.lugre.PARAM_VECTOR_ORDER`.

    ``delta`` given: δ enters as that number, not from ``p`` (CasADi's derivative of
    |v|**δ with respect to a symbolic δ is log(0)·0 = NaN at rest, and δ = 2 then uses the
    smooth form (v/vs)²); ``None``: δ is ``p``'s entry (fitted).
    """
    x = ca.SX.sym("x", 3)
    us = ca.SX.sym("u")
    ps = ca.SX.sym("p", 11)
    plist: list[Any] = [ps[i] for i in range(11)]
    if delta is not None:
        plist[PARAM_VECTOR_ORDER.index("delta")] = float(delta)
    dz, fr = lugre_rhs(x[2], x[1], plist)
    f = ca.Function("f", [x, us, ps], [ca.vertcat(x[1], (us - fr) / inertia, dz)])
    hs = ca.SX.sym("h")
    return ca.Function("step", [x, us, hs, ps], [_rk4(f, x, us, hs, ps, substeps)])



class _StallStop(ca.Callback):
    """IPOPT iteration callback that ends a solve which only chatters.

    The output-error problem is non-smooth at rest (|v|, sign v), so near the optimum IPOPT
    may keep taking steps of the same size without reducing its dual infeasibility (and
    the barrier parameter), until the iteration limit. The solve is stopped (IPOPT
    ``User_Requested_Stop``) once, over the last :attr:`WINDOW` iterations, the objective
    has changed by at most :attr:`OBJ_RTOL` relative, the log-parameters by at most
    :attr:`XI_ATOL` (a relative change of the parameters of 1e-4, far below their
    standard errors) and the shooting gaps stay below :attr:`GAP_TOL`.
    """

    WINDOW = 5
    OBJ_RTOL = 1e-7
    XI_ATOL = 1e-4
    GAP_TOL = 1e-6
    WHAT = "objective and parameters flat over 5 iterations"

    def __init__(self, nx: int, ng: int, nxi: int) -> None:
        ca.Callback.__init__(self)
        self._nx, self._ng, self._nxi = nx, ng, nxi
        self._obj: list[float] = []
        self._xi: list[FloatArray] = []
        self.stalled = False
        self.construct("stall_stop", {})

    def get_n_in(self) -> int:
        return int(ca.nlpsol_n_out())

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return str(ca.nlpsol_out(i))

    def get_name_out(self, i: int) -> str:
        return "ret"

    def get_sparsity_in(self, i: int) -> Any:
        name = ca.nlpsol_out(i)
        if name == "f":
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self._nx)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self._ng)
        return ca.Sparsity(0, 0)

    def eval(self, arg: Any) -> list[Any]:
        x = np.asarray(arg[0]).ravel()
        self._obj.append(float(arg[1]))
        self._xi.append(x[: self._nxi].copy())
        gap = float(np.max(np.abs(np.asarray(arg[2])))) if self._ng else 0.0
        w = self.WINDOW
        if len(self._obj) >= w and gap < self.GAP_TOL:
            obj = self._obj[-w:]
            xi = np.array(self._xi[-w:])
            if (max(obj) - min(obj) <= self.OBJ_RTOL * max(abs(obj[-1]), 1e-300)
                    and float(np.max(np.ptp(xi, axis=0), initial=0.0)) <= self.XI_ATOL):
                self.stalled = True
                return [1]
        return [0]

