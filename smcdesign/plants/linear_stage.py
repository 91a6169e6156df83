"""Direct-drive translational stage (linear motor on a guide), optionally with a flexible load.

Coordinates (SI): carriage position x [m] and velocity v [m/s]; with a load, load position
x_l [m] and velocity v_l [m/s]. The friction of the guide acts on the carriage (force units N,
m, m/s). The input is the motor force u [N] = K_f × command voltage (force constant of motor
and amplifier together, N/V).

* Rigid: m ẍ = u − F(v, z). States ``[x, v, friction states]``; measured: x.
* Flexible load (``load_mass > 0``): m ẍ = u − F − f_c, m_l ẍ_l = f_c with
  f_c = k_l (x − x_l) + b_l (v − v_l). States ``[x, v, x_load, v_load, friction states]``;
  measured: the load (``measure="load"``, e.g. a tool-point interferometer) or the carriage
  (``measure="carriage"``, the motor's linear encoder).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import casadi as ca

from smcdesign._core.validate import real
from smcdesign.plants.base import PlantModel, compose

__all__ = ["LinearStageParams", "linear_stage"]

_UNITS = {
    "mass": "kg",
    "force_constant": "N/V",
    "u_max": "V",
    "load_mass": "kg",
    "load_stiffness": "N/m",
    "load_damping": "N·s/m",
}


@dataclass(frozen=True)
class LinearStageParams:
    """Mechanical parameters of a direct-drive stage.

    Parameters
    ----------
    mass : float
        Moving mass of the carriage (motor forcer, slide, encoder head) [kg], > 0.
    force_constant : float
        Force per command volt of amplifier and motor together [N/V], > 0.
    u_max : float
        Command limit [V], > 0 (default ±10 V).
    load_mass : float
        Mass of a flexibly mounted load [kg], >= 0 (0: rigid stage).
    load_stiffness : float
        Stiffness of the load mounting [N/m], > 0 when ``load_mass > 0``.
    load_damping : float
        Damping of the load mounting [N·s/m], >= 0.
    measure : {"load", "carriage"}
        Which body the position sensor sees (only with a load).
    """

    mass: float
    force_constant: float
    u_max: float = 10.0
    load_mass: float = 0.0
    load_stiffness: float = 0.0
    load_damping: float = 0.0
    measure: str = "load"

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            if f.name == "measure":
                continue
            strict = f.name in ("mass", "force_constant", "u_max")
            val = real(f.name, getattr(self, f.name), _UNITS[f.name], minimum=0.0,
                       strict=strict)
            object.__setattr__(self, f.name, val)
        if self.load_mass > 0 and not self.load_stiffness > 0:
            raise ValueError(
                "load_stiffness must be > 0 [N/m] with a load "
                f"(load_mass={self.load_mass!r} kg), got {self.load_stiffness!r}"
            )
        if self.measure not in ("load", "carriage"):
            raise ValueError(f"measure must be 'load' or 'carriage', got {self.measure!r}")

    @property
    def flexible(self) -> bool:
        """True with a flexibly mounted load."""
        return self.load_mass > 0

    @property
    def total_mass(self) -> float:
        """Carriage plus load [kg] (the rigid-body mass)."""
        return self.mass + self.load_mass

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of all fields."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> LinearStageParams:
        """Build from a mapping; unknown keys raise ``ValueError`` naming them."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"unknown linear-stage parameter field(s): {', '.join(unknown)}")
        for k, v in data.items():
            if k == "measure":
                if not isinstance(v, str):
                    raise ValueError(f"measure must be 'load' or 'carriage', got {v!r}")
            elif isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ValueError(f"{k} must be a number, got {v!r}")
        return cls(**dict(data))


def linear_stage(
    mass: float | LinearStageParams | None = None,
    friction: Any = None,
    force_constant: float | None = None,
    *,
    u_max: float = 10.0,
    load_mass: float = 0.0,
    load_stiffness: float = 0.0,
    load_damping: float = 0.0,
    measure: str = "load",
    name: str = "linear_stage",
) -> PlantModel:
    """A direct-drive translational stage with friction on its guide (module docstring).

    Parameters
    ----------
    mass : float or LinearStageParams
        Carriage mass [kg], or the whole parameter object (then the keyword values below are
        ignored).
    friction : FrictionModel, parameters of a registered model, mapping, or None
        Guide friction in force units [N, m, m/s].
    force_constant : float
        Force per command volt [N/V].
    u_max, load_mass, load_stiffness, load_damping, measure
        See :class:`LinearStageParams`.
    name : str
        Label of the plant.

    Returns
    -------
    PlantModel
        Input: motor force [N]; measured output: position [m].

    Examples
    --------
    >>> from smcdesign.friction import LuGreParams
    >>> fr = LuGreParams(sigma0=2e6, sigma1=900.0, sigma2=40.0, fc=3.0, fs=4.0, vs=2e-3)
    >>> plant = linear_stage(mass=2.5, friction=fr, force_constant=8.0)
    >>> plant.states, plant.actuator_gain, plant.rigid_inertia
    (('x', 'v', 'z'), 8.0, 2.5)
    """
    if isinstance(mass, LinearStageParams):
        p = mass
    else:
        if mass is None or force_constant is None:
            raise ValueError("linear_stage needs mass [kg] and force_constant [N/V]")
        p = LinearStageParams(mass=mass, force_constant=force_constant, u_max=u_max,
                              load_mass=load_mass, load_stiffness=load_stiffness,
                              load_damping=load_damping, measure=measure)

    def rebuild(mech: Any, fr: Any) -> PlantModel:
        return linear_stage(mech, fr, name=name)

    def payload(m: LinearStageParams, kg: float) -> LinearStageParams:
        # on the measured body: the load if there is one and it is measured, else the carriage
        if m.flexible and m.measure == "load":
            return dataclasses.replace(m, load_mass=m.load_mass + kg)
        return dataclasses.replace(m, mass=m.mass + kg)

    def set_inertia(m: LinearStageParams, total: float) -> LinearStageParams:
        if not total > m.load_mass:
            raise ValueError(f"mass {total!r} kg must exceed the load mass {m.load_mass!r} kg")
        return dataclasses.replace(m, mass=total - m.load_mass)

    common = dict(
        mech=p, drive_position=0, drive_velocity=1, drive_inertia=p.mass,
        rigid_inertia=p.total_mass, actuator_gain=p.force_constant, u_max=p.u_max,
        transmission=1.0, input_unit="N", drive_unit="m", rebuild=rebuild, payload=payload,
        set_inertia=set_inertia,
    )
    if not p.flexible:
        def rhs(x: Any, u: Any, fr: Any) -> Any:
            return ca.vertcat(x[1], (u - fr) / p.mass)

        return compose(name, ("x", "v"), rhs, lambda x: x[0], friction,
                       rest_direction=(1.0, 0.0), **common)  # type: ignore[arg-type]

    def rhs_flex(x: Any, u: Any, fr: Any) -> Any:
        fc = p.load_stiffness * (x[0] - x[2]) + p.load_damping * (x[1] - x[3])
        return ca.vertcat(x[1], (u - fr - fc) / p.mass, x[3], fc / p.load_mass)

    idx = 2 if p.measure == "load" else 0
    return compose(name, ("x", "v", "x_load", "v_load"), rhs_flex, lambda x: x[idx], friction,
                   rest_direction=(1.0, 0.0, 1.0, 0.0), **common)  # type: ignore[arg-type]


def from_table(table: Mapping[str, Any], friction: Any) -> PlantModel:
    """``[rig.plant] kind = "linear_stage"``: the fields of :class:`LinearStageParams`."""
    return linear_stage(LinearStageParams.from_dict(table), friction)

