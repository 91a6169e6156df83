"""Ball-screw slide plant (paper Table 1): reduced-order and two-mass models in CasADi.

Coordinates (SI): screw angle θ [rad], screw speed ω [rad/s], nut position x1 [m], slide
position x2 [m], LuGre bristle state z [rad] (friction acts on the screw, in torque units
N·m, as in the paper's eq. 2). The input is the motor torque u [N·m] = K_u × command voltage.

* Reduced-order model (paper eq. 2): J θ̈ + F(θ̇, z) = u, J = J_rot + (M1 + M2) l_p²,
  slide position x2 = l_p θ. States ``[theta, omega, z]``.
* Two-mass model (Fig. 1, our reading): J_rot θ̈ = u − F − l_p f_nut,
  M1 ẍ1 = f_nut − f_flex, M2 ẍ2 = f_flex, with f_nut = K_Nut (l_p θ − x1) + B_Nut (l_p ω − v1)
  and f_flex = K_f (x1 − x2) + B_f (v1 − v2). States
  ``[theta, omega, x1, v1, x2, v2, z]``. Only x2 is measured.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from smcdesign._validate import fmt, real
from smcdesign.friction import LuGreParams, lugre_rhs

__all__ = [
    "BallScrewParams",
    "PlantModel",
    "reduced_order_model",
    "two_mass_model",
    "slide_um_to_rad",
    "rad_to_slide_um",
    "volts_to_torque",
    "torque_to_volts",
    "ModalData",
]

FloatArray = NDArray[np.float64]

_UNITS = {
    "j_rot": "kg·m²",
    "m1": "kg",
    "m2": "kg",
    "lead": "m/rad",
    "k_f": "N/m",
    "b_f": "N·s/m",
    "k_nut": "N/m",
    "b_nut": "N·s/m",
    "k_u": "N·m/V",
    "u_max": "V",
}


@dataclass(frozen=True)
class BallScrewParams:
    """Mechanical parameters of the ball-screw slide (defaults: paper Table 1).

    Parameters
    ----------
    j_rot : float
        Rotational inertia of ball screw and motor J_rot [kg·m²] (Table 1: 5.94e-5).
    m1 : float
        Nut-flexure mass M1 [kg] (Table 1: 0.653).
    m2 : float
        Slide mass M2 [kg] (Table 1: 11.79).
    lead : float
        Lead pitch l_p [m/rad] (Table 1: 7.958e-4, i.e. 5 mm per revolution).
    k_f : float
        Flexure stiffness K_f [N/m] (Table 1: 7.1e6).
    b_f : float
        Flexure damping B_f [N·s/m] (Table 1: 41.59).
    k_nut : float
        Nut rigidity K_Nut [N/m] (Table 1: 8.828e7).
    b_nut : float
        Nut damping B_Nut [N·s/m]. *Not in the paper*: assumed 200 N·s/m, which gives the
        nut mode (≈ 1.93 kHz) a damping ratio ≈ 0.015, typical of a preloaded ball nut.
    k_u : float
        Amplifier + motor torque gain K_u [N·m/V]. *Not in the paper*: assumed 0.1 N·m/V
        (a current-controlled servo amplifier at ~1 A/V into a ~0.1 N·m/A DC motor); the
        testbed config may override it.
    u_max : float
        DAC command saturation [V] (assumed ±10 V, a standard DSP analogue output).
    """

    j_rot: float = 5.94e-5
    m1: float = 0.653
    m2: float = 11.79
    lead: float = 7.958e-4
    k_f: float = 7.1e6
    b_f: float = 41.59
    k_nut: float = 8.828e7
    b_nut: float = 200.0
    k_u: float = 0.1
    u_max: float = 10.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            val = real(f.name, getattr(self, f.name), _UNITS[f.name], minimum=0.0,
                       strict=f.name not in ("b_f", "b_nut"))
            object.__setattr__(self, f.name, val)

    @property
    def inertia(self) -> float:
        """Effective inertia J = J_rot + (M1 + M2) l_p² [kg·m²] of the reduced model."""
        return self.j_rot + (self.m1 + self.m2) * self.lead**2

    def to_dict(self) -> dict[str, float]:
        """Plain dict of all fields."""
        return {k: float(v) for k, v in dataclasses.asdict(self).items()}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> BallScrewParams:
        """Build from a mapping; unknown keys raise ``ValueError`` naming them."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"unknown ball-screw parameter field(s): {', '.join(unknown)}")
        kwargs: dict[str, float] = {}
        for k, v in data.items():
            try:
                kwargs[k] = float(v)
            except (TypeError, ValueError):
                raise ValueError(f"{k} must be a number, got {v!r}") from None
        return cls(**kwargs)


# unit helpers -------------------------------------------------------------------------
def slide_um_to_rad(x_um: ArrayLike, params: BallScrewParams | None = None) -> Any:
    """Slide displacement [µm] to screw angle [rad]: θ = x / l_p."""
    lead = (params or BallScrewParams()).lead
    return np.asarray(x_um, dtype=float) * 1e-6 / lead


def rad_to_slide_um(theta: ArrayLike, params: BallScrewParams | None = None) -> Any:
    """Screw angle [rad] to slide displacement [µm]: x = l_p θ."""
    lead = (params or BallScrewParams()).lead
    return np.asarray(theta, dtype=float) * lead * 1e6


def volts_to_torque(volts: ArrayLike, params: BallScrewParams | None = None) -> Any:
    """Command voltage [V] to motor torque [N·m]: u = K_u V."""
    return np.asarray(volts, dtype=float) * (params or BallScrewParams()).k_u


def torque_to_volts(torque: ArrayLike, params: BallScrewParams | None = None) -> Any:
    """Motor torque [N·m] to command voltage [V]."""
    return np.asarray(torque, dtype=float) / (params or BallScrewParams()).k_u


@dataclass(frozen=True)
class ModalData:
    """Modes of a linear model: natural frequencies [Hz] and damping ratios, ascending."""

    frequency_hz: FloatArray
    damping: FloatArray

    def to_dict(self) -> dict[str, list[float]]:
        """Plain dict."""
        return {"frequency_hz": self.frequency_hz.tolist(), "damping": self.damping.tolist()}


@dataclass(frozen=True)
class PlantModel:
    """A plant with LuGre friction as CasADi functions.

    Attributes
    ----------
    name : str
        ``"reduced"`` or ``"two_mass"``.
    mech : BallScrewParams
        Mechanical parameters.
    friction : LuGreParams
        Friction parameters (torque units: N·m, rad, rad/s).
    states : tuple of str
        State names.
    f : casadi.Function
        ``f(x, u) -> dx/dt`` with u the motor torque [N·m].
    h : casadi.Function
        ``h(x) -> [slide position x2 (m), screw speed (rad/s), friction torque (N·m)]``.
    """

    name: str
    mech: BallScrewParams
    friction: LuGreParams
    states: tuple[str, ...]
    f: ca.Function
    h: ca.Function

    @property
    def nx(self) -> int:
        """Number of states."""
        return len(self.states)

    @property
    def slide_index(self) -> int | None:
        """Index of the slide position state (None for the reduced model)."""
        return self.states.index("x2") if "x2" in self.states else None

    def dynamics(self, t: float, x: ArrayLike, u: ArrayLike, params: Any = None) -> FloatArray:
        """Numeric right-hand side in python-control order ``(t, x, u, params)``."""
        del t, params
        return np.asarray(self.f(np.asarray(x, float), np.asarray(u, float))).ravel()

    def output(self, x: ArrayLike) -> FloatArray:
        """Numeric ``[slide position (m), screw speed (rad/s), friction (N·m)]``."""
        return np.asarray(self.h(np.asarray(x, float))).ravel()

    def initial_state(self, slide_position: float = 0.0) -> FloatArray:
        """Equilibrium state at rest with the slide at ``slide_position`` [m], z = 0."""
        real("slide_position", slide_position, "m")
        x = np.zeros(self.nx)
        theta = slide_position / self.mech.lead
        x[0] = theta
        if self.name == "two_mass":
            x[2] = slide_position
            x[4] = slide_position
        return x

    def _operating_point(self, x0: ArrayLike | None, u0: float) -> FloatArray:
        x0v = np.zeros(self.nx) if x0 is None else np.asarray(x0, float).ravel()
        if x0v.size != self.nx:
            raise ValueError(f"x0 must have {self.nx} entries {self.states}, got {x0v.size}")
        bad = np.flatnonzero(~np.isfinite(x0v))
        if bad.size:
            raise ValueError(f"x0[{bad[0]}] ({self.states[bad[0]]}) is not finite")
        if not math.isfinite(float(u0)):
            raise ValueError(f"u0 must be a finite torque [N·m], got {fmt(u0)}")
        return x0v

    def state_jacobian(self, x0: ArrayLike | None = None, u0: float = 0.0) -> FloatArray:
        """∂f/∂x at ``(x0, u0)`` (default: rest at 0) as a numpy array, from CasADi.

        At rest this is the presliding linearisation (see :meth:`linearize`).
        """
        x0v = self._operating_point(x0, u0)
        xs = ca.SX.sym("x", self.nx)
        us = ca.SX.sym("u")
        jac = ca.Function("A", [xs, us], [ca.jacobian(self.f(xs, us), xs)])
        return np.array(jac(x0v, float(u0)), dtype=float)

    def linearize(
        self, x0: ArrayLike | None = None, u0: float = 0.0, *, friction: str = "presliding"
    ) -> Any:
        """Linearise at ``(x0, u0)`` into a ``control.StateSpace``.

        Parameters
        ----------
        x0 : array_like, optional
            Operating state (default: rest at 0).
        u0 : float
            Operating torque [N·m].
        friction : {"presliding", "none", "exact"}
            ``"presliding"`` replaces friction with the small-motion LuGre limit
            F ≈ σ0 z, ż = θ̇ i.e. spring σ0 and damping σ1 + σ2 (the Jacobian of the LuGre
            model at v = 0 from the sticking side); ``"none"`` drops friction and the z state;
            ``"exact"`` uses the CasADi Jacobian at ``x0`` (at v = 0 this equals
            "presliding"; |v| is not differentiable there and CasADi takes the v > 0 branch
            zero-slope, so use it away from rest).

        Returns
        -------
        control.StateSpace
            Input: torque [N·m]. Outputs: slide position [m], screw speed [rad/s].
        """
        import control

        x0v = self._operating_point(x0, u0)
        A = self.state_jacobian(x0v, u0)
        xs = ca.SX.sym("x", self.nx)
        us = ca.SX.sym("u")
        fx = self.f(xs, us)
        B = np.asarray(ca.Function("B", [xs, us], [ca.jacobian(fx, us)])(x0v, u0))
        hx = self.h(xs)[0:2]
        C = np.asarray(ca.Function("C", [xs], [ca.jacobian(hx, xs)])(x0v))
        iw = self.states.index("omega")
        iz = self.states.index("z")
        if friction not in ("presliding", "none", "exact"):
            raise ValueError(
                f"friction must be 'presliding', 'none' or 'exact', got {friction!r}"
            )
        if friction in ("presliding", "none") and abs(x0v[iw]) > 0:
            raise ValueError(
                f"friction={friction!r} linearises at rest: x0[omega] must be 0, "
                f"got {fmt(x0v[iw])} rad/s (use friction='exact' while sliding)"
            )
        # At v = 0 the CasADi Jacobian of the LuGre model is the small-motion limit
        # (∂ż/∂v = 1, ∂F/∂z = σ0, ∂F/∂v = σ1 + σ2: CasADi differentiates |v| to sign(0) = 0),
        # so "presliding" is the exact Jacobian at rest.
        if friction == "none":
            fp = self.friction
            j_drive = self.mech.j_rot if self.name == "two_mass" else self.mech.inertia
            A[iw, iz] = 0.0
            A[iw, iw] += (fp.sigma1 + fp.sigma2) / j_drive
            keep = [i for i in range(self.nx) if i != iz]
            A = A[np.ix_(keep, keep)]
            B = B[keep, :]
            C = C[:, keep]
        states = list(self.states) if friction != "none" else [
            s for s in self.states if s != "z"
        ]
        return control.ss(
            A,
            B,
            C,
            np.zeros((2, 1)),
            inputs=["torque"],
            outputs=["x2", "omega"],
            states=states,
            name=f"{self.name}_lin",
        )

    def modes(self) -> ModalData:
        """Natural frequencies [Hz] and damping of the frictionless linear model.

        Rigid-body (zero) eigenvalues are dropped, so the reduced model has no modes. For the
        two-mass model with the Table 1 values the flexure mode (≈ 126 Hz, ζ ≈ 0.0022) and the
        nut mode (≈ 1.93 kHz, ζ ≈ 0.015) come out.
        """
        sys = self.linearize(friction="none")
        ev = np.linalg.eigvals(np.asarray(sys.A))
        ev = ev[np.abs(ev) > 1e-6 * max(1.0, float(np.max(np.abs(ev))))]
        ev = ev[ev.imag >= 0]
        wn = np.abs(ev)
        zeta = -ev.real / wn
        order = np.argsort(wn)
        return ModalData(frequency_hz=wn[order] / (2 * np.pi), damping=zeta[order])


def _friction_for(friction: LuGreParams | None) -> LuGreParams:
    if friction is None:
        raise ValueError("friction must be a LuGreParams (torque units), got None")
    if not isinstance(friction, LuGreParams):
        raise TypeError(f"friction must be a LuGreParams, got {type(friction).__name__}")
    return friction


def _build(
    name: str,
    mech: BallScrewParams,
    friction: LuGreParams,
    states: tuple[str, ...],
    rhs: Callable[[Any, Any], tuple[Any, Any, Any]],
) -> PlantModel:
    x = ca.SX.sym("x", len(states))
    u = ca.SX.sym("u")
    dx, x2, fr = rhs(x, u)
    f = ca.Function(f"{name}_f", [x, u], [dx], ["x", "u"], ["dx"])
    h = ca.Function(
        f"{name}_h", [x], [ca.vertcat(x2, x[1], fr)], ["x"], ["y"]
    )
    return PlantModel(name=name, mech=mech, friction=friction, states=states, f=f, h=h)


def reduced_order_model(
    mech: BallScrewParams | None = None, friction: LuGreParams | None = None
) -> PlantModel:
    """Reduced-order model J θ̈ + F = u (paper eq. 2) with LuGre state; x = [θ, ω, z]."""
    m = mech or BallScrewParams()
    fp = _friction_for(friction)

    def rhs(x: Any, u: Any) -> tuple[Any, Any, Any]:
        dz, fr = lugre_rhs(x[2], x[1], fp)
        return ca.vertcat(x[1], (u - fr) / m.inertia, dz), m.lead * x[0], fr

    return _build("reduced", m, fp, ("theta", "omega", "z"), rhs)


def two_mass_model(
    mech: BallScrewParams | None = None, friction: LuGreParams | None = None
) -> PlantModel:
    """Screw + nut + slide model of Fig. 1; x = [θ, ω, x1, v1, x2, v2, z]."""
    m = mech or BallScrewParams()
    fp = _friction_for(friction)

    def rhs(x: Any, u: Any) -> tuple[Any, Any, Any]:
        th, w, x1, v1, x2, v2, z = (x[i] for i in range(7))
        dz, fr = lugre_rhs(z, w, fp)
        f_nut = m.k_nut * (m.lead * th - x1) + m.b_nut * (m.lead * w - v1)
        f_flex = m.k_f * (x1 - x2) + m.b_f * (v1 - v2)
        dx = ca.vertcat(
            w,
            (u - fr - m.lead * f_nut) / m.j_rot,
            v1,
            (f_nut - f_flex) / m.m1,
            v2,
            f_flex / m.m2,
            dz,
        )
        return dx, x2, fr

    return _build(
        "two_mass", m, fp, ("theta", "omega", "x1", "v1", "x2", "v2", "z"), rhs
    )
