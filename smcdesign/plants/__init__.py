"""Plants: a generic :class:`PlantModel` (built by :func:`compose`) and one file per family.

* :mod:`~smcdesign.plants.ballscrew` — the paper's ball-screw slide (reduced, two-mass);

Registered by config name in :data:`PLANTS` (``[rig.plant] kind = ...``).
"""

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

__all__ = [
    "PlantModel",
    "ModalData",
    "compose",
    "BallScrewParams",
    "reduced_order_model",
    "two_mass_model",
    "ball_screw_reduced",
    "ball_screw_two_mass",
    "slide_um_to_rad",
    "rad_to_slide_um",
    "volts_to_torque",
    "torque_to_volts",
]
