"""Plants: a generic :class:`PlantModel` (built by :func:`compose`) and one file per family.

* :mod:`~smcdesign.plants.ballscrew` — the paper's ball-screw slide (reduced, two-mass);
* :mod:`~smcdesign.plants.linear_stage` — a direct-drive translational stage;
* :mod:`~smcdesign.plants.statespace` — the user's ``control.StateSpace`` + friction.

Registered by config name in :data:`PLANTS` (``[rig.plant] kind = ...``). A new family is
one file — its parameter dataclass, a builder on :func:`compose` and a
``from_table(table, friction)`` reading its config table — and one line in :data:`PLANTS`.
:func:`plant_from_dict` builds any registered plant.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from smcdesign.plants import ballscrew, statespace
from smcdesign.plants import linear_stage as linear_stage_module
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


#: Registered plant families by config name: ``build(table, friction) -> PlantModel``.
PLANTS: dict[str, Callable[[Mapping[str, Any], Any], PlantModel]] = {
    "ball_screw_two_mass": ballscrew.two_mass_from_table,
    "ball_screw_reduced": ballscrew.reduced_from_table,
    "linear_stage": linear_stage_module.from_table,
    "state_space": statespace.from_table,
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
