"""Dahl friction with shape exponent α: parameters and the :class:`FrictionModel` implementation.

Dahl (1968) models friction as a function of the *path* only (rate-independent). In the
sign-safe form (see Olsson et al. 1998)::

    dF/dx = sigma0 |1 - F/Fc sgn(v)|**alpha sgn(1 - F/Fc sgn(v))

With the state z [m] and F = sigma0 z (no viscous term) this is the ODE in time::

    dz/dt = v phi(u),   u = 1 - sigma0 z sgn(v) / Fc,   phi(u) = sgn(u) |u|**alpha

u is the distance to the steady state in units of Fc (u = 0 at F = Fc sgn(v); u in [0, 2]
while |F| <= Fc, a set the dynamics leave invariant). For α = 1 this is
dz/dt = v − σ0 |v| z / Fc (LuGre with g(v) = Fc, σ1 = σ2 = 0). The steady-state map is
F_ss(v) = Fc sgn(v). Every α has the slope σ0 at F = 0; a larger α makes it fall off faster
with F, and for α > 1 the approach to Fc is algebraic (Fc − F ∝ ξ^(−1/(α−1)) after a
displacement ξ) rather than exponential. α < 1 reaches Fc after a finite displacement,
Fc/((1 − α) σ0) from F = 0.

Closed forms used by the tests and by :meth:`Dahl.observer_update`: along monotone motion of
sign s from a turning point with u = u_r, with ξ = |x − x_r| and ξ̃ = σ0 ξ / Fc,
α = 1: u = u_r exp(−ξ̃); α ≠ 1: u^(1−α) = u_r^(1−α) − (1 − α) ξ̃ (clipped at 0 for α < 1),
and F = s Fc (1 − u).

Units are generic: z in m (rad for a screw), v in m/s (rad/s), F in N (N·m).

References
----------
P. R. Dahl, "A solid friction model", Tech. Rep. TOR-0158(3107-18)-1, The Aerospace
Corporation, El Segundo, CA, 1968.
P. R. Dahl, "Solid friction damping of mechanical vibrations", AIAA Journal 14(12),
1675-1682, 1976.
H. Olsson, K. J. Åström, C. Canudas de Wit, M. Gäfvert, P. Lischinsky, "Friction models and
friction compensation", European Journal of Control 4(3), 176-195, 1998.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any, ClassVar

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from smcdesign._core.validate import positive
from smcdesign.friction.base import FrictionModel, FrictionParams
from smcdesign.friction.stribeck import StribeckSide

__all__ = [
    "DahlParams",
    "Dahl",
    "dahl_rhs",
    "shape_power",
    "shape_slope_max",
    "held_velocity_decay",
    "SHAPE_BAND",
    "REFERENCE_MASS",
]

FloatArray = NDArray[np.float64]

#: Half-width of the band |u| < SHAPE_BAND in which φ(u) = sgn(u)|u|^α is replaced by its
#: secant u·SHAPE_BAND^(α−1) when α < 1 [-]. |u|^α has an infinite slope at u = 0 for α < 1
#: (non-Lipschitz right-hand side, no Jacobian for CVODES); the secant makes it Lipschitz with
#: constant SHAPE_BAND^(α−1). The steady state is unchanged (φ(0) = 0), and the force differs
#: from the unregularised model only while |F − Fc sgn(v)| < SHAPE_BAND·Fc.
SHAPE_BAND = 1e-6

#: Reference mass (inertia) [kg] (kg·m² for a screw) of :meth:`Dahl.sides`' placeholder
#: velocity Fc/sqrt(σ0·REFERENCE_MASS).
REFERENCE_MASS = 1.0

_FIELD_UNITS = {
    "sigma0": "N/m (N·m/rad for a screw)",
    "fc": "N",
    "alpha": "-",
}


@dataclass(frozen=True)
class DahlParams(FrictionParams):
    """Parameters of the Dahl friction model.

    Parameters
    ----------
    sigma0 : float
        Rest stiffness σ0 = dF/dx at F = 0 [N/m] (N·m/rad for a screw). Must be > 0.
    fc : float
        Coulomb level Fc [N] (N·m): the steady friction magnitude. Must be > 0.
    alpha : float
        Shape exponent α [-] of the stress-strain curve, default 1 (the common choice).
        Must be > 0.

    Examples
    --------
    >>> p = DahlParams(sigma0=1e5, fc=1.0)
    >>> p.alpha, p.presliding_range
    (1.0, 1e-05)
    """

    label: ClassVar[str] = "Dahl"

    sigma0: float
    fc: float
    alpha: float = 1.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            val = positive(f.name, getattr(self, f.name), _FIELD_UNITS[f.name])
            object.__setattr__(self, f.name, val)

    @property
    def presliding_range(self) -> float:
        """Fc/σ0 [m]: the deflection scale of the stress-strain curve."""
        return self.fc / self.sigma0


# ---------------------------------------------------------------------------------------
# CasADi expressions (shared with the GMS elements)
# ---------------------------------------------------------------------------------------
def shape_power(u: Any, alpha: float) -> Any:
    """φ(u) = sgn(u)|u|^α [-] without fractional powers of negative numbers (CasADi or float).

    α = 1 and α = 2 use the polynomial forms u and u|u|. For α < 1 the band
    |u| < :data:`SHAPE_BAND` uses the secant u·SHAPE_BAND^(α−1) (continuous, odd, Lipschitz;
    see :data:`SHAPE_BAND`), and the power is taken of max(|u|, SHAPE_BAND) so that neither the
    value nor the derivative ever evaluates 0^(α−1).

    Parameters
    ----------
    u : casadi SX/MX or float
        Normalised distance to the steady state [-].
    alpha : float
        Shape exponent α [-], > 0.
    """
    a = float(alpha)
    if a == 1.0:
        return u
    if a == 2.0:
        return u * ca.fabs(u)
    if a > 1.0:
        return ca.sign(u) * ca.fabs(u) ** a
    m = SHAPE_BAND
    au = ca.fabs(u)
    outer = ca.sign(u) * ca.fmax(au, m) ** a
    return ca.if_else(au >= m, outer, u * m ** (a - 1.0))


def shape_slope_max(alpha: float) -> float:
    """max of dφ/du over the invariant band u ∈ [0, 2] [-] (for the sliding rates).

    α ≥ 1: α·2^(α−1) (at u = 2, just after a reversal from the opposite steady level);
    α < 1: SHAPE_BAND^(α−1) (the secant slope of the regularisation at u = 0).
    """
    a = float(alpha)
    return a * 2.0 ** (a - 1.0) if a >= 1.0 else SHAPE_BAND ** (a - 1.0)


def held_velocity_decay(u0: Any, c: Any, T: float, alpha: float) -> Any:
    """Exact solution u(T) of du/dt = −c φ(u) (c ≥ 0 held) from u(0) = u0 (CasADi or float).

    α = 1: u0 exp(−cT); α > 1: u0 (1 + (α−1) c T |u0|^(α−1))^(−1/(α−1)) (algebraic decay,
    written without 0^(negative)); α < 1: sgn(u0) max(0, |u0|^(1−α) − (1−α) c T)^(1/(1−α))
    (reaches 0 in finite time). This is the unregularised φ; with α < 1 it differs from the
    regularised right-hand side only inside the band |u| < :data:`SHAPE_BAND`. Never overshoots
    0 and |u(T)| <= |u0|, for any T >= 0.

    Parameters
    ----------
    u0 : casadi SX/MX or float
        Initial normalised distance to the steady state [-].
    c : casadi SX/MX or float
        Rate σ0|v|/Fc [1/s] (per element for GMS), >= 0.
    T : float
        Duration [s].
    alpha : float
        Shape exponent α [-].
    """
    a = float(alpha)
    if a == 1.0:
        return u0 * ca.exp(-c * T)
    if a > 1.0:
        return u0 * (1.0 + (a - 1.0) * c * T * ca.fabs(u0) ** (a - 1.0)) ** (-1.0 / (a - 1.0))
    base = ca.fmax(0.0, ca.fabs(u0) ** (1.0 - a) - (1.0 - a) * c * T)
    return ca.sign(u0) * base ** (1.0 / (1.0 - a))


def dahl_rhs(z: Any, v: Any, p: DahlParams) -> tuple[Any, Any]:
    """Dahl state rate and friction force as CasADi expressions (or floats).

    Parameters
    ----------
    z : casadi SX/MX or float
        State z = F/σ0 [m] (rad).
    v : casadi SX/MX or float
        Sliding velocity [m/s] (rad/s).
    p : DahlParams
        Parameters.

    Returns
    -------
    (dz, F)
        dz/dt = v φ(1 − σ0 z sgn(v)/Fc) [m/s] and F = σ0 z [N]. dz/dt is continuous in v
        (it is 0 at v = 0 from both sides) and, for α >= 1, Lipschitz in z.
    """
    s0, fc = p.sigma0, p.fc
    if p.alpha == 1.0:
        dz = v - ca.fabs(v) * s0 * z / fc
    else:
        dz = v * shape_power(1.0 - ca.sign(v) * s0 * z / fc, p.alpha)
    return dz, s0 * z


# ---------------------------------------------------------------------------------------
# the model object
# ---------------------------------------------------------------------------------------
class Dahl(FrictionModel):
    """Dahl friction model bound to a parameter set (see the module docstring).

    Parameters
    ----------
    params : DahlParams
        The parameter set.
    rtol, atol : float
        Tolerances of the adaptive integrator of the canonical experiments (z is scaled by
        Fc/σ0, velocity by :meth:`velocity_scale`).

    Examples
    --------
    >>> f = Dahl(DahlParams(sigma0=1e5, fc=1.0, alpha=2.0))
    >>> f.steady_state(np.array([-1e-3, 0.0, 1e-3])).tolist()
    [-1.0, 0.0, 1.0]
    """

    params: DahlParams

    kind = "dahl"
    params_type = DahlParams

    @property
    def state_names(self) -> tuple[str, ...]:
        """One state ``("z",)`` [m], F = σ0 z."""
        return ("z",)

    def parameter_vector(self) -> FloatArray:
        """``[σ0, Fc]`` (α is structural: :meth:`parametric_key`)."""
        return np.array([self.params.sigma0, self.params.fc], dtype=float)

    def parametric_key(self) -> tuple[Any, ...]:
        """``("dahl", 1, α)``."""
        return (self.kind, 1, float(self.params.alpha))

    def parametric_rhs(self, z: Any, v: Any, p: Any) -> tuple[Any, Any]:
        """:func:`dahl_rhs` with σ0 = ``p[0]``, Fc = ``p[1]``."""
        zz = z[0] if isinstance(z, (ca.SX, ca.MX)) and z.numel() == 1 else z
        return dahl_rhs(zz, v, SimpleNamespace(sigma0=p[0], fc=p[1],  # type: ignore[arg-type]
                                               alpha=float(self.params.alpha)))

    def rhs(self, z: Any, v: Any) -> tuple[Any, Any]:
        """(dz/dt [m/s], F [N]) as CasADi expressions (or floats); see :func:`dahl_rhs`."""
        zz = z[0] if isinstance(z, (ca.SX, ca.MX)) and z.numel() == 1 else z
        return dahl_rhs(zz, v, self.params)

    def sides(self) -> tuple[StribeckSide, StribeckSide]:
        """Static terms: Fs = Fc, σ2 = 0, and a placeholder Stribeck velocity (both sides).

        The steady map Fc·sgn(v) has no velocity scale (Dahl friction is rate-independent), so
        ``vs`` never changes it (Fs = Fc). It is what :meth:`velocity_scale` returns, and the
        canonical mass experiment scales the velocity state by it, so it is set to a
        characteristic velocity of the contact: vs = Fc/sqrt(σ0·M) with M =
        :data:`REFERENCE_MASS` = 1 kg, the peak speed of a unit mass released on the Dahl
        spring at F = Fc (energy Fc²/(2σ0) = M v²/2), i.e. the presliding range Fc/σ0 times
        the presliding natural frequency sqrt(σ0/M) [m/s]. For the classic σ0 = 1e5 N/m,
        Fc = 1 N it is 3.2e-3 m/s, the order of the LuGre Stribeck velocities.
        """
        p = self.params
        vs = p.fc / math.sqrt(p.sigma0 * REFERENCE_MASS)
        side = StribeckSide(fc=p.fc, fs=p.fc, vs=vs, sigma2=0.0)
        return side, side

    def stiffness(self) -> float:
        """σ0 [N/m]: dF/dx = σ0 φ(u) at rest and unloaded (F = 0, u = 1, φ(1) = 1), any α."""
        return float(self.params.sigma0)

    def with_stiffness(self, stiffness: float) -> Dahl:
        """Dahl with σ0 = ``stiffness`` [N/m]."""
        return Dahl(dataclasses.replace(self.params, sigma0=float(stiffness)),
                    rtol=self.rtol, atol=self.atol)

    def damping(self) -> float:
        """0 [N·s/m]: the Dahl model has no rate-dependent term."""
        return 0.0

    def sliding_rate(self, v: ArrayLike) -> FloatArray:
        """Fastest linearised rate |∂ż/∂z| [1/s] of the state while sliding at velocity v.

        ∂ż/∂z = −(σ0|v|/Fc) φ'(u). At the steady state (u = 0) φ'(0) is 1 for α = 1, 0 for
        α > 1 (algebraic, not exponential, approach) and infinite for α < 1, so the
        steady-state linearisation is only meaningful for α = 1. What an explicit integrator
        must resolve is the largest rate over the states reachable with |F| <= Fc
        (u ∈ [0, 2]), which is returned::

            α = 1 : σ0 |v| / Fc                   (the same everywhere)
            α > 1 : α 2^(α−1) σ0 |v| / Fc          (at u = 2, just after a reversal)
            α < 1 : SHAPE_BAND^(α−1) σ0 |v| / Fc   (the bound the regularisation imposes)

        The α < 1 value is the exact bound of the implemented right-hand side (see
        :data:`SHAPE_BAND`); the unregularised model has no finite bound. 0 at v = 0.
        """
        p = self.params
        vv = np.asarray(v, dtype=float)
        return np.asarray(shape_slope_max(p.alpha) * p.sigma0 * np.abs(vv) / p.fc, dtype=float)

    def observer_update(self, z: Any, v: Any, T: float) -> tuple[Any, Any]:
        """Exact solution over one sample of length T [s] with the velocity v [m/s] held.

        With u = 1 − σ0 z sgn(v)/Fc and c = σ0|v|/Fc, du/dt = −c φ(u) is solved in closed
        form (:func:`held_velocity_decay`); for α = 1 this is the exponential of the LuGre
        observer with g = Fc: z⁺ = z e^(−cT) + sgn(v) (Fc/σ0)(1 − e^(−cT)). Stable and
        non-overshooting for any T. (The base class's linearly implicit Euler step would be
        stable and monotone for α >= 1, where u⁺/u = (1 + (α−1)b)/(1 + αb) ∈ (0, 1) with
        b = cT|u|^(α−1), but for α < 1/2 that ratio tends to (α−1)/α < −1 near u = 0 and the
        estimate would oscillate about the steady state.)

        Returns ``(z_next [m], F_hat [N])`` with F̂ = σ0 z_next.
        """
        p = self.params
        s = ca.sign(v)
        c = p.sigma0 * ca.fabs(v) / p.fc
        u0 = 1.0 - s * p.sigma0 * z / p.fc
        u1 = held_velocity_decay(u0, c, T, p.alpha)
        # z = s (Fc/σ0)(1 − u) for v != 0; written as an increment so that v = 0 keeps z
        z_next = z + s * (p.fc / p.sigma0) * (u0 - u1)
        return z_next, p.sigma0 * z_next
