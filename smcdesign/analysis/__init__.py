"""Linearised analysis of the surface and the sampled-data loop (python-control).

Submodules, by job:

* :mod:`smcdesign.analysis.lti` — generic LTI helpers (balancing, frequency responses,
  margins), independent of the rest of the package;
* :mod:`smcdesign.analysis.surface` — error dynamics on the λ-surface and the reaching phase;
* :mod:`smcdesign.analysis.linearize` — the plant (presliding) and the controller step
  linearised at rest;
* :mod:`smcdesign.analysis.loops` — boundary-layer loop, sampled-data loop, (λ, φ) maps.
"""

from smcdesign.analysis.linearize import (
    LinearController,
    frozen_gain,
    linearize_controller,
    presliding_plant,
)
from smcdesign.analysis.loops import (
    BoundaryLayerLoop,
    DiscreteLoop,
    StabilityMap,
    boundary_layer_loop,
    discrete_loop,
    stability_map,
)
from smcdesign.analysis.lti import Margins, balance, frequency_response, loop_margins
from smcdesign.analysis.surface import (
    SETTLING_2PCT,
    ErrorDynamics,
    ReachingAnalysis,
    error_dynamics,
    reaching_dynamics,
)

__all__ = [
    "ErrorDynamics",
    "error_dynamics",
    "ReachingAnalysis",
    "reaching_dynamics",
    "Margins",
    "loop_margins",
    "frequency_response",
    "presliding_plant",
    "balance",
    "frozen_gain",
    "LinearController",
    "linearize_controller",
    "BoundaryLayerLoop",
    "boundary_layer_loop",
    "DiscreteLoop",
    "discrete_loop",
    "StabilityMap",
    "stability_map",
    "SETTLING_2PCT",
]
