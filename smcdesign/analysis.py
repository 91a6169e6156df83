"""Linearised analysis of the sliding mode loop with python-control.

Four layers, from the ideal sliding motion to the sampled-data loop of the testbed:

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
3. **Boundary-layer linearisation with the two-mass plant** (:func:`boundary_layer_loop`).
   Inside the layer sgn(S) → S/(Ĵφ) and in presliding the friction is F ≈ σ0 θ + (σ1+σ2) θ̇,
   F̂ ≈ σ̂0 θ_m + (σ̂1+σ̂2) θ̇_m, so the controller is linear (θ_m = x2/l_p, ideal derivative):

       u = −k_p θ_m − k_d θ̇_m − k_i ∫θ_m + (reference terms),
       k_p = Ĵλ² + 2λ g − σ̂0,  k_d = 2λĴ + g − (σ̂1+σ̂2),  k_i = λ² g,  g = K/φ.

   The plant is the CasADi two-mass model linearised at rest (:func:`presliding_plant`).
   Loop gain at the plant input, gain/phase margins (``control.stability_margins``),
   sensitivity peak, closed-loop bandwidth and the damping the loop gives the flexure mode.
4. **Sampled-data loop** (:func:`discrete_loop`): the plant sampled with ZOH at T
   (``control.sample_system``) in series with the computation delay z⁻ᵈ, closed by the
   *actual* CasADi controller step linearised (:func:`linearize_controller`: Kalman filter,
   first differences, friction observer, integral of e — everything the C code runs).
   Discrete closed-loop poles, margins, and maps over a (λ, φ) grid (:func:`stability_map`).

Units: torque N·m, angle rad, time s, slide position m, command V. Gains K, η, Δ are in N·m
in this module unless the name ends in ``_V``.

The variable gain K = |u − u_m| + η (eqs. 12–16) multiplies sat(S/(Ĵφ)); for small signals
|u − u_m|·sat(·) is of second order, so the small-signal controller is the fixed-gain one with
K = η. Design analyses freeze K at a chosen value (:func:`frozen_gain`), typically the
fixed-K equivalent of :func:`smcdesign.design.switching_gain_bound`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import control
import numpy as np
import scipy.linalg
import scipy.optimize
from numpy.typing import ArrayLike, NDArray

from smcdesign._validate import positive, real
from smcdesign.controllers.base import DiscreteController
from smcdesign.controllers.smc import SlidingModeController, SMCParams
from smcdesign.plant import PlantModel

__all__ = [
    "ErrorDynamics",
    "error_dynamics",
    "ReachingAnalysis",
    "reaching_dynamics",
    "Margins",
    "loop_margins",
    "frequency_response",
    "presliding_plant",
    "balance",
    "frozen_gain",
    "LinearController",
    "linearize_controller",
    "BoundaryLayerLoop",
    "boundary_layer_loop",
    "DiscreteLoop",
    "discrete_loop",
    "StabilityMap",
    "stability_map",
    "SETTLING_2PCT",
]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

#: λ·t at which (1 + λt) e^{−λt} = 0.02: 2 % settling of a critically damped double pole.
SETTLING_2PCT = 5.833921701917391

#: Velocity [rad/s] of the operating point at which the controller step is differentiated.
#: The LuGre observer contains |v| and sign(v); CasADi differentiates them to 0 at v = 0,
#: which would drop the observer's presliding integration ẑ ← ẑ + T v. Just off zero the
#: derivative is the presliding limit up to a relative error σ0 ε T / g ≈ 1e-10.
_LINEARIZATION_VELOCITY = 1e-9


def _json(x: float) -> float | None:
    """Float for JSON: NaN and ±inf become None."""
    return float(x) if math.isfinite(x) else None


def _pairs(z: ArrayLike) -> list[list[float]]:
    """Complex numbers as [re, im] pairs."""
    return [[float(np.real(v)), float(np.imag(v))] for v in np.asarray(z).ravel()]


# ---------------------------------------------------------------------------------------
# 1. error dynamics on the surface
# ---------------------------------------------------------------------------------------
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


# ---------------------------------------------------------------------------------------
# frequency responses and margins
# ---------------------------------------------------------------------------------------
def balance(sys: Any) -> tuple[Any, FloatArray]:
    """Diagonal state scaling of a state-space system (``scipy.linalg.matrix_balance``).

    Returns ``(sys_b, d)`` with A_b = D⁻¹ A D, B_b = D⁻¹ B, C_b = C D, D = diag(d); the
    input-output behaviour is unchanged. The models mix metres and radians (l_p ≈ 8e-4), so
    the raw matrices span many decades; the scaled ones are what the eigenvalue,
    frequency-response and LMI computations use.
    """
    A = np.asarray(sys.A, float)
    if A.size == 0:
        return sys, np.ones(0)
    _, (d, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    d = np.asarray(d, float)
    Ab = A * d[None, :] / d[:, None]
    Bb = np.asarray(sys.B, float) / d[:, None]
    Cb = np.asarray(sys.C, float) * d[None, :]
    out = control.ss(
        Ab,
        Bb,
        Cb,
        np.asarray(sys.D, float),
        dt=sys.dt,
        inputs=sys.input_labels,
        outputs=sys.output_labels,
        states=sys.state_labels,
        name=sys.name,
    )
    return out, d


def _ss_response(sb: Any, x: ComplexArray) -> ComplexArray:
    """C (xI − A)⁻¹ B + D of a SISO state-space system at the points ``x``."""
    A = np.asarray(sb.A, complex)
    n = A.shape[0]
    Dm = complex(np.asarray(sb.D)[0, 0])
    if n == 0:
        return np.full(x.shape, Dm)
    Bm = np.asarray(sb.B, complex)[:, :1]
    Cm = np.asarray(sb.C, complex)[:1, :]
    M = x[:, None, None] * np.eye(n)[None, :, :] - A[None, :, :]
    sol = np.linalg.solve(M, np.broadcast_to(Bm, (x.size, n, 1)))
    return np.asarray((Cm[None, :, :] @ sol)[:, 0, 0] + Dm)


def _is_discrete(sys: Any) -> bool:
    return getattr(sys, "dt", None) not in (None, 0, False)


def frequency_response(sys: Any, omega: ArrayLike) -> ComplexArray:
    """Complex SISO response at ``omega`` [rad/s] (s = jω, or z = e^{jωT} if discrete).

    State-space systems are balanced and evaluated as C (xI − A)⁻¹ B + D by a batched linear
    solve (well conditioned where polynomial coefficients would not be); transfer functions
    are evaluated by python-control.
    """
    w = np.atleast_1d(np.asarray(omega, dtype=float))
    x = np.exp(1j * w * sys.dt) if _is_discrete(sys) else 1j * w
    if isinstance(sys, control.StateSpace):
        return _ss_response(balance(sys)[0], x)
    return np.asarray(sys(x, warn_infinite=False), complex).ravel()


@dataclass(frozen=True)
class Margins:
    """Classical stability margins of a SISO loop gain L (negative feedback).

    Attributes
    ----------
    gain_margin : float
        Factor by which the loop gain may change at the phase crossover (inf: none). The
        crossing with |log GM| smallest is reported (as ``control.stability_margins``).
    phase_margin_deg : float
        Phase margin [deg] at the gain crossover with the smallest |PM| (inf: no crossover).
    gain_crossover : float
        |L| = 1 frequency [rad/s] (nan: none).
    phase_crossover : float
        ∠L = −180° frequency [rad/s] (nan: none).
    stability_margin : float
        min_ω |1 + L(jω)| (the Nyquist distance to −1).
    stability_margin_frequency : float
        Frequency of that minimum [rad/s].
    bandwidth : float
        Closed-loop bandwidth [rad/s]: first frequency where |L/(1+L)| falls 3 dB below its
        zero-frequency value (nan if not found on the grid).
    """

    gain_margin: float
    phase_margin_deg: float
    gain_crossover: float
    phase_crossover: float
    stability_margin: float
    stability_margin_frequency: float
    bandwidth: float

    @property
    def gain_margin_db(self) -> float:
        """20 log10(GM) [dB]."""
        return 20.0 * math.log10(self.gain_margin) if self.gain_margin > 0 else -math.inf

    @property
    def sensitivity_peak(self) -> float:
        """M_s = max |1/(1+L)| = 1/stability_margin."""
        return 1.0 / self.stability_margin if self.stability_margin > 0 else math.inf

    @property
    def sensitivity_peak_db(self) -> float:
        """20 log10(M_s) [dB]."""
        return 20.0 * math.log10(self.sensitivity_peak)

    @property
    def delay_margin(self) -> float:
        """Extra loop delay that consumes the phase margin, PM/ω_c [s]."""
        if not (math.isfinite(self.phase_margin_deg) and math.isfinite(self.gain_crossover)):
            return math.inf
        return math.radians(self.phase_margin_deg) / self.gain_crossover

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dict (non-finite values → None)."""
        return {
            "gain_margin": _json(self.gain_margin),
            "gain_margin_db": _json(self.gain_margin_db),
            "phase_margin_deg": _json(self.phase_margin_deg),
            "gain_crossover_rad_s": _json(self.gain_crossover),
            "phase_crossover_rad_s": _json(self.phase_crossover),
            "stability_margin": _json(self.stability_margin),
            "sensitivity_peak": _json(self.sensitivity_peak),
            "sensitivity_peak_db": _json(self.sensitivity_peak_db),
            "stability_margin_frequency_rad_s": _json(self.stability_margin_frequency),
            "bandwidth_rad_s": _json(self.bandwidth),
            "bandwidth_hz": _json(self.bandwidth / (2 * math.pi)),
            "delay_margin_s": _json(self.delay_margin),
        }


def _default_grid(sys: Any, n: int) -> FloatArray:
    """Log grid around the poles, refined near lightly damped poles (|ζ| < 0.2)."""
    poles = np.asarray(control.poles(sys), complex)
    if _is_discrete(sys):
        w_hi = math.pi / sys.dt * (1.0 - 1e-9)
        w_lo = w_hi * 1e-6
        nz = poles[np.abs(poles) > 1e-12]
        sp = np.log(nz) / sys.dt
    else:
        sp = poles
        mags = np.abs(sp[np.abs(sp) > 1e-9])
        if mags.size == 0:
            mags = np.array([1.0])
        w_lo, w_hi = max(mags.min(), 1e-6) * 1e-3, mags.max() * 1e2
    grid = [np.geomspace(w_lo, w_hi, n)]
    for p in sp:
        wn = abs(p)
        if p.imag <= 0 or wn == 0 or not (w_lo < wn < w_hi):
            continue
        zeta = -p.real / wn
        if abs(zeta) < 0.2:
            half = max(abs(zeta), 1e-4) * wn
            grid.append(p.imag + half * np.linspace(-8.0, 8.0, 81))
    w = np.unique(np.concatenate(grid))
    return w[(w >= w_lo) & (w <= w_hi)]


def loop_margins(
    loop: Any,
    omega: ArrayLike | None = None,
    *,
    n_points: int = 800,
    dt: float | None = None,
) -> Margins:
    """Gain, phase and stability margins and closed-loop bandwidth of a SISO loop gain.

    The crossings are located by ``control.stability_margins`` on a dense frequency-response
    data set (``(mag, phase, omega)``; polynomial root finding is ill conditioned for the
    high-order, badly scaled models here) and then polished with Brent's method on the exact
    response.

    Parameters
    ----------
    loop : control LTI system or callable
        L(s) / L(z), or a function ω ↦ L(jω) (e.g. a loop with an exact delay e^{−jωτ}).
    omega : array_like, optional
        Frequency grid [rad/s] (default: log grid around the poles; up to π/T if discrete).
    n_points : int
        Size of the default log grid (refined near lightly damped poles).
    dt : float, optional
        Sample time if ``loop`` is a callable of a discrete loop (limits the grid to π/T).
    """
    if callable(loop) and not isinstance(loop, control.LTI):
        resp_fn: Callable[[FloatArray], ComplexArray] = lambda w: np.asarray(  # noqa: E731
            loop(np.asarray(w, float)), complex
        )
        if omega is None:
            if dt:
                w_hi = math.pi / dt * (1.0 - 1e-9)
                omega = np.geomspace(w_hi * 1e-6, w_hi, n_points)
            else:
                omega = np.geomspace(1e-3, 1e4, n_points)
        nyquist = math.pi / dt if dt else None
    else:
        sys = loop
        if not (sys.ninputs == 1 and sys.noutputs == 1):
            raise ValueError("loop_margins needs a SISO loop gain")
        if isinstance(sys, control.StateSpace):
            sb = balance(sys)[0]
            if _is_discrete(sys):
                resp_fn = lambda w: _ss_response(  # noqa: E731
                    sb, np.exp(1j * w * sys.dt).astype(complex))
            else:
                resp_fn = lambda w: _ss_response(sb, (1j * w).astype(complex))  # noqa: E731
        else:
            resp_fn = lambda w: frequency_response(sys, w)  # noqa: E731
        if omega is None:
            omega = _default_grid(sys, n_points)
        nyquist = math.pi / sys.dt if _is_discrete(sys) else None
    w = np.asarray(omega, float)
    if w.ndim != 1 or w.size < 10 or np.any(np.diff(w) <= 0) or w[0] <= 0:
        raise ValueError("omega must be an increasing 1-D grid of > 10 positive frequencies")
    L = resp_fn(w)
    mag = np.abs(L)
    phase = np.unwrap(np.angle(L)) * 180.0 / math.pi
    gm_all, pm_all, sm_all, wpc_all, wgc_all, wms_all = control.stability_margins(
        (mag, phase, w), returnall=True
    )

    def polish_root(fn: Callable[[float], float], w0: float) -> float:
        i = int(np.clip(np.searchsorted(w, w0), 1, w.size - 1))
        lo, hi = w[max(i - 2, 0)], w[min(i + 1, w.size - 1)]
        try:
            if fn(lo) * fn(hi) < 0:
                return float(scipy.optimize.brentq(fn, lo, hi, xtol=1e-14 * hi, rtol=1e-14))
        except ValueError:
            pass
        return float(w0)

    def ev(x: float) -> complex:
        return complex(resp_fn(np.array([x]))[0])

    gms: list[tuple[float, float]] = []
    for wp in np.atleast_1d(wpc_all):
        wp2 = polish_root(lambda x: ev(x).imag, float(wp))
        val = ev(wp2)
        if val.real < 0:
            gms.append((1.0 / abs(val), wp2))
    if nyquist is not None:
        lv = ev(nyquist * (1 - 1e-12))
        if lv.real < 0 and abs(lv.imag) < 1e-6 * max(abs(lv), 1e-300):
            gms.append((1.0 / abs(lv), nyquist))
    pms: list[tuple[float, float]] = []
    for wc in np.atleast_1d(wgc_all):
        wc2 = polish_root(lambda x: abs(ev(x)) - 1.0, float(wc))
        val = ev(wc2)
        pm = float(np.remainder(np.angle(val, deg=True), 360.0) - 180.0)
        pms.append((pm, wc2))
    # stability margin: refine the grid minimum of |1 + L|
    dist = np.abs(1.0 + L)
    i = int(np.argmin(dist))
    lo, hi = w[max(i - 1, 0)], w[min(i + 1, w.size - 1)]
    sm_w = w[i]
    sm = float(dist[i])
    if hi > lo:
        res = scipy.optimize.minimize_scalar(
            lambda x: abs(1.0 + ev(x)), bounds=(lo, hi), method="bounded",
            options={"xatol": 1e-12 * hi},
        )
        if res.fun < sm:
            sm, sm_w = float(res.fun), float(res.x)
    del sm_all, wms_all, gm_all, pm_all
    if gms:
        gm, wpc = min(gms, key=lambda p: abs(math.log(p[0])) if p[0] > 0 else math.inf)
    else:
        gm, wpc = math.inf, math.nan
    if pms:
        pm, wgc = min(pms, key=lambda p: abs(p[0]))
    else:
        pm, wgc = math.inf, math.nan
    # bandwidth of T = L/(1+L), relative to its zero-frequency value
    Tm = np.abs(L / (1.0 + L))
    l0 = ev(float(w[0]) * 1e-6)
    ref = abs(l0 / (1.0 + l0)) if math.isfinite(abs(l0)) else 1.0
    below = np.flatnonzero(Tm < ref / math.sqrt(2.0))
    bw = math.nan
    if below.size and below[0] > 0:
        j = int(below[0])
        fn = lambda x: abs(ev(x) / (1 + ev(x))) - ref / math.sqrt(2.0)  # noqa: E731
        bw = polish_root(fn, float(w[j]))
    return Margins(
        gain_margin=float(gm),
        phase_margin_deg=float(pm),
        gain_crossover=float(wgc),
        phase_crossover=float(wpc),
        stability_margin=sm,
        stability_margin_frequency=float(sm_w),
        bandwidth=float(bw),
    )


# ---------------------------------------------------------------------------------------
# plant and controller linearisation
# ---------------------------------------------------------------------------------------
def presliding_plant(plant: PlantModel) -> Any:
    """Linear plant at rest with presliding friction, torque [N·m] → slide position x2 [m].

    From ``plant.linearize(friction="presliding")`` (the CasADi Jacobian at rest:
    F ≈ σ0 z + (σ1+σ2) θ̇, ż = θ̇). In that linearisation ż = θ̇, so z − θ is conserved and
    uncontrollable from the torque (a pole at s = 0 that no input reaches); from rest it is
    0, so z is replaced by θ: F ≈ σ0 θ + (σ1+σ2) θ̇, as in the module docstring. States:
    the model's states without ``z``.
    """
    lin = plant.linearize(friction="presliding")
    A = np.asarray(lin.A, float)
    B = np.asarray(lin.B, float)
    C = np.asarray(lin.C, float)[0:1, :]
    names = list(lin.state_labels)
    iz, ith = names.index("z"), names.index("theta")
    if not np.allclose(A[iz], A[ith], rtol=1e-12, atol=0.0):
        raise ValueError("presliding linearisation: dz/dt differs from dtheta/dt")
    keep = [i for i in range(len(names)) if i != iz]
    kth = keep.index(ith)
    Ar = A[np.ix_(keep, keep)].copy()
    Ar[:, kth] += A[keep, iz]
    Cr = C[:, keep].copy()
    Cr[:, kth] += C[:, iz]
    return control.ss(
        Ar,
        B[keep, :],
        Cr,
        np.zeros((1, 1)),
        inputs=["torque"],
        outputs=["x2"],
        states=[names[i] for i in keep],
        name=f"{plant.name}_presliding",
    )


def frozen_gain(params: SMCParams, K: float) -> SMCParams:
    """The fixed-gain controller with K frozen at ``K`` [V] (same λ, φ, Ĵ, F̂, filter)."""
    if not isinstance(params, SMCParams):
        raise TypeError(f"params must be SMCParams, got {type(params).__name__}")
    if not (isinstance(K, (int, float)) and math.isfinite(K) and K >= 0):
        raise ValueError(f"K must be a finite gain >= 0 [V], got {K!r}")
    return dataclasses.replace(params, gain="fixed", K=float(K), K_max=None)


@dataclass(frozen=True)
class LinearController:
    """A discrete controller linearised at rest: xc⁺ = A xc + B w, v = C xc + D w.

    ``w = [y (m), r (m), r_dot (m/s), r_ddot (m/s²)]``, v in V.

    Attributes
    ----------
    sys : control.StateSpace
        The linear controller (dt = T), inputs ``y, r, r_dot, r_ddot``, output ``v``.
    x0 : ndarray
        Operating point of the controller state at which it was differentiated.
    """

    sys: Any
    x0: FloatArray

    @property
    def feedback(self) -> Any:
        """The y → v channel (SISO)."""
        return self.sys[0, 0]

    def to_dict(self) -> dict[str, Any]:
        """Matrices as nested lists, with the state names."""
        return {
            "states": list(self.sys.state_labels),
            "inputs": list(self.sys.input_labels),
            "A": np.asarray(self.sys.A).tolist(),
            "B": np.asarray(self.sys.B).tolist(),
            "C": np.asarray(self.sys.C).tolist(),
            "D": np.asarray(self.sys.D).tolist(),
            "dt": float(self.sys.dt),
        }


def _operating_state(controller: DiscreteController) -> FloatArray:
    x0 = np.asarray(controller.initial_state(0.0), float).copy()
    names = controller.state_names
    eps = _LINEARIZATION_VELOCITY
    if isinstance(controller, SlidingModeController):
        key = "xhat_1" if controller.params.kalman is not None else "theta_prev"
        if key not in names:
            raise ValueError(f"controller state {key!r} not found in {names}")
        if key == "xhat_1":
            x0[names.index(key)] = eps  # θ̂̇ (the Kalman model's 2nd state is ω)
        else:
            x0[names.index(key)] = -eps * controller.T  # (θ − θ_prev)/T = ε
    elif "y_prev" in names:  # PID: velocity from the first difference of y
        lead = float(getattr(getattr(controller, "params", None), "lead", 1.0))
        x0[names.index("y_prev")] = -eps * controller.T * lead
    return x0


def linearize_controller(controller: DiscreteController) -> LinearController:
    """Linearise the controller's CasADi step (the exact sampled law) at rest.

    A sliding mode controller must have a continuous switching function (φ > 0) and a fixed
    gain (use :func:`frozen_gain` for the variable-gain law). The Jacobian is taken at
    a state with a velocity estimate of 1e-9 rad/s (see ``_LINEARIZATION_VELOCITY``) so that
    the LuGre observer gets its presliding derivative.
    """
    if not isinstance(controller, DiscreteController):
        raise TypeError(
            f"controller must be a DiscreteController, got {type(controller).__name__}"
        )
    if isinstance(controller, SlidingModeController):
        p = controller.params
        if p.phi <= 0:
            raise ValueError(
                "phi must be > 0 [rad/s] to linearise a sliding mode controller "
                "(sgn(S) has no linearisation; use a boundary layer)"
            )
        if p.gain != "fixed":
            raise ValueError(
                "linearize a fixed-gain controller: freeze the variable gain with "
                "frozen_gain(params, K)"
            )
    fn = controller.step_function()
    nc = max(controller.nc, 1)
    xc = ca.SX.sym("xc", nc)
    w = ca.SX.sym("w", 4)
    xn, v, _ = fn(xc, w[0], w[1:4])
    jac = ca.Function(
        "ctrl_jacobian", [xc, w], [ca.jacobian(xn, xc), ca.jacobian(xn, w), ca.jacobian(v, xc),
                         ca.jacobian(v, w)]
    )
    x0 = _operating_state(controller) if controller.nc else np.zeros(1)
    A, B, C, D = (np.asarray(m, float) for m in jac(x0, np.zeros(4)))
    states = list(controller.state_names) if controller.nc else ["none"]
    sys = control.ss(
        A, B, C, D, dt=controller.T,
        inputs=["y", "r", "r_dot", "r_ddot"], outputs=["v"], states=states,
        name=f"{controller.name}_lin",
    )
    return LinearController(sys=sys, x0=x0)


# ---------------------------------------------------------------------------------------
# 3. boundary-layer loop, continuous time
# ---------------------------------------------------------------------------------------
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
    s0 = params.friction.sigma0 if params.friction else 0.0
    s12 = (params.friction.sigma1 + params.friction.sigma2) if params.friction else 0.0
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
    rho = plant.mech.k_u / params.k_u  # true / nominal torque gain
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
    ku = plant.mech.k_u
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
