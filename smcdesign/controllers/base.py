"""Base class of discrete-time controllers with explicit state, expressed in CasADi.

A controller maps, once per sample k,

    (xc[k], y[k], ref[k]) -> (xc[k+1], v[k], log[k])

with ``y`` the measured slide position [m], ``ref = (r, r_dot, r_ddot)`` the slide reference
[m, m/s, m/s²] and ``v`` the command voltage [V] sent to the DAC. Because the step is a CasADi
expression, one definition serves the compiled closed-loop engine (:mod:`smcdesign.sim.closedloop`),
python-control analysis, and C code generation (:mod:`smcdesign.export.ccode`).

Also here, because every controller file needs them to declare itself to the registry
(:mod:`smcdesign.controllers.registry`): :class:`ControllerContext` (what a controller is
built from), :class:`Option` (one typed, named option of a controller kind) and
:class:`ControllerKind` (the options of a kind and its builder).
"""

from __future__ import annotations

import numbers
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Literal, cast

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from smcdesign._core.validate import integer_choice, positive, real
from smcdesign.plants.base import PlantModel

__all__ = [
    "DiscreteController",
    "ControllerContext",
    "ControllerKind",
    "Option",
    "REQUIRED",
    "check_gain",
    "check_choice_int",
]

FloatArray = NDArray[np.float64]


def check_gain(name: str, value: float, unit: str, *, minimum: float = 0.0,
               strict: bool = True) -> float:
    """Validate a controller gain: finite and > ``minimum`` (or >= when not ``strict``)."""
    return real(name, value, unit, minimum=minimum, strict=strict)


#: Validate an integer option (bools are rejected, numpy integers accepted).
check_choice_int = integer_choice


def friction_option(friction: Any) -> Any:
    """A controller's friction option as a :class:`~smcdesign.friction.FrictionModel` (or
    ``None``): models, parameter objects of registered models and config tables are accepted;
    anything else is a ``ValueError`` naming ``friction``."""
    if friction is None:
        return None
    from smcdesign.friction import as_friction_model

    try:
        return as_friction_model(friction)
    except TypeError:
        raise ValueError(
            "friction must be a friction model, its parameters or None, got "
            f"{type(friction).__name__}"
        ) from None
    except ValueError as exc:
        raise ValueError(f"friction: {exc}") from None


class DiscreteController(ABC):
    """A sampled controller with explicit state (see module docstring).

    Subclasses define ``state_names``, ``log_names``, :meth:`initial_state` and
    :meth:`step_expr`. :meth:`step_function` compiles the step once per instance.
    """

    #: Names of the controller states, in order.
    state_names: tuple[str, ...] = ()
    #: Names of the logged per-sample signals, in order.
    log_names: tuple[str, ...] = ()
    #: Sample period [s].
    T: float = 2e-4
    #: Human-readable name used in reports.
    name: str = "controller"

    @property
    def nc(self) -> int:
        """Number of controller states."""
        return len(self.state_names)

    @abstractmethod
    def initial_state(self, y0: float = 0.0) -> FloatArray:
        """Controller state for a loop that starts at rest with measured position ``y0`` [m]."""

    def linearization_state(self, velocity: float) -> FloatArray:
        """Controller state at rest whose velocity estimate is ``velocity`` (drive units/s).

        Analysis linearises the step there: just off zero velocity, so that |v| in a friction
        observer is differentiated on its presliding branch. Default: the rest state.
        """
        del velocity
        return np.asarray(self.initial_state(0.0), float).copy()

    @abstractmethod
    def step_expr(self, xc: Any, y: Any, ref: Any) -> tuple[Any, Any, Any]:
        """Symbolic step: returns ``(xc_next, v_command [V], log)`` CasADi expressions."""

    def step_function(self) -> ca.Function:
        """The compiled step ``(xc, y, ref) -> (xc_next, v, log)`` (built once)."""
        fn = self.__dict__.get("_step_fn")
        if fn is None:
            xc = ca.SX.sym("xc", max(self.nc, 1))
            y = ca.SX.sym("y")
            ref = ca.SX.sym("ref", 3)
            xn, v, log = self.step_expr(xc[: self.nc] if self.nc else xc, y, ref)
            if self.nc == 0:
                xn = ca.SX.zeros(1)
            log = ca.vertcat(*log) if isinstance(log, (list, tuple)) else log
            if log.numel() == 0:
                log = ca.SX.zeros(0, 1)
            fn = ca.Function(
                f"{self.name}_step",
                [xc, y, ref],
                [xn, v, log],
                ["xc", "y", "ref"],
                ["xc_next", "v", "log"],
            )
            self.__dict__["_step_fn"] = fn
        return fn

    def step(self, xc: ArrayLike, y: float, ref: ArrayLike) -> tuple[FloatArray, float, FloatArray]:
        """Numeric step (for tests and the C-code match check)."""
        res = self.step_function()(np.asarray(xc, float), float(y), np.asarray(ref, float))
        return (
            np.asarray(res[0]).ravel(),
            float(res[1]),
            np.asarray(res[2]).ravel(),
        )

    def describe(self) -> dict[str, Any]:
        """Design values for reports (override to add gains)."""
        return {"name": self.name, "T": self.T}


# ------------------------------------------------------------------------------------------
# what the registry builds controllers from
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ControllerContext:
    """What a controller is built from: the nominal plant, the loop, and design defaults.

    Parameters
    ----------
    nominal_plant : PlantModel
        The plant the controller is *told* about (nominal or identified values), never the
        true plant. Controllers read its declared quantities: ``rigid_inertia`` (Ĵ),
        ``actuator_gain`` (K̂_u, input per volt), ``transmission`` (measured position per
        drive unit), ``friction`` (the friction feedforward) and its frictionless linear
        model (the Kalman filter).
    T : float
        Sample period [s] (> 0).
    delay : int
        Computation delay of the loop [samples] (0 or 1).
    u_max : float or None
        DAC limit [V] (> 0); ``None`` = the nominal plant's ``u_max``.
    lam : float
        Default surface weight λ [1/s] (> 0).
    eta : float
        Default reaching margin η of the variable gain [V] (>= 0).
    phi : float
        Default boundary layer φ [drive units/s] (>= 0; 0 = sign).
    kalman : bool
        Whether sliding mode controllers estimate θ, θ̇ with a Kalman filter by default
        (else by first difference).
    kalman_process_noise : float
        Kalman process noise: standard deviation of the unknown drive input [N·m or N] (> 0).
    kalman_measurement_noise : float
        Kalman measurement noise [m] (> 0).
    kalman_disturbance_noise : float or None
        Random-walk increment of the Kalman filter's input-disturbance state [N·m or N per
        sample] (>= 0; 0 or ``None`` = no disturbance state; stored as a float).

    Examples
    --------
    >>> from smcdesign.plants import linear_stage
    >>> ctx = ControllerContext(linear_stage(mass=2.5, force_constant=8.0), T=2e-4)
    >>> ctx.u_max, ctx.delay
    (10.0, 1)
    """

    nominal_plant: PlantModel
    T: float
    delay: int = 1
    u_max: float | None = None
    lam: float = 150.0
    eta: float = 0.01
    phi: float = 0.0
    kalman: bool = True
    kalman_process_noise: float = 1e-3
    kalman_measurement_noise: float = 1e-9
    kalman_disturbance_noise: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.nominal_plant, PlantModel):
            raise ValueError(
                "nominal_plant must be a PlantModel, got "
                f"{type(self.nominal_plant).__name__}"
            )
        object.__setattr__(self, "T", positive("T", self.T, "s"))
        object.__setattr__(self, "delay", integer_choice("delay", self.delay, (0, 1)))
        u_max = self.nominal_plant.u_max if self.u_max is None else self.u_max
        if self.kalman_disturbance_noise is None:
            object.__setattr__(self, "kalman_disturbance_noise", 0.0)
        object.__setattr__(self, "u_max", positive("u_max", u_max, "V"))
        object.__setattr__(self, "lam", positive("lam", self.lam, "1/s"))
        for name, unit in (("eta", "V"), ("phi", "drive units/s"),
                           ("kalman_disturbance_noise", "input units per sample")):
            object.__setattr__(self, name, real(name, getattr(self, name), unit, minimum=0.0))
        for name, unit in (("kalman_process_noise", "input units"),
                           ("kalman_measurement_noise", "m")):
            object.__setattr__(self, name, positive(name, getattr(self, name), unit))
        if not isinstance(self.kalman, (bool, np.bool_)):
            raise ValueError(f"kalman must be True or False, got {self.kalman!r}")
        object.__setattr__(self, "kalman", bool(self.kalman))

    @property
    def dac_limit(self) -> float:
        """The resolved DAC limit [V] (``u_max``, or the nominal plant's)."""
        return cast(float, self.u_max)

    @classmethod
    def from_design(cls, nominal_plant: PlantModel, T: float, *, delay: int = 1,
                    u_max: float | None = None, design: Any = None,
                    kalman: bool = True) -> ControllerContext:
        """A context whose design defaults are read from ``design``.

        Parameters
        ----------
        nominal_plant, T, delay, u_max, kalman
            As in the class.
        design : object, optional
            Anything with the attributes ``lam``, ``eta``, ``phi``, ``kalman_process_noise``,
            ``kalman_measurement_noise`` and ``kalman_disturbance_noise`` (e.g. the testbed's
            :class:`~smcdesign.rig.testbed.ControllerDesign`); ``None`` = class defaults.
        """
        fields = ("lam", "eta", "phi", "kalman_process_noise", "kalman_measurement_noise",
                  "kalman_disturbance_noise")
        values: dict[str, Any] = {}
        if design is not None:
            missing = [f for f in fields if not hasattr(design, f)]
            if missing:
                raise ValueError(
                    f"design ({type(design).__name__}) lacks {', '.join(missing)}"
                )
            values = {f: getattr(design, f) for f in fields}
        return cls(nominal_plant=nominal_plant, T=T, delay=delay, u_max=u_max, kalman=kalman,
                   **values)


OptionType = Literal["number", "bool", "choice", "text"]

class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


#: Marks an option without a default (it must be given).
REQUIRED: Any = _Required()


def _type_name(value: object) -> str:
    return type(value).__name__


@dataclass(frozen=True)
class Option:
    """One named, typed option of a controller kind.

    Parameters
    ----------
    name : str
        Option key.
    type : {"number", "bool", "choice", "text"}
        A real number (``bool`` rejected, numpy scalars accepted, returned as ``float``), a
        ``bool`` (``np.bool_`` accepted), one of ``choices`` (a string), or a string.
    default : object
        Value when the option is not given (:data:`REQUIRED`: it must be given). ``None``
        usually means "the context's default".
    unit : str
        Unit for messages and documentation.
    doc : str
        One-line description.
    choices : tuple of str
        Allowed values of a ``"choice"`` option.
    nullable : bool
        Whether ``None`` may be given explicitly (it then means the same as omitting the
        option when the default is ``None``).
    """

    name: str
    type: OptionType
    default: Any = None
    unit: str = ""
    doc: str = ""
    choices: tuple[str, ...] = ()
    nullable: bool = True

    def check(self, kind: str, value: Any) -> Any:
        """``value`` validated and normalised; ``ValueError`` naming the option otherwise."""
        where = f"controller kind {kind!r}: option {self.name!r}"
        if value is None:
            if self.nullable:
                return None
            raise ValueError(f"{where} must not be None")
        if self.type == "number":
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
                unit = f" [{self.unit}]" if self.unit else ""
                raise ValueError(f"{where} must be a number{unit}, got {value!r} "
                                 f"({_type_name(value)})")
            return float(value)
        if self.type == "bool":
            if not isinstance(value, (bool, np.bool_)):
                raise ValueError(f"{where} must be True or False, got {value!r} "
                                 f"({_type_name(value)})")
            return bool(value)
        if not isinstance(value, str):
            raise ValueError(f"{where} must be a string, got {value!r} ({_type_name(value)})")
        if self.type == "choice" and value not in self.choices:
            raise ValueError(f"{where} must be one of {', '.join(map(repr, self.choices))}, "
                             f"got {value!r}")
        return value


@dataclass(frozen=True)
class ControllerKind:
    """A registered controller kind: its options and how to build it.

    Parameters
    ----------
    summary : str
        One line for listings.
    options : tuple of Option
        Every accepted option (nothing else is accepted).
    builder : callable
        ``builder(options, context) -> DiscreteController``, called with every option
        present (validated, defaults filled in) and a :class:`ControllerContext`.
    """

    summary: str
    options: tuple[Option, ...]
    builder: Callable[[dict[str, Any], ControllerContext], DiscreteController]

    def __post_init__(self) -> None:
        names = [o.name for o in self.options]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"duplicate option name(s): {', '.join(dup)}")

    @property
    def option_names(self) -> tuple[str, ...]:
        """The accepted option keys, sorted."""
        return tuple(sorted(o.name for o in self.options))

    def resolve(self, kind: str, options: Mapping[str, Any]) -> dict[str, Any]:
        """Validate ``options`` and fill in the defaults (``ValueError`` naming the key)."""
        if not isinstance(options, Mapping):
            raise ValueError(
                f"controller kind {kind!r}: options must be a mapping, got {options!r}"
            )
        allowed = self.option_names
        for key in options:
            if not isinstance(key, str) or key not in allowed:
                raise ValueError(
                    f"controller kind {kind!r}: unknown option {key!r}; allowed options: "
                    f"{', '.join(allowed)}"
                )
        out: dict[str, Any] = {}
        for opt in self.options:
            if opt.name in options:
                out[opt.name] = opt.check(kind, options[opt.name])
            elif opt.default is REQUIRED:
                raise ValueError(
                    f"controller kind {kind!r}: missing required option {opt.name!r}"
                )
            else:
                out[opt.name] = opt.default
        return out

    def build(self, kind: str, options: Mapping[str, Any],
              context: ControllerContext) -> DiscreteController:
        """Resolve the options and call the builder; parameter errors name the kind."""
        if not isinstance(context, ControllerContext):
            raise TypeError(
                f"context must be a ControllerContext, got {type(context).__name__}"
            )
        resolved = self.resolve(kind, options)
        try:
            return self.builder(resolved, context)
        except ValueError as exc:
            raise ValueError(f"controller kind {kind!r}: {exc}") from None
