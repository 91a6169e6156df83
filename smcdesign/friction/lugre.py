"""LuGre friction: parameters, steady-state map, CasADi dynamics and canonical experiments.

The model is the one of de Wit, Olsson, Åström and Lischinsky (1995), paper eq. (3)::

    dz/dt = v - |v| sigma0 z / g(v)
    F     = sigma0 z + sigma1 dz/dt + sigma2 v
    g(v)  = Fc + (Fs - Fc) exp(-|v / vs|**delta)

with separate Stribeck/viscous terms for negative velocity when the friction is
direction-biased (the rig of the paper, Fig. 2).  Units are generic: for a linear contact
z, v are m and m/s and F is N; for the ball screw (see :mod:`smcdesign.plants.ballscrew`)
they are rad, rad/s and N·m.  :class:`LuGre` implements
:class:`~smcdesign.friction.base.FrictionModel`; the CasADi expressions of :func:`lugre_rhs`
are the single definition used by every simulator and by identification.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass
from typing import Any, ClassVar

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from smcdesign._core.validate import fmt, nonnegative, positive
from smcdesign.errors import ModelError
from smcdesign.friction.base import (
    FrictionModel,
    FrictionParams,
    FrictionResponse,
    MassResponse,
    validate_time_series,
)
from smcdesign.friction.stribeck import StribeckSide, stribeck

#: Former name of :func:`smcdesign.friction.stribeck.stribeck` (kept for callers).
stribeck_expr = stribeck

__all__ = [
    "LuGreParams",
    "LuGre",
    "LuGreDiagnostics",
    "LuGrePassivityWarning",
    "FrictionResponse",
    "MassResponse",
    "stribeck_expr",
    "lugre_rhs",
    "validate_time_series",
    "DE_WIT_1995",
]

FloatArray = NDArray[np.float64]


class LuGrePassivityWarning(UserWarning):
    """The parameter set violates a dissipativity/passivity condition of the LuGre model."""


_FIELD_UNITS = {
    "sigma0": "N/m (N·m/rad for a screw)",
    "sigma1": "N·s/m",
    "sigma2": "N·s/m",
    "fc": "N",
    "fs": "N",
    "vs": "m/s",
    "delta": "1",
    "fc_neg": "N",
    "fs_neg": "N",
    "vs_neg": "m/s",
    "sigma2_neg": "N·s/m",
}


@dataclass(frozen=True)
class LuGreParams(FrictionParams):
    """Parameters of the LuGre friction model.

    Parameters
    ----------
    sigma0 : float
        Bristle stiffness σ0 [N/m] (for a screw: N·m/rad). Must be > 0.
    sigma1 : float
        Bristle (micro-)damping σ1 [N·s/m] (N·m·s/rad). Must be >= 0.
    sigma2 : float
        Viscous coefficient σ2 for v > 0 [N·s/m] (N·m·s/rad). Must be >= 0.
    fc : float
        Coulomb level Fc for v > 0 [N] (N·m). Must be >= 0.
    fs : float
        Static (stiction) level Fs for v > 0 [N] (N·m). Must satisfy Fs >= Fc and Fs > 0.
    vs : float
        Stribeck velocity vs for v > 0 [m/s] (rad/s). Must be > 0.
    delta : float
        Stribeck exponent δ [-], default 2 (Gaussian). Must be > 0.
    fc_neg, fs_neg, vs_neg, sigma2_neg : float or None
        Magnitudes of the same terms for v < 0 (direction-biased friction). ``None`` means
        "same as the positive side". Friction for v < 0 is
        ``-(g_neg(v)) + sigma2_neg * v``, so all four are given as positive numbers.

    Notes
    -----
    **Zero Coulomb friction.** ``fc = 0`` (or ``fc_neg = 0``) is a valid *static* description
    (the steady-state map Fs·exp(−|v/vs|^δ) + σ2 v, a fit at its bound, serialisation), so
    these parameters accept it. The *dynamic* model refuses it: :class:`LuGre` (and hence
    every plant, simulator, observer and canonical experiment built on it) raises
    :class:`~smcdesign.errors.ModelError` naming the field, because g(v) → 0 at high speed
    makes the bristle rate σ0|v|/g(v) unbounded (dz/dt divides by zero: a loop went
    non-finite at its second step). Give a Coulomb level fc > 0, however small.

    Examples
    --------
    >>> p = LuGreParams(sigma0=1e5, sigma1=316.2, sigma2=0.4, fc=1.0, fs=1.5, vs=1e-3)
    >>> p.asymmetric
    False
    >>> dataclasses.replace(p, fc_neg=0.8, fs_neg=1.2).asymmetric
    True
    """

    label: ClassVar[str] = "LuGre"

    sigma0: float
    sigma1: float
    sigma2: float
    fc: float
    fs: float
    vs: float
    delta: float = 2.0
    fc_neg: float | None = None
    fs_neg: float | None = None
    vs_neg: float | None = None
    sigma2_neg: float | None = None

    def __post_init__(self) -> None:
        self._validate()
        # store plain floats (numpy scalars and ints are accepted on input)
        for f in dataclasses.fields(self):
            val = getattr(self, f.name)
            if val is not None:
                object.__setattr__(self, f.name, float(val))

    def _validate(self) -> None:
        positive("sigma0", self.sigma0, _FIELD_UNITS["sigma0"])
        nonnegative("sigma1", self.sigma1, _FIELD_UNITS["sigma1"])
        nonnegative("sigma2", self.sigma2, _FIELD_UNITS["sigma2"])
        nonnegative("fc", self.fc, _FIELD_UNITS["fc"])
        positive("fs", self.fs, _FIELD_UNITS["fs"])
        positive("vs", self.vs, _FIELD_UNITS["vs"])
        positive("delta", self.delta, _FIELD_UNITS["delta"])
        if self.fs < self.fc:
            raise ValueError(
                f"fs must be >= fc [N]: got fs={fmt(self.fs)} < fc={fmt(self.fc)}"
            )
        for name in ("fc_neg", "sigma2_neg"):
            val = getattr(self, name)
            if val is not None:
                nonnegative(name, val, _FIELD_UNITS[name])
        for name in ("fs_neg", "vs_neg"):
            val = getattr(self, name)
            if val is not None:
                positive(name, val, _FIELD_UNITS[name])
        if self.fs_negative < self.fc_negative:
            raise ValueError(
                f"fs_neg must be >= fc_neg [N]: got fs_neg={fmt(self.fs_negative)} < "
                f"fc_neg={fmt(self.fc_negative)}"
            )

    # effective negative-side values -------------------------------------------------
    @property
    def fc_negative(self) -> float:
        """Coulomb level for v < 0 (magnitude) [N]."""
        return self.fc if self.fc_neg is None else self.fc_neg

    @property
    def fs_negative(self) -> float:
        """Static level for v < 0 (magnitude) [N]."""
        return self.fs if self.fs_neg is None else self.fs_neg

    @property
    def vs_negative(self) -> float:
        """Stribeck velocity for v < 0 [m/s]."""
        return self.vs if self.vs_neg is None else self.vs_neg

    @property
    def sigma2_negative(self) -> float:
        """Viscous coefficient for v < 0 [N·s/m]."""
        return self.sigma2 if self.sigma2_neg is None else self.sigma2_neg

    @property
    def asymmetric(self) -> bool:
        """True when any negative-side term differs from the positive side."""
        return (
            self.fc_negative != self.fc
            or self.fs_negative != self.fs
            or self.vs_negative != self.vs
            or self.sigma2_negative != self.sigma2
        )

    def as_vector(self) -> FloatArray:
        """Numeric parameter vector in the order of :data:`PARAM_VECTOR_ORDER`."""
        return np.array(
            [
                self.sigma0,
                self.sigma1,
                self.sigma2,
                self.fc,
                self.fs,
                self.vs,
                self.delta,
                self.fc_negative,
                self.fs_negative,
                self.vs_negative,
                self.sigma2_negative,
            ],
            dtype=float,
        )


PARAM_VECTOR_ORDER = (
    "sigma0",
    "sigma1",
    "sigma2",
    "fc",
    "fs",
    "vs",
    "delta",
    "fc_neg",
    "fs_neg",
    "vs_neg",
    "sigma2_neg",
)

#: The classic parameter set of de Wit et al. (1995), unit mass, SI units.
DE_WIT_1995 = LuGreParams(
    sigma0=1e5, sigma1=math.sqrt(1e5), sigma2=0.4, fc=1.0, fs=1.5, vs=1e-3
)


# ---------------------------------------------------------------------------------------
# CasADi expressions: the single definition of the model
# ---------------------------------------------------------------------------------------
def _same(a: Any, b: Any) -> bool:
    """True when both are numbers and equal (symbolic parameters are never "the same")."""
    return isinstance(a, float) and isinstance(b, float) and a == b


def lugre_rhs(z: Any, v: Any, p: Any) -> tuple[Any, Any]:
    """LuGre bristle rate and friction force as CasADi expressions.

    Parameters
    ----------
    z : casadi SX/MX or float
        Bristle deflection [m] (rad).
    v : casadi SX/MX or float
        Sliding velocity [m/s] (rad/s).
    p : LuGreParams or sequence of 11 expressions
        Either a parameter object (numeric) or a vector in the order of
        ``PARAM_VECTOR_ORDER`` (symbolic, used by identification).

    Returns
    -------
    (dz, F)
        dz/dt [m/s] and friction F [N] (opposing positive v when F > 0).
    """
    if isinstance(p, LuGreParams):
        s0, s1, s2, fc, fs, vs, de, fcn, fsn, vsn, s2n = (float(x) for x in p.as_vector())
        asym = p.asymmetric
    else:
        s0, s1, s2, fc, fs, vs, de, fcn, fsn, vsn, s2n = (p[i] for i in range(11))
        asym = True
    if asym:
        # select the side's parameters first so that one exponential is evaluated
        # (``if_else`` evaluates both branches)
        pos = v >= 0
        fc_v = ca.if_else(pos, fc, fcn)
        fs_v = ca.if_else(pos, fs, fsn)
        vs_v = vs if _same(vs, vsn) else ca.if_else(pos, vs, vsn)
        s2_v = s2 if _same(s2, s2n) else ca.if_else(pos, s2, s2n)
        g = stribeck_expr(v, fc_v, fs_v, vs_v, de)
        visc = s2_v * v
    else:
        g = stribeck_expr(v, fc, fs, vs, de)
        visc = s2 * v
    dz = v - ca.fabs(v) * s0 * z / g
    force = s0 * z + s1 * dz + visc
    return dz, force


@dataclass(frozen=True)
class LuGreDiagnostics:
    """Designer's diagnostics of a LuGre parameter set (see :meth:`LuGre.diagnostics`).

    Attributes
    ----------
    presliding_range : float
        Fs/σ0 [m]: largest steady bristle deflection, the extent of the spring-like regime.
    presliding_range_negative : float
        Fs_neg/σ0 [m].
    natural_frequency : float
        Small-motion natural frequency sqrt(σ0/m) [rad/s] for the given mass.
    damping_ratio : float
        Small-motion damping (σ1 + σ2)/(2 sqrt(σ0 m)) [-].
    passive : bool
        Whether the map v -> F is passive by Barabanov & Ortega (2000):
        σ1 <= 4 σ2 Fc/(Fs − Fc) on each side (always true when Fs = Fc).
    passivity_bound : float
        The right-hand side of that condition [N·s/m] (min over both sides; inf if Fs = Fc).
    """

    presliding_range: float
    presliding_range_negative: float
    natural_frequency: float
    damping_ratio: float
    passive: bool
    passivity_bound: float

    def to_dict(self) -> dict[str, float | bool]:
        """Plain dict."""
        return dataclasses.asdict(self)


# ---------------------------------------------------------------------------------------
# the model object
# ---------------------------------------------------------------------------------------
class LuGre(FrictionModel):
    """LuGre friction model bound to a parameter set.

    Parameters
    ----------
    params : LuGreParams
        The parameter set; ``fc = 0`` or ``fc_neg = 0`` is refused
        (:class:`~smcdesign.errors.ModelError`, see :class:`LuGreParams`).
    rtol, atol : float
        Relative and (scaled) absolute tolerances of the adaptive BDF integrator (CVODES
        through CasADi) used by the canonical experiments. States are scaled to O(1)
        internally (z by Fs/σ0, velocity by vs), so ``atol`` is relative to those scales.

    Examples
    --------
    >>> f = LuGre(DE_WIT_1995)
    >>> float(f.steady_state(np.array([1.0]))[0])  # Fc + σ2 v at large v
    1.4
    """

    params: LuGreParams

    kind = "lugre"
    params_type = LuGreParams

    def __init__(self, params: LuGreParams, *, rtol: float = 1e-10, atol: float = 1e-10):
        super().__init__(params, rtol=rtol, atol=atol)
        for name, fc in (("fc", params.fc), ("fc_neg", params.fc_negative)):
            if fc == 0.0:
                raise ModelError(
                    f"LuGre friction with {name} = 0 cannot be simulated: g(v) = Fc + (Fs - Fc)"
                    "*exp(-|v/vs|^delta) -> 0 at high speed, so the bristle rate "
                    f"sigma0*|v|/g(v) is unbounded (dz/dt divides by zero); give {name} > 0 "
                    "(LuGreParams accepts 0 only as a static description)"
                )

    # interface -------------------------------------------------------------------------
    @property
    def state_names(self) -> tuple[str, ...]:
        """One bristle state ``("z",)``."""
        return ("z",)

    def sides(self) -> tuple[StribeckSide, StribeckSide]:
        """Static terms (positive, negative side)."""
        p = self.params
        return (
            StribeckSide(p.fc, p.fs, p.vs, p.sigma2),
            StribeckSide(p.fc_negative, p.fs_negative, p.vs_negative, p.sigma2_negative),
        )

    def stribeck_exponent(self) -> float:
        """δ."""
        return float(self.params.delta)

    def stiffness(self) -> float:
        """σ0 [N/m]: ∂F/∂x at rest (ż = v, F ≈ σ0 z)."""
        return float(self.params.sigma0)

    def damping(self) -> float:
        """σ1 + σ2 [N·s/m]: ∂F/∂v at rest."""
        return float(self.params.sigma1 + self.params.sigma2)

    def with_stiffness(self, stiffness: float) -> LuGre:
        """LuGre with σ0 = ``stiffness`` [N/m]."""
        return LuGre(dataclasses.replace(self.params, sigma0=float(stiffness)),
                     rtol=self.rtol, atol=self.atol)

    def sliding_rate(self, v: ArrayLike) -> FloatArray:
        """σ0 |v| / g(v) [1/s]: the rate of the bristle lag while sliding (0 at v = 0)."""
        vv = np.asarray(v, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            rate = np.where(vv == 0, 0.0, self.params.sigma0 * np.abs(vv) / self.stribeck(vv))
        return np.asarray(rate, dtype=float)

    def observer_update(self, z: Any, v: Any, T: float) -> tuple[Any, Any]:
        """Exact solution of dz/dt = v − a z (a = σ0|v|/g(v)) for v held over T.

        Stable for any sample time (an explicit Euler update diverges once a·T > 2).
        Returns ``(z_next, F_hat)``, F̂ = σ0 ẑ + σ1 dẑ/dt + σ2 v with the state at the end of
        the sample.
        """
        p = self.params
        g_pos = stribeck(v, p.fc, p.fs, p.vs, p.delta)
        if p.asymmetric:
            g_neg = stribeck(v, p.fc_negative, p.fs_negative, p.vs_negative, p.delta)
            g = ca.if_else(v >= 0, g_pos, g_neg)
            s2 = ca.if_else(v >= 0, p.sigma2, p.sigma2_negative)
        else:
            g = g_pos
            s2 = p.sigma2
        a = p.sigma0 * ca.fabs(v) / g
        decay = ca.exp(-a * T)
        # z(T) = z e^{-aT} + (v/a)(1 - e^{-aT}); v/a = sign(v) g/σ0 (0 at v = 0)
        z_next = z * decay + ca.sign(v) * (g / p.sigma0) * (1 - decay)
        dz = v - a * z_next
        f_hat = p.sigma0 * z_next + p.sigma1 * dz + s2 * v
        return z_next, f_hat

    def parameter_vector(self) -> FloatArray:
        """The parameters of :func:`lugre_rhs` in ``PARAM_VECTOR_ORDER`` without δ (δ is
        structural: :meth:`parametric_key`), negative side filled in."""
        return np.delete(self.params.as_vector(), PARAM_VECTOR_ORDER.index("delta"))

    def parametric_key(self) -> tuple[Any, ...]:
        """``("lugre", 1, δ)``."""
        return (self.kind, 1, float(self.params.delta))

    def parametric_rhs(self, z: Any, v: Any, p: Any) -> tuple[Any, Any]:
        """:func:`lugre_rhs` on the vector ``p`` of :meth:`parameter_vector` (both sides'
        terms as inputs, so a symmetric and an asymmetric set share one graph)."""
        zz = z[0] if isinstance(z, (ca.SX, ca.MX)) and z.numel() == 1 else z
        i = PARAM_VECTOR_ORDER.index("delta")
        pv = [p[k] for k in range(i)] + [float(self.params.delta)] + \
            [p[k] for k in range(i, len(PARAM_VECTOR_ORDER) - 1)]
        return lugre_rhs(zz, v, pv)

    def rhs(self, z: Any, v: Any) -> tuple[Any, Any]:
        """(dz/dt, F) as CasADi expressions (or floats); see :func:`lugre_rhs`."""
        zz = z[0] if isinstance(z, (ca.SX, ca.MX)) and z.numel() == 1 else z
        return lugre_rhs(zz, v, self.params)

    # static map -----------------------------------------------------------------------
    def stribeck(self, v: ArrayLike) -> FloatArray:
        """g(v) [N], with the negative-side terms for v < 0."""
        p = self.params
        vv = np.asarray(v, dtype=float)
        gp = stribeck(vv, p.fc, p.fs, p.vs, p.delta)
        gn = stribeck(vv, p.fc_negative, p.fs_negative, p.vs_negative, p.delta)
        return np.where(vv >= 0, gp, gn)

    def bristle_rate(self, z: ArrayLike, v: ArrayLike) -> FloatArray:
        """dz/dt = v − |v| σ0 z / g(v) [m/s] (numpy, elementwise)."""
        zz = np.asarray(z, dtype=float)
        vv = np.asarray(v, dtype=float)
        return vv - np.abs(vv) * self.params.sigma0 * zz / self.stribeck(vv)

    def force(self, z: ArrayLike, v: ArrayLike) -> FloatArray:
        """Friction F = σ0 z + σ1 dz/dt + σ2 v [N] for deflection z [m], velocity v [m/s]."""
        p = self.params
        zz = np.asarray(z, dtype=float)
        vv = np.asarray(v, dtype=float)
        if zz.ndim == 2:
            zz = zz[:, 0]
        visc = np.where(vv >= 0, p.sigma2, p.sigma2_negative) * vv
        return p.sigma0 * zz + p.sigma1 * self.bristle_rate(zz, vv) + visc

    # diagnostics ------------------------------------------------------------------------
    def diagnostics(self, mass: float = 1.0, *, warn: bool = True) -> LuGreDiagnostics:
        """Small-motion frequency/damping for ``mass`` [kg] and passivity check.

        Emits :class:`LuGrePassivityWarning` (does not refuse) when σ1 exceeds the passivity
        bound of Barabanov & Ortega (2000), σ1 <= 4 σ2 Fc / (Fs − Fc).
        """
        positive("mass", mass, "kg")
        p = self.params
        bounds = []
        for fc, fs, s2 in (
            (p.fc, p.fs, p.sigma2),
            (p.fc_negative, p.fs_negative, p.sigma2_negative),
        ):
            bounds.append(math.inf if fs == fc else 4.0 * s2 * fc / (fs - fc))
        bound = min(bounds)
        passive = p.sigma1 <= bound
        if warn and not passive:
            warnings.warn(
                f"LuGre parameters are not passive: sigma1={p.sigma1:g} exceeds "
                f"4*sigma2*Fc/(Fs-Fc)={bound:g} (Barabanov & Ortega 2000); the model may "
                "inject energy at some velocities",
                LuGrePassivityWarning,
                stacklevel=2,
            )
        return LuGreDiagnostics(
            presliding_range=p.fs / p.sigma0,
            presliding_range_negative=p.fs_negative / p.sigma0,
            natural_frequency=math.sqrt(p.sigma0 / mass),
            damping_ratio=(p.sigma1 + p.sigma2) / (2.0 * math.sqrt(p.sigma0 * mass)),
            passive=passive,
            passivity_bound=bound,
        )
