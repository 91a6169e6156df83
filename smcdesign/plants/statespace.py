"""A plant from the user's own linear model (``control.StateSpace``) with friction at its input.

The user's continuous-time model ẋ = A x + B u_in, y = C x describes the mechanics (any order:
flexible modes, a measured model, a model reduced from FE), with one input: the force or
torque at the drive. Friction acts at that input, opposing the drive velocity:

    ẋ = A x + B (u − F(v_drive, z)),   v_drive = x[drive_velocity]

The measured position is output ``measured_output`` of C. Everything the toolbox needs is
declared by the caller or derived from (A, B, C) with the derivation stated:

* drive inertia: 1 / B[drive_velocity] (the instantaneous acceleration per unit input);
* rigid-body inertia: the low-frequency limit 1 / lim s² G(s) of the input → drive-position
  transfer function, from the modal form;
* rest direction: the null space of A (the rigid-body mode), scaled to unit measured position.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import casadi as ca
import numpy as np

from smcdesign._core.validate import real
from smcdesign.errors import ModelError
from smcdesign.plants.base import PlantModel, compose

__all__ = ["from_statespace", "StateSpaceMech"]


class StateSpaceMech:
    """The user's matrices (the ``mech`` of a state-space plant), with ``to_dict``."""

    def __init__(self, A: Any, B: Any, C: Any, meta: dict[str, Any]):
        self.A = np.asarray(A, float)
        self.B = np.asarray(B, float)
        self.C = np.asarray(C, float)
        self.meta = dict(meta)

    def to_dict(self) -> dict[str, Any]:
        """Matrices as nested lists and the declared quantities."""
        return {"A": self.A.tolist(), "B": self.B.ravel().tolist(), "C": self.C.tolist(),
                **self.meta}

    def __repr__(self) -> str:
        return f"StateSpaceMech({self.to_dict()!r})"


def _rigid_inertia(A: np.ndarray, B: np.ndarray, c_pos: np.ndarray) -> float:
    """1 / lim_{s→0} s² c (sI − A)^{-1} B: the mass the input sees at low frequency."""
    n = A.shape[0]
    # s² G(s) at s → 0 by the modal limit: evaluate at a few small s and extrapolate
    ev = np.abs(np.linalg.eigvals(A))
    nz = ev[ev > 1e-6 * max(1.0, float(ev.max()) if ev.size else 1.0)]  # as PlantModel.modes
    s0 = 1e-3 * (float(nz.min()) if nz.size else 1.0)
    vals = []
    for s in (s0, 2 * s0):
        g = c_pos @ np.linalg.solve(s * np.eye(n) - A, B)
        vals.append(float(np.real(s * s * np.ravel(g)[0])))
    lim = 2 * vals[0] - vals[1]  # Richardson: the error is O(s)
    if not lim > 0:
        raise ModelError(
            "state-space plant: the drive position has no rigid-body (double-integrator) "
            "behaviour, so its rigid inertia cannot be derived; pass rigid_inertia"
        )
    return 1.0 / lim


def from_statespace(
    sys: Any,
    friction: Any,
    *,
    drive_position: int,
    drive_velocity: int,
    actuator_gain: float,
    u_max: float = 10.0,
    measured_output: int = 0,
    transmission: float = 1.0,
    drive_inertia: float | None = None,
    rigid_inertia: float | None = None,
    input_unit: str = "N",
    drive_unit: str = "m",
    name: str = "state_space",
) -> PlantModel:
    """A :class:`PlantModel` from a continuous ``control.StateSpace`` plus a friction model.

    Parameters
    ----------
    sys : control.StateSpace
        Continuous-time mechanics, one input (force/torque at the drive [``input_unit``]).
    friction : FrictionModel, parameters of a registered model, mapping, or None
        Friction at the input, in the drive's units.
    drive_position, drive_velocity : int
        State indices of the drive coordinate and its velocity (ẋ[drive_position] must be
        x[drive_velocity]).
    actuator_gain : float
        Input per command volt [``input_unit``/V].
    u_max : float
        Command limit [V].
    measured_output : int
        Row of C that is the measured position [m].
    transmission : float
        Measured position per unit of drive coordinate.
    drive_inertia, rigid_inertia : float, optional
        Override the derivations of the module docstring.
    name : str
        Label.
    """
    import control

    if not isinstance(sys, control.StateSpace):
        raise TypeError(f"sys must be a control.StateSpace, got {type(sys).__name__}")
    if sys.isdtime(strict=True):
        raise ModelError("state-space plant: sys must be continuous-time (dt = 0)")
    A = np.asarray(sys.A, float)
    B = np.asarray(sys.B, float)
    C = np.asarray(sys.C, float)
    n = A.shape[0]
    if B.shape[1] != 1:
        raise ModelError(f"state-space plant: sys must have one input, got {B.shape[1]}")
    for label, idx, size in (("drive_position", drive_position, n),
                             ("drive_velocity", drive_velocity, n),
                             ("measured_output", measured_output, C.shape[0])):
        if not isinstance(idx, (int, np.integer)) or not 0 <= idx < size:
            raise ModelError(f"state-space plant: {label} must be an index < {size}, got {idx}")
    row = np.zeros(n)
    row[drive_velocity] = 1.0
    if not np.allclose(A[drive_position], row, atol=1e-12) or abs(B[drive_position, 0]) > 0:
        raise ModelError(
            f"state-space plant: d x[{drive_position}]/dt must equal x[{drive_velocity}] "
            "(drive position and velocity as declared)"
        )
    b_w = float(B[drive_velocity, 0])
    if drive_inertia is None:
        if not b_w > 0:
            raise ModelError(
                "state-space plant: B[drive_velocity] must be > 0 (1/drive inertia); "
                "pass drive_inertia"
            )
        drive_inertia = 1.0 / b_w
    drive_inertia = real("drive_inertia", drive_inertia, None, minimum=0.0, strict=True)
    c_drive = np.zeros(n)
    c_drive[drive_position] = 1.0
    if rigid_inertia is None:
        rigid_inertia = _rigid_inertia(A, B, c_drive)
    rigid_inertia = real("rigid_inertia", rigid_inertia, None, minimum=0.0, strict=True)
    # rest direction: null space of A, unit measured position
    _, sv, vt = np.linalg.svd(A)
    null = vt[-1] if sv[-1] <= 1e-9 * max(1.0, float(sv[0])) else np.zeros(n)
    cm = float(C[measured_output] @ null)
    rest = null / cm if abs(cm) > 0 else np.zeros(n)
    rest[np.abs(rest) < 1e-6 * max(1.0, float(np.max(np.abs(rest))))] = 0.0  # SVD round-off
    states = tuple(str(s) for s in sys.state_labels)
    Ad, Bd, Cm = ca.DM(A), ca.DM(B), ca.DM(C[measured_output : measured_output + 1])

    def rhs(x: Any, u: Any, fr: Any) -> Any:
        return ca.mtimes(Ad, x) + ca.mtimes(Bd, u - fr)

    mech = StateSpaceMech(A, B, C, {
        "drive_position": int(drive_position), "drive_velocity": int(drive_velocity),
        "measured_output": int(measured_output),
    })

    def rebuild(m: Any, fr: Any) -> PlantModel:
        return from_statespace(
            control.ss(m.A, m.B, m.C, 0, states=list(states)), fr,
            drive_position=drive_position, drive_velocity=drive_velocity,
            actuator_gain=actuator_gain, u_max=u_max, measured_output=measured_output,
            transmission=transmission, drive_inertia=drive_inertia,
            rigid_inertia=rigid_inertia, input_unit=input_unit, drive_unit=drive_unit,
            name=name,
        )

    return compose(
        name, states, rhs, lambda x: ca.mtimes(Cm, x), friction, mech=mech,
        drive_position=int(drive_position), drive_velocity=int(drive_velocity),
        drive_inertia=drive_inertia, rigid_inertia=rigid_inertia,
        actuator_gain=actuator_gain, u_max=u_max, transmission=transmission,
        rest_direction=tuple(float(r) for r in rest), input_unit=input_unit,
        drive_unit=drive_unit, rebuild=rebuild,
    )


_SS_KEYS = {"A", "B", "C", "drive_position", "drive_velocity", "actuator_gain", "u_max",
            "measured_output", "transmission", "drive_inertia", "rigid_inertia", "input_unit",
            "drive_unit", "states"}


def from_table(table: Mapping[str, Any], friction: Any) -> PlantModel:
    """``[rig.plant] kind = "state_space"``: matrices ``A``, ``B``, ``C`` (nested lists) and
    the keywords of :func:`from_statespace`."""
    import control

    unknown = sorted(set(table) - _SS_KEYS)
    if unknown:
        raise ValueError(f"unknown state-space plant key(s): {', '.join(unknown)}")
    for key in ("A", "B", "C", "drive_position", "drive_velocity", "actuator_gain"):
        if key not in table:
            raise ValueError(f"state-space plant: missing key {key!r}")
    try:
        A = np.array(table["A"], dtype=float)
        B = np.array(table["B"], dtype=float).reshape(-1, 1)
        C = np.atleast_2d(np.array(table["C"], dtype=float))
    except (TypeError, ValueError) as exc:
        raise ValueError(f"state-space plant: A, B, C must be numeric matrices ({exc})") from None
    kw = {k: v for k, v in table.items() if k not in ("A", "B", "C", "states")}
    states = table.get("states")
    sys = control.ss(A, B, C, 0, states=list(states) if states else None)
    return from_statespace(sys, friction, **kw)
