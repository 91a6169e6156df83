"""Friction whose level varies along the travel and drifts in time: a wrapper of any model.

Real drives are not one friction law at one level. Two effects a fitted model does not
carry:

* **position dependence** — in a ball screw the drag torque varies along the stroke (ball
  recirculation, preload and lead errors), with the screw revolution as its period;
* **drift** — the level changes slowly with the lubricant's temperature.

:class:`ModulatedFriction` multiplies the whole force of a base model by

    m(p, τ) = 1 + a_p cos(2π p / P_p) + a_d sin(2π τ / P_d),

p the drive position [drive units: rad for a screw, m for a linear drive] and τ the time
since the start of the run [s], carried as an extra state ``tau`` with dτ/dt = 1 so that the
plant stays autonomous (the engine's integrator and the linearisation need no explicit
time). The base model's states evolve unchanged; scaling its force scales every friction
level, the presliding stiffness and the damping alike, which is how a change of the normal
load (preload) acts on a bristle or Maxwell-slip contact. With the cosine the travel starts
at a maximum of the position term (the friction at p = 0 is (1 + a_p) times the mean);
the drift starts at the mean and rises at a_d 2π/P_d per second.

Each term is absent when its amplitude is 0: no ``tau`` state without drift, no position
input without the position term (a wrapper with both 0 is the base model's dynamics, and
:func:`modulate` then returns the base model itself).

The plant hands the drive position to the friction (:func:`smcdesign.plants.base.compose`
passes ``position=`` when :attr:`ModulatedFriction.uses_position` is true). Callers without a
position (the canonical experiments, an observer) get p = 0.

For design code the wrapper reports the base model's mean terms (:meth:`sides`,
:meth:`stiffness`, :meth:`damping`, the same :meth:`sliding_rate`: the states' rates do not
change), :meth:`peak_force` at the largest factor (refinement bounds) and
:meth:`steady_speeds` at the smallest (runaway bounds): both on the safe side.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from smcdesign._core.validate import real
from smcdesign.friction.base import FrictionModel
from smcdesign.friction.stribeck import StribeckSide

__all__ = ["Modulation", "ModulatedFriction", "modulate"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Modulation:
    """The factor m(p, τ) = 1 + a_p cos(2π p/P_p) + a_d sin(2π τ/P_d) (module docstring).

    Parameters
    ----------
    position_amplitude : float
        a_p [-], fraction of the friction levels, >= 0.
    position_period : float
        P_p [drive units: rad, m], > 0.
    drift_amplitude : float
        a_d [-], fraction of the friction levels, >= 0.
    drift_period : float
        P_d [s], > 0.

    a_p + a_d must be < 1 so that the friction never changes sign.
    """

    position_amplitude: float = 0.0
    position_period: float = 1.0
    drift_amplitude: float = 0.0
    drift_period: float = 1.0

    def __post_init__(self) -> None:
        for name, unit, strict in (("position_amplitude", "-", False),
                                   ("position_period", "drive units", True),
                                   ("drift_amplitude", "-", False),
                                   ("drift_period", "s", True)):
            object.__setattr__(self, name, real(name, getattr(self, name), unit, minimum=0.0,
                                                strict=strict))
        if self.position_amplitude + self.drift_amplitude >= 1.0:
            raise ValueError(
                f"position_amplitude + drift_amplitude must be < 1 (the friction factor "
                f"1 ± a stays positive), got {self.position_amplitude!r} + "
                f"{self.drift_amplitude!r}"
            )

    @property
    def off(self) -> bool:
        """True when both amplitudes are 0."""
        return self.position_amplitude == 0.0 and self.drift_amplitude == 0.0

    def factor(self, position: Any = 0.0, time: Any = 0.0) -> Any:
        """m(p, τ) (numpy in, numpy out; CasADi in, CasADi out)."""
        sym = any(isinstance(x, (ca.SX, ca.MX, ca.DM)) for x in (position, time))
        cos, sin = (ca.cos, ca.sin) if sym else (np.cos, np.sin)
        m: Any = 1.0
        if self.position_amplitude > 0:
            m = m + self.position_amplitude * cos(2 * math.pi * position
                                                  / self.position_period)
        if self.drift_amplitude > 0:
            m = m + self.drift_amplitude * sin(2 * math.pi * time / self.drift_period)
        return m

    @property
    def factor_range(self) -> tuple[float, float]:
        """(smallest, largest) factor [-]."""
        a = self.position_amplitude + self.drift_amplitude
        return 1.0 - a, 1.0 + a

    def to_dict(self) -> dict[str, float]:
        """Plain dict."""
        return {"position_amplitude": self.position_amplitude,
                "position_period": self.position_period,
                "drift_amplitude": self.drift_amplitude, "drift_period": self.drift_period}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Modulation:
        """Build from a mapping; unknown keys raise ``ValueError`` naming them."""
        if not isinstance(data, Mapping):
            raise ValueError(f"modulation must be a table, got {data!r}")
        names = ("position_amplitude", "position_period", "drift_amplitude", "drift_period")
        unknown = sorted(set(data) - set(names))
        if unknown:
            raise ValueError(f"unknown modulation field(s): {', '.join(unknown)}")
        return cls(**dict(data))


class ModulatedFriction(FrictionModel):
    """A base friction model with its force scaled by m(p, τ) (module docstring).

    Parameters
    ----------
    base : FrictionModel
        The friction law (its parameters are :attr:`params`, so code that reads the law's
        parameters sees the base law's).
    modulation : Modulation
        The factor.

    Examples
    --------
    >>> from smcdesign.friction import LuGre, DE_WIT_1995
    >>> f = ModulatedFriction(LuGre(DE_WIT_1995), Modulation(0.1, 5e-3, 0.05, 40.0))
    >>> f.state_names, f.uses_position
    (('z', 'tau'), True)
    """

    kind = "modulated"

    def __init__(self, base: FrictionModel, modulation: Modulation):
        if not isinstance(base, FrictionModel) or isinstance(base, ModulatedFriction):
            raise TypeError(f"base must be a (non-modulated) FrictionModel, got "
                            f"{type(base).__name__}")
        if not isinstance(modulation, Modulation):
            raise TypeError(f"modulation must be a Modulation, got {type(modulation).__name__}")
        self.base = base
        self.modulation = modulation
        self.params = base.params
        self.rtol, self.atol = base.rtol, base.atol

    def __repr__(self) -> str:
        return f"ModulatedFriction({self.base!r}, {self.modulation!r})"

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, ModulatedFriction) and other.base == self.base
                and other.modulation == self.modulation)

    def __hash__(self) -> int:
        return hash(("ModulatedFriction", self.base, self.modulation))

    # ---- structure ------------------------------------------------------------------------
    @property
    def uses_position(self) -> bool:
        """Whether :meth:`rhs` reads the drive position (the position term is on)."""
        return self.modulation.position_amplitude > 0

    @property
    def has_clock(self) -> bool:
        """Whether the state carries the time ``tau`` (the drift term is on)."""
        return self.modulation.drift_amplitude > 0

    @property
    def clock_states(self) -> tuple[int, ...]:
        """``(nz_base,)`` with drift (the ``tau`` state), else the base model's."""
        return (self.base.nz,) if self.has_clock else self.base.clock_states

    @property
    def state_names(self) -> tuple[str, ...]:
        """The base model's states, then ``tau`` [s] with drift."""
        return self.base.state_names + (("tau",) if self.has_clock else ())

    def rhs(self, z: Any, v: Any, position: Any = 0.0) -> tuple[Any, Any]:
        """(dz/dt, F) with F = m(position, τ) F_base(z, v); dτ/dt = 1 with drift.

        ``position`` is the drive position [drive units] (0 when not given).
        """
        nb = self.base.nz
        dz, fr = self.base.rhs(z[:nb] if self.has_clock else z, v)
        tau = z[nb] if self.has_clock else 0.0
        m = self.modulation.factor(position, tau)
        if self.has_clock:
            dz = ca.vertcat(dz, 1.0 + 0.0 * v)
        return dz, m * fr

    # ---- parametric form (one graph for every draw of a structure) ----------------------
    def parameter_vector(self) -> FloatArray | None:
        """The base model's :meth:`~FrictionModel.parameter_vector`, then a_p [-],
        2π/P_p [1/drive unit], a_d [-], 2π/P_d [1/s]; ``None`` when the base has none."""
        b = self.base.parameter_vector()
        if b is None:
            return None
        m = self.modulation
        return np.concatenate([np.asarray(b, dtype=float),
                               [m.position_amplitude, 2.0 * math.pi / m.position_period,
                                m.drift_amplitude, 2.0 * math.pi / m.drift_period]])

    def parametric_key(self) -> tuple[Any, ...]:
        """``("modulated", base key, uses_position, has_clock)``: which terms exist is
        structure, their amplitudes and periods are inputs."""
        return (self.kind, self.base.parametric_key(), self.uses_position, self.has_clock)

    def parametric_rhs(self, z: Any, v: Any, p: Any, position: Any = 0.0) -> tuple[Any, Any]:
        """:meth:`rhs` with the parameters as the vector ``p`` of :meth:`parameter_vector`
        (``position``: the drive position [drive units], as :meth:`rhs`)."""
        nb = self.base.nz
        base_p = self.base.parameter_vector()
        if base_p is None:
            raise NotImplementedError(f"{type(self.base).__name__} has no parametric form")
        k = int(np.asarray(base_p).size)
        dz, fr = self.base.parametric_rhs(z[:nb] if self.has_clock else z, v, p[:k])
        m: Any = 1.0
        if self.uses_position:
            m = m + p[k] * ca.cos(p[k + 1] * position)
        if self.has_clock:
            m = m + p[k + 2] * ca.sin(p[k + 3] * z[nb])
            dz = ca.vertcat(dz, 1.0 + 0.0 * v)
        return dz, m * fr

    # ---- design quantities (module docstring) ------------------------------------------
    def sides(self) -> tuple[StribeckSide, StribeckSide]:
        """The base model's (mean) static terms."""
        return self.base.sides()

    def stribeck_exponent(self) -> float:
        """The base model's δ."""
        return self.base.stribeck_exponent()

    def steady_state(self, v: ArrayLike) -> FloatArray:
        """The base model's mean steady-state map (m = 1)."""
        return self.base.steady_state(v)

    def stiffness(self) -> float:
        """The base model's (mean) presliding stiffness."""
        return self.base.stiffness()

    def damping(self) -> float:
        """The base model's (mean) damping at rest."""
        return self.base.damping()

    def sliding_rate(self, v: ArrayLike) -> FloatArray:
        """The base model's: m scales the force, not the states' rates."""
        return self.base.sliding_rate(v)

    def initial_state(self) -> FloatArray:
        """The base model's rest state, then τ = 0."""
        z0 = self.base.initial_state()
        return np.concatenate([z0, [0.0]]) if self.has_clock else z0

    def deflection_scale(self) -> FloatArray:
        """The base model's, then the drift period for τ."""
        d = self.base.deflection_scale()
        return np.concatenate([d, [self.modulation.drift_period]]) if self.has_clock else d

    def peak_force(self) -> float:
        """The base model's breakaway level at the largest factor."""
        return self.base.peak_force() * self.modulation.factor_range[1]

    def steady_speeds(self, force: float) -> tuple[float, float]:
        """Steady sliding speeds at the smallest factor (the fastest the drive can go)."""
        m = self.modulation.factor_range[0]
        pos, neg = self.base.steady_speeds(force / m)
        return pos, neg

    def observer_update(self, z: Any, v: Any, T: float) -> tuple[Any, Any]:
        """The generic linearly implicit step on :meth:`rhs` at position 0."""
        return super().observer_update(z, v, T)

    def with_stiffness(self, stiffness: float) -> FrictionModel:
        """The base model with mean stiffness ``stiffness``, modulated alike."""
        return ModulatedFriction(self.base.with_stiffness(stiffness), self.modulation)

    def scaled(self, factors: Mapping[str, float]) -> FrictionModel:
        """The base model's fields scaled (:meth:`FrictionModel.scaled`), modulated alike."""
        return ModulatedFriction(self.base.scaled(factors), self.modulation)

    def to_dict(self) -> dict[str, Any]:
        """The base model's table plus ``"modulation"`` (read back by
        :func:`smcdesign.friction.friction_from_dict`)."""
        return {**self.base.to_dict(), "modulation": self.modulation.to_dict()}


def modulate(base: FrictionModel, modulation: Modulation) -> FrictionModel:
    """``base`` modulated by ``modulation``; ``base`` itself when both amplitudes are 0."""
    if modulation.off:
        return base
    return ModulatedFriction(base, modulation)
