"""Linearisation at rest of the plant (presliding friction) and of the controller step.

:func:`presliding_plant` is the two-mass plant linearised at rest with the presliding
friction F ≈ σ0 θ + (σ1+σ2) θ̇ (torque → slide position); :func:`linearize_controller`
differentiates the *actual* CasADi controller step (Kalman filter, first differences,
friction observer, integral of e — everything the C code runs) into a
:class:`LinearController`.

The variable gain K = |u − u_m| + η (eqs. 12–16) multiplies sat(S/(Ĵφ)); for small signals
|u − u_m|·sat(·) is of second order, so the small-signal controller is the fixed-gain one with
K = η. Design analyses freeze K at a chosen value (:func:`frozen_gain`), typically the
fixed-K equivalent of :func:`smcdesign.design.bounds.switching_gain_bound`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import control
import numpy as np

from smcdesign.analysis.lti import FloatArray
from smcdesign.controllers.base import DiscreteController
from smcdesign.controllers.smc import SlidingModeController, SMCParams
from smcdesign.plants.ballscrew import PlantModel

__all__ = [
    "presliding_plant",
    "frozen_gain",
    "LinearController",
    "linearize_controller",
]

#: Velocity [rad/s] of the operating point at which the controller step is differentiated.
#: The LuGre observer contains |v| and sign(v); CasADi differentiates them to 0 at v = 0,
#: which would drop the observer's presliding integration ẑ ← ẑ + T v. Just off zero the
#: derivative is the presliding limit up to a relative error σ0 ε T / g ≈ 1e-10.
_LINEARIZATION_VELOCITY = 1e-9


def presliding_plant(plant: PlantModel) -> Any:
    """Linear plant at rest with presliding friction, torque [N·m] → slide position x2 [m].

    From ``plant.linearize(friction="presliding")`` (the CasADi Jacobian at rest:
    F ≈ σ0 z + (σ1+σ2) θ̇, ż = θ̇). In that linearisation ż = θ̇, so z − θ is conserved and
    uncontrollable from the torque (a pole at s = 0 that no input reaches); from rest it is
    0, so z is replaced by θ: F ≈ σ0 θ + (σ1+σ2) θ̇, as in the module docstring. States:
    the model's states without ``z``.
    """
    lin = plant.linearize(friction="presliding")
    A = np.asarray(lin.A, float)
    B = np.asarray(lin.B, float)
    C = np.asarray(lin.C, float)[0:1, :]
    names = list(lin.state_labels)
    ith = plant.drive_position
    nm = plant.n_mech
    fm = plant.friction
    clocks = [nm + i for i in (fm.clock_states if fm is not None else ())]
    for ic in clocks:  # a clock state (drifting friction): dτ/dt = 1 and F = 0 at rest
        if np.any(A[ic] != 0.0) or np.any(B[ic] != 0.0) or np.any(A[:, ic] != 0.0):
            raise ValueError(f"presliding linearisation: clock state {names[ic]} is coupled "
                             "to the motion at rest")
    izs = [i for i in plant.friction_states if i not in clocks]
    for iz in izs:
        if not np.allclose(A[iz], A[ith], rtol=1e-12, atol=0.0):
            raise ValueError(
                f"presliding linearisation: d{names[iz]}/dt differs from d{names[ith]}/dt"
            )
    keep = [i for i in range(len(names)) if i not in izs and i not in clocks]
    kth = keep.index(ith)
    Ar = A[np.ix_(keep, keep)].copy()
    Cr = C[:, keep].copy()
    for iz in izs:
        Ar[:, kth] += A[keep, iz]
        Cr[:, kth] += C[:, iz]
    return control.ss(
        Ar,
        B[keep, :],
        Cr,
        np.zeros((1, 1)),
        inputs=["torque"],
        outputs=["x2"],
        states=[names[i] for i in keep],
        name=f"{plant.name}_presliding",
    )


def frozen_gain(params: SMCParams, K: float) -> SMCParams:
    """The fixed-gain controller with K frozen at ``K`` [V] (same λ, φ, Ĵ, F̂, filter)."""
    if not isinstance(params, SMCParams):
        raise TypeError(f"params must be SMCParams, got {type(params).__name__}")
    if not (isinstance(K, (int, float)) and math.isfinite(K) and K >= 0):
        raise ValueError(f"K must be a finite gain >= 0 [V], got {K!r}")
    return dataclasses.replace(params, gain="fixed", K=float(K), K_max=None)


@dataclass(frozen=True)
class LinearController:
    """A discrete controller linearised at rest: xc⁺ = A xc + B w, v = C xc + D w.

    ``w = [y (m), r (m), r_dot (m/s), r_ddot (m/s²)]``, v in V.

    Attributes
    ----------
    sys : control.StateSpace
        The linear controller (dt = T), inputs ``y, r, r_dot, r_ddot``, output ``v``.
    x0 : ndarray
        Operating point of the controller state at which it was differentiated.
    """

    sys: Any
    x0: FloatArray

    @property
    def feedback(self) -> Any:
        """The y → v channel (SISO)."""
        return self.sys[0, 0]

    def to_dict(self) -> dict[str, Any]:
        """Matrices as nested lists, with the state names."""
        return {
            "states": list(self.sys.state_labels),
            "inputs": list(self.sys.input_labels),
            "A": np.asarray(self.sys.A).tolist(),
            "B": np.asarray(self.sys.B).tolist(),
            "C": np.asarray(self.sys.C).tolist(),
            "D": np.asarray(self.sys.D).tolist(),
            "dt": float(self.sys.dt),
        }


def _operating_state(controller: DiscreteController) -> FloatArray:
    """The controller's own linearisation point at a drive velocity of
    :data:`_LINEARIZATION_VELOCITY` (see :meth:`DiscreteController.linearization_state`)."""
    return np.asarray(controller.linearization_state(_LINEARIZATION_VELOCITY), float)


def linearize_controller(controller: DiscreteController) -> LinearController:
    """Linearise the controller's CasADi step (the exact sampled law) at rest.

    A sliding mode controller must have a continuous switching function (φ > 0) and a fixed
    gain (use :func:`frozen_gain` for the variable-gain law). The Jacobian is taken at
    a state with a velocity estimate of 1e-9 rad/s (see ``_LINEARIZATION_VELOCITY``) so that
    the LuGre observer gets its presliding derivative.
    """
    if not isinstance(controller, DiscreteController):
        raise TypeError(
            f"controller must be a DiscreteController, got {type(controller).__name__}"
        )
    if isinstance(controller, SlidingModeController):
        p = controller.params
        if p.phi <= 0:
            raise ValueError(
                "phi must be > 0 [rad/s] to linearise a sliding mode controller "
                "(sgn(S) has no linearisation; use a boundary layer)"
            )
        if p.gain != "fixed":
            raise ValueError(
                "linearize a fixed-gain controller: freeze the variable gain with "
                "frozen_gain(params, K)"
            )
    fn = controller.step_function()
    nc = max(controller.nc, 1)
    xc = ca.SX.sym("xc", nc)
    w = ca.SX.sym("w", 4)
    xn, v, _ = fn(xc, w[0], w[1:4])
    jac = ca.Function(
        "ctrl_jacobian", [xc, w], [ca.jacobian(xn, xc), ca.jacobian(xn, w), ca.jacobian(v, xc),
                         ca.jacobian(v, w)]
    )
    x0 = _operating_state(controller) if controller.nc else np.zeros(1)
    A, B, C, D = (np.asarray(m, float) for m in jac(x0, np.zeros(4)))
    states = list(controller.state_names) if controller.nc else ["none"]
    sys = control.ss(
        A, B, C, D, dt=controller.T,
        inputs=["y", "r", "r_dot", "r_ddot"], outputs=["v"], states=states,
        name=f"{controller.name}_lin",
    )
    return LinearController(sys=sys, x0=x0)
