"""LuGre friction: parameters, steady-state map, CasADi dynamics and canonical experiments.

The model is the one of de Wit, Olsson, Åström and Lischinsky (1995), paper eq. (3)::

    dz/dt = v - |v| sigma0 z / g(v)
    F     = sigma0 z + sigma1 dz/dt + sigma2 v
    g(v)  = Fc + (Fs - Fc) exp(-|v / vs|**delta)

with separate Stribeck/viscous terms for negative velocity when the friction is
direction-biased (the rig of the paper, Fig. 2).  Units are generic: for a linear contact
z, v are m and m/s and F is N; for the ball screw (see :mod:`smcdesign.plant`) they are rad,
rad/s and N·m.  The CasADi expressions built by :func:`lugre_rhs` are the single definition
used by every simulator and by identification.
"""

from __future__ import annotations

import dataclasses
import json
import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, ClassVar

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from smcdesign._validate import fmt, nonnegative, positive, real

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
class LuGreParams:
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

    Examples
    --------
    >>> p = LuGreParams(sigma0=1e5, sigma1=316.2, sigma2=0.4, fc=1.0, fs=1.5, vs=1e-3)
    >>> p.asymmetric
    False
    >>> dataclasses.replace(p, fc_neg=0.8, fs_neg=1.2).asymmetric
    True
    """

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

    # serialisation --------------------------------------------------------------------
    def to_dict(self) -> dict[str, float]:
        """Plain dict of the set fields (``None`` negative-side fields are omitted)."""
        return {
            k: float(v) for k, v in dataclasses.asdict(self).items() if v is not None
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> LuGreParams:
        """Build from a mapping; unknown keys raise ``ValueError`` naming them."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"unknown LuGre parameter field(s): {', '.join(unknown)}")
        missing = sorted(
            f.name
            for f in dataclasses.fields(cls)
            if f.default is dataclasses.MISSING and f.name not in data
        )
        if missing:
            raise ValueError(f"missing LuGre parameter field(s): {', '.join(missing)}")
        kwargs: dict[str, Any] = {}
        for k, v in data.items():
            if v is None:
                kwargs[k] = None
                continue
            try:
                kwargs[k] = float(v)
            except (TypeError, ValueError):
                raise ValueError(f"{k} must be a number, got {v!r}") from None
        return cls(**kwargs)

    def to_json(self) -> str:
        """JSON text of :meth:`to_dict`."""
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> LuGreParams:
        """Inverse of :meth:`to_json`."""
        return cls.from_dict(json.loads(text))

    def to_toml(self) -> str:
        """TOML text (one ``key = value`` per line) of :meth:`to_dict`."""
        return "".join(f"{k} = {v!r}\n" for k, v in self.to_dict().items())

    @classmethod
    def from_toml(cls, text: str) -> LuGreParams:
        """Inverse of :meth:`to_toml`."""
        try:
            import tomllib
        except ModuleNotFoundError:  # pragma: no cover - Python 3.10
            import tomli as tomllib  # type: ignore[no-redef]
        return cls.from_dict(tomllib.loads(text))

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
def stribeck_expr(v: Any, fc: Any, fs: Any, vs: Any, delta: Any = 2.0) -> Any:
    """Stribeck curve g(v) = Fc + (Fs − Fc) exp(−|v/vs|^δ) as a CasADi (or numpy) expression.

    Works for numeric and symbolic (SX/MX) arguments. For ``delta == 2`` exactly the smooth
    form (v/vs)² is used so that derivatives exist at v = 0.
    """
    if isinstance(delta, (int, float)) and float(delta) == 2.0:
        expo = (v / vs) ** 2
    else:
        expo = ca.fabs(v / vs) ** delta
    return fc + (fs - fc) * ca.exp(-expo)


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


# ---------------------------------------------------------------------------------------
# input validation shared by the simulators
# ---------------------------------------------------------------------------------------
def validate_time_series(
    t: ArrayLike, **signals: ArrayLike
) -> tuple[FloatArray, dict[str, FloatArray]]:
    """Check a time vector and signals sampled on it; raise ``ValueError`` naming the field.

    ``t`` must be 1-D, finite, strictly increasing with at least two samples; each signal
    must be 1-D, the same length and finite.
    """
    tt = np.asarray(t, dtype=float)
    if tt.ndim != 1:
        raise ValueError(f"t must be a 1-D array, got shape {tt.shape}")
    if tt.size < 2:
        raise ValueError(f"t must have at least 2 samples, got {tt.size}")
    bad = np.flatnonzero(~np.isfinite(tt))
    if bad.size:
        raise ValueError(f"t[{bad[0]}] is not finite ({fmt(tt[bad[0]])})")
    dt = np.diff(tt)
    bad = np.flatnonzero(dt <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise ValueError(
            f"t must be strictly increasing: t[{i}]={fmt(tt[i])} <= t[{i - 1}]={fmt(tt[i - 1])}"
        )
    out: dict[str, FloatArray] = {}
    for name, sig in signals.items():
        s = np.asarray(sig, dtype=float)
        if s.ndim == 0:
            s = np.full_like(tt, float(s))
        if s.ndim != 1:
            raise ValueError(f"{name} must be a 1-D array, got shape {s.shape}")
        if s.shape != tt.shape:
            raise ValueError(
                f"{name} has {s.size} samples but t has {tt.size}: lengths must match"
            )
        bad = np.flatnonzero(~np.isfinite(s))
        if bad.size:
            raise ValueError(f"{name}[{bad[0]}] is not finite ({fmt(s[bad[0]])})")
        out[name] = s
    return tt, out


# ---------------------------------------------------------------------------------------
# result objects
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FrictionResponse:
    """Response to a prescribed velocity: samples at the input times.

    Attributes
    ----------
    t : ndarray
        Time [s].
    v : ndarray
        Prescribed velocity [m/s].
    z : ndarray
        Bristle deflection [m].
    force : ndarray
        Friction force [N].
    """

    t: FloatArray
    v: FloatArray
    z: FloatArray
    force: FloatArray

    def to_dict(self) -> dict[str, list[float]]:
        """Arrays as lists."""
        return {k: getattr(self, k).tolist() for k in ("t", "v", "z", "force")}

    def to_csv(self, path: Any) -> None:
        """Write ``t,v,z,force`` columns (atomic)."""
        from smcdesign._io import atomic_write_csv

        atomic_write_csv(path, {k: getattr(self, k) for k in ("t", "v", "z", "force")})

    def plot(self, ax: Any = None) -> Any:
        """Friction force against velocity (hysteresis loop). Returns the axes."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots()
        ax.plot(self.v, self.force)
        ax.set_xlabel("velocity [m/s]")
        ax.set_ylabel("friction force [N]")
        return ax


@dataclass(frozen=True)
class MassResponse:
    """Response of a mass driven by a force and sliding on LuGre friction.

    Attributes
    ----------
    t : ndarray
        Time [s].
    applied : ndarray
        Applied force [N] (the input).
    position, velocity : ndarray
        Mass position [m] and velocity [m/s].
    z : ndarray
        Bristle deflection [m].
    force : ndarray
        Friction force [N].
    """

    t: FloatArray
    applied: FloatArray
    position: FloatArray
    velocity: FloatArray
    z: FloatArray
    force: FloatArray

    _fields: ClassVar[tuple[str, ...]] = ("t", "applied", "position", "velocity", "z", "force")

    def to_dict(self) -> dict[str, list[float]]:
        """Arrays as lists."""
        return {k: getattr(self, k).tolist() for k in self._fields}

    def to_csv(self, path: Any) -> None:
        """Write all columns (atomic)."""
        from smcdesign._io import atomic_write_csv

        atomic_write_csv(path, {k: getattr(self, k) for k in self._fields})

    def plot(self, ax: Any = None) -> Any:
        """Position against time. Returns the axes."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots()
        ax.plot(self.t, self.position)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("position [m]")
        return ax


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
@lru_cache(maxsize=64)
def _interval_integrator(
    kind: str, key: tuple[float, ...], rtol: float, atol: float
) -> ca.Function:
    """CVODES integrator over one input interval, normalised time τ ∈ [0, 1].

    State is scaled so that all components are O(1): bristle z by Fs/σ0, velocity by vs,
    position by Fs/σ0. Inputs are held piecewise-linear over the interval: the parameter
    vector is [h, u0, u1] (plus the mass for ``kind == "mass"``). Keyed on the numeric
    parameter tuple, which fully determines the function.
    """
    p = LuGreParams(**dict(zip(PARAM_VECTOR_ORDER, key, strict=True)))
    zs = max(p.fs, p.fs_negative) / p.sigma0
    vsc = min(p.vs, p.vs_negative)
    tau = ca.SX.sym("tau")
    if kind == "velocity":
        x = ca.SX.sym("x", 1)
        par = ca.SX.sym("par", 3)
        h, v0, v1 = par[0], par[1], par[2]
        v = v0 + (v1 - v0) * tau
        dz, _ = lugre_rhs(x[0] * zs, v, p)
        ode = h * dz / zs
    elif kind == "mass":
        x = ca.SX.sym("x", 3)  # position/zs, velocity/vsc, z/zs
        par = ca.SX.sym("par", 4)
        h, f0, f1, m = par[0], par[1], par[2], par[3]
        fa = f0 + (f1 - f0) * tau
        vel = x[1] * vsc
        dz, fr = lugre_rhs(x[2] * zs, vel, p)
        ode = h * ca.vertcat(vel / zs, (fa - fr) / m / vsc, dz / zs)
    else:  # pragma: no cover - internal
        raise ValueError(kind)
    dae = {"x": x, "p": par, "t": tau, "ode": ode}
    opts = {"abstol": atol, "reltol": rtol, "max_num_steps": 200000}
    return ca.integrator(f"lugre_{kind}", "cvodes", dae, 0.0, 1.0, opts)


class LuGre:
    """LuGre friction model bound to a parameter set.

    Parameters
    ----------
    params : LuGreParams
        The parameter set.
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

    def __init__(self, params: LuGreParams, *, rtol: float = 1e-10, atol: float = 1e-10):
        if not isinstance(params, LuGreParams):
            raise TypeError(f"params must be a LuGreParams, got {type(params).__name__}")
        positive("rtol", rtol, "1")
        positive("atol", atol, "1")
        self.params = params
        self.rtol = float(rtol)
        self.atol = float(atol)

    def __repr__(self) -> str:
        return f"LuGre({self.params!r})"

    # static map -----------------------------------------------------------------------
    def stribeck(self, v: ArrayLike) -> FloatArray:
        """g(v) [N], with the negative-side terms for v < 0."""
        p = self.params
        vv = np.asarray(v, dtype=float)
        gp = p.fc + (p.fs - p.fc) * np.exp(-np.abs(vv / p.vs) ** p.delta)
        gn = p.fc_negative + (p.fs_negative - p.fc_negative) * np.exp(
            -np.abs(vv / p.vs_negative) ** p.delta
        )
        return np.where(vv >= 0, gp, gn)

    def steady_state(self, v: ArrayLike) -> FloatArray:
        """Steady-state friction F_ss(v) = sign(v) g(v) + σ2 v [N] for velocity v [m/s]."""
        p = self.params
        vv = np.asarray(v, dtype=float)
        visc = np.where(vv >= 0, p.sigma2, p.sigma2_negative) * vv
        return np.sign(vv) * self.stribeck(vv) + visc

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
        visc = np.where(vv >= 0, p.sigma2, p.sigma2_negative) * vv
        return p.sigma0 * zz + p.sigma1 * self.bristle_rate(zz, vv) + visc

    def rhs(self, z: Any, v: Any) -> tuple[Any, Any]:
        """(dz/dt, F) as CasADi expressions (or floats); see :func:`lugre_rhs`."""
        return lugre_rhs(z, v, self.params)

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

    # canonical experiments ---------------------------------------------------------------
    def _key(self) -> tuple[float, ...]:
        return tuple(float(x) for x in self.params.as_vector())

    def simulate_velocity(self, t: ArrayLike, v: ArrayLike, z0: float = 0.0) -> FrictionResponse:
        """Friction under a prescribed velocity, held piecewise-linear between samples.

        Parameters
        ----------
        t : array_like
            Sample times [s], strictly increasing.
        v : array_like
            Velocity [m/s] at ``t``.
        z0 : float
            Initial bristle deflection [m].

        Returns
        -------
        FrictionResponse
            z and friction force at ``t``. The integrator is adaptive (CVODES), so the
            accuracy does not depend on the spacing of ``t``.
        """
        tt, sig = validate_time_series(t, v=v)
        vv = sig["v"]
        real("z0", z0, "m")
        p = self.params
        zs = max(p.fs, p.fs_negative) / p.sigma0
        integ = _interval_integrator("velocity", self._key(), self.rtol, self.atol)
        n = tt.size - 1
        par = np.vstack([np.diff(tt), vv[:-1], vv[1:]])
        acc = integ.mapaccum("acc", n)
        res = acc(x0=float(z0) / zs, p=par)
        z = np.concatenate([[float(z0)], np.asarray(res["xf"]).ravel() * zs])
        _check_finite_states(tt, z[:, None], ("z",))
        return FrictionResponse(t=tt, v=vv, z=z, force=self.force(z, vv))

    def simulate_mass(
        self,
        t: ArrayLike,
        force: ArrayLike,
        mass: float = 1.0,
        *,
        x0: float = 0.0,
        v0: float = 0.0,
        z0: float = 0.0,
    ) -> MassResponse:
        """A mass pushed by ``force`` (piecewise-linear between samples) on this friction.

        Solves m ẍ = force − F(v, z) with the LuGre state, adaptively (CVODES).

        Parameters
        ----------
        t : array_like
            Sample times [s], strictly increasing.
        force : array_like
            Applied force [N] at ``t``.
        mass : float
            Mass [kg], > 0.
        x0, v0, z0 : float
            Initial position [m], velocity [m/s] and bristle deflection [m].

        Returns
        -------
        MassResponse
            ``position``, ``velocity``, ``z`` and friction ``force`` at ``t``.
        """
        tt, sig = validate_time_series(t, force=force)
        fa = sig["force"]
        positive("mass", mass, "kg")
        for name, val, unit in (("x0", x0, "m"), ("v0", v0, "m/s"), ("z0", z0, "m")):
            real(name, val, unit)
        p = self.params
        zs = max(p.fs, p.fs_negative) / p.sigma0
        vsc = min(p.vs, p.vs_negative)
        integ = _interval_integrator("mass", self._key(), self.rtol, self.atol)
        n = tt.size - 1
        par = np.vstack([np.diff(tt), fa[:-1], fa[1:], np.full(n, float(mass))])
        acc = integ.mapaccum("acc", n)
        xs0 = np.array([x0 / zs, v0 / vsc, z0 / zs])
        res = acc(x0=xs0, p=par)
        xf = np.asarray(res["xf"]).T
        states = np.vstack([xs0, xf]) * np.array([zs, vsc, zs])
        _check_finite_states(tt, states, ("position", "velocity", "z"))
        fr = self.force(states[:, 2], states[:, 1])
        return MassResponse(
            t=tt,
            applied=fa,
            position=states[:, 0],
            velocity=states[:, 1],
            z=states[:, 2],
            force=fr,
        )


def _check_finite_states(t: FloatArray, states: FloatArray, names: tuple[str, ...]) -> None:
    bad = np.argwhere(~np.isfinite(states))
    if bad.size:
        k, j = int(bad[0, 0]), int(bad[0, 1])
        raise FloatingPointError(
            f"state {names[j]} became non-finite at step {k} (t={t[k]:.6g} s)"
        )
