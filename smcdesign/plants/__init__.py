"""Plants: a generic :class:`PlantModel` (built by :func:`compose`) and one file per family.

* :mod:`~smcdesign.plants.ballscrew` — the paper's ball-screw slide (reduced, two-mass);
* :mod:`~smcdesign.plants.linear_stage` — a direct-drive translational stage;
* :mod:`~smcdesign.plants.statespace` — the user's ``control.StateSpace`` + friction.

Registered by config name in :data:`PLANTS` (``[rig.plant] kind = ...``); a new family is one
file and one line there. :func:`plant_from_dict` builds any registered plant.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from smcdesign.plants.ballscrew import (
    BallScrewParams,
    ball_screw_reduced,
    ball_screw_two_mass,
    rad_to_slide_um,
    reduced_order_model,
    slide_um_to_rad,
    torque_to_volts,
    two_mass_model,
    volts_to_torque,
)
from smcdesign.plants.base import ModalData, PlantModel, compose
from smcdesign.plants.linear_stage import LinearStageParams, linear_stage
from smcdesign.plants.statespace import from_statespace

__all__ = [
    "PlantModel",
    "ModalData",
    "compose",
    "BallScrewParams",
    "reduced_order_model",
    "two_mass_model",
    "ball_screw_reduced",
    "ball_screw_two_mass",
    "LinearStageParams",
    "linear_stage",
    "from_statespace",
    "slide_um_to_rad",
    "rad_to_slide_um",
    "volts_to_torque",
    "torque_to_volts",
    "PLANTS",
    "plant_from_dict",
]


def _ball_screw(builder: Callable[..., PlantModel]) -> Callable[[Mapping[str, Any], Any],
                                                                PlantModel]:
    def build(table: Mapping[str, Any], friction: Any) -> PlantModel:
        return builder(BallScrewParams.from_dict(table), friction)

    return build


def _linear(table: Mapping[str, Any], friction: Any) -> PlantModel:
    return linear_stage(LinearStageParams.from_dict(table), friction)


_SS_KEYS = {"A", "B", "C", "drive_position", "drive_velocity", "actuator_gain", "u_max",
            "measured_output", "transmission", "drive_inertia", "rigid_inertia", "input_unit",
            "drive_unit", "states"}


def _state_space(table: Mapping[str, Any], friction: Any) -> PlantModel:
    import control
    import numpy as np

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


#: Registered plant families by config name: ``build(table, friction) -> PlantModel``.
PLANTS: dict[str, Callable[[Mapping[str, Any], Any], PlantModel]] = {
    "ball_screw_two_mass": _ball_screw(two_mass_model),
    "ball_screw_reduced": _ball_screw(reduced_order_model),
    "linear_stage": _linear,
    "state_space": _state_space,
}


def plant_from_dict(table: Mapping[str, Any], friction: Any) -> PlantModel:
    """Build a registered plant from ``{"kind": name, **fields}`` and a friction model.

    Unknown kinds and keys raise ``ValueError`` naming them.
    """
    if not isinstance(table, Mapping):
        raise ValueError(f"plant must be a table, got {table!r}")
    d = dict(table)
    kind = d.pop("kind", None)
    if not isinstance(kind, str) or kind not in PLANTS:
        raise ValueError(f"unknown plant kind {kind!r}; known kinds: {', '.join(sorted(PLANTS))}")
    return PLANTS[kind](d, friction)
