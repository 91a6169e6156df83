"""Sliding mode controllers of the paper: fixed-gain (eq. 8) and variable-gain (eqs. 12–16).

Notation (screw coordinates, SI): θ = x2 / l_p is the measured screw angle [rad] (the slide
position from the interferometer mapped through the lead; for a direct drive, whose
transmission is 1, θ is the measured position [m] and torques are forces [N]), e = θd − θ, and

    S    = Ĵ (ė + 2λ e + λ² ∫e dt)                                   (eq. 5)
    u_eq = Ĵ θ̈d + F̂ + Ĵ (2λ ė + λ² e)                                (eq. 7)
    u    = u_eq + K sgn(S)                                           (eq. 8)

with θ̇ by first difference and θ̈ by difference of θ̇ (as the paper does) or θ, θ̇ from a
Kalman filter, F̂ from a friction observer with nominal parameters (LuGre in the paper), and
the switching gain K either fixed or variable:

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
(With the Kalman front end, θ̂̇[k] − θ̂̇[k−1] was predicted with the single input u[k−1−d]
net of F̂[k−1], and that is the pair; each front end declares its pairing, see
:meth:`~smcdesign.controllers.frontends.MotionFrontEnd.paired_input_expr`.)

The estimation is not inlined: :class:`SlidingModeController` composes a motion front end
(:class:`~smcdesign.controllers.frontends.FirstDifference` or
:class:`~smcdesign.controllers.frontends.KalmanFrontEnd`), a
:class:`~smcdesign.controllers.frontends.FrictionObserver` and the surface/switching law
(:meth:`SlidingModeController.switching_gain_expr`, :meth:`SlidingModeController.switch_expr`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from smcdesign._core.validate import real
from smcdesign.controllers.base import (
    ControllerContext,
    ControllerKind,
    DiscreteController,
    Option,
    check_choice_int,
    check_gain,
    friction_option,
)
from smcdesign.controllers.frontends import (
    FirstDifference,
    FrictionObserver,
    KalmanEstimator,
    KalmanFrontEnd,
    MotionFrontEnd,
    design_kalman,
)
from smcdesign.friction import FrictionModel

__all__ = [
    "SMCParams",
    "SlidingModeController",
    "sliding_surface",
    "motion_front_end",
    "VGSMC_KIND",
    "SMC_KIND",
]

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
    preset_integral : bool
        Integral sliding mode: the integral state ∫e is preset so that S = 0 at the first
        sample and at every sample where the reference jumps (``preset_jump``), i.e.
        ∫e := −(ė + 2λe)/λ². The error then starts on the surface and follows eq. (18),
        e0 (1 + λt) e^{−λt} for a step (ė0 = 0), without a reaching phase. Default off (the
        paper's law: ∫e starts at 0).
    preset_jump : float
        Per-sample change of the reference [m] (measured position units) that counts as a
        jump (> 0). Default 1e-7 m: 100 nm in one sample is 0.5 mm/s at 5 kHz, above every
        smooth reference of the study (a 5 µm, 2 Hz sine changes by ≤ 13 nm per sample) and
        a tenth of the paper's smallest step (1 µm).
    kalman : KalmanEstimator or None
        When given, θ and θ̇ come from this steady-state Kalman filter of the (nominal,
        frictionless) two-mass model, as in the paper (Section 2: θ, θ̇ are estimated, x1,
        ẋ1 by a Kalman filter), instead of first differences of the measured slide position.
        The filter is driven by the applied torque minus F̂, so the switching action is
        seen in the estimated acceleration; θ̈ is the difference of θ̂̇. θ and θ̇ are read at
        its ``drive_position`` and ``drive_velocity`` indices, its output is the slide
        position [m].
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
    preset_integral: bool = False
    preset_jump: float = 1e-7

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
        if not isinstance(self.preset_integral, (bool, np.bool_)):
            raise ValueError(f"preset_integral must be True or False, got "
                             f"{self.preset_integral!r}")
        object.__setattr__(self, "preset_integral", bool(self.preset_integral))
        check_gain("preset_jump", self.preset_jump, "m")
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
        object.__setattr__(self, "friction", friction_option(self.friction))

    @property
    def friction_model(self) -> FrictionModel | None:
        """The nominal friction model (``None`` without feedforward)."""
        return self.friction


#: The law's own states (between the front end's first state and its others).
_LAW_STATES = ("omega_prev", "e_int")  # velocity estimate at k-1 [rad/s], ∫e dt [rad·s]
_HISTORY = (
    "u1",  # commanded (saturated) torque at k-1 [N·m]
    "u2",  # ... at k-2
    "u3",  # ... at k-3
    "um_prev",  # u_m at k-1 [N·m] (literal pairing)
    "f_prev",  # F̂ at k-1 [N·m]
)
#: States of the integral preset (appended last, only when ``preset_integral``).
_PRESET_STATES = (
    "r_prev",  # reference at k-1 [m]
    "preset_armed",  # 1 until the first sample has preset the integral, then 0
)


def motion_front_end(params: SMCParams) -> MotionFrontEnd:
    """The position/velocity front end the parameters ask for: a :class:`KalmanFrontEnd`
    when ``params.kalman`` is set, else a :class:`FirstDifference` in drive units."""
    if params.kalman is not None:
        return KalmanFrontEnd(params.kalman, params.lead)
    return FirstDifference(params.lead, params.T, coordinate="drive")


class SlidingModeController(DiscreteController):
    """Fixed- or variable-gain sliding mode controller (see module docstring).

    Composes a motion front end (:class:`~smcdesign.controllers.frontends.FirstDifference`
    or :class:`~smcdesign.controllers.frontends.KalmanFrontEnd`, :attr:`front_end`), the
    friction observer (:attr:`friction_observer`) and the surface/switching law.

    State vector: the front end's first state (``theta_prev``), ``omega_prev``, ``e_int``,
    the observer's states (``z_hat`` or ``z_hat_1..``), ``u1, u2, u3, um_prev, f_prev``, then
    the front end's other states (``xhat_0..`` with the Kalman filter), then, with
    ``preset_integral``, ``r_prev`` and ``preset_armed``.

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
        #: Position/velocity estimation.
        self.front_end: MotionFrontEnd = motion_front_end(params)
        #: Friction estimation F̂.
        self.friction_observer = FrictionObserver(params.friction, params.T)
        fe, fo = self.front_end, self.friction_observer
        self._i_z = 1 + len(_LAW_STATES)
        self._i_hist = self._i_z + fo.nz
        self._i_tail = self._i_hist + len(_HISTORY)
        self._i_preset = self._i_tail + fe.nx - 1
        self.state_names = (
            fe.state_names[:1] + _LAW_STATES + fo.state_names + _HISTORY + fe.state_names[1:]
            + (_PRESET_STATES if params.preset_integral else ())
        )
        if name is None:
            if params.gain == "fixed":
                name = "smc"
            else:
                name = "vgsmc" if params.pairing == "causal" else "vgsmc_literal"
        self.name = name

    # ---- layout ---------------------------------------------------------------------------
    def _place(self, x_fe: FloatArray, z: FloatArray, *, armed: bool = True,
               r_prev: float = 0.0) -> FloatArray:
        x = np.zeros(self.nc)
        x[0] = x_fe[0]
        x[self._i_z : self._i_hist] = z
        x[self._i_tail : self._i_preset] = x_fe[1:]
        if self.params.preset_integral:
            x[self._i_preset] = r_prev
            x[self._i_preset + 1] = 1.0 if armed else 0.0  # armed: the next sample presets ∫e
        return x

    def initial_state(self, y0: float = 0.0) -> FloatArray:
        """At rest: the front end's rest state at ``y0`` (θ_prev = y0 / l_p), the observer's
        rest state, all else zero."""
        return self._place(self.front_end.initial_state(y0),
                           self.friction_observer.initial_state())

    def linearization_state(self, velocity: float) -> FloatArray:
        """Rest with the velocity estimate at ``velocity`` [rad/s]: θ̂̇ of the Kalman filter,
        or θ_prev one sample behind so that the first difference gives ``velocity``."""
        return self._place(self.front_end.linearization_state(velocity),
                           self.friction_observer.initial_state(), armed=False)

    # ---- the law ------------------------------------------------------------------------
    def switching_gain_expr(self, acc: Any, f_hat: Any, history: Sequence[Any],
                            like: Any) -> tuple[Any, Any]:
        """The switching gain K [N·m] and the model torque u_m [N·m] at sample k.

        Parameters
        ----------
        acc : casadi.SX
            Acceleration estimate (θ̂̇[k] − θ̂̇[k−1]) / T [rad/s²].
        f_hat : casadi.SX
            F̂[k] [N·m].
        history : sequence of casadi.SX
            ``(u1, u2, u3, um_prev, f_prev)`` (see :attr:`state_names`).
        like : casadi.SX
            An expression of the step's inputs (makes a constant K an expression).
        """
        p = self.params
        u1, u2, u3, um_p, f_p = history
        if p.gain == "fixed":
            K = p.K * p.k_u + 0.0 * like
            u_m = p.j_hat * acc + f_hat
        elif p.pairing == "literal":
            K = ca.fabs(u1 - um_p) + p.eta * p.k_u
            u_m = p.j_hat * acc + f_hat
        else:
            u_bar, f_bar = self.front_end.paired_input_expr((u1, u2, u3), p.delay, f_hat, f_p)
            u_m = p.j_hat * acc + f_bar
            K = ca.fabs(u_bar - u_m) + p.eta * p.k_u
        if p.K_max is not None and p.gain == "variable":
            K = ca.fmin(K, p.K_max * p.k_u)
        return K, u_m

    def switch_expr(self, S: Any) -> Any:
        """sgn(S), or sat(S / (Ĵ φ)) with a boundary layer φ > 0."""
        p = self.params
        if p.phi > 0:
            return ca.fmax(-1.0, ca.fmin(1.0, S / (p.j_hat * p.phi)))
        return ca.sign(S)

    def step_expr(self, xc: Any, y: Any, ref: Any) -> tuple[Any, Any, Any]:
        p = self.params
        T = p.T
        fe = self.front_end
        x_fe = ca.vertcat(xc[0], xc[self._i_tail : self._i_preset])
        w_p, e_int = xc[1], xc[2]
        z_hat = xc[self._i_z : self._i_hist]
        history = [xc[self._i_hist + i] for i in range(len(_HISTORY))]
        u1, u2 = history[0], history[1]
        th_d, w_d, a_d = ref[0] / p.lead, ref[1] / p.lead, ref[2] / p.lead
        est = fe.estimate_expr(x_fe, y)
        th, w = est.position, est.velocity
        acc = (w - w_p) / T
        e = th_d - th
        e_dot = w_d - w
        e_int_n = e_int + T * e
        if p.preset_integral:
            r_prev, armed = xc[self._i_preset], xc[self._i_preset + 1]
            jump = ca.logic_or(armed > 0.5, ca.fabs(ref[0] - r_prev) > p.preset_jump)
            e_int_n = ca.if_else(jump, -(e_dot + 2 * p.lam * e) / p.lam**2, e_int_n)
        S = sliding_surface(e, e_dot, e_int_n, p.lam, p.j_hat)
        z_n, f_hat = self.friction_observer.step_expr(z_hat, w)
        u_eq = p.j_hat * a_d + f_hat + p.j_hat * (2 * p.lam * e_dot + p.lam**2 * e)
        K, u_m = self.switching_gain_expr(acc, f_hat, history, th)
        u = u_eq + K * self.switch_expr(S)
        v = ca.fmax(-p.u_max, ca.fmin(p.u_max, u / p.k_u))
        u_sat = v * p.k_u
        u_next = u_sat if p.delay == 0 else u1  # torque applied over [k, k+1)
        x_fe_n = fe.advance_expr(est, u_next - f_hat)
        xn = ca.vertcat(x_fe_n[0], w, e_int_n, z_n, u_sat, u1, u2, u_m, f_hat)
        if fe.nx > 1:
            xn = ca.vertcat(xn, x_fe_n[1:])
        if p.preset_integral:
            xn = ca.vertcat(xn, ref[0], 0.0 * th)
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
            "preset_integral": p.preset_integral,
            "preset_jump_m": p.preset_jump if p.preset_integral else None,
        }


# ------------------------------------------------------------------------------------------
# registry entries (smcdesign.controllers.registry)
# ------------------------------------------------------------------------------------------
def _smc_builder(
    gain: GainMode,
) -> Callable[[dict[str, Any], ControllerContext], SlidingModeController]:
    def build(opts: dict[str, Any], ctx: ControllerContext) -> SlidingModeController:
        plant = ctx.nominal_plant
        use_kalman = ctx.kalman if opts["kalman"] is None else opts["kalman"]
        dn = opts["disturbance_noise"]
        dn = ctx.kalman_disturbance_noise if dn is None else real(
            "disturbance_noise", dn, "input units per sample", minimum=0.0)
        kf = None
        if use_kalman:
            kf = design_kalman(plant, ctx.T,
                               process_noise_torque=ctx.kalman_process_noise,
                               measurement_noise=ctx.kalman_measurement_noise,
                               disturbance_noise=dn if dn > 0 else None)
        params = SMCParams(
            lam=ctx.lam if opts["lam"] is None else opts["lam"],
            j_hat=plant.rigid_inertia,
            k_u=plant.actuator_gain,
            lead=plant.transmission,
            gain=gain,
            K=opts.get("K", 0.0),
            eta=ctx.eta if opts["eta"] is None else opts["eta"],
            pairing=opts.get("pairing", "causal"),
            phi=ctx.phi if opts["phi"] is None else opts["phi"],
            K_max=opts.get("K_max"),
            friction=plant.friction,
            delay=ctx.delay,
            u_max=ctx.dac_limit,
            T=ctx.T,
            kalman=kf,
            preset_integral=opts["preset_integral"],
            preset_jump=opts["preset_jump"],
        )
        return SlidingModeController(params, name=opts["name"])

    return build


_COMMON_OPTIONS = (
    Option("lam", "number", None, "1/s", "surface weight λ (None: the context's)"),
    Option("eta", "number", None, "V", "reaching margin η (None: the context's)"),
    Option("phi", "number", None, "drive units/s",
           "boundary layer φ, 0 = sign (None: the context's)"),
    Option("kalman", "bool", None, "",
           "θ, θ̇ from a Kalman filter, else first difference (None: the context's)"),
    Option("disturbance_noise", "number", None, "input units per sample",
           "Kalman disturbance state, 0 = none (None: the context's)"),
    Option("name", "text", None, "", "controller name (None: the kind's)"),
    Option("preset_integral", "bool", False, "",
           "integral sliding mode: ∫e preset so that S = 0 at the start and at each reference "
           "jump", nullable=False),
    Option("preset_jump", "number", 1e-7, "m",
           "per-sample reference change that counts as a jump (preset_integral)",
           nullable=False),
)

#: Variable-gain SMC (eqs. 12–16), causal pairing by default.
VGSMC_KIND = ControllerKind(
    summary="variable-gain sliding mode controller (eqs. 12-16)",
    options=(
        Option("pairing", "choice", "causal", "", "sample pairing of the variable gain",
               choices=("causal", "literal"), nullable=False),
        Option("K_max", "number", None, "V", "clamp of the variable gain (None: unbounded)"),
    ) + _COMMON_OPTIONS,
    builder=_smc_builder("variable"),
)

#: Fixed-gain SMC (eq. 8).
SMC_KIND = ControllerKind(
    summary="fixed-gain sliding mode controller (eq. 8)",
    options=(
        Option("K", "number", 0.0, "V", "switching gain", nullable=False),
    ) + _COMMON_OPTIONS,
    builder=_smc_builder("fixed"),
)
