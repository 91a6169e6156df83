"""Base class of discrete-time controllers with explicit state, expressed in CasADi.

A controller maps, once per sample k,

    (xc[k], y[k], ref[k]) -> (xc[k+1], v[k], log[k])

with ``y`` the measured slide position [m], ``ref = (r, r_dot, r_ddot)`` the slide reference
[m, m/s, m/s²] and ``v`` the command voltage [V] sent to the DAC. Because the step is a CasADi
expression, one definition serves the compiled closed-loop engine (:mod:`smcdesign.sim.closedloop`),
python-control analysis, and C code generation (:mod:`smcdesign.export.ccode`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from smcdesign._core.validate import integer_choice, real

__all__ = ["DiscreteController", "check_gain", "check_choice_int"]

FloatArray = NDArray[np.float64]


def check_gain(name: str, value: float, unit: str, *, minimum: float = 0.0,
               strict: bool = True) -> float:
    """Validate a controller gain: finite and > ``minimum`` (or >= when not ``strict``)."""
    return real(name, value, unit, minimum=minimum, strict=strict)


#: Validate an integer option (bools are rejected, numpy integers accepted).
check_choice_int = integer_choice


class DiscreteController(ABC):
    """A sampled controller with explicit state (see module docstring).

    Subclasses define ``state_names``, ``log_names``, :meth:`initial_state` and
    :meth:`step_expr`. :meth:`step_function` compiles the step once per instance.
    """

    #: Names of the controller states, in order.
    state_names: tuple[str, ...] = ()
    #: Names of the logged per-sample signals, in order.
    log_names: tuple[str, ...] = ()
    #: Sample period [s].
    T: float = 2e-4
    #: Human-readable name used in reports.
    name: str = "controller"

    @property
    def nc(self) -> int:
        """Number of controller states."""
        return len(self.state_names)

    @abstractmethod
    def initial_state(self, y0: float = 0.0) -> FloatArray:
        """Controller state for a loop that starts at rest with measured position ``y0`` [m]."""

    def linearization_state(self, velocity: float) -> FloatArray:
        """Controller state at rest whose velocity estimate is ``velocity`` (drive units/s).

        Analysis linearises the step there: just off zero velocity, so that |v| in a friction
        observer is differentiated on its presliding branch. Default: the rest state.
        """
        del velocity
        return np.asarray(self.initial_state(0.0), float).copy()

    @abstractmethod
    def step_expr(self, xc: Any, y: Any, ref: Any) -> tuple[Any, Any, Any]:
        """Symbolic step: returns ``(xc_next, v_command [V], log)`` CasADi expressions."""

    def step_function(self) -> ca.Function:
        """The compiled step ``(xc, y, ref) -> (xc_next, v, log)`` (built once)."""
        fn = self.__dict__.get("_step_fn")
        if fn is None:
            xc = ca.SX.sym("xc", max(self.nc, 1))
            y = ca.SX.sym("y")
            ref = ca.SX.sym("ref", 3)
            xn, v, log = self.step_expr(xc[: self.nc] if self.nc else xc, y, ref)
            if self.nc == 0:
                xn = ca.SX.zeros(1)
            log = ca.vertcat(*log) if isinstance(log, (list, tuple)) else log
            if log.numel() == 0:
                log = ca.SX.zeros(0, 1)
            fn = ca.Function(
                f"{self.name}_step",
                [xc, y, ref],
                [xn, v, log],
                ["xc", "y", "ref"],
                ["xc_next", "v", "log"],
            )
            self.__dict__["_step_fn"] = fn
        return fn

    def step(self, xc: ArrayLike, y: float, ref: ArrayLike) -> tuple[FloatArray, float, FloatArray]:
        """Numeric step (for tests and the C-code match check)."""
        res = self.step_function()(np.asarray(xc, float), float(y), np.asarray(ref, float))
        return (
            np.asarray(res[0]).ravel(),
            float(res[1]),
            np.asarray(res[2]).ravel(),
        )

    def describe(self) -> dict[str, Any]:
        """Design values for reports (override to add gains)."""
        return {"name": self.name, "T": self.T}
