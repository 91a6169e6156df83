"""Discrete PID position controller: the linear baseline.

v[k] = Kp e[k] + Ki Σ e T + Kd ė_f[k] (+ optional friction feedforward F̂ / K̂_u), with e the
slide position error [m], ė_f the first-difference error rate through a first-order filter
of time constant ``tf``, and the integrator clamped when the DAC saturates (anti-windup).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from smcdesign.controllers.base import (
    REQUIRED,
    ControllerContext,
    ControllerKind,
    DiscreteController,
    Option,
    check_gain,
    friction_option,
)
from smcdesign.controllers.frontends import FirstDifference, FrictionObserver

__all__ = ["PIDParams", "PIDController", "PID_KIND"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PIDParams:
    """PID gains on the slide position error.

    Parameters
    ----------
    kp : float
        Proportional gain [V/m] (> 0).
    ki : float
        Integral gain [V/(m·s)] (>= 0).
    kd : float
        Derivative gain [V·s/m] (>= 0).
    tf : float
        Derivative filter time constant [s] (>= 0; 0 = unfiltered difference).
    u_max : float
        DAC saturation [V] (> 0).
    T : float
        Sample period [s] (> 0).
    friction : FrictionModel, parameters of a registered model, or None
        Optional friction feedforward (drive units), its observer fed with the measured
        drive speed.
    k_u, lead : float
        Nominal torque gain [N·m/V] and lead [m/rad], used only with ``friction``.
    """

    kp: float
    ki: float = 0.0
    kd: float = 0.0
    tf: float = 0.0
    u_max: float = 10.0
    T: float = 2e-4
    friction: Any = None
    k_u: float = 0.1
    lead: float = 7.958e-4

    def __post_init__(self) -> None:
        check_gain("kp", self.kp, "V/m")
        check_gain("ki", self.ki, "V/(m·s)", strict=False)
        check_gain("kd", self.kd, "V·s/m", strict=False)
        check_gain("tf", self.tf, "s", strict=False)
        check_gain("u_max", self.u_max, "V")
        check_gain("T", self.T, "s")
        check_gain("k_u", self.k_u, "N·m/V")
        check_gain("lead", self.lead, "m/rad")
        object.__setattr__(self, "friction", friction_option(self.friction))


class PIDController(DiscreteController):
    """Discrete PID (see module docstring). Logs ``e`` [m], ``e_dot`` [m/s], ``F_hat`` [V].

    Composes a :class:`~smcdesign.controllers.frontends.FirstDifference` in measured units
    (:attr:`front_end`) and a :class:`~smcdesign.controllers.frontends.FrictionObserver`
    (:attr:`friction_observer`) fed with the drive velocity (measured velocity / lead).
    State vector: ``y_prev`` [m], ``e_int`` [m·s], ``ed_f`` [m/s], then the observer's states
    (``z_hat`` or ``z_hat_1..``; one unused without feedforward).
    """

    log_names = ("e", "e_dot", "F_hat")

    def __init__(self, params: PIDParams, name: str = "pid"):
        if not isinstance(params, PIDParams):
            raise TypeError(f"params must be PIDParams, got {type(params).__name__}")
        self.params = params
        self.T = params.T
        self.name = name
        #: Measured velocity by first difference (slide units).
        self.front_end = FirstDifference(params.lead, params.T, coordinate="measured")
        #: Friction feedforward F̂ (drive units).
        self.friction_observer = FrictionObserver(params.friction, params.T)
        self.state_names = (self.front_end.state_names + ("e_int", "ed_f")
                            + self.friction_observer.state_names)

    def _place(self, x_fe: FloatArray) -> FloatArray:
        x = np.zeros(self.nc)
        x[0] = x_fe[0]
        x[3:] = self.friction_observer.initial_state()
        return x

    def initial_state(self, y0: float = 0.0) -> FloatArray:
        """At rest at ``y0`` [m]: y_prev = y0, the observer at rest, all else zero."""
        return self._place(self.front_end.initial_state(y0))

    def linearization_state(self, velocity: float) -> FloatArray:
        """Rest with the first-difference velocity at ``velocity`` (drive units/s)."""
        return self._place(self.front_end.linearization_state(velocity))

    def step_expr(self, xc: Any, y: Any, ref: Any) -> tuple[Any, Any, Any]:
        p = self.params
        e_int, ed_f = xc[1], xc[2]
        z_hat = xc[3 : self.nc]
        est = self.front_end.estimate_expr(xc[0:1], y)
        e = ref[0] - y
        ed_raw = ref[1] - est.measured_velocity
        alpha = p.T / (p.tf + p.T)
        ed_n = ed_f + alpha * (ed_raw - ed_f)
        z_n, f_hat = self.friction_observer.step_expr(z_hat, est.velocity)
        ff = f_hat / p.k_u if p.friction is not None else 0.0 * y
        e_int_try = e_int + p.T * e
        v_raw = p.kp * e + p.ki * e_int_try + p.kd * ed_n + ff
        v = ca.fmax(-p.u_max, ca.fmin(p.u_max, v_raw))
        # conditional integration: freeze the integrator while saturated
        e_int_n = ca.if_else(ca.fabs(v_raw) > p.u_max, e_int, e_int_try)
        x_fe_n = self.front_end.advance_expr(est, None)
        return ca.vertcat(x_fe_n, e_int_n, ed_n, z_n), v, [e, ed_n, ff]

    def describe(self) -> dict[str, Any]:
        p = self.params
        return {"name": self.name, "kp_V_per_m": p.kp, "ki": p.ki, "kd": p.kd, "tf_s": p.tf}


# ------------------------------------------------------------------------------------------
# registry entry (smcdesign.controllers.registry)
# ------------------------------------------------------------------------------------------
def _build_pid(opts: dict[str, Any], ctx: ControllerContext) -> PIDController:
    plant = ctx.nominal_plant
    if opts["feedforward"] and plant.friction is None:
        raise ValueError("feedforward=True needs a friction model in the nominal plant")
    params = PIDParams(
        kp=opts["kp"], ki=opts["ki"], kd=opts["kd"], tf=opts["tf"],
        u_max=ctx.dac_limit,
        T=ctx.T,
        friction=plant.friction if opts["feedforward"] else None,
        k_u=plant.actuator_gain, lead=plant.transmission,
    )
    return PIDController(params, name=opts["name"])


#: PID on the measured position, optionally with friction feedforward.
PID_KIND = ControllerKind(
    summary="PID on the measured position (optional friction feedforward)",
    options=(
        Option("kp", "number", REQUIRED, "V/m", "proportional gain", nullable=False),
        Option("ki", "number", 0.0, "V/(m·s)", "integral gain", nullable=False),
        Option("kd", "number", 0.0, "V·s/m", "derivative gain", nullable=False),
        Option("tf", "number", 0.0, "s", "derivative filter time constant",
               nullable=False),
        Option("feedforward", "bool", False, "",
               "friction feedforward from the nominal plant's friction", nullable=False),
        Option("name", "text", "pid", "", "controller name", nullable=False),
    ),
    builder=_build_pid,
)
