"""Generic LTI helpers: state balancing, frequency responses and loop margins.

Nothing here knows about the plant or the controllers (python-control, NumPy and SciPy
only): :func:`balance` (diagonal state scaling), :func:`frequency_response` (well
conditioned SISO responses of state-space models), and :func:`loop_margins` / :class:`Margins`
(gain, phase and stability margins and closed-loop bandwidth of a SISO loop gain).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import control
import numpy as np
import scipy.linalg
import scipy.optimize
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "Margins",
    "loop_margins",
    "frequency_response",
    "balance",
]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]


def _json(x: float) -> float | None:
    """Float for JSON: NaN and ±inf become None."""
    return float(x) if math.isfinite(x) else None


def _pairs(z: ArrayLike) -> list[list[float]]:
    """Complex numbers as [re, im] pairs."""
    return [[float(np.real(v)), float(np.imag(v))] for v in np.asarray(z).ravel()]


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
