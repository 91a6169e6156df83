"""Simulation: one integrator, the open-loop and closed-loop engines, references, metrics.

* :mod:`~smcdesign.sim.integrators` — the one substep rule and refinement policy;
* :mod:`~smcdesign.sim.openloop` — :class:`Simulator` (inputs held per sample);
* :mod:`~smcdesign.sim.closedloop` — :class:`ClosedLoop` with :class:`Instruments`;
* :mod:`~smcdesign.sim.parametric` — plants with their parameters as graph inputs;
* :mod:`~smcdesign.sim.compiled` — C compilation with an on-disk cache of shared objects;
* :mod:`~smcdesign.sim.results` — :class:`SimResult`;
* :mod:`~smcdesign.sim.references`, :mod:`~smcdesign.sim.metrics`.
* :mod:`~smcdesign.sim.batch` — :func:`run_batch` of many :class:`Draw` s, per-run metrics;
* :mod:`~smcdesign.sim.montecarlo` — :func:`montecarlo` over the uncertainty box, on Dask.
"""

from smcdesign.errors import NonFiniteStateError
from smcdesign.sim.batch import BatchResult, Draw, run_batch
from smcdesign.sim.closedloop import ClosedLoop, Instruments
from smcdesign.sim.integrators import (
    SubstepWarning,
    check_substeps,
    default_substeps,
    max_steady_speed,
    refined_step,
    rk4_step,
    sliding_bristle_rate,
    supported_speed,
)
from smcdesign.sim.montecarlo import MonteCarloResult, montecarlo
from smcdesign.sim.openloop import DEFAULT_SAMPLE_TIME, Simulator
from smcdesign.sim.results import SimResult, check_finite

__all__ = [
    "Draw",
    "BatchResult",
    "run_batch",
    "montecarlo",
    "MonteCarloResult",
    "Simulator",
    "SimResult",
    "ClosedLoop",
    "Instruments",
    "DEFAULT_SAMPLE_TIME",
    "NonFiniteStateError",
    "SubstepWarning",
    "check_finite",
    "check_substeps",
    "default_substeps",
    "max_steady_speed",
    "refined_step",
    "rk4_step",
    "sliding_bristle_rate",
    "supported_speed",
]
