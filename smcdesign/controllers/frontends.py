"""Estimation front ends of the controllers, separate from the control laws.

Each class has one job and is written with CasADi expressions, so that the controller step
that composes them compiles, linearises and exports to C as one function:

* :class:`FirstDifference`: the drive position θ = y / l (l the transmission: the lead of a
  screw [m/rad], 1 for a direct drive) and its velocity by first difference, as the paper
  does (Section 2 and eq. 12);
* :class:`KalmanFrontEnd`: θ̂ and θ̂̇ from a steady-state :class:`KalmanEstimator` of the
  nominal, frictionless linear model (designed by :func:`design_kalman` with python-control's
  ``dlqe``), corrected with the measurement and predicted with the applied drive input minus
  the friction estimate;
* :class:`FrictionObserver`: the friction estimate F̂ from a friction model's
  :meth:`~smcdesign.friction.FrictionModel.observer_update` fed with the estimated drive
  velocity (for LuGre: the exact solution of dz/dt = v − a z, a = σ0|v|/g(v), for v held over
  the sample, stable for any sample time).

**State layout.** A *motion* front end (:class:`MotionFrontEnd`) keeps the previous
drive-position estimate as its first state (``theta_prev``, or ``y_prev`` for a first
difference in measured units): the first difference needs it, the Kalman front end records
it. Controllers put that first state at index 0 of their state vector and the front end's
other states (the filter's) after their own, which keeps one layout for every front end.

A motion step is split in two because the Kalman prediction needs the input the law computes
from the estimate: :meth:`MotionFrontEnd.estimate_expr` (measurement → θ̂, θ̂̇) and
:meth:`MotionFrontEnd.advance_expr` (input → next front-end state). :meth:`~MotionFrontEnd.
step_expr` chains them for an input known beforehand.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from smcdesign._core.validate import positive
from smcdesign.friction import FrictionModel, LuGre, LuGreParams, as_friction_model

__all__ = [
    "MotionEstimate",
    "MotionFrontEnd",
    "FirstDifference",
    "KalmanFrontEnd",
    "FrictionObserver",
    "KalmanEstimator",
    "design_kalman",
    "lugre_observer_update",
    "friction_observer_update",
]

FloatArray = NDArray[np.float64]


def lugre_observer_update(z: Any, v: Any, p: LuGreParams, T: float) -> tuple[Any, Any]:
    """One sample of the LuGre friction observer (:meth:`LuGre.observer_update`).

    Kept for callers of the former API; every controller calls the model's own
    ``observer_update`` (through :class:`FrictionObserver`), so any registered friction model
    can be the observer.
    """
    return LuGre(p).observer_update(z, v, T)


def friction_observer_update(model: FrictionModel, z: Any, v: Any, T: float) -> tuple[Any, Any]:
    """One sample of the friction observer of ``model`` driven by the measured velocity ``v``
    (held over the sample): ``(z_next, F_hat)``; see
    :meth:`smcdesign.friction.FrictionModel.observer_update`."""
    return model.observer_update(z, v, T)


# ------------------------------------------------------------------------------------------
# Kalman filter
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class KalmanEstimator:
    """Steady-state (predictor–corrector) Kalman filter of a discrete linear model.

    x̂⁻[k+1] = A x̂[k] + B u[k];  x̂[k] = x̂⁻[k] + L (y[k] − C x̂⁻[k]).

    Attributes
    ----------
    A, B, C : ndarray
        Discrete model (ZOH at ``T``), input the drive input [N·m or N], output the measured
        position [m].
    L : ndarray
        Kalman (filter) gain from python-control ``dlqe``.
    T : float
        Sample period [s].
    states : tuple of str
        State names of the model.
    drive_position, drive_velocity : int
        Indices of the drive position θ and velocity θ̇ among ``states`` (default 0 and 1).
    rest_direction : tuple of float or None
        ``y0 · rest_direction`` is the model state at rest with the measured position at
        ``y0`` [m] (the plant's :attr:`~smcdesign.plants.PlantModel.rest_direction`, 0 for an
        added disturbance state). ``None``: only the drive position is set at rest.
    """

    A: FloatArray
    B: FloatArray
    C: FloatArray
    L: FloatArray
    T: float
    states: tuple[str, ...]
    drive_position: int = 0
    drive_velocity: int = 1
    rest_direction: tuple[float, ...] | None = None

    @property
    def nx(self) -> int:
        """Number of filter states."""
        return int(self.A.shape[0])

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
        Plant whose states are estimated (typically the nominal model given to a controller).
    T : float
        Sample period [s].
    process_noise_torque : float
        Standard deviation of the unknown drive input (friction error) entering at the input
        [N·m or N]; the default 5 mN·m is ~15 % of the testbed's Coulomb torque.
    measurement_noise : float
        Standard deviation of the position measurement [m] (interferometer noise and
        quantization q/√12).
    disturbance_noise : float, optional
        When given, the model is augmented with an input disturbance state ``d`` (a random
        walk whose increment per sample has this standard deviation [N·m or N]), so the
        filter estimates the unmodelled input (friction error, inertia error) instead of
        treating it as white noise. The disturbance enters like the input: the plant is
        driven by u − d. With it, θ̂̈ follows the true acceleration, and the variable gain
        K = |u − Ĵθ̂̈ − F̂| sees the friction error the paper's eq. (13) is about.

    Returns
    -------
    KalmanEstimator
        With the model's drive indices and rest direction.
    """
    import control

    lin = model.linearize(friction="none")
    sysd = control.c2d(control.ss(lin.A, lin.B, lin.C[0:1, :], 0), T, method="zoh")
    A = np.asarray(sysd.A)
    B = np.asarray(sysd.B)
    C = np.asarray(sysd.C)
    states = tuple(lin.state_labels)
    rest = getattr(model, "rest_direction", None)
    rest_direction = None if rest is None else tuple(float(r) for r in rest)[: len(states)]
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
        if rest_direction is not None:
            rest_direction = rest_direction + (0.0,)
    RN = np.array([[measurement_noise**2]])
    L, _, _ = control.dlqe(A, G, C, QN, RN)
    L = np.linalg.solve(A, L)  # dlqe gives the predictor gain A·M; the corrector needs M
    return KalmanEstimator(
        A=A, B=B, C=C, L=np.asarray(L), T=float(T), states=states,
        drive_position=int(getattr(model, "drive_position", 0)),
        drive_velocity=int(getattr(model, "drive_velocity", 1)),
        rest_direction=rest_direction,
    )


# ------------------------------------------------------------------------------------------
# motion front ends: measured position -> drive position and velocity estimates
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MotionEstimate:
    """What a motion front end estimates at sample k (CasADi expressions).

    Attributes
    ----------
    position : casadi.SX
        Drive position estimate θ̂[k] [rad or m].
    velocity : casadi.SX
        Drive velocity estimate θ̂̇[k] [rad/s or m/s].
    measured_velocity : casadi.SX
        The same velocity in measured units [m/s] (velocity × transmission).
    internal : casadi.SX
        What :meth:`MotionFrontEnd.advance_expr` needs (the corrected filter state, ...).
    """

    position: Any
    velocity: Any
    measured_velocity: Any
    internal: Any = None


class MotionFrontEnd(ABC):
    """Estimates the drive position and velocity from the measured position y [m].

    Subclasses set :attr:`state_names` (the first one the previous drive-position estimate,
    see the module docstring) and implement :meth:`initial_state`,
    :meth:`linearization_state`, :meth:`estimate_expr`, :meth:`advance_expr` and
    :meth:`paired_input_expr`.
    """

    #: Names of the front end's states, in order.
    state_names: tuple[str, ...] = ()
    #: Measured position per unit of drive coordinate [m/rad or m/m].
    transmission: float = 1.0
    #: Sample period [s].
    T: float = 2e-4

    @property
    def nx(self) -> int:
        """Number of front-end states."""
        return len(self.state_names)

    @abstractmethod
    def initial_state(self, y0: float = 0.0) -> FloatArray:
        """State at rest with the measured position at ``y0`` [m]."""

    @abstractmethod
    def linearization_state(self, velocity: float) -> FloatArray:
        """State at rest (position 0) whose velocity estimate is ``velocity`` (drive
        units/s), for the analysis' operating point."""

    @abstractmethod
    def estimate_expr(self, x: Any, y: Any) -> MotionEstimate:
        """θ̂[k], θ̂̇[k] from the front-end state ``x`` and the measurement ``y`` [m]."""

    @abstractmethod
    def advance_expr(self, estimate: MotionEstimate, u: Any) -> Any:
        """Next front-end state, given the drive input ``u`` [N·m or N] that acts over
        [k, k+1) net of the friction estimate (ignored by front ends without a model)."""

    @abstractmethod
    def paired_input_expr(self, applied: Sequence[Any], delay: int, f_hat: Any,
                          f_prev: Any) -> tuple[Any, Any]:
        """The drive input and friction estimate that produced the latest velocity increment.

        Parameters
        ----------
        applied : sequence of casadi.SX
            Commanded (saturated) drive inputs u[k−1], u[k−2], u[k−3] [N·m or N].
        delay : int
            Computation delay of the loop [samples].
        f_hat, f_prev : casadi.SX
            Friction estimates F̂[k] and F̂[k−1] [N·m or N].

        Returns
        -------
        u_bar, f_bar : casadi.SX
            Mean applied input and mean friction estimate over the interval that
            (θ̂̇[k] − θ̂̇[k−1]) / T averages (the causal pairing of the variable gain).
        """

    def step_expr(self, x: Any, y: Any, u: Any) -> tuple[Any, Any, Any]:
        """One sample with an input known beforehand: ``(x_next, θ̂[k], θ̂̇[k])``."""
        est = self.estimate_expr(x, y)
        return self.advance_expr(est, u), est.position, est.velocity


class FirstDifference(MotionFrontEnd):
    """Drive position θ = y / l and velocity by first difference (the paper's estimator).

    Parameters
    ----------
    transmission : float
        Measured position per unit of drive coordinate l [m/rad or m/m] (> 0).
    T : float
        Sample period [s] (> 0).
    coordinate : {"drive", "measured"}
        Where the difference is taken: ``"drive"`` keeps θ[k−1] [rad] and gives
        θ̇ = (y/l − θ[k−1]) / T (the sliding mode controllers); ``"measured"`` keeps y[k−1]
        [m] and gives θ̇ = ((y − y[k−1]) / T) / l (the PID, whose law is in slide units).

    Examples
    --------
    >>> import numpy as np
    >>> fd = FirstDifference(transmission=1e-3, T=1e-3)
    >>> x_next, theta, omega = fd.step_expr(np.array([0.0]), 2e-6, 0.0)
    >>> round(float(theta), 12), round(float(omega), 9)
    (0.002, 2.0)
    """

    def __init__(self, transmission: float, T: float,
                 coordinate: Literal["drive", "measured"] = "drive"):
        self.transmission = positive("transmission", transmission, "m per drive unit")
        self.T = positive("T", T, "s")
        if coordinate not in ("drive", "measured"):
            raise ValueError(f"coordinate must be 'drive' or 'measured', got {coordinate!r}")
        self.coordinate = coordinate
        self.state_names = ("theta_prev",) if coordinate == "drive" else ("y_prev",)

    def initial_state(self, y0: float = 0.0) -> FloatArray:
        """``[y0 / l]`` (drive) or ``[y0]`` (measured)."""
        return np.array([y0 / self.transmission if self.coordinate == "drive" else y0], float)

    def linearization_state(self, velocity: float) -> FloatArray:
        """The previous position one sample behind, so that the difference is ``velocity``."""
        if self.coordinate == "drive":
            return np.array([-velocity * self.T], float)
        return np.array([-velocity * self.T * self.transmission], float)

    def estimate_expr(self, x: Any, y: Any) -> MotionEstimate:
        if self.coordinate == "drive":
            th = y / self.transmission
            w = (th - x[0]) / self.T
            return MotionEstimate(position=th, velocity=w,
                                  measured_velocity=w * self.transmission, internal=th)
        vel = (y - x[0]) / self.T
        return MotionEstimate(position=y / self.transmission, velocity=vel / self.transmission,
                              measured_velocity=vel, internal=y)

    def advance_expr(self, estimate: MotionEstimate, u: Any) -> Any:
        del u
        return estimate.internal

    def paired_input_expr(self, applied: Sequence[Any], delay: int, f_hat: Any,
                          f_prev: Any) -> tuple[Any, Any]:
        """θ̈[k] = (θ[k] − 2θ[k−1] + θ[k−2]) / T² is the mean acceleration over [k−2, k),
        driven (ZOH, delay d) by u[k−2−d] and u[k−1−d]: both halves averaged."""
        return 0.5 * (applied[delay] + applied[delay + 1]), 0.5 * (f_hat + f_prev)

    def __repr__(self) -> str:
        return (f"FirstDifference(transmission={self.transmission!r}, T={self.T!r}, "
                f"coordinate={self.coordinate!r})")


class KalmanFrontEnd(MotionFrontEnd):
    """θ̂, θ̂̇ from a steady-state Kalman filter (the paper's Section 2 estimator).

    Per sample: correct the predicted state with the measurement, read θ̂ and θ̂̇ at the
    filter's drive indices, and predict with the drive input applied over [k, k+1) minus F̂
    (so the switching action is seen in the estimated acceleration).

    States: ``theta_prev`` (θ̂[k−1], recorded, see the module docstring) then the predicted
    filter state ``xhat_0 .. xhat_{n−1}``.

    Parameters
    ----------
    estimator : KalmanEstimator
        The filter; its output is the measured position [m].
    transmission : float
        Measured position per unit of drive coordinate [m/rad or m/m] (> 0), for the rest
        state.
    """

    def __init__(self, estimator: KalmanEstimator, transmission: float):
        if not isinstance(estimator, KalmanEstimator):
            raise ValueError(
                f"estimator must be a KalmanEstimator, got {type(estimator).__name__}"
            )
        self.estimator = estimator
        self.transmission = positive("transmission", transmission, "m per drive unit")
        self.T = estimator.T
        n = estimator.nx
        for label, idx in (("drive_position", estimator.drive_position),
                           ("drive_velocity", estimator.drive_velocity)):
            if not 0 <= idx < n:
                raise ValueError(f"kalman.{label} must index one of {estimator.states}, "
                                 f"got {idx}")
        self.state_names = ("theta_prev",) + tuple(f"xhat_{i}" for i in range(n))

    def filter_rest_state(self, y0: float) -> FloatArray:
        """Filter state at rest with the measured position at ``y0`` [m]: every body at
        ``y0`` (the drive position at y0 / l), velocities zero."""
        kf = self.estimator
        if kf.rest_direction is None:
            xh = np.zeros(kf.nx)
        else:
            xh = y0 * np.asarray(kf.rest_direction, float)
        xh[kf.drive_position] = y0 / self.transmission
        return xh

    def initial_state(self, y0: float = 0.0) -> FloatArray:
        """``[y0 / l, x̂⁻ at rest]``."""
        return np.concatenate([[y0 / self.transmission], self.filter_rest_state(y0)])

    def linearization_state(self, velocity: float) -> FloatArray:
        """Rest at 0 with the filter's drive velocity at ``velocity``."""
        x = self.initial_state(0.0)
        x[1 + self.estimator.drive_velocity] = velocity
        return x

    def estimate_expr(self, x: Any, y: Any) -> MotionEstimate:
        kf = self.estimator
        x_hat = kf.correct_expr(x[1 : 1 + kf.nx], y)
        th = x_hat[kf.drive_position]
        w = x_hat[kf.drive_velocity]
        return MotionEstimate(position=th, velocity=w,
                              measured_velocity=w * self.transmission, internal=x_hat)

    def advance_expr(self, estimate: MotionEstimate, u: Any) -> Any:
        x_hat = estimate.internal
        return ca.vertcat(estimate.position, self.estimator.predict_expr(x_hat, u))

    def paired_input_expr(self, applied: Sequence[Any], delay: int, f_hat: Any,
                          f_prev: Any) -> tuple[Any, Any]:
        """θ̂̇[k] − θ̂̇[k−1] was predicted with the input applied over [k−1, k), u[k−1−d],
        net of the F̂[k−1] subtracted then."""
        del f_hat
        return applied[delay], f_prev

    def __repr__(self) -> str:
        return (f"KalmanFrontEnd(states={self.estimator.states!r}, "
                f"transmission={self.transmission!r})")


# ------------------------------------------------------------------------------------------
# friction observer
# ------------------------------------------------------------------------------------------
class FrictionObserver:
    """The friction estimate F̂ of a nominal friction model, fed with a velocity estimate.

    Parameters
    ----------
    model : FrictionModel, parameters of a registered model, or None
        The nominal friction (drive units: N·m, rad/s for a screw; N, m/s for a linear
        guide). ``None``: no friction feedforward, F̂ = 0; one unused state is kept so that
        the controller's layout does not depend on it.
    T : float
        Sample period [s] (> 0).

    Examples
    --------
    >>> from smcdesign.friction import LuGreParams
    >>> obs = FrictionObserver(LuGreParams(sigma0=25.0, sigma1=0.03, sigma2=0.004,
    ...                                    fc=0.025, fs=0.033, vs=0.02), T=2e-4)
    >>> obs.state_names
    ('z_hat',)
    >>> z, f = obs.step_expr(0.0, 0.0)
    >>> float(f)
    0.0
    """

    def __init__(self, model: Any, T: float):
        self.T = positive("T", T, "s")
        self.model: FrictionModel | None = None if model is None else as_friction_model(model)
        nz = 1 if self.model is None else self.model.nz
        self.state_names: tuple[str, ...] = (
            ("z_hat",) if nz == 1 else tuple(f"z_hat_{i + 1}" for i in range(nz))
        )

    @property
    def nz(self) -> int:
        """Number of observer states (1 without a model)."""
        return len(self.state_names)

    def initial_state(self) -> FloatArray:
        """The model's rest state (zeros without a model)."""
        if self.model is None:
            return np.zeros(1)
        return np.asarray(self.model.initial_state(), float).copy()

    def step_expr(self, z: Any, v: Any) -> tuple[Any, Any]:
        """``(z_next, F̂)`` for the observer state ``z`` and the velocity ``v`` held over the
        sample [drive units/s]; F̂ [N·m or N] is 0 (as an expression of v) without a model."""
        if self.model is None:
            return z, 0.0 * v
        return self.model.observer_update(z, v, self.T)

    def __repr__(self) -> str:
        return f"FrictionObserver({self.model!r}, T={self.T!r})"
