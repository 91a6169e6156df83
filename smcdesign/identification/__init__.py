"""Identification of LuGre friction and drive parameters from measured data.

* :mod:`~smcdesign.identification.data` — load CSV / NPZ / MATLAB data with named columns,
  unit scaling and validation (:class:`MeasuredData`, :func:`load_data`).
* :class:`StaticFrictionFit` — Stribeck map (Fc, Fs, vs, σ2, per side) by constrained
  (optionally Huber-robust) least squares with cvxpy, vs profiled.
* :class:`DynamicFrictionFit` — σ0, σ1 by output-error multiple shooting with IPOPT.
* :class:`DriveFit` — inertia, viscous, Coulomb, offset by filtered linear least squares.
* :mod:`~smcdesign.identification.experiments` — virtual experiments on a known plant.
"""

from smcdesign.identification._common import IdentificationWarning
from smcdesign.identification.data import MeasuredData, as_measured, load_data
from smcdesign.identification.drive import DriveFit, DriveFitResult
from smcdesign.identification.dynamic import (
    DynamicFrictionFit,
    DynamicFrictionResult,
    initial_guess,
)
from smcdesign.identification.experiments import (
    Instrument,
    closed_loop_trajectory,
    constant_velocity_sweep,
    presliding_experiment,
    sweep_velocities,
)
from smcdesign.identification.static import (
    StaticFrictionFit,
    StaticFrictionParams,
    StaticFrictionResult,
)

__all__ = [
    "MeasuredData",
    "load_data",
    "as_measured",
    "StaticFrictionFit",
    "StaticFrictionParams",
    "StaticFrictionResult",
    "DynamicFrictionFit",
    "DynamicFrictionResult",
    "initial_guess",
    "DriveFit",
    "DriveFitResult",
    "IdentificationWarning",
    "Instrument",
    "sweep_velocities",
    "constant_velocity_sweep",
    "presliding_experiment",
    "closed_loop_trajectory",
]
