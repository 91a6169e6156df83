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

from smcdesign.controllers.base import DiscreteController, check_gain
from smcdesign.friction import as_friction_model

__all__ = ["PIDParams", "PIDController"]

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
        if self.friction is not None:
            try:
                object.__setattr__(self, "friction", as_friction_model(self.friction))
            except TypeError:
                raise ValueError(
                    "friction must be a friction model, its parameters or None, got "
                    f"{type(self.friction).__name__}"
                ) from None
            except ValueError as exc:
                raise ValueError(f"friction: {exc}") from None


class PIDController(DiscreteController):
    """Discrete PID (see module docstring). Logs ``e`` [m], ``e_dot`` [m/s], ``F_hat`` [V]."""

    log_names = ("e", "e_dot", "F_hat")

    def __init__(self, params: PIDParams, name: str = "pid"):
        if not isinstance(params, PIDParams):
            raise TypeError(f"params must be PIDParams, got {type(params).__name__}")
        self.params = params
        self.T = params.T
        self.name = name
        nz = 1 if params.friction is None else params.friction.nz  # one unused without
        znames = ("z_hat",) if nz == 1 else tuple(f"z_hat_{i + 1}" for i in range(nz))
        self.state_names = ("y_prev", "e_int", "ed_f") + znames

    def initial_state(self, y0: float = 0.0) -> FloatArray:
        x = np.zeros(self.nc)
        x[0] = y0
        return x

    def linearization_state(self, velocity: float) -> FloatArray:
        """Rest with the first-difference velocity at ``velocity`` (drive units/s)."""
        x0 = self.initial_state(0.0)
        x0[0] = -velocity * self.T * self.params.lead
        return x0

    def step_expr(self, xc: Any, y: Any, ref: Any) -> tuple[Any, Any, Any]:
        p = self.params
        y_p, e_int, ed_f = xc[0], xc[1], xc[2]
        z_hat = xc[3 : self.nc]
        e = ref[0] - y
        vel = (y - y_p) / p.T
        ed_raw = ref[1] - vel
        alpha = p.T / (p.tf + p.T)
        ed_n = ed_f + alpha * (ed_raw - ed_f)
        if p.friction is not None:
            z_n, f_hat = p.friction.observer_update(z_hat, vel / p.lead, p.T)
            ff = f_hat / p.k_u
        else:
            z_n, ff = z_hat, 0.0 * y
        e_int_try = e_int + p.T * e
        v_raw = p.kp * e + p.ki * e_int_try + p.kd * ed_n + ff
        v = ca.fmax(-p.u_max, ca.fmin(p.u_max, v_raw))
        # conditional integration: freeze the integrator while saturated
        e_int_n = ca.if_else(ca.fabs(v_raw) > p.u_max, e_int, e_int_try)
        return ca.vertcat(y, e_int_n, ed_n, z_n), v, [e, ed_n, ff]

    def describe(self) -> dict[str, Any]:
        p = self.params
        return {"name": self.name, "kp_V_per_m": p.kp, "ki": p.ki, "kd": p.kd, "tf_s": p.tf}
