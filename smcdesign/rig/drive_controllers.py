"""The experimenter's controllers of the virtual experiments (:mod:`smcdesign.rig.experiments`):
a velocity PI for the constant-velocity sweep, a position PD for the inertia trajectory and
an open-loop command schedule, all :class:`~smcdesign.controllers.base.DiscreteController`
commanding volts, so that every experiment runs on the one closed-loop engine."""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from smcdesign._core.validate import nonnegative, positive
from smcdesign.controllers.base import DiscreteController

__all__ = ["VelocityPI", "PositionPD", "CommandSchedule"]

FloatArray = NDArray[np.float64]


class _DriveController(DiscreteController):
    """Common part: drive coordinate from the measured position, torque → volts, biquads.

    The law works in the drive coordinate θ = y / ``transmission`` and in torque (force)
    units; the command is divided by ``actuator_gain`` [N·m/V or N/V] and passes through the
    biquads ``filters`` (transposed direct form II, two states each) to give volts.
    """

    def __init__(self, T: float, transmission: float, actuator_gain: float,
                 filters: list[FloatArray] | None) -> None:
        self.T = positive("T", T, "s")
        self.transmission = positive("transmission", transmission, None)
        self.actuator_gain = positive("actuator_gain", actuator_gain, None)
        rows = [np.asarray(f, dtype=float).ravel() for f in (filters or [])]
        for r in rows:
            if r.size != 5 or not np.all(np.isfinite(r)):
                raise ValueError("filters must be finite rows [b0, b1, b2, a1, a2]")
        self.filters = rows

    def initial_state(self, y0: float = 0.0) -> FloatArray:
        """At rest at measured position ``y0``: θ_prev = y0 / transmission, all else 0."""
        x = np.zeros(self.nc)
        x[0] = y0 / self.transmission
        return x

    def _filter_states(self) -> tuple[str, ...]:
        return tuple(f"filter{i}_{j}" for i in range(len(self.filters)) for j in (1, 2))

    def _volts(self, u: Any, fst: Any) -> tuple[Any, list[Any]]:
        """Volts for torque ``u`` through the biquads, and the biquads' next states."""
        v = u / self.actuator_gain
        nxt: list[Any] = []
        for i, (b0, b1, b2, a1, a2) in enumerate(self.filters):
            s1, s2 = fst[2 * i], fst[2 * i + 1]
            out = b0 * v + s1
            nxt += [b1 * v - a1 * out + s2, b2 * v - a2 * out]
            v = out
        return v, nxt


class VelocityPI(_DriveController):
    """Velocity PI on the first difference of the measured drive position, command in volts.

    ``u = Kp e + Ki ∫e + J_ff·θ̈_ref`` [N·m or N] with ``e = θ̇_ref − (θ_k − θ_{k−1})/T``,
    θ = y / transmission; the reference ``(r, ṙ, r̈)`` is that of the measured position [m],
    so θ̇_ref = ṙ / transmission, θ̈_ref = r̈ / transmission (acceleration feedforward with
    the inertia ``inertia_ff``, 0 to disable). Output: ``u / actuator_gain`` through the
    biquads ``filters``.
    """

    name = "velocity_pi"

    def __init__(self, T: float, kp: float, ki: float, *, transmission: float = 1.0,
                 actuator_gain: float = 1.0, inertia_ff: float = 0.0,
                 filters: list[FloatArray] | None = None) -> None:
        super().__init__(T, transmission, actuator_gain, filters)
        self.kp = positive("kp", kp, None)
        self.ki = nonnegative("ki", ki, None)
        self.inertia_ff = nonnegative("inertia_ff", inertia_ff, None)
        self.state_names = ("theta_prev", "integral", *self._filter_states())

    def step_expr(self, xc: Any, y: Any, ref: Any) -> tuple[Any, Any, Any]:
        theta = y / self.transmission
        w = (theta - xc[0]) / self.T
        e = ref[1] / self.transmission - w
        integ = xc[1] + e * self.T
        u = self.kp * e + self.ki * integ + self.inertia_ff * ref[2] / self.transmission
        v, fst = self._volts(u, xc[2:])
        return ca.vertcat(theta, integ, *fst), v, []

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), "kp": self.kp, "ki": self.ki,
                "inertia_ff": self.inertia_ff, "filters": len(self.filters)}


class PositionPD(_DriveController):
    """PD position control of the drive coordinate, command in volts.

    ``u = Kp (r − θ_k) + Kd (ṙ − (θ_k − θ_{k−1})/T)`` [N·m or N], θ = y / transmission and
    ``(r, ṙ)`` the reference of the measured position divided by the transmission. Output:
    ``u / actuator_gain`` through the biquads ``filters``.
    """

    name = "position_pd"

    def __init__(self, T: float, kp: float, kd: float, *, transmission: float = 1.0,
                 actuator_gain: float = 1.0, filters: list[FloatArray] | None = None) -> None:
        super().__init__(T, transmission, actuator_gain, filters)
        self.kp = positive("kp", kp, None)
        self.kd = nonnegative("kd", kd, None)
        self.state_names = ("theta_prev", *self._filter_states())

    def step_expr(self, xc: Any, y: Any, ref: Any) -> tuple[Any, Any, Any]:
        theta = y / self.transmission
        r, rd = ref[0] / self.transmission, ref[1] / self.transmission
        u = self.kp * (r - theta) + self.kd * (rd - (theta - xc[0]) / self.T)
        v, fst = self._volts(u, xc[1:])
        return ca.vertcat(theta, *fst), v, []

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), "kp": self.kp, "kd": self.kd,
                "filters": len(self.filters)}


class CommandSchedule(DiscreteController):
    """Open loop: plays a sampled command ``volts[k]`` [V] at sample k (held afterwards).

    The state is the sample counter; the measurement and reference are ignored.
    """

    state_names = ("k",)
    name = "command_schedule"

    def __init__(self, T: float, volts: ArrayLike) -> None:
        self.T = positive("T", T, "s")
        v = np.asarray(volts, dtype=float).ravel()
        if v.size == 0 or not np.all(np.isfinite(v)):
            raise ValueError("volts must be a non-empty finite sampled command [V]")
        self.volts = v

    def initial_state(self, y0: float = 0.0) -> FloatArray:
        return np.zeros(1)

    def step_expr(self, xc: Any, y: Any, ref: Any) -> tuple[Any, Any, Any]:
        v = self.volts
        if v.size == 1:
            return xc[0] + 1.0, ca.SX(float(v[0])), []
        # linear interpolation on the integer grid: exactly volts[k] at sample k
        table = ca.interpolant(f"{self.name}_table", "linear",
                               [np.arange(v.size, dtype=float)], v)
        k = ca.fmin(xc[0], float(v.size - 1))
        return xc[0] + 1.0, table(k), []


# ---- running an experiment on the engine -----------------------------------------------------
