"""The generic plant: named states, declared drive, friction as a plug-in, CasADi dynamics.

A :class:`PlantModel` is built by :func:`compose` from

* a *mechanical* right-hand side ``mech_rhs(xm, u, F) -> dxm/dt`` (CasADi), where ``u`` is the
  actuator output (force [N] or torque [N·m]) and ``F`` the friction force acting on the
  *drive* body, opposing its velocity;
* the index of the drive position and drive velocity among the mechanical states, and a
  measurement map ``measure(xm)`` (the measured position [m]);
* a :class:`~smcdesign.friction.FrictionModel` (or ``None``), whose states are appended after
  the mechanical ones.

Everything the engine, the controllers, the analysis and the design need is declared, never
guessed from names: the drive inertia (the body the friction acts on), the rigid-body inertia
(what a controller's Ĵ estimates), the actuator gain [input unit per V] and limit [V], the
transmission (measured position per unit of drive coordinate: the lead for a screw, 1 for a
direct drive) and the rest direction (a state with every body at position p is
``p · rest_direction``). Nothing outside :mod:`smcdesign.plants` tests a plant's name or its
state names.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from smcdesign._core.validate import fmt, real
from smcdesign.errors import ModelError
from smcdesign.friction import FrictionModel, as_friction_model

__all__ = ["PlantModel", "ModalData", "compose"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ModalData:
    """Modes of a linear model: natural frequencies [Hz] and damping ratios, ascending."""

    frequency_hz: FloatArray
    damping: FloatArray

    def to_dict(self) -> dict[str, list[float]]:
        """Plain dict."""
        return {"frequency_hz": self.frequency_hz.tolist(), "damping": self.damping.tolist()}


@dataclass(frozen=True, eq=False)
class PlantModel:
    """A plant with friction at its drive, as CasADi functions (build with :func:`compose`).

    Attributes
    ----------
    name : str
        A label (reports, function names). Behaviour never depends on it.
    states : tuple of str
        State names: mechanical states, then the friction model's.
    f : casadi.Function
        ``f(x, u) -> dx/dt``, ``u`` the actuator output [``input_unit``].
    h : casadi.Function
        ``h(x) -> [measured position (m), drive velocity, friction force]``.
    f_free : casadi.Function
        ``f_free(xm, u) -> dxm/dt``: the mechanical part without friction.
    friction : FrictionModel or None
        The friction at the drive.
    mech : object
        The family's parameter object (e.g. :class:`~smcdesign.plants.BallScrewParams`);
        read only by the family's own code and for reports (``to_dict``).
    n_mech : int
        Number of mechanical states (the first ``n_mech`` of ``states``).
    drive_position, drive_velocity : int
        Indices of the drive coordinate and its velocity.
    drive_inertia : float
        Inertia/mass of the body the friction acts on [kg or kg·m²].
    rigid_inertia : float
        Inertia of the whole plant moving rigidly, referred to the drive [kg or kg·m²].
    actuator_gain : float
        Actuator output per command volt [N/V or N·m/V].
    u_max : float
        Command limit [V].
    transmission : float
        Measured position per unit of drive coordinate [m/m or m/rad].
    rest_direction : tuple of float
        ``p · rest_direction`` is the rest state with the measured position at p.
    input_unit, drive_unit : str
        Units of ``u`` ("N", "N·m") and of the drive coordinate ("m", "rad").
    rebuild : callable
        ``rebuild(mech, friction) -> PlantModel`` of the same family (variations, payload).
    payload : callable or None
        ``payload(mech, kg) -> mech``: the family's parameters with a payload [kg] added to
        the measured body (:meth:`with_payload`).
    set_inertia : callable or None
        ``set_inertia(mech, J) -> mech``: the family's parameters with rigid inertia J
        (:meth:`with_rigid_inertia`).
    """

    name: str
    states: tuple[str, ...]
    f: ca.Function
    h: ca.Function
    f_free: ca.Function
    friction: FrictionModel | None
    mech: Any
    n_mech: int
    drive_position: int
    drive_velocity: int
    drive_inertia: float
    rigid_inertia: float
    actuator_gain: float
    u_max: float
    transmission: float
    rest_direction: tuple[float, ...]
    input_unit: str = "N"
    drive_unit: str = "m"
    rebuild: Callable[[Any, Any], PlantModel] | None = field(default=None, repr=False)
    payload: Callable[[Any, float], Any] | None = field(default=None, repr=False)
    set_inertia: Callable[[Any, float], Any] | None = field(default=None, repr=False)
    inputs: tuple[str, ...] = ("u",)
    outputs: tuple[str, ...] = ("position", "velocity", "friction")

    # ---- sizes and indices --------------------------------------------------------------
    @property
    def nx(self) -> int:
        """Number of states."""
        return len(self.states)

    @property
    def friction_states(self) -> tuple[int, ...]:
        """Indices of the friction model's states."""
        return tuple(range(self.n_mech, self.nx))

    @property
    def inertia(self) -> float:
        """Alias of :attr:`rigid_inertia`."""
        return self.rigid_inertia

    def with_friction(self, friction: Any) -> PlantModel:
        """The same plant with another friction model (or parameter set)."""
        if self.rebuild is None:
            raise ValueError(f"plant {self.name!r} cannot be rebuilt (no rebuild function)")
        return self.rebuild(self.mech, friction)

    def with_mech(self, mech: Any) -> PlantModel:
        """The same family with other mechanical parameters."""
        if self.rebuild is None:
            raise ValueError(f"plant {self.name!r} cannot be rebuilt (no rebuild function)")
        return self.rebuild(mech, self.friction)

    def with_payload(self, kg: float) -> PlantModel:
        """The same plant with a payload of ``kg`` [kg] on the measured body."""
        kg = real("payload", kg, "kg", minimum=0.0)
        if kg == 0.0:
            return self
        if self.payload is None:
            raise ModelError(f"plant {self.name!r} does not say where a payload goes")
        return self.with_mech(self.payload(self.mech, kg))

    def with_rigid_inertia(self, inertia: float) -> PlantModel:
        """The same plant with rigid-body inertia ``inertia`` [kg or kg·m²] (e.g. an
        identified value), changed where the family says (the drive's own inertia)."""
        inertia = real("inertia", inertia, None, minimum=0.0, strict=True)
        if self.set_inertia is None:
            raise ModelError(f"plant {self.name!r} cannot change its inertia")
        return self.with_mech(self.set_inertia(self.mech, inertia))

    # ---- numeric evaluation -----------------------------------------------------------------
    def dynamics(self, t: float, x: ArrayLike, u: ArrayLike, params: Any = None) -> FloatArray:
        """Numeric right-hand side in python-control order ``(t, x, u, params)``."""
        del t, params
        return np.asarray(self.f(np.asarray(x, float), np.asarray(u, float))).ravel()

    def output(self, x: ArrayLike) -> FloatArray:
        """Numeric ``[measured position (m), drive velocity, friction force]``."""
        return np.asarray(self.h(np.asarray(x, float))).ravel()

    def initial_state(self, position: float = 0.0) -> FloatArray:
        """Equilibrium at rest with the measured position at ``position`` [m], friction
        states at their rest value."""
        real("position", position, "m")
        x = np.zeros(self.nx)
        x[: self.n_mech] = position * np.asarray(self.rest_direction)
        if self.friction is not None:
            x[self.n_mech :] = self.friction.initial_state()
        return x

    def to_nlsys(self, *, name: str | None = None) -> Any:
        """The plant as a ``control.NonlinearIOSystem`` (continuous time).

        Input ``u`` [``input_unit``]; outputs ``position`` [m], ``velocity`` (drive),
        ``friction``; states named as :attr:`states`.
        """
        import control

        fnum, hnum = self.f, self.h

        def updfcn(t: float, x: Any, u: Any, params: Any) -> FloatArray:
            return np.asarray(fnum(np.asarray(x, float), np.atleast_1d(u)[0])).ravel()

        def outfcn(t: float, x: Any, u: Any, params: Any) -> FloatArray:
            return np.asarray(hnum(np.asarray(x, float))).ravel()

        return control.nlsys(
            updfcn, outfcn, inputs=list(self.inputs), outputs=list(self.outputs),
            states=list(self.states), name=name or self.name,
        )

    # ---- linearisation ------------------------------------------------------------------------
    def _operating_point(self, x0: ArrayLike | None, u0: float) -> FloatArray:
        x0v = np.zeros(self.nx) if x0 is None else np.asarray(x0, float).ravel()
        if x0v.size != self.nx:
            raise ValueError(f"x0 must have {self.nx} entries {self.states}, got {x0v.size}")
        bad = np.flatnonzero(~np.isfinite(x0v))
        if bad.size:
            raise ValueError(f"x0[{bad[0]}] ({self.states[bad[0]]}) is not finite")
        if not math.isfinite(float(u0)):
            raise ValueError(f"u0 must be a finite input [{self.input_unit}], got {fmt(u0)}")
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
            Operating input [``input_unit``].
        friction : {"presliding", "none", "exact"}
            ``"presliding"``: the Jacobian at rest, where every friction model here acts as
            its small-motion spring and damper (``friction.stiffness()``,
            ``friction.damping()``); ``"none"`` drops friction and its states (the
            mechanical part alone); ``"exact"`` the CasADi Jacobian at ``x0`` (use it away
            from rest).

        Returns
        -------
        control.StateSpace
            Input: ``u``. Outputs: measured position [m], drive velocity.
        """
        import control

        if friction not in ("presliding", "none", "exact"):
            raise ValueError(
                f"friction must be 'presliding', 'none' or 'exact', got {friction!r}"
            )
        x0v = self._operating_point(x0, u0)
        iw = self.drive_velocity
        if friction in ("presliding", "none") and abs(x0v[iw]) > 0:
            raise ValueError(
                f"friction={friction!r} linearises at rest: x0[{self.states[iw]}] (the drive "
                f"velocity) must be 0, got {fmt(x0v[iw])} (use friction='exact' while sliding)"
            )
        if friction == "none":
            n = self.n_mech
            xs = ca.SX.sym("x", n)
            us = ca.SX.sym("u")
            fx = self.f_free(xs, us)
            hx = self.h_free(xs)
            jac = ca.Function("ABC", [xs, us], [ca.jacobian(fx, xs), ca.jacobian(fx, us),
                                                 ca.jacobian(hx, xs)])
            A, B, C = (np.array(m, dtype=float) for m in jac(x0v[:n], float(u0)))
            states = list(self.states[:n])
        else:
            xs = ca.SX.sym("x", self.nx)
            us = ca.SX.sym("u")
            fx = self.f(xs, us)
            hx = self.h(xs)[0:2]
            jac = ca.Function("ABC", [xs, us], [ca.jacobian(fx, xs), ca.jacobian(fx, us),
                                                 ca.jacobian(hx, xs)])
            A, B, C = (np.array(m, dtype=float) for m in jac(x0v, float(u0)))
            states = list(self.states)
        return control.ss(
            A, B, C, np.zeros((2, 1)), inputs=list(self.inputs),
            outputs=list(self.outputs[:2]), states=states, name=f"{self.name}_lin",
        )

    def h_free(self, xm: Any) -> Any:
        """``[measured position, drive velocity]`` of the mechanical states (CasADi)."""
        x = ca.vertcat(xm, ca.SX.zeros(self.nx - self.n_mech)) if isinstance(xm, ca.SX) \
            else ca.vertcat(xm, ca.MX.zeros(self.nx - self.n_mech))
        return self.h(x)[0:2]

    def modes(self) -> ModalData:
        """Natural frequencies [Hz] and damping of the frictionless linear model.

        Rigid-body (zero) eigenvalues are dropped.
        """
        sys = self.linearize(friction="none")
        ev = np.linalg.eigvals(np.asarray(sys.A))
        ev = ev[np.abs(ev) > 1e-6 * max(1.0, float(np.max(np.abs(ev))))]
        ev = ev[ev.imag >= 0]
        wn = np.abs(ev)
        zeta = -ev.real / wn
        order = np.argsort(wn)
        return ModalData(frequency_hz=wn[order] / (2 * np.pi), damping=zeta[order])

    def oscillatory_rate(self) -> float:
        """Largest eigenvalue modulus [1/s] of the linearisation at rest (presliding)."""
        return float(np.max(np.abs(np.linalg.eigvals(self.state_jacobian()))))

    def to_dict(self) -> dict[str, Any]:
        """Name, declared quantities and the family parameters (reports, hashes)."""
        mech = self.mech.to_dict() if hasattr(self.mech, "to_dict") else repr(self.mech)
        return {
            "name": self.name,
            "states": list(self.states),
            "mech": mech,
            "friction": None if self.friction is None else self.friction.to_dict(),
            "drive_inertia": self.drive_inertia,
            "rigid_inertia": self.rigid_inertia,
            "actuator_gain": self.actuator_gain,
            "u_max": self.u_max,
            "transmission": self.transmission,
        }


def compose(
    name: str,
    mech_states: tuple[str, ...],
    mech_rhs: Callable[[Any, Any, Any], Any],
    measure: Callable[[Any], Any],
    friction: Any,
    *,
    mech: Any,
    drive_position: int,
    drive_velocity: int,
    drive_inertia: float,
    rigid_inertia: float,
    actuator_gain: float,
    u_max: float,
    transmission: float,
    rest_direction: tuple[float, ...],
    input_unit: str = "N",
    drive_unit: str = "m",
    rebuild: Callable[[Any, Any], PlantModel] | None = None,
    payload: Callable[[Any, float], Any] | None = None,
    set_inertia: Callable[[Any, float], Any] | None = None,
) -> PlantModel:
    """Build a :class:`PlantModel` from its mechanical part and a friction model.

    Parameters
    ----------
    name : str
        Label.
    mech_states : tuple of str
        Names of the mechanical states.
    mech_rhs : callable
        ``mech_rhs(xm, u, F) -> dxm/dt`` (CasADi SX expressions); F is the friction force
        on the drive body, opposing the drive velocity when positive.
    measure : callable
        ``measure(xm) -> measured position [m]`` (CasADi).
    friction : FrictionModel, parameters of a registered model, mapping, or None
        Friction at the drive (states appended after the mechanical ones; their names are
        the model's, prefixed with nothing for one state ``z`` and ``z1..zN`` otherwise).
    mech, drive_position, drive_velocity, drive_inertia, rigid_inertia, actuator_gain, u_max,
    transmission, rest_direction, input_unit, drive_unit, rebuild, payload, set_inertia
        See :class:`PlantModel`.
    """
    fm = None if friction is None else as_friction_model(friction)
    for label, val in (("drive_inertia", drive_inertia), ("rigid_inertia", rigid_inertia),
                       ("actuator_gain", actuator_gain), ("u_max", u_max),
                       ("transmission", transmission)):
        real(label, val, None, minimum=0.0, strict=True)
    nm = len(mech_states)
    if len(rest_direction) != nm:
        raise ValueError(f"rest_direction must have {nm} entries, got {len(rest_direction)}")
    for label, idx in (("drive_position", drive_position), ("drive_velocity", drive_velocity)):
        if not 0 <= idx < nm:
            raise ValueError(f"{label} must index one of {mech_states}, got {idx}")
    fr_states = () if fm is None else fm.state_names
    states = tuple(mech_states) + tuple(fr_states)
    dup = sorted({s for s in states if states.count(s) > 1})
    if dup:
        raise ValueError(f"state names must be unique, got duplicates {dup}")
    x = ca.SX.sym("x", len(states))
    u = ca.SX.sym("u")
    xm = x[:nm]
    w = xm[drive_velocity]
    if fm is None:
        dzf: Any = ca.SX.zeros(0, 1)
        fr: Any = ca.SX(0.0)
    elif getattr(fm, "uses_position", False):  # position-dependent friction (modulated.py)
        rhs_at: Any = fm.rhs  # ModulatedFriction.rhs(z, v, position)
        dzf, fr = rhs_at(x[nm:], w, position=xm[drive_position])
    else:
        dzf, fr = fm.rhs(x[nm:], w)
    # the mechanical part built once on its own symbols (F a symbol too), then placed: in f
    # with the friction force, in f_free with F = 0 (substitution re-evaluates the same
    # operations, with CasADi's usual simplifications of a 0 operand)
    xf = ca.SX.sym("xm", nm)
    fs = ca.SX.sym("F")
    dxm = mech_rhs(xf, u, fs)
    dx = ca.vertcat(ca.substitute([dxm], [xf, fs], [xm, fr])[0], dzf)
    f = ca.Function(f"{name}_f", [x, u], [dx], ["x", "u"], ["dx"])
    h = ca.Function(f"{name}_h", [x], [ca.vertcat(measure(xm), w, fr)], ["x"], ["y"])
    f_free = ca.Function(f"{name}_free", [xf, u], [ca.substitute(dxm, fs, ca.SX(0.0))],
                         ["x", "u"], ["dx"])
    return PlantModel(
        name=name, states=states, f=f, h=h, f_free=f_free, friction=fm, mech=mech,
        n_mech=nm, drive_position=int(drive_position), drive_velocity=int(drive_velocity),
        drive_inertia=float(drive_inertia), rigid_inertia=float(rigid_inertia),
        actuator_gain=float(actuator_gain), u_max=float(u_max),
        transmission=float(transmission),
        rest_direction=tuple(float(r) for r in rest_direction), input_unit=input_unit,
        drive_unit=drive_unit, rebuild=rebuild, payload=payload, set_inertia=set_inertia,
    )
