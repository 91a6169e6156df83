"""Sliding mode controllers of the paper: fixed-gain (eq. 8) and variable-gain (eqs. 12–16).

Notation (screw coordinates, SI): θ = x2 / l_p is the measured screw angle [rad] (the slide
position from the interferometer mapped through the lead), e = θd − θ, and

    S    = Ĵ (ė + 2λ e + λ² ∫e dt)                                   (eq. 5)
    u_eq = Ĵ θ̈d + F̂ + Ĵ (2λ ė + λ² e)                                (eq. 7)
    u    = u_eq + K sgn(S)                                           (eq. 8)

with θ̇ by first difference and θ̈ by difference of θ̇ (as the paper does), F̂ from a LuGre
observer with nominal parameters, and the switching gain K either fixed or variable:

    u_m = Ĵ θ̈ + F̂,  K = |u − u_m| + η                                (eqs. 12–16)

**Sample pairing of the variable gain.** ``pairing="literal"`` implements eq. (15) as printed
(one sample old): K[k] = |u[k−1] − u_m[k−1]| + η, where u_m[k−1] uses θ̈[k−1]. But θ̈[k−1] is
built from positions up to k−1, which have not yet seen u[k−1] (nor, with a computation
delay, u[k−2]). The switching part K sgn(S) of u[k−1] then appears in u − u_m uncancelled, so
whenever S changes sign K[k] ≈ 2 K[k−2] + …: the gain winds up. ``pairing="causal"`` pairs
the latest acceleration estimate with the torques that actually produced it: with ZOH and a
computation delay of d samples, θ̈[k] = (θ[k] − 2θ[k−1] + θ[k−2])/T² equals the mean of the
accelerations over [k−2, k), driven by u[k−2−d] and u[k−1−d], so

    K[k] = | (u[k−1−d] + u[k−2−d])/2 − (Ĵ θ̈[k] + (F̂[k] + F̂[k−1])/2) | + η,

which is the estimate of |J̃θ̈ + F̃| that the paper's argument (eq. 13) needs; the switching
term it contains is then seen in θ̈ and cancels. Both are selectable and both are reported.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from smcdesign.controllers.base import DiscreteController, check_choice_int, check_gain
from smcdesign.controllers.frontends import KalmanEstimator
from smcdesign.friction import FrictionModel, as_friction_model

__all__ = ["SMCParams", "SlidingModeController", "sliding_surface"]

FloatArray = NDArray[np.float64]

GainMode = Literal["fixed", "variable"]
Pairing = Literal["causal", "literal"]


def sliding_surface(e: Any, e_dot: Any, e_int: Any, lam: float, j_hat: float) -> Any:
    """S = Ĵ (ė + 2λe + λ²∫e) (paper eq. 5) [N·m·s]; works on numbers and CasADi symbols."""
    return j_hat * (e_dot + 2.0 * lam * e + lam**2 * e_int)


@dataclass(frozen=True)
class SMCParams:
    """Design values of a sliding mode controller.

    Parameters
    ----------
    lam : float
        Surface weight λ [1/s] (> 0): the error dynamics on S = 0 have a double pole at −λ.
    j_hat : float
        Nominal inertia Ĵ [kg·m²] (> 0).
    k_u : float
        Nominal amplifier torque gain K̂_u [N·m/V] (> 0), to convert torque to volts.
    lead : float
        Lead pitch l_p [m/rad] (> 0), to map slide position to screw angle.
    gain : {"fixed", "variable"}
        Fixed K (eq. 8) or the variable gain of eqs. (12)–(16).
    K : float
        Fixed switching gain [V] (>= 0); used when ``gain == "fixed"``.
    eta : float
        η [V] (>= 0) added to the variable gain (eq. 16).
    pairing : {"causal", "literal"}
        Sample pairing of the variable gain (see module docstring).
    phi : float
        Boundary-layer width φ [rad/s] (>= 0): sgn(S) is replaced by sat(S / (Ĵ φ)) when
        φ > 0, i.e. φ is the width in units of ė + 2λe + λ²∫e. 0 = pure sign.
    K_max : float or None
        Optional clamp of the variable gain [V] (> 0); ``None`` = unbounded (the law as
        the paper states it).
    friction : FrictionModel, parameters of a registered model, or None
        Nominal friction model for F̂ (drive units, e.g. N·m for a screw); its
        :meth:`~smcdesign.friction.FrictionModel.observer_update` is the observer. ``None`` =
        no friction feedforward.
    delay : int
        Computation delay of the loop in samples (0 or 1) that the causal pairing assumes.
    u_max : float
        DAC saturation [V] (> 0); the command is clipped to ±u_max.
    T : float
        Sample period [s] (> 0).
    kalman : KalmanEstimator or None
        When given, θ and θ̇ come from this steady-state Kalman filter of the (nominal,
        frictionless) two-mass model, as in the paper (Section 2: θ, θ̇ are estimated, x1,
        ẋ1 by a Kalman filter), instead of first differences of the measured slide position.
        The filter is driven by the applied torque minus F̂, so the switching action is
        seen in the estimated acceleration; θ̈ is the difference of θ̂̇. Its first state must
        be θ and its second θ̇, its output the slide position [m].
    """

    lam: float
    j_hat: float
    k_u: float
    lead: float
    gain: GainMode = "variable"
    K: float = 0.0
    eta: float = 0.0
    pairing: Pairing = "causal"
    phi: float = 0.0
    K_max: float | None = None
    friction: Any = None
    delay: int = 1
    u_max: float = 10.0
    T: float = 2e-4
    kalman: KalmanEstimator | None = None

    def __post_init__(self) -> None:
        check_gain("lam", self.lam, "1/s")
        check_gain("j_hat", self.j_hat, "kg·m²")
        check_gain("k_u", self.k_u, "N·m/V")
        check_gain("lead", self.lead, "m/rad")
        check_gain("K", self.K, "V", strict=False)
        check_gain("eta", self.eta, "V", strict=False)
        check_gain("phi", self.phi, "rad/s", strict=False)
        check_gain("u_max", self.u_max, "V")
        check_gain("T", self.T, "s")
        if self.K_max is not None:
            check_gain("K_max", self.K_max, "V")
        if self.gain not in ("fixed", "variable"):
            raise ValueError(f"gain must be 'fixed' or 'variable', got {self.gain!r}")
        if self.pairing not in ("causal", "literal"):
            raise ValueError(f"pairing must be 'causal' or 'literal', got {self.pairing!r}")
        object.__setattr__(self, "delay", check_choice_int("delay", self.delay, (0, 1)))
        if self.kalman is not None:
            if not isinstance(self.kalman, KalmanEstimator):
                raise ValueError(
                    f"kalman must be a KalmanEstimator or None, got {type(self.kalman).__name__}"
                )
            if abs(self.kalman.T - self.T) > 1e-15:
                raise ValueError(
                    f"kalman.T={self.kalman.T!r} s differs from the controller T={self.T!r} s"
                )
        if self.friction is not None:
            try:
                object.__setattr__(self, "friction", as_friction_model(self.friction))
            except TypeError:
                raise ValueError(
                    "friction must be a friction model, its parameters or None, got "
                    f"{type(self.friction).__name__}"
                ) from None
            except ValueError as exc:
                raise ValueError(f"friction: {exc}") from None

    @property
    def friction_model(self) -> FrictionModel | None:
        """The nominal friction model (``None`` without feedforward)."""
        return self.friction


_STATES = (
    "theta_prev",  # measured screw angle at k-1 [rad]
    "omega_prev",  # first-difference velocity at k-1 [rad/s]
    "e_int",  # ∫e dt [rad·s]
    # then the friction observer's states (one unused state without friction), then:
    "u1",  # commanded (saturated) torque at k-1 [N·m]
    "u2",  # ... at k-2
    "u3",  # ... at k-3
    "um_prev",  # u_m at k-1 [N·m] (literal pairing)
    "f_prev",  # F̂ at k-1 [N·m]
)


class SlidingModeController(DiscreteController):
    """Fixed- or variable-gain sliding mode controller (see module docstring).

    Logged signals per sample: ``S`` [N·m·s], ``K`` [V], ``F_hat`` [V], ``u_eq`` [V],
    ``e`` [m] (slide error), ``omega_hat`` [rad/s], ``u_m`` [V].

    Examples
    --------
    >>> c = SlidingModeController(SMCParams(lam=100.0, j_hat=6.7e-5, k_u=0.1, lead=7.958e-4))
    >>> xc = c.initial_state(0.0)
    >>> xn, v, log = c.step(xc, 0.0, [0.0, 0.0, 0.0])
    >>> v
    0.0
    """

    log_names = ("S", "K", "F_hat", "u_eq", "e", "omega_hat", "u_m")

    def __init__(self, params: SMCParams, name: str | None = None):
        if not isinstance(params, SMCParams):
            raise TypeError(f"params must be SMCParams, got {type(params).__name__}")
        self.params = params
        self.T = params.T
        nk = 0 if params.kalman is None else params.kalman.A.shape[0]
        fm = params.friction
        nz = 1 if fm is None else fm.nz
        self._nz = nz
        znames = ("z_hat",) if nz == 1 else tuple(f"z_hat_{i + 1}" for i in range(nz))
        self.state_names = (
            _STATES[:3] + znames + _STATES[3:] + tuple(f"xhat_{i}" for i in range(nk))
        )
        if name is None:
            if params.gain == "fixed":
                name = "smc"
            else:
                name = "vgsmc" if params.pairing == "causal" else "vgsmc_literal"
        self.name = name

    def initial_state(self, y0: float = 0.0) -> FloatArray:
        """At rest: θ_prev = y0 / l_p, all else zero."""
        x = np.zeros(self.nc)
        x[0] = y0 / self.params.lead
        kf = self.params.kalman
        if kf is not None:
            # rest at y0: every position state at the same place (θ = y0/l_p, x1 = x2 = y0)
            xh = np.zeros(kf.A.shape[0])
            xh[0] = y0 / self.params.lead
            for i, name in enumerate(kf.states):
                if name in ("x1", "x2"):
                    xh[i] = y0
            x[len(_STATES) + self._nz:] = xh
        return x

    def linearization_state(self, velocity: float) -> FloatArray:
        """Rest with the velocity estimate at ``velocity`` [rad/s]: θ̂̇ of the Kalman filter,
        or θ_prev one sample behind so that the first difference gives ``velocity``."""
        x0 = self.initial_state(0.0)
        if self.params.kalman is not None:
            x0[len(_STATES) + self._nz + 1] = velocity  # the Kalman model's 2nd state is ω
        else:
            x0[0] = -velocity * self.T  # (θ − θ_prev)/T = velocity
        return x0

    def step_expr(self, xc: Any, y: Any, ref: Any) -> tuple[Any, Any, Any]:
        p = self.params
        T = p.T
        nz = self._nz
        th_p, w_p, e_int = xc[0], xc[1], xc[2]
        z_hat = xc[3 : 3 + nz]
        u1, u2, u3, um_p, f_p = (xc[3 + nz + i] for i in range(5))
        n0 = len(_STATES)
        kf = p.kalman
        th_d, w_d, a_d = ref[0] / p.lead, ref[1] / p.lead, ref[2] / p.lead
        if kf is None:
            th = y / p.lead
            w = (th - th_p) / T
        else:
            x_pred = xc[n0 + self._nz : self.nc]
            x_hat = kf.correct_expr(x_pred, y)
            th = x_hat[0]
            w = x_hat[1]
        acc = (w - w_p) / T
        e = th_d - th
        e_dot = w_d - w
        e_int_n = e_int + T * e
        S = sliding_surface(e, e_dot, e_int_n, p.lam, p.j_hat)
        if p.friction is not None:
            z_n, f_hat = p.friction.observer_update(z_hat, w, T)
        else:
            z_n, f_hat = z_hat, 0.0 * th
        u_eq = p.j_hat * a_d + f_hat + p.j_hat * (2 * p.lam * e_dot + p.lam**2 * e)
        if p.gain == "fixed":
            K = p.K * p.k_u + 0.0 * th
            u_m = p.j_hat * acc + f_hat
        elif p.pairing == "literal":
            K = ca.fabs(u1 - um_p) + p.eta * p.k_u
            u_m = p.j_hat * acc + f_hat
        elif kf is None:
            applied = [u1, u2, u3]
            u_bar = 0.5 * (applied[p.delay] + applied[p.delay + 1])
            u_m = p.j_hat * acc + 0.5 * (f_hat + f_p)
            K = ca.fabs(u_bar - u_m) + p.eta * p.k_u
        else:
            # θ̂̇[k] − θ̂̇[k−1] was predicted with the torque applied over [k−1, k)
            u_bar = [u1, u2][p.delay]
            u_m = p.j_hat * acc + f_p
            K = ca.fabs(u_bar - u_m) + p.eta * p.k_u
        if p.K_max is not None and p.gain == "variable":
            K = ca.fmin(K, p.K_max * p.k_u)
        if p.phi > 0:
            sw = ca.fmax(-1.0, ca.fmin(1.0, S / (p.j_hat * p.phi)))
        else:
            sw = ca.sign(S)
        u = u_eq + K * sw
        v = ca.fmax(-p.u_max, ca.fmin(p.u_max, u / p.k_u))
        u_sat = v * p.k_u
        xn = ca.vertcat(th, w, e_int_n, z_n, u_sat, u1, u2, u_m, f_hat)
        if kf is not None:
            u_next = u_sat if p.delay == 0 else u1  # torque applied over [k, k+1)
            xn = ca.vertcat(xn, kf.predict_expr(x_hat, u_next - f_hat))
        log = [S, K / p.k_u, f_hat / p.k_u, u_eq / p.k_u, e * p.lead, w, u_m / p.k_u]
        return xn, v, log

    def describe(self) -> dict[str, Any]:
        p = self.params
        return {
            "name": self.name,
            "gain": p.gain,
            "pairing": p.pairing if p.gain == "variable" else None,
            "lambda_per_s": p.lam,
            "K_V": p.K if p.gain == "fixed" else None,
            "eta_V": p.eta,
            "phi_rad_per_s": p.phi,
            "j_hat_kg_m2": p.j_hat,
            "k_u_N_m_per_V": p.k_u,
            "delay_samples": p.delay,
            "T_s": p.T,
            "friction_feedforward": p.friction.to_dict() if p.friction else None,
            "state_estimator": "kalman" if p.kalman is not None else "first-difference",
        }
