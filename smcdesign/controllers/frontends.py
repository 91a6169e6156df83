"""Estimators used by the controllers: differences, the LuGre friction observer, a Kalman filter.

* Velocity by first difference and acceleration by difference of the measured position, as
  the paper does (Section 2 and eq. 12).
* The friction estimate F̂ from a LuGre observer fed with the measured velocity. Its bristle
  state is advanced with the exact solution of dz/dt = v − a z (a = σ0|v|/g(v)) for v held
  over the sample, so the update is stable for any sample time (an explicit Euler update
  diverges once σ0|v|T/g(v) > 2).
* A steady-state Kalman filter for the unmeasured two-mass states, designed with
  python-control (``dlqe``) on the frictionless linearised two-mass model.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from smcdesign.friction import FrictionModel, LuGre, LuGreParams

__all__ = [
    "lugre_observer_update",
    "friction_observer_update",
    "KalmanEstimator",
    "design_kalman",
]

FloatArray = NDArray[np.float64]


def lugre_observer_update(z: Any, v: Any, p: LuGreParams, T: float) -> tuple[Any, Any]:
    """One sample of the LuGre friction observer (:meth:`LuGre.observer_update`).

    Kept for callers of the former API; every controller calls the model's own
    ``observer_update``, so any registered friction model can be the observer.
    """
    return LuGre(p).observer_update(z, v, T)


def friction_observer_update(model: FrictionModel, z: Any, v: Any, T: float) -> tuple[Any, Any]:
    """One sample of the friction observer of ``model`` driven by the measured velocity ``v``
    (held over the sample): ``(z_next, F_hat)``; see
    :meth:`smcdesign.friction.FrictionModel.observer_update`."""
    return model.observer_update(z, v, T)


@dataclass(frozen=True)
class KalmanEstimator:
    """Steady-state (predictor–corrector) Kalman filter of a discrete linear model.

    x̂⁻[k+1] = A x̂[k] + B u[k];  x̂[k] = x̂⁻[k] + L (y[k] − C x̂⁻[k]).

    Attributes
    ----------
    A, B, C : ndarray
        Discrete model (ZOH at ``T``), input torque [N·m], output slide position [m].
    L : ndarray
        Kalman gain from python-control ``dlqe``.
    T : float
        Sample period [s].
    states : tuple of str
        State names of the model.
    """

    A: FloatArray
    B: FloatArray
    C: FloatArray
    L: FloatArray
    T: float
    states: tuple[str, ...]

    def correct_expr(self, x_pred: Any, y: Any) -> Any:
        """Measurement update x̂ = x̂⁻ + L (y − C x̂⁻) as a CasADi expression."""
        innov = y - ca.mtimes(ca.DM(self.C), x_pred)
        return x_pred + ca.mtimes(ca.DM(self.L), innov)

    def predict_expr(self, x_hat: Any, u: Any) -> Any:
        """Time update x̂⁻ = A x̂ + B u as a CasADi expression."""
        return ca.mtimes(ca.DM(self.A), x_hat) + ca.mtimes(ca.DM(self.B), u)


def design_kalman(
    model: Any,
    T: float,
    *,
    process_noise_torque: float = 5e-3,
    measurement_noise: float = 2e-9,
    disturbance_noise: float | None = None,
) -> KalmanEstimator:
    """Design a steady-state Kalman filter for a plant's frictionless linear model.

    Parameters
    ----------
    model : PlantModel
        Plant whose states are estimated (typically the nominal two-mass model).
    T : float
        Sample period [s].
    process_noise_torque : float
        Standard deviation of the unknown torque (friction error) entering at the input
        [N·m]; the default 5 mN·m is ~15 % of the testbed's Coulomb torque.
    measurement_noise : float
        Standard deviation of the slide measurement [m] (interferometer noise and
        quantization q/√12).
    disturbance_noise : float, optional
        When given, the model is augmented with an input-torque disturbance state ``d``
        (a random walk whose increment per sample has this standard deviation [N·m]), so
        the filter estimates the unmodelled torque (friction error, inertia error) instead
        of treating it as white noise. The disturbance enters like the input: the plant is
        driven by u − d. With it, θ̂̈ follows the true acceleration, and the variable gain
        K = |u − Ĵθ̂̈ − F̂| sees the friction error the paper's eq. (13) is about.

    Returns
    -------
    KalmanEstimator
    """
    import control

    lin = model.linearize(friction="none")
    sysd = control.c2d(control.ss(lin.A, lin.B, lin.C[0:1, :], 0), T, method="zoh")
    A = np.asarray(sysd.A)
    B = np.asarray(sysd.B)
    C = np.asarray(sysd.C)
    states = tuple(lin.state_labels)
    if process_noise_torque <= 0 or measurement_noise <= 0:
        raise ValueError(
            f"noise levels must be > 0: process_noise_torque={process_noise_torque!r} N·m, "
            f"measurement_noise={measurement_noise!r} m"
        )
    if disturbance_noise is None:
        G = B
        QN = np.array([[process_noise_torque**2]])
    else:
        if not disturbance_noise > 0:
            raise ValueError(f"disturbance_noise must be > 0 [N·m], got {disturbance_noise!r}")
        n = A.shape[0]
        A = np.block([[A, -B], [np.zeros((1, n)), np.ones((1, 1))]])
        B = np.vstack([B, [[0.0]]])
        C = np.hstack([C, [[0.0]]])
        G = np.block([[B[:n], np.zeros((n, 1))], [np.zeros((1, 1)), np.ones((1, 1))]])
        QN = np.diag([process_noise_torque**2, disturbance_noise**2])
        states = states + ("d",)
    RN = np.array([[measurement_noise**2]])
    L, _, _ = control.dlqe(A, G, C, QN, RN)
    L = np.linalg.solve(A, L)  # dlqe gives the predictor gain A·M; the corrector needs M
    return KalmanEstimator(A=A, B=B, C=C, L=np.asarray(L), T=float(T), states=states)
