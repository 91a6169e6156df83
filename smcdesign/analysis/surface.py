"""Error dynamics on the λ-surface and the reaching phase of the sliding mode loop.

The first two layers of the analysis, from the ideal sliding motion towards the sampled-data
loop of :mod:`smcdesign.analysis.loops`:

1. **Error dynamics on the λ-surface** (:func:`error_dynamics`). With σ = S/Ĵ = ė + 2λe + λ²∫e
   (paper eq. 5) the error is a filtered copy of the surface value,
   E(s) = s/(s+λ)² Σ(s), so on S ≡ 0 it obeys ë + 2λė + λ²e = 0 (eq. 18): characteristic
   polynomial s² + 2λs + λ², a double pole at −λ. Under the equivalent control alone
   (eq. 7, K = 0, exact model) a torque disturbance d gives Jσ̇ = −d, hence
   E(s)/D(s) = −1/(Ĵ (s+λ)²); with the boundary-layer gain p_r = K/(Ĵφ) it becomes
   E(s)/D(s) = −s/(Ĵ (s+λ)² (s+p_r)).
2. **Reaching dynamics** (:func:`reaching_dynamics`). Ṡ = Δ − K sgn(S), Δ = J̃θ̈ + F̃, so
   with K ≥ sup|Δ| + η: S Ṡ ≤ −η|S| and S reaches 0 within |S(0)|/η. With a boundary layer
   the surface enters |S| ≤ Ĵφ, then decays with rate p_r to |S| ≤ Ĵφ sup|Δ|/K; the error
   is then bounded by |e| ≤ 2 σ_max/(e λ) (the L1 norm of s/(s+λ)²) and |∫e| ≤ σ_max/λ².

Units: torque N·m, angle rad, time s. Gains K, η, Δ are in N·m in this module unless the
name ends in ``_V``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import control
import numpy as np
from numpy.typing import ArrayLike

from smcdesign._core.validate import positive, real
from smcdesign.analysis.lti import ComplexArray, FloatArray, _json, _pairs

__all__ = [
    "ErrorDynamics",
    "error_dynamics",
    "ReachingAnalysis",
    "reaching_dynamics",
    "SETTLING_2PCT",
]

#: λ·t at which (1 + λt) e^{−λt} = 0.02: 2 % settling of a critically damped double pole.
SETTLING_2PCT = 5.833921701917391


@dataclass(frozen=True)
class ErrorDynamics:
    """Error dynamics on (and near) the surface S = Ĵ (ė + 2λe + λ²∫e).

    Attributes
    ----------
    lam : float
        λ [1/s].
    j_hat : float
        Ĵ [kg·m²].
    reaching_pole : float or None
        p_r = K/(Ĵφ) [1/s] of the boundary layer, or None (ideal sliding / K = 0).
    characteristic_polynomial : ndarray
        [1, 2λ, λ²] (eq. 18).
    poles : ndarray of complex
        Roots of the characteristic polynomial: −λ (twice).
    surface_to_error : control.TransferFunction
        E(s)/Σ(s) = s/(s+λ)², σ = S/Ĵ [rad/s → rad].
    surface_to_error_integral : control.TransferFunction
        (∫e)(s)/Σ(s) = 1/(s+λ)².
    disturbance_to_error : control.TransferFunction
        E(s)/D(s) = −1/(Ĵ (s+λ)²) under the equivalent control (K = 0) with an exact model
        [rad/(N·m)]: the surface integrates the disturbance, Ĵσ̇ = −d.
    disturbance_to_error_bl : control.TransferFunction or None
        E(s)/D(s) = −s/(Ĵ (s+λ)² (s+p_r)) with the boundary-layer term (integral action:
        zero steady-state error for a constant disturbance).
    """

    lam: float
    j_hat: float
    reaching_pole: float | None
    characteristic_polynomial: FloatArray
    poles: ComplexArray
    surface_to_error: Any
    surface_to_error_integral: Any
    disturbance_to_error: Any
    disturbance_to_error_bl: Any

    @property
    def settling_time_2pct(self) -> float:
        """2 % settling time [s] of the double pole: (1+λt)e^{−λt} = 0.02 at λt ≈ 5.834."""
        return SETTLING_2PCT / self.lam

    def disturbance_step(
        self, t: ArrayLike, amplitude: float = 1.0, *, boundary_layer: bool = False
    ) -> tuple[FloatArray, FloatArray]:
        """Error e(t) [rad] after a torque step ``amplitude`` [N·m] (``control.step_response``).

        Without the boundary layer the closed form is
        e(t) = −(d/(Ĵλ²)) (1 − (1+λt) e^{−λt}).
        """
        sys = self.disturbance_to_error_bl if boundary_layer else self.disturbance_to_error
        if sys is None:
            raise ValueError("no boundary-layer transfer function: reaching_pole was not given")
        tt = np.asarray(t, dtype=float)
        resp = control.step_response(sys, T=tt)
        return np.asarray(resp.time), amplitude * np.asarray(resp.outputs).ravel()

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe summary (transfer functions as numerator/denominator coefficients)."""

        def tf_dict(sys: Any) -> dict[str, list[float]] | None:
            if sys is None:
                return None
            num = np.asarray(sys.num[0][0], float)
            den = np.asarray(sys.den[0][0], float)
            return {"num": num.tolist(), "den": den.tolist()}

        return {
            "lambda": self.lam,
            "j_hat_kg_m2": self.j_hat,
            "reaching_pole_per_s": self.reaching_pole,
            "characteristic_polynomial": self.characteristic_polynomial.tolist(),
            "poles": _pairs(self.poles),
            "natural_frequency_rad_s": self.lam,
            "damping_ratio": 1.0,
            "settling_time_2pct_s": self.settling_time_2pct,
            "surface_to_error": tf_dict(self.surface_to_error),
            "disturbance_to_error": tf_dict(self.disturbance_to_error),
            "disturbance_to_error_dc_rad_per_Nm": -1.0 / (self.j_hat * self.lam**2),
            "disturbance_to_error_bl": tf_dict(self.disturbance_to_error_bl),
        }


def error_dynamics(lam: float, j_hat: float, reaching_pole: float | None = None) -> ErrorDynamics:
    """Transfer functions of the error on the λ-surface (see module docstring, item 1).

    Parameters
    ----------
    lam : float
        Surface weight λ [1/s] (> 0).
    j_hat : float
        Nominal inertia Ĵ [kg·m²] (> 0); the plant is taken equal to it.
    reaching_pole : float, optional
        Boundary-layer rate p_r = K/(Ĵφ) [1/s] (> 0) for the disturbance response with the
        switching term linearised.

    Examples
    --------
    >>> ed = error_dynamics(100.0, 1e-4)
    >>> ed.characteristic_polynomial.tolist()
    [1.0, 200.0, 10000.0]
    """
    lam = positive("lam", lam, "1/s")
    j_hat = positive("j_hat", j_hat, "kg·m²")
    charpoly = np.array([1.0, 2.0 * lam, lam**2])
    den = control.tf([1.0], charpoly)
    s2e = control.tf([1.0, 0.0], charpoly)
    d2e = control.tf([-1.0 / j_hat], charpoly)
    d2e_bl = None
    if reaching_pole is not None:
        pr = positive("reaching_pole", reaching_pole, "1/s")
        d2e_bl = control.tf([-1.0 / j_hat, 0.0], np.polymul(charpoly, [1.0, pr]))
    return ErrorDynamics(
        lam=lam,
        j_hat=j_hat,
        reaching_pole=None if reaching_pole is None else float(reaching_pole),
        characteristic_polynomial=charpoly,
        poles=np.roots(charpoly).astype(complex),
        surface_to_error=s2e,
        surface_to_error_integral=den,
        disturbance_to_error=d2e,
        disturbance_to_error_bl=d2e_bl,
    )


# ---------------------------------------------------------------------------------------
# 2. reaching dynamics
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ReachingAnalysis:
    """Reaching phase of Ṡ = Δ − K sgn(S) (or − K sat(S/(Ĵφ))), |Δ| ≤ Δ_max.

    All torques in N·m, S in N·m·s.

    Attributes
    ----------
    S0 : float
        Initial surface value |S(0)| [N·m·s].
    K, eta, delta_max : float
        Switching gain, margin η and uncertainty bound sup|J̃θ̈ + F̃| [N·m].
    lam, j_hat, phi : float
        λ [1/s], Ĵ [kg·m²], boundary-layer width φ [rad/s] (0 = sign).
    """

    S0: float
    K: float
    eta: float
    delta_max: float
    lam: float
    j_hat: float
    phi: float

    @property
    def sliding_condition(self) -> bool:
        """K ≥ Δ_max + η: then S Ṡ ≤ −η|S| outside the layer (paper eq. 13)."""
        return self.K >= self.delta_max + self.eta - 1e-15 * max(1.0, self.K)

    @property
    def approach_rate(self) -> float:
        """Guaranteed decrease rate of |S| outside the layer, K − Δ_max [N·m]."""
        return self.K - self.delta_max

    @property
    def reaching_time_bound(self) -> float:
        """|S(0)|/η [s]: the paper's reaching-time bound (inf if η = 0 or not sliding)."""
        if not self.sliding_condition or self.eta <= 0:
            return math.inf
        return abs(self.S0) / self.eta

    @property
    def reaching_time_tight(self) -> float:
        """|S(0)|/(K − Δ_max) [s] ≤ :attr:`reaching_time_bound`."""
        rate = self.approach_rate
        return abs(self.S0) / rate if rate > 0 else math.inf

    @property
    def layer_width(self) -> float:
        """Half-width of the boundary layer in S units, Ĵφ [N·m·s]."""
        return self.j_hat * self.phi

    @property
    def layer_entry_time(self) -> float:
        """Time bound to enter |S| ≤ Ĵφ, (|S(0)| − Ĵφ)₊/(K − Δ_max) [s]."""
        rate = self.approach_rate
        excess = max(abs(self.S0) - self.layer_width, 0.0)
        if excess == 0:
            return 0.0
        return excess / rate if rate > 0 else math.inf

    @property
    def reaching_pole(self) -> float | None:
        """p_r = K/(Ĵφ) [1/s], the linear decay rate inside the layer (None for φ = 0)."""
        return self.K / self.layer_width if self.phi > 0 else None

    @property
    def ultimate_surface(self) -> float:
        """Ultimate bound on |S|: Ĵφ min(1, Δ_max/K) [N·m·s] (0 for ideal sliding)."""
        if self.phi == 0:
            return 0.0
        return self.layer_width * min(1.0, self.delta_max / self.K)

    @property
    def ultimate_error(self) -> float:
        """Ultimate bound on |e|: 2 σ_max/(e λ) [rad] with σ_max = :attr:`ultimate_surface`/Ĵ."""
        return 2.0 * (self.ultimate_surface / self.j_hat) / (math.e * self.lam)

    @property
    def ultimate_error_integral(self) -> float:
        """Ultimate bound on |∫e|: σ_max/λ² [rad·s]."""
        return (self.ultimate_surface / self.j_hat) / self.lam**2

    def surface_bound(self, t: ArrayLike) -> FloatArray:
        """Worst-case envelope of |S(t)| [N·m·s] over all |Δ(t)| ≤ Δ_max.

        Linear decrease at rate K − Δ_max down to the layer, then exponential approach
        (rate p_r) to :attr:`ultimate_surface`.
        """
        tt = np.asarray(t, dtype=float)
        rate = self.approach_rate
        s0 = abs(self.S0)
        lin = np.maximum(s0 - max(rate, 0.0) * tt, 0.0) if rate > 0 else np.full_like(tt, s0)
        if self.phi == 0:
            return lin
        w = self.layer_width
        s_ult = self.ultimate_surface
        t1 = self.layer_entry_time
        start = min(s0, w)
        pr = self.K / w
        inside = s_ult + max(start - s_ult, 0.0) * np.exp(-pr * np.maximum(tt - t1, 0.0))
        inside = np.maximum(inside, np.minimum(start, s_ult))
        return np.where(tt < t1, np.maximum(lin, w), np.minimum(inside, np.maximum(lin, w)))

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe summary."""
        return {
            "S0_Nms": self.S0,
            "K_Nm": self.K,
            "eta_Nm": self.eta,
            "delta_max_Nm": self.delta_max,
            "phi_rad_s": self.phi,
            "sliding_condition": self.sliding_condition,
            "reaching_time_bound_s": _json(self.reaching_time_bound),
            "reaching_time_tight_s": _json(self.reaching_time_tight),
            "layer_entry_time_s": _json(self.layer_entry_time),
            "reaching_pole_per_s": self.reaching_pole,
            "ultimate_surface_Nms": self.ultimate_surface,
            "ultimate_error_rad": self.ultimate_error,
            "ultimate_error_integral_rad_s": self.ultimate_error_integral,
        }


def reaching_dynamics(
    S0: float,
    K: float,
    eta: float,
    delta_max: float,
    *,
    lam: float,
    j_hat: float,
    phi: float = 0.0,
) -> ReachingAnalysis:
    """Reaching-phase bounds (module docstring, item 2). Torques in N·m, S0 in N·m·s."""
    for name, val, unit in (
        ("S0", S0, "N·m·s"),
        ("K", K, "N·m"),
        ("eta", eta, "N·m"),
        ("delta_max", delta_max, "N·m"),
        ("phi", phi, "rad/s"),
    ):
        real(name, val, unit, minimum=None if name == "S0" else 0.0)
    if phi > 0 and K <= 0:
        raise ValueError(f"K must be > 0 [N·m] with a boundary layer, got {K!r}")
    return ReachingAnalysis(
        S0=float(S0),
        K=float(K),
        eta=float(eta),
        delta_max=float(delta_max),
        lam=positive("lam", lam, "1/s"),
        j_hat=positive("j_hat", j_hat, "kg·m²"),
        phi=float(phi),
    )
