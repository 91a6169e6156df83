"""Discrete-time controllers with explicit state, expressed in CasADi.

- :mod:`~smcdesign.controllers.smc`: sliding surface (eq. 5), fixed-gain SMC (eq. 8),
  variable-gain SMC (eqs. 12–16, literal and causal sample pairing), boundary layer.
- :mod:`~smcdesign.controllers.pid`: PID baseline.
- :mod:`~smcdesign.controllers.frontends`: LuGre friction observer, Kalman filter.
"""

from smcdesign.controllers.base import DiscreteController
from smcdesign.controllers.frontends import KalmanEstimator, design_kalman, lugre_observer_update
from smcdesign.controllers.pid import PIDController, PIDParams
from smcdesign.controllers.smc import SlidingModeController, SMCParams, sliding_surface

__all__ = [
    "DiscreteController",
    "KalmanEstimator",
    "design_kalman",
    "lugre_observer_update",
    "PIDController",
    "PIDParams",
    "SlidingModeController",
    "SMCParams",
    "sliding_surface",
]
