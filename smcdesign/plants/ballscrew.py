"""Ball-screw slide plant (paper Table 1): reduced-order and two-mass models in CasADi.

Coordinates (SI): screw angle θ [rad], screw speed ω [rad/s], nut position x1 [m], slide
position x2 [m], LuGre bristle state z [rad] (friction acts on the screw, in torque units
N·m, as in the paper's eq. 2). The input is the motor torque u [N·m] = K_u × command voltage.

* Reduced-order model (paper eq. 2): J θ̈ + F(θ̇, z) = u, J = J_rot + (M1 + M2) l_p²,
  slide position x2 = l_p θ. States ``[theta, omega, z]``.

Both are :class:`~smcdesign.plants.base.PlantModel` built by
:func:`~smcdesign.plants.base.compose`; any registered friction model can sit on the screw.

* Two-mass model (Fig. 1, our reading): J_rot θ̈ = u − F − l_p f_nut,
  M1 ẍ1 = f_nut − f_flex, M2 ẍ2 = f_flex, with f_nut = K_Nut (l_p θ − x1) + B_Nut (l_p ω − v1)
  and f_flex = K_f (x1 − x2) + B_f (v1 − v2). States
  ``[theta, omega, x1, v1, x2, v2, z]``. Only x2 is measured.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from smcdesign._core.validate import real
from smcdesign.plants.base import ModalData, PlantModel, compose

__all__ = [
    "BallScrewParams",
    "PlantModel",
    "reduced_order_model",
    "two_mass_model",
    "slide_um_to_rad",
    "rad_to_slide_um",
    "volts_to_torque",
    "torque_to_volts",
    "ModalData",
    "ball_screw_reduced",
    "ball_screw_two_mass",
]

FloatArray = NDArray[np.float64]

_UNITS = {
    "j_rot": "kg·m²",
    "m1": "kg",
    "m2": "kg",
    "lead": "m/rad",
    "k_f": "N/m",
    "b_f": "N·s/m",
    "k_nut": "N/m",
    "b_nut": "N·s/m",
    "k_u": "N·m/V",
    "u_max": "V",
}


@dataclass(frozen=True)
class BallScrewParams:
    """Mechanical parameters of the ball-screw slide (defaults: paper Table 1).

    Parameters
    ----------
    j_rot : float
        Rotational inertia of ball screw and motor J_rot [kg·m²] (Table 1: 5.94e-5).
    m1 : float
        Nut-flexure mass M1 [kg] (Table 1: 0.653).
    m2 : float
        Slide mass M2 [kg] (Table 1: 11.79).
    lead : float
        Lead pitch l_p [m/rad] (Table 1: 7.958e-4, i.e. 5 mm per revolution).
    k_f : float
        Flexure stiffness K_f [N/m] (Table 1: 7.1e6).
    b_f : float
        Flexure damping B_f [N·s/m] (Table 1: 41.59).
    k_nut : float
        Nut rigidity K_Nut [N/m] (Table 1: 8.828e7).
    b_nut : float
        Nut damping B_Nut [N·s/m]. *Not in the paper*: assumed 200 N·s/m, which gives the
        nut mode (≈ 1.93 kHz) a damping ratio ≈ 0.015, typical of a preloaded ball nut.
    k_u : float
        Amplifier + motor torque gain K_u [N·m/V]. *Not in the paper*: assumed 0.1 N·m/V
        (a current-controlled servo amplifier at ~1 A/V into a ~0.1 N·m/A DC motor); the
        testbed config may override it.
    u_max : float
        DAC command saturation [V] (assumed ±10 V, a standard DSP analogue output).
    """

    j_rot: float = 5.94e-5
    m1: float = 0.653
    m2: float = 11.79
    lead: float = 7.958e-4
    k_f: float = 7.1e6
    b_f: float = 41.59
    k_nut: float = 8.828e7
    b_nut: float = 200.0
    k_u: float = 0.1
    u_max: float = 10.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            val = real(f.name, getattr(self, f.name), _UNITS[f.name], minimum=0.0,
                       strict=f.name not in ("b_f", "b_nut"))
            object.__setattr__(self, f.name, val)

    @property
    def inertia(self) -> float:
        """Effective inertia J = J_rot + (M1 + M2) l_p² [kg·m²] of the reduced model."""
        return self.j_rot + (self.m1 + self.m2) * self.lead**2

    def to_dict(self) -> dict[str, float]:
        """Plain dict of all fields."""
        return {k: float(v) for k, v in dataclasses.asdict(self).items()}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> BallScrewParams:
        """Build from a mapping; unknown keys raise ``ValueError`` naming them."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"unknown ball-screw parameter field(s): {', '.join(unknown)}")
        for k, v in data.items():
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
                raise ValueError(f"{k} must be a number, got {v!r}")
        return cls(**{k: float(v) for k, v in data.items()})


# unit helpers -------------------------------------------------------------------------
def slide_um_to_rad(x_um: ArrayLike, params: BallScrewParams | None = None) -> Any:
    """Slide displacement [µm] to screw angle [rad]: θ = x / l_p."""
    lead = (params or BallScrewParams()).lead
    return np.asarray(x_um, dtype=float) * 1e-6 / lead


def rad_to_slide_um(theta: ArrayLike, params: BallScrewParams | None = None) -> Any:
    """Screw angle [rad] to slide displacement [µm]: x = l_p θ."""
    lead = (params or BallScrewParams()).lead
    return np.asarray(theta, dtype=float) * lead * 1e6


def volts_to_torque(volts: ArrayLike, params: BallScrewParams | None = None) -> Any:
    """Command voltage [V] to motor torque [N·m]: u = K_u V."""
    return np.asarray(volts, dtype=float) * (params or BallScrewParams()).k_u


def torque_to_volts(torque: ArrayLike, params: BallScrewParams | None = None) -> Any:
    """Motor torque [N·m] to command voltage [V]."""
    return np.asarray(torque, dtype=float) / (params or BallScrewParams()).k_u


def _friction_for(friction: Any) -> Any:
    if friction is None:
        raise ValueError("friction must be a friction model or its parameters (torque units), "
                         "got None")
    return friction


def _payload(m: BallScrewParams, kg: float) -> BallScrewParams:
    """A payload rides on the slide (M2)."""
    return dataclasses.replace(m, m2=m.m2 + kg)


def _set_inertia(m: BallScrewParams, inertia: float) -> BallScrewParams:
    """The effective inertia J = J_rot + (M1 + M2) l_p² changes through J_rot (motor side:
    coupling, encoder, what Table 1 cannot know)."""
    j_rot = inertia - (m.m1 + m.m2) * m.lead**2
    if not j_rot > 0:
        raise ValueError(
            f"inertia {inertia!r} kg·m² is below the nut and slide share "
            f"(M1 + M2) l_p² = {(m.m1 + m.m2) * m.lead**2!r} kg·m²"
        )
    return dataclasses.replace(m, j_rot=j_rot)


def _reduced_rhs(m: BallScrewParams) -> Callable[[Any, Any, Any], Any]:
    def rhs(x: Any, u: Any, fr: Any) -> Any:
        return ca.vertcat(x[1], (u - fr) / m.inertia)

    return rhs


def reduced_order_model(mech: BallScrewParams | None = None, friction: Any = None) -> PlantModel:
    """Reduced-order model J θ̈ + F = u (paper eq. 2); x = [θ, ω, friction states].

    Input: motor torque [N·m]; measured output: slide position l_p θ [m].
    """
    m = mech or BallScrewParams()
    return compose(
        "reduced", ("theta", "omega"), _reduced_rhs(m), lambda x: m.lead * x[0],
        _friction_for(friction), mech=m, drive_position=0, drive_velocity=1,
        drive_inertia=m.inertia, rigid_inertia=m.inertia, actuator_gain=m.k_u,
        u_max=m.u_max, transmission=m.lead, rest_direction=(1.0 / m.lead, 0.0),
        input_unit="N·m", drive_unit="rad", rebuild=reduced_order_model, payload=_payload,
        set_inertia=_set_inertia,
    )


def _two_mass_rhs(m: BallScrewParams) -> Callable[[Any, Any, Any], Any]:
    def rhs(x: Any, u: Any, fr: Any) -> Any:
        th, w, x1, v1, x2, v2 = (x[i] for i in range(6))
        f_nut = m.k_nut * (m.lead * th - x1) + m.b_nut * (m.lead * w - v1)
        f_flex = m.k_f * (x1 - x2) + m.b_f * (v1 - v2)
        return ca.vertcat(
            w,
            (u - fr - m.lead * f_nut) / m.j_rot,
            v1,
            (f_nut - f_flex) / m.m1,
            v2,
            f_flex / m.m2,
        )

    return rhs


def two_mass_model(mech: BallScrewParams | None = None, friction: Any = None) -> PlantModel:
    """Screw + nut + slide model of Fig. 1; x = [θ, ω, x1, v1, x2, v2, friction states].

    Input: motor torque [N·m]; measured output: slide position x2 [m] (interferometer).
    """
    m = mech or BallScrewParams()
    return compose(
        "two_mass", ("theta", "omega", "x1", "v1", "x2", "v2"), _two_mass_rhs(m),
        lambda x: x[4], _friction_for(friction), mech=m, drive_position=0, drive_velocity=1,
        drive_inertia=m.j_rot, rigid_inertia=m.inertia, actuator_gain=m.k_u,
        u_max=m.u_max, transmission=m.lead,
        rest_direction=(1.0 / m.lead, 0.0, 1.0, 0.0, 1.0, 0.0),
        input_unit="N·m", drive_unit="rad", rebuild=two_mass_model, payload=_payload,
        set_inertia=_set_inertia,
    )


#: Config names of the ball-screw plants.
ball_screw_reduced = reduced_order_model
ball_screw_two_mass = two_mass_model


def two_mass_from_table(table: Mapping[str, Any], friction: Any) -> PlantModel:
    """``[rig.plant] kind = "ball_screw_two_mass"``: the fields of :class:`BallScrewParams`."""
    return two_mass_model(BallScrewParams.from_dict(table), friction)


def reduced_from_table(table: Mapping[str, Any], friction: Any) -> PlantModel:
    """``[rig.plant] kind = "ball_screw_reduced"``: the fields of :class:`BallScrewParams`."""
    return reduced_order_model(BallScrewParams.from_dict(table), friction)
