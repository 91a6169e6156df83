"""Generalised Maxwell-slip (GMS) friction, smooth multi-element form: parameters and model.

The GMS model of Al-Bender, Lampaert and Swevers (2005) is N elementary elements in parallel,
each a spring k_i whose force is limited by the fraction α_i of the Stribeck curve s(v). In the
original, element i with force F_i = k_i z_i *sticks* (dz_i/dt = v) or *slips*
(dF_i/dt = sgn(v) C (α_i − F_i/s(v)), C the attraction rate), with a switch between the two;
that switch is not smooth and cannot be integrated by CVODES directly. The variant
implemented here is smooth, each element a LuGre/Dahl-like state::

    dz_i/dt = v − |v| k_i z_i / (α_i s(v))                       i = 1..N
    F       = sum_i (k_i z_i + sigma1_i dz_i/dt) + sigma2 v
    s(v)    = Fc + (Fs − Fc) exp(−|v/vs|**delta),   sum_i α_i = 1

It has the same steady-state map as GMS and LuGre, F_ss(v) = sgn(v) s(v) + σ2 v (element i
settles at z_i = sgn(v) α_i s(v)/k_i), a rest stiffness Σk_i and a presliding virgin curve
that is a sum of N exponentials with break-away deflections Δ_i = α_i s/k_i (one LuGre state
gives a single exponential), so elements spread over several decades of Δ_i can shape the
gradual presliding curve.

Memory, stated plainly: each smooth element is a Dahl (α = 1) element, whose slope
dz_i/dx = 1 − sgn(v) z_i/Δ_i depends on the deflection from the very start of a reversal
(it never sticks). The sum therefore does *not* have the exact wiping-out/return-point memory
of the switching GMS (whose elements are play operators, a Prandtl-Ishlinskii model, for any
N). Inner presliding loops close only approximately and the miss is set by the element shape,
not by N. Example (equal weights, Δ_i spread geometrically over 1-100 µm, Fs = Fc = 1 N; a
reversal from gross sliding, back D = 10 µm, an inner loop of d = 3 µm): the force on return
to the loop's start misses the first visit by 14 % of the loop's force amplitude for N = 10
and 16 % for N = 30 or 100, against 38 % for one LuGre state of the same total stiffness.
The advantage is not uniform: for d = 0.1 D (D = 5-20 µm) GMS misses by 35-52 % and LuGre
by 48-69 %, and once the reversal lies more than ~10 LuGre presliding ranges Fs/σ0 back, the
saturated LuGre state closes small loops better than the GMS sum (see
``tests/test_friction_gms.py``).
For a smoothed GMS formulation aimed at gradient-based estimation see Boegli et al. (2014).

Units are generic: z_i in m (rad for a screw), v in m/s (rad/s), F in N (N·m).

References
----------
F. Al-Bender, V. Lampaert, J. Swevers, "The generalized Maxwell-slip model: a novel model for
friction simulation and compensation", IEEE Trans. Automatic Control 50(11), 1883-1887, 2005.
M. Boegli, T. De Laet, J. De Schutter, J. Swevers, "A smoothed GMS friction model suited for
gradient-based friction state and parameter estimation", IEEE/ASME Trans. Mechatronics 19(5),
1593-1602, 2014.
C. Canudas de Wit, H. Olsson, K. J. Åström, P. Lischinsky, "A new model for control of
systems with friction", IEEE Trans. Automatic Control 40(3), 419-425, 1995 (the element).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, ClassVar

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from smcdesign._core.validate import fmt, nonnegative, positive
from smcdesign.friction.base import FrictionModel, FrictionParams
from smcdesign.friction.stribeck import StribeckSide, stribeck

__all__ = ["GMSParams", "GMS", "gms_rhs", "ALPHA_SUM_TOL"]

FloatArray = NDArray[np.float64]

#: Tolerance on |Σα_i − 1| [-].
ALPHA_SUM_TOL = 1e-9

_FIELD_UNITS = {
    "k": "N/m (N·m/rad for a screw)",
    "alpha": "-",
    "sigma1": "N·s/m",
    "sigma2": "N·s/m",
    "fc": "N",
    "fs": "N",
    "vs": "m/s",
    "delta": "-",
}


def _element_tuple(name: str, value: Any, *, strict: bool) -> tuple[float, ...]:
    """A non-empty tuple of finite floats (> 0 if ``strict`` else >= 0), errors naming k[i]."""
    unit = _FIELD_UNITS[name]
    if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
        raise ValueError(
            f"{name} must be a sequence of numbers, one per element [{unit}], got {value!r}"
        )
    items = tuple(value)
    if not items:
        raise ValueError(f"{name} must have at least one element [{unit}], got {value!r}")
    check = positive if strict else nonnegative
    return tuple(check(f"{name}[{i}]", x, unit) for i, x in enumerate(items))


@dataclass(frozen=True)
class GMSParams(FrictionParams):
    """Parameters of the smooth generalised Maxwell-slip model (N elements).

    Parameters
    ----------
    k : tuple of float
        Element stiffnesses k_i [N/m] (N·m/rad). Each > 0. Sequences are stored as tuples.
    alpha : tuple of float
        Element weights α_i [-]: the fraction of the Stribeck force s(v) element i carries
        at steady sliding. Each > 0, summing to 1 within :data:`ALPHA_SUM_TOL`.
    sigma1 : tuple of float or float
        Element micro-damping σ1_i [N·s/m] (N·m·s/rad), each >= 0; a single number is the
        same for every element. Stored as a tuple of N floats.
    sigma2 : float
        Viscous coefficient σ2 [N·s/m] (N·m·s/rad), >= 0.
    fc : float
        Coulomb level Fc [N] (N·m), > 0 (s(v) -> Fc at high speed and divides the rates).
    fs : float
        Static level Fs [N] (N·m), >= Fc.
    vs : float
        Stribeck velocity vs [m/s] (rad/s), > 0.
    delta : float
        Stribeck exponent δ [-], default 2. Must be > 0.

    Examples
    --------
    >>> p = GMSParams(k=[1e5, 2e4], alpha=[0.5, 0.5], sigma1=0.0, sigma2=0.4,
    ...               fc=1.0, fs=1.5, vs=1e-3)
    >>> p.n_elements, p.sigma1
    (2, (0.0, 0.0))
    >>> [round(x * 1e6, 3) for x in p.breakaway_deflections]  # α_i Fs / k_i in µm
    [7.5, 37.5]
    """

    label: ClassVar[str] = "GMS"

    k: tuple[float, ...]
    alpha: tuple[float, ...]
    sigma1: tuple[float, ...] | float
    sigma2: float
    fc: float
    fs: float
    vs: float
    delta: float = 2.0

    def __post_init__(self) -> None:
        k = _element_tuple("k", self.k, strict=True)
        alpha = _element_tuple("alpha", self.alpha, strict=True)
        if len(alpha) != len(k):
            raise ValueError(
                f"alpha has {len(alpha)} entries but k has {len(k)}: one per element"
            )
        total = math.fsum(alpha)
        if abs(total - 1.0) > ALPHA_SUM_TOL:
            raise ValueError(
                f"alpha must sum to 1 [-] (fractions of the Stribeck force) within "
                f"{ALPHA_SUM_TOL:g}, got sum {total!r}"
            )
        if isinstance(self.sigma1, numbers.Real) and not isinstance(self.sigma1, bool):
            s1 = (nonnegative("sigma1", self.sigma1, _FIELD_UNITS["sigma1"]),) * len(k)
        else:
            s1 = _element_tuple("sigma1", self.sigma1, strict=False)
            if len(s1) != len(k):
                raise ValueError(
                    f"sigma1 has {len(s1)} entries but k has {len(k)}: one per element "
                    "(or a single number for all)"
                )
        sigma2 = nonnegative("sigma2", self.sigma2, _FIELD_UNITS["sigma2"])
        fc = positive("fc", self.fc, _FIELD_UNITS["fc"])
        fs = positive("fs", self.fs, _FIELD_UNITS["fs"])
        vs = positive("vs", self.vs, _FIELD_UNITS["vs"])
        delta = positive("delta", self.delta, _FIELD_UNITS["delta"])
        if fs < fc:
            raise ValueError(f"fs must be >= fc [N]: got fs={fmt(fs)} < fc={fmt(fc)}")
        for name, val in (
            ("k", k), ("alpha", alpha), ("sigma1", s1), ("sigma2", sigma2),
            ("fc", fc), ("fs", fs), ("vs", vs), ("delta", delta),
        ):
            object.__setattr__(self, name, val)

    @property
    def n_elements(self) -> int:
        """Number of elements N."""
        return len(self.k)

    @property
    def breakaway_deflections(self) -> tuple[float, ...]:
        """Δ_i = α_i Fs / k_i [m]: element i's steady deflection at v -> 0."""
        return tuple(a * self.fs / k for a, k in zip(self.alpha, self.k, strict=True))


def gms_rhs(z: Any, v: Any, p: GMSParams) -> tuple[Any, Any]:
    """Element rates and friction force as CasADi expressions.

    Parameters
    ----------
    z : casadi SX/MX/DM or array_like
        Element deflections z_i [m] (rad), N entries.
    v : casadi SX/MX or float
        Sliding velocity [m/s] (rad/s).
    p : GMSParams
        Parameters.

    Returns
    -------
    (dz, F)
        dz_i/dt = v − |v| k_i z_i/(α_i s(v)) [m/s] (N-vector) and
        F = Σ(k_i z_i + σ1_i dz_i/dt) + σ2 v [N].
    """
    if not isinstance(z, (ca.SX, ca.MX)):
        z = ca.DM(np.asarray(z, dtype=float).reshape(-1))
    if isinstance(v, (ca.SX, ca.MX)):
        s = stribeck(v, p.fc, p.fs, p.vs, p.delta)
    else:
        v = float(v)
        s = float(stribeck(v, p.fc, p.fs, p.vs, p.delta))
    k = ca.DM(p.k)
    ratio = ca.DM([ki / ai for ki, ai in zip(p.k, p.alpha, strict=True)])
    dz = v - ca.fabs(v) * ratio * z / s
    force = ca.dot(k, z) + ca.dot(ca.DM(p.sigma1), dz) + p.sigma2 * v
    return dz, force


class GMS(FrictionModel):
    """Smooth generalised Maxwell-slip friction bound to a parameter set (module docstring).

    Parameters
    ----------
    params : GMSParams
        The parameter set.
    rtol, atol : float
        Tolerances of the adaptive integrator of the canonical experiments (element i is
        scaled by its break-away deflection α_i Fs/k_i, velocity by vs).

    Examples
    --------
    >>> f = GMS(GMSParams(k=[1e5, 2e4], alpha=[0.5, 0.5], sigma1=0.0, sigma2=0.4,
    ...                   fc=1.0, fs=1.5, vs=1e-3))
    >>> f.state_names, f.stiffness()
    (('z1', 'z2'), 120000.0)
    >>> round(float(f.steady_state(np.array([1.0]))[0]), 12)  # Fc + σ2 v at large v
    1.4
    """

    params: GMSParams

    kind = "gms"
    params_type = GMSParams

    @property
    def state_names(self) -> tuple[str, ...]:
        """``("z1", ..., "zN")``: element deflections [m]."""
        return tuple(f"z{i + 1}" for i in range(self.params.n_elements))

    def rhs(self, z: Any, v: Any) -> tuple[Any, Any]:
        """(dz/dt [m/s] (N-vector), F [N]) as CasADi expressions; see :func:`gms_rhs`."""
        return gms_rhs(z, v, self.params)

    def sides(self) -> tuple[StribeckSide, StribeckSide]:
        """Static terms (the same on both sides): Fc, Fs, vs, σ2."""
        p = self.params
        side = StribeckSide(fc=p.fc, fs=p.fs, vs=p.vs, sigma2=p.sigma2)
        return side, side

    def stribeck_exponent(self) -> float:
        """δ [-]."""
        return float(self.params.delta)

    def stribeck(self, v: ArrayLike) -> FloatArray:
        """s(v) = Fc + (Fs − Fc) exp(−|v/vs|^δ) [N] (numpy, elementwise)."""
        p = self.params
        return np.asarray(stribeck(np.asarray(v, dtype=float), p.fc, p.fs, p.vs, p.delta))

    def stiffness(self) -> float:
        """Σ k_i [N/m]: ∂F/∂x at rest (every element follows x, dz_i/dt = v)."""
        return float(math.fsum(self.params.k))

    def with_stiffness(self, stiffness: float) -> GMS:
        """GMS with every k_i scaled so that Σ k_i = ``stiffness`` [N/m] (the elements'
        breakaway distances α_i s(v)/k_i scale inversely)."""
        import dataclasses

        f = float(stiffness) / self.stiffness()
        return GMS(dataclasses.replace(self.params, k=tuple(k * f for k in self.params.k)),
                   rtol=self.rtol, atol=self.atol)

    def damping(self) -> float:
        """Σ σ1_i + σ2 [N·s/m]: ∂F/∂v at rest."""
        s1 = self.params.sigma1
        return float(math.fsum(s1 if isinstance(s1, tuple) else (s1,)) + self.params.sigma2)

    def sliding_rate(self, v: ArrayLike) -> FloatArray:
        """max_i k_i |v| / (α_i s(v)) [1/s]: the fastest element's lag rate (0 at v = 0).

        Each element is linear in its own state for v held, so this is exact everywhere.
        """
        p = self.params
        vv = np.asarray(v, dtype=float)
        ratio = max(k / a for k, a in zip(p.k, p.alpha, strict=True))
        return np.asarray(ratio * np.abs(vv) / self.stribeck(vv), dtype=float)

    def deflection_scale(self) -> FloatArray:
        """α_i Fs / k_i [m] per element: its steady deflection at v -> 0."""
        return np.array(self.params.breakaway_deflections, dtype=float)

    def observer_update(self, z: Any, v: Any, T: float) -> tuple[Any, Any]:
        """Exact solution over one sample of length T [s] for the velocity v [m/s] held.

        Element i obeys dz_i/dt = v − a_i z_i with a_i = k_i|v|/(α_i s(v)) constant, so
        z_i⁺ = z_i e^(−a_i T) + sgn(v) (α_i s(v)/k_i)(1 − e^(−a_i T)), stable for any T (the
        LuGre observer per element). Returns ``(z_next [m] (N-vector), F_hat [N])``, F̂
        evaluated with the state at the end of the sample.
        """
        p = self.params
        if not isinstance(z, (ca.SX, ca.MX)):
            z = ca.DM(np.asarray(z, dtype=float).reshape(-1))
        s = stribeck(v, p.fc, p.fs, p.vs, p.delta)
        if not isinstance(v, (ca.SX, ca.MX)):
            v, s = float(v), float(s)
        ratio = ca.DM([ki / ai for ki, ai in zip(p.k, p.alpha, strict=True)])
        a = ratio * ca.fabs(v) / s
        decay = ca.exp(-a * T)
        z_next = z * decay + ca.sign(v) * (s / ratio) * (1 - decay)
        dz = v - a * z_next
        f_hat = ca.dot(ca.DM(p.k), z_next) + ca.dot(ca.DM(p.sigma1), dz) + p.sigma2 * v
        return z_next, f_hat
