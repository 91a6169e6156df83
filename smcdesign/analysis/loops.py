"""Closed loops of the SMC with the plant: boundary layer, sampled data, (λ, φ) maps.

The last two layers of the analysis (items 1 and 2, the surface and the reaching phase,
are in :mod:`smcdesign.analysis.surface`):

3. **Boundary-layer linearisation with the two-mass plant** (:func:`boundary_layer_loop`).
   Inside the layer sgn(S) → S/(Ĵφ) and in presliding the friction is F ≈ σ0 θ + (σ1+σ2) θ̇,
   F̂ ≈ σ̂0 θ_m + (σ̂1+σ̂2) θ̇_m, so the controller is linear (θ_m = x2/l_p, ideal derivative):

       u = −k_p θ_m − k_d θ̇_m − k_i ∫θ_m + (reference terms),
       k_p = Ĵλ² + 2λ g − σ̂0,  k_d = 2λĴ + g − (σ̂1+σ̂2),  k_i = λ² g,  g = K/φ.

   The plant is the CasADi two-mass model linearised at rest
   (:func:`smcdesign.analysis.linearize.presliding_plant`). Loop gain at the plant input,
   gain/phase margins (``control.stability_margins``), sensitivity peak, closed-loop
   bandwidth and the damping the loop gives the flexure mode.
4. **Sampled-data loop** (:func:`discrete_loop`): the plant sampled with ZOH at T
   (``control.sample_system``) in series with the computation delay z⁻ᵈ, closed by the
   *actual* CasADi controller step linearised
   (:func:`smcdesign.analysis.linearize.linearize_controller`: Kalman filter, first
   differences, friction observer, integral of e — everything the C code runs).
   Discrete closed-loop poles, margins, and maps over a (λ, φ) grid (:func:`stability_map`).

Units: torque N·m, angle rad, time s, slide position m, command V.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import control
import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from smcdesign.analysis.linearize import (
    LinearController,
    frozen_gain,
    linearize_controller,
    presliding_plant,
)
from smcdesign.analysis.lti import (
    ComplexArray,
    FloatArray,
    Margins,
    _json,
    _pairs,
    balance,
    loop_margins,
)
from smcdesign.controllers.base import DiscreteController
from smcdesign.controllers.smc import SlidingModeController, SMCParams
from smcdesign.plants.ballscrew import PlantModel

__all__ = [
    "BoundaryLayerLoop",
    "boundary_layer_loop",
    "DiscreteLoop",
    "discrete_loop",
    "StabilityMap",
    "stability_map",
]

def _flexure_pole(plant: PlantModel) -> complex | None:
    modes = plant.modes()
    if modes.frequency_hz.size == 0:
        return None
    wn = 2 * math.pi * float(modes.frequency_hz[0])
    z = float(modes.damping[0])
    return complex(-z * wn, wn * math.sqrt(max(1 - z * z, 0.0)))


def _nearest_mode(poles: ComplexArray, target: complex | None) -> tuple[float, float]:
    """(frequency [Hz], damping) of the pole closest to ``target`` (upper half plane)."""
    if target is None:
        return math.nan, math.nan
    cand = poles[poles.imag > 0]
    if cand.size == 0:
        return math.nan, math.nan
    p = cand[int(np.argmin(np.abs(cand - target)))]
    wn = abs(p)
    return wn / (2 * math.pi), -p.real / wn


@dataclass(frozen=True)
class BoundaryLayerLoop:
    """Continuous-time boundary-layer loop (module docstring, item 3).

    Attributes
    ----------
    kp, kd, ki : float
        Linear feedback gains on θ_m [N·m/rad, N·m·s/rad, N·m/(rad·s)].
    loop_gain : control.StateSpace
        L(s) at the plant input (torque), negative feedback.
    sensitivity, complementary : control.StateSpace
        S = 1/(1+L), T = L/(1+L).
    margins : Margins
    closed_loop_poles : ndarray of complex
    flexure_open_loop : (float, float)
        Frictionless flexure mode (frequency [Hz], damping).
    flexure_closed_loop : (float, float)
        Closed-loop pole nearest to it (frequency [Hz], damping).
    measurement : str
        ``"screw"`` or ``"slide"`` (see :func:`boundary_layer_loop`).
    """

    kp: float
    kd: float
    ki: float
    loop_gain: Any
    sensitivity: Any
    complementary: Any
    margins: Margins
    closed_loop_poles: ComplexArray
    flexure_open_loop: tuple[float, float]
    flexure_closed_loop: tuple[float, float]
    measurement: str = "screw"

    @property
    def stable(self) -> bool:
        """All closed-loop poles in the open left half plane."""
        return bool(np.all(self.closed_loop_poles.real < 0))

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe summary."""
        return {
            "measurement": self.measurement,
            "kp_Nm_per_rad": self.kp,
            "kd_Nms_per_rad": self.kd,
            "ki_Nm_per_rad_s": self.ki,
            **self.margins.to_dict(),
            "stable": self.stable,
            "closed_loop_poles": _pairs(self.closed_loop_poles),
            "flexure_open_loop": {
                "frequency_hz": _json(self.flexure_open_loop[0]),
                "damping": _json(self.flexure_open_loop[1]),
            },
            "flexure_closed_loop": {
                "frequency_hz": _json(self.flexure_closed_loop[0]),
                "damping": _json(self.flexure_closed_loop[1]),
            },
        }


def _smc_gain(params: SMCParams, K: float | None) -> float:
    if K is None:
        K = params.K if params.gain == "fixed" else params.eta
    if not (isinstance(K, (int, float)) and math.isfinite(K) and K >= 0):
        raise ValueError(f"K must be a finite gain >= 0 [V], got {K!r}")
    return float(K)


def boundary_layer_loop(
    plant: PlantModel,
    params: SMCParams,
    *,
    K: float | None = None,
    measurement: str | None = None,
) -> BoundaryLayerLoop:
    """Continuous boundary-layer loop of the SMC with ``plant`` (module docstring, item 3).

    Parameters
    ----------
    plant : PlantModel
        True plant (its K_u converts the controller's volts to torque).
    params : SMCParams
        Controller design; φ must be > 0.
    K : float, optional
        Frozen switching gain [V] (default ``params.K`` for a fixed gain, ``params.eta`` for
        the variable gain — its small-signal value).
    measurement : {"screw", "slide"}, optional
        What θ_m, θ̇_m are: ``"screw"`` the screw angle and speed (the paper's arrangement:
        θ, θ̇ estimated by the Kalman filter; ideal estimate assumed here), ``"slide"`` the
        slide position through the lead, x2/l_p and v2/l_p (first differences of the
        interferometer; non-collocated across the flexure). Default: ``"screw"`` when
        ``params.kalman`` is set, else ``"slide"``. :func:`discrete_loop` models the actual
        estimator.
    """
    if params.phi <= 0:
        raise ValueError("phi must be > 0 [rad/s] for the boundary-layer linearisation")
    if measurement is None:
        measurement = "screw" if params.kalman is not None else "slide"
    if measurement not in ("screw", "slide"):
        raise ValueError(f"measurement must be 'screw' or 'slide', got {measurement!r}")
    kv = _smc_gain(params, K)
    g = kv * params.k_u / params.phi  # K/φ [N·m·s/rad]
    lam, jh = params.lam, params.j_hat
    s0 = params.friction.stiffness() if params.friction else 0.0
    s12 = params.friction.damping() if params.friction else 0.0
    kp = jh * lam**2 + 2 * lam * g - s0
    kd = 2 * lam * jh + g - s12
    ki = lam**2 * g
    P = presliding_plant(plant)
    A, B = np.asarray(P.A, float), np.asarray(P.B, float)
    n = A.shape[0]
    names = list(P.state_labels)
    if measurement == "screw":
        c_pos = np.zeros((1, n))
        c_pos[0, names.index("theta")] = 1.0
        c_vel = np.zeros((1, n))
        c_vel[0, names.index("omega")] = 1.0
    else:
        c_pos = np.asarray(P.C, float) / params.lead
        if np.max(np.abs(c_pos @ B)) > 1e-12 * np.max(np.abs(c_pos)) * np.max(np.abs(B)):
            raise ValueError("slide position has relative degree 1 from the torque")
        c_vel = c_pos @ A
    rho = plant.actuator_gain / params.k_u  # true / nominal torque gain
    AL = np.block([[A, np.zeros((n, 1))], [c_pos, np.zeros((1, 1))]])
    BL = np.vstack([B, np.zeros((1, 1))])
    CL = rho * np.hstack([kp * c_pos + kd * c_vel, [[ki]]])
    L, _ = balance(
        control.ss(AL, BL, CL, np.zeros((1, 1)), inputs=["u"], outputs=["L"], name="L_bl")
    )
    Acl = np.asarray(L.A) - np.asarray(L.B) @ np.asarray(L.C)
    poles = np.linalg.eigvals(Acl)
    S = control.ss(Acl, L.B, -np.asarray(L.C), np.eye(1), name="S_bl")
    Tc = control.ss(Acl, L.B, L.C, np.zeros((1, 1)), name="T_bl")
    margins = loop_margins(L)
    ol = plant.modes()
    fl_ol = (
        (float(ol.frequency_hz[0]), float(ol.damping[0])) if ol.frequency_hz.size
        else (math.nan, math.nan)
    )
    return BoundaryLayerLoop(
        kp=kp, kd=kd, ki=ki, loop_gain=L, sensitivity=S, complementary=Tc, margins=margins,
        closed_loop_poles=poles, flexure_open_loop=fl_ol,
        flexure_closed_loop=_nearest_mode(poles, _flexure_pole(plant)),
        measurement=measurement,
    )


# ---------------------------------------------------------------------------------------
# 4. sampled-data loop
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class DiscreteLoop:
    """Sampled-data loop: ZOH plant, z⁻ᵈ, linearised controller (module docstring, item 4).

    Attributes
    ----------
    T : float
        Sample period [s].
    delay : int
        Computation delay [samples].
    plant_d : control.StateSpace
        ZOH-sampled plant, torque → x2 (physical states, SI).
    controller : LinearController
    loop_gain : control.StateSpace
        L(z) broken at the controller output: −C_y(z) z⁻ᵈ K_u P(z).
    closed_loop : control.StateSpace
        Inputs ``r, r_dot, r_ddot, d`` (d: torque disturbance [N·m] at the plant input,
        n: measurement noise [m]), outputs ``y`` (measured = x2) and ``v`` [V]. States
        ``[plant, pending commands, controller]`` in physical units (the same coordinates
        for every plant, as the robust certificate needs).
    poles : ndarray of complex
        Closed-loop eigenvalues.
    conserved : int
        Number of eigenvalues at z = 1 that no input reaches (conserved quantities of the
        linearisation, e.g. ẑ − θ_prev with first differences); excluded from
        :attr:`max_pole_modulus`.
    margins : Margins or None
        Margins of :attr:`loop_gain` (None if not computed).
    flexure_closed_loop : (float, float)
        Closed-loop pole nearest to the flexure mode as (frequency [Hz], damping), from
        s = ln(z)/T.
    """

    T: float
    delay: int
    plant_d: Any
    controller: LinearController
    loop_gain: Any
    closed_loop: Any
    poles: ComplexArray
    conserved: int
    margins: Margins | None
    flexure_closed_loop: tuple[float, float]
    _active: NDArray[np.bool_] = field(repr=False, default_factory=lambda: np.zeros(0, bool))

    @property
    def max_pole_modulus(self) -> float:
        """Spectral radius over the modes that inputs reach (< 1: asymptotically stable)."""
        act = self.poles[self._active] if self._active.size else self.poles
        return float(np.max(np.abs(act))) if act.size else 0.0

    @property
    def stable(self) -> bool:
        """:attr:`max_pole_modulus` < 1."""
        return self.max_pole_modulus < 1.0

    def small_signal_step(self, amplitude: float, n_steps: int) -> tuple[FloatArray, ...]:
        """Linear prediction of a reference step ``amplitude`` [m] from rest.

        Returns ``(t, y, v)``: sample times [s], measured slide position [m], command [V],
        for samples k = 0..n_steps−1, as the ClosedLoop engine reports them.
        """
        t = np.asarray(self.T * np.arange(n_steps), dtype=np.float64)
        U = np.zeros((4, n_steps))
        U[0] = amplitude
        resp = control.forced_response(self.closed_loop, T=t, U=U)
        out = np.asarray(resp.outputs)
        return t, np.asarray(out[0], float), np.asarray(out[1], float)

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe summary."""
        return {
            "T_s": self.T,
            "delay_samples": self.delay,
            "max_pole_modulus": self.max_pole_modulus,
            "stable": self.stable,
            "conserved_modes": self.conserved,
            "poles": _pairs(self.poles),
            "margins": None if self.margins is None else self.margins.to_dict(),
            "flexure_closed_loop": {
                "frequency_hz": _json(self.flexure_closed_loop[0]),
                "damping": _json(self.flexure_closed_loop[1]),
            },
        }


def _delay_line(d: int, T: float) -> Any:
    """z⁻ᵈ as a state-space system (d = 0: unit gain)."""
    if d == 0:
        return control.ss([], [], [], [[1.0]], dt=T)
    A = np.eye(d, k=-1)
    B = np.zeros((d, 1))
    B[0, 0] = 1.0
    C = np.zeros((1, d))
    C[0, -1] = 1.0
    return control.ss(A, B, C, [[0.0]], dt=T)


def _conserved_mask(A: FloatArray, Bext: FloatArray, tol: float = 1e-6) -> NDArray[np.bool_]:
    """True for eigenvalues that are *not* unreachable conserved modes at z = 1.

    PBH test |wᴴb| / (‖w‖‖b‖) < tol for every external input column b, in diagonally
    balanced coordinates (the physical ones span many decades). The linearisation point
    (velocity ε, see ``_LINEARIZATION_VELOCITY``) perturbs an exact conservation by
    ~σ0 ε T/g ≈ 1e-10, hence the tolerance.
    """
    _, (d, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    Ab = A * d[None, :] / d[:, None]
    Bb = Bext / d[:, None]
    ev, vl = scipy.linalg.eig(Ab, left=True, right=False)
    active = np.ones(ev.size, bool)
    scale = np.linalg.norm(Bb, axis=0)
    for i, lam in enumerate(ev):
        if abs(lam - 1.0) < 1e-7:
            wv = vl[:, i] / np.linalg.norm(vl[:, i])
            reach = np.abs(wv.conj() @ Bb) / np.where(scale > 0, scale, 1.0)
            if np.all(reach < tol):
                active[i] = False
    return active


def discrete_loop(
    plant: PlantModel,
    params: SMCParams | DiscreteController,
    *,
    K: float | None = None,
    delay: int | None = None,
    with_margins: bool = True,
) -> DiscreteLoop:
    """Sampled-data loop of the controller with ``plant`` (module docstring, item 4).

    Parameters
    ----------
    plant : PlantModel
        True plant, linearised in presliding (:func:`presliding_plant`) and sampled with
        ZOH at the controller's T; its K_u scales the command.
    params : SMCParams or DiscreteController
        The controller. SMC parameters are frozen at ``K`` (see :func:`frozen_gain`);
        a controller object is linearised as is.
    K : float, optional
        Frozen switching gain [V] (default ``params.K`` if fixed, else ``params.eta``).
    delay : int, optional
        Computation delay [samples] of the loop (default: the controller's ``delay``, else 1).
    with_margins : bool
        Compute the margins (the costly part); ``False`` leaves ``margins`` None.
    """
    if isinstance(params, SMCParams):
        ctrl: DiscreteController = SlidingModeController(frozen_gain(params, _smc_gain(params,
                                                                                       K)))
        d = params.delay if delay is None else delay
    else:
        ctrl = params
        d = int(getattr(getattr(ctrl, "params", None), "delay", 1)) if delay is None else delay
    if d not in (0, 1, 2):
        raise ValueError(f"delay must be 0, 1 or 2 samples, got {d!r}")
    T = float(ctrl.T)
    lc = linearize_controller(ctrl)
    P = presliding_plant(plant)
    # ZOH of the balanced model (accurate matrix exponential), back in physical states
    Pb, sc = balance(P)
    Pdb = control.sample_system(Pb, T, method="zoh")
    Ad = np.asarray(Pdb.A, float) * sc[:, None] / sc[None, :]
    Bd = np.asarray(Pdb.B, float) * sc[:, None]
    Cd = np.asarray(Pdb.C, float) / sc[None, :]
    Pd = control.ss(Ad, Bd, Cd, np.zeros((1, 1)), dt=T, inputs=["torque"], outputs=["x2"],
                    states=list(P.state_labels), name=f"{P.name}_zoh")
    ku = plant.actuator_gain
    Ac, Bc, Cc, Dc = (np.asarray(m, float) for m in (lc.sys.A, lc.sys.B, lc.sys.C, lc.sys.D))
    n, nc = Ad.shape[0], Ac.shape[0]
    # loop gain broken at the controller output v: L = −C_y z^{-d} K_u P
    Lsys = -control.series(_delay_line(d, T), ku * Pd, lc.feedback)
    # closed loop, states [x_plant, pending v (d), xc]; inputs [r, rd, rdd, d_torque]
    N = n + d + nc
    Acl = np.zeros((N, N))
    Bcl = np.zeros((N, 4))
    Dy = Dc[:, :1]  # v sensitivity to y
    Dr = Dc[:, 1:]
    # v_k = Cc xc + Dy Cd x + Dr r
    vrow = np.zeros((1, N))
    vrow[:, :n] = Dy @ Cd
    vrow[:, n + d:] = Cc
    Acl[:n, :n] = Ad
    if d == 0:
        Acl[:n, :] += ku * Bd @ vrow
        Bcl[:n, 0:3] = ku * Bd @ Dr
    else:
        Acl[:n, n + d - 1 : n + d] = ku * Bd  # oldest pending command is applied
        Acl[n, :] = vrow[0]
        Bcl[n, 0:3] = Dr[0]
        for j in range(1, d):
            Acl[n + j, n + j - 1] = 1.0
    Bcl[:n, 3:4] = Bd
    Acl[n + d:, :n] = Bc[:, :1] @ Cd
    Acl[n + d:, n + d:] = Ac
    Bcl[n + d:, 0:3] = Bc[:, 1:]
    Ccl = np.vstack([np.hstack([Cd, np.zeros((1, d + nc))]), vrow])
    Dcl = np.zeros((2, 4))
    Dcl[1, 0:3] = Dr[0]
    states = [f"plant_{s}" for s in P.state_labels] + [f"v_pending_{j}" for j in range(d)] + [
        f"ctrl_{s}" for s in lc.sys.state_labels
    ]
    cl = control.ss(
        Acl, Bcl, Ccl, Dcl, dt=T, inputs=["r", "r_dot", "r_ddot", "d"], outputs=["y", "v"],
        states=states, name="closed_loop",
    )
    poles = np.linalg.eigvals(Acl).astype(complex)
    # external inputs incl. measurement noise at y (enters like the plant output)
    Bn = np.zeros((N, 1))
    Bn[n + d:, 0] = Bc[:, 0]
    if d:
        Bn[n, 0] = Dy[0, 0]
    else:
        Bn[:n, 0] = (ku * Bd @ Dy)[:, 0]
    active = _conserved_mask(Acl, np.hstack([Bcl, Bn]))
    margins = loop_margins(Lsys) if with_margins else None
    nz = poles[np.abs(poles) > 0]
    sp = np.log(nz.astype(complex)) / T
    flex = _nearest_mode(sp, _flexure_pole(plant))
    return DiscreteLoop(
        T=T, delay=d, plant_d=Pd, controller=lc, loop_gain=Lsys, closed_loop=cl, poles=poles,
        conserved=int(np.sum(~active)), margins=margins, flexure_closed_loop=flex,
        _active=active,
    )


@dataclass(frozen=True)
class StabilityMap:
    """Discrete-loop stability and margins over a (λ, φ) grid.

    Arrays have shape (len(lam), len(phi)); margins are NaN where the loop is unstable.
    """

    lam: FloatArray
    phi: FloatArray
    K: float
    max_pole_modulus: FloatArray
    gain_margin_db: FloatArray
    phase_margin_deg: FloatArray
    sensitivity_peak_db: FloatArray

    @property
    def stable(self) -> NDArray[np.bool_]:
        """max pole modulus < 1."""
        return self.max_pole_modulus < 1.0

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dict (NaN/inf → None)."""

        def grid(a: FloatArray) -> list[list[float | None]]:
            return [[_json(float(x)) for x in row] for row in a]

        return {
            "lambda": self.lam.tolist(),
            "phi_rad_s": self.phi.tolist(),
            "K_V": self.K,
            "stable": self.stable.tolist(),
            "max_pole_modulus": grid(self.max_pole_modulus),
            "gain_margin_db": grid(self.gain_margin_db),
            "phase_margin_deg": grid(self.phase_margin_deg),
            "sensitivity_peak_db": grid(self.sensitivity_peak_db),
        }


def stability_map(
    plant: PlantModel,
    params: SMCParams,
    lam: Sequence[float],
    phi: Sequence[float],
    *,
    K: float | None = None,
    delay: int | None = None,
) -> StabilityMap:
    """:func:`discrete_loop` over a (λ, φ) grid with the other design values of ``params``."""
    lam_a = np.asarray(lam, float)
    phi_a = np.asarray(phi, float)
    if lam_a.ndim != 1 or phi_a.ndim != 1 or lam_a.size == 0 or phi_a.size == 0:
        raise ValueError("lam and phi must be non-empty 1-D grids")
    kv = _smc_gain(params, K)
    shape = (lam_a.size, phi_a.size)
    rho = np.full(shape, np.nan)
    gm = np.full(shape, np.nan)
    pm = np.full(shape, np.nan)
    ms = np.full(shape, np.nan)
    for i, lv in enumerate(lam_a):
        for j, pv in enumerate(phi_a):
            p = dataclasses.replace(params, lam=float(lv), phi=float(pv))
            dl = discrete_loop(plant, p, K=kv, delay=delay, with_margins=False)
            rho[i, j] = dl.max_pole_modulus
            if dl.stable:
                dl = discrete_loop(plant, p, K=kv, delay=delay)
                assert dl.margins is not None
                gm[i, j] = dl.margins.gain_margin_db
                pm[i, j] = dl.margins.phase_margin_deg
                ms[i, j] = dl.margins.sensitivity_peak_db
    return StabilityMap(
        lam=lam_a, phi=phi_a, K=kv, max_pole_modulus=rho, gain_margin_db=gm,
        phase_margin_deg=pm, sensitivity_peak_db=ms,
    )
