"""The virtual rig: testbed, virtual experiments, identification on the rig."""

from smcdesign.rig.effects import EFFECT_FIELDS, RigEffects, residual_disturbance
from smcdesign.rig.experiments import (
    HENE_LAMBDA_512,
    Instrument,
    closed_loop_trajectory,
    constant_velocity_sweep,
    output_filters,
    presliding_experiment,
    sweep_velocities,
)
from smcdesign.rig.identify import (
    IdentifiedModel,
    identify_rig,
    identify_testbed,
)
from smcdesign.rig.testbed import (
    ControllerDesign,
    Rig,
    Testbed,
    default_testbed_path,
)

__all__ = [
    "RigEffects",
    "EFFECT_FIELDS",
    "residual_disturbance",
    "Rig",
    "Testbed",
    "ControllerDesign",
    "default_testbed_path",
    "Instrument",
    "HENE_LAMBDA_512",
    "sweep_velocities",
    "constant_velocity_sweep",
    "presliding_experiment",
    "closed_loop_trajectory",
    "output_filters",
    "IdentifiedModel",
    "identify_testbed",
    "identify_rig",
]
