"""Discrete-time controllers with explicit state, expressed in CasADi.

- :mod:`~smcdesign.controllers.base`: :class:`DiscreteController`, and what the registry
  builds from (:class:`ControllerContext`, :class:`ControllerKind`, :class:`Option`).
- :mod:`~smcdesign.controllers.frontends`: estimation front ends, one job each: first
  difference, Kalman filter, friction observer.
- :mod:`~smcdesign.controllers.smc`: sliding surface (eq. 5), fixed-gain SMC (eq. 8),
  variable-gain SMC (eqs. 12–16, literal and causal sample pairing), boundary layer.
- :mod:`~smcdesign.controllers.pid`: PID baseline.
- :mod:`~smcdesign.controllers.registry`: controllers by kind (:data:`CONTROLLERS`,
  :func:`build_controller`).
"""

from smcdesign.controllers.base import (
    REQUIRED,
    ControllerContext,
    ControllerKind,
    DiscreteController,
    Option,
)
from smcdesign.controllers.frontends import (
    FirstDifference,
    FrictionObserver,
    KalmanEstimator,
    KalmanFrontEnd,
    MotionEstimate,
    MotionFrontEnd,
    design_kalman,
    friction_observer_update,
    lugre_observer_update,
)
from smcdesign.controllers.pid import PID_KIND, PIDController, PIDParams
from smcdesign.controllers.registry import CONTROLLERS, build_controller, controller_options
from smcdesign.controllers.smc import (
    SMC_KIND,
    VGSMC_KIND,
    SlidingModeController,
    SMCParams,
    motion_front_end,
    sliding_surface,
)

__all__ = [
    "DiscreteController",
    "ControllerContext",
    "ControllerKind",
    "Option",
    "REQUIRED",
    "CONTROLLERS",
    "build_controller",
    "controller_options",
    "MotionEstimate",
    "MotionFrontEnd",
    "FirstDifference",
    "KalmanFrontEnd",
    "FrictionObserver",
    "KalmanEstimator",
    "design_kalman",
    "lugre_observer_update",
    "friction_observer_update",
    "PIDController",
    "PIDParams",
    "PID_KIND",
    "SlidingModeController",
    "SMCParams",
    "SMC_KIND",
    "VGSMC_KIND",
    "motion_front_end",
    "sliding_surface",
]
