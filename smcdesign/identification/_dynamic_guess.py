"""Physically derived starting values of σ0, σ1 for the dynamic fit (:func:`initial_guess`).

Imported from :mod:`smcdesign.identification.dynamic` (its public home); the method is
described there.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

from smcdesign.identification.data import MeasuredData, as_measured
from smcdesign.identification.static import StaticFrictionParams

__all__ = ["initial_guess"]

FloatArray = NDArray[np.float64]


# ---------------------------------------------------------------------------------------
# physically derived initial guesses
# ---------------------------------------------------------------------------------------
def _plateaus(u: FloatArray, min_len: int) -> list[tuple[int, int]]:
    """Index ranges [a, b) where the input is constant for at least ``min_len`` samples."""
    scale = float(np.max(np.abs(u))) or 1.0
    change = np.flatnonzero(np.abs(np.diff(u)) > 1e-9 * scale) + 1
    edges = np.concatenate([[0], change, [u.size]])
    return [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:], strict=True)
            if b - a >= min_len]


def _sigma0_from_plateaus(
    u: FloatArray, theta: FloatArray, static: StaticFrictionParams, min_len: int
) -> tuple[float | None, list[tuple[int, int]]]:
    plats = _plateaus(u, min_len)
    est = []
    for (a0, b0), (a1, b1) in zip(plats[:-1], plats[1:], strict=True):
        if a1 != b0 and a1 - b0 > min_len:  # not adjacent: something in between (a ramp)
            continue
        f_r, f = float(u[a0]), float(u[a1])
        th_r = float(np.mean(theta[b0 - max(2, (b0 - a0) // 3):b0]))
        th = float(np.mean(theta[b1 - max(2, (b1 - a1) // 3):b1]))
        dth = th - th_r
        if f == f_r or dth == 0 or np.sign(dth) != np.sign(f - f_r):
            continue
        if f > f_r:
            g = static.fs
            num, den = g - f_r, g - f
        else:
            g = static.side(True)[1]
            num, den = g + f_r, g + f
        if num > 0 and den > 0 and abs(f) < g and abs(f_r) < g:
            est.append(g * math.log(num / den) / abs(dth))
        else:
            est.append(abs(f - f_r) / abs(dth))
    return (float(np.median(est)) if est else None), plats


def _second_order_fit(
    t: FloatArray, theta: FloatArray, k0: int, k1: int
) -> tuple[float, float] | None:
    """(ωn, ζ) of a 2nd-order step response fitted to θ over samples [k0, k1)."""
    tt = t[k0:k1] - t[k0]
    y = theta[k0:k1]
    y0 = float(np.mean(theta[max(0, k0 - 5):k0 + 1]))
    yf = float(np.mean(y[-max(3, y.size // 4):]))
    if yf == y0 or tt.size < 10:
        return None

    def model(q: FloatArray) -> FloatArray:
        wn, zeta, dy, off = math.exp(q[0]), q[1], q[2], q[3]
        if zeta < 1:
            wd = wn * math.sqrt(1 - zeta**2)
            resp = 1 - np.exp(-zeta * wn * tt) * (
                np.cos(wd * tt) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * tt)
            )
        else:
            s1 = -wn * (zeta - math.sqrt(zeta**2 - 1))
            s2 = -wn * (zeta + math.sqrt(zeta**2 - 1))
            if abs(s1 - s2) < 1e-12 * wn:
                resp = 1 - (1 - s1 * tt) * np.exp(s1 * tt)
            else:
                resp = 1 + (s2 * np.exp(s1 * tt) - s1 * np.exp(s2 * tt)) / (s1 - s2)
        return np.asarray(off + dy * resp, dtype=float)

    # time to 63 % of the final value as the first ωn guess
    frac = (y - y0) / (yf - y0)
    k63 = int(np.argmax(frac > 0.63)) or 1
    wn0 = 1.5 / max(tt[k63], tt[1])
    best = None
    for z0 in (0.2, 0.5, 0.9):
        try:
            sol = least_squares(
                lambda q: model(q) - y,
                np.array([math.log(wn0), z0, yf - y0, y0]),
                bounds=([-np.inf, 0.01, -np.inf, -np.inf], [np.inf, 5.0, np.inf, np.inf]),
            )
        except ValueError:  # pragma: no cover - degenerate data
            continue
        if best is None or sol.cost < best.cost:
            best = sol
    if best is None or not best.success:
        return None
    return math.exp(best.x[0]), float(best.x[1])


def initial_guess(
    data: MeasuredData | Mapping[str, ArrayLike],
    static: StaticFrictionParams,
    inertia: float,
    *,
    min_plateau: int = 20,
) -> dict[str, float]:
    """Physically derived σ0 [N·m/rad] and σ1 [N·m·s/rad] guesses from presliding data.

    See the module docstring. Falls back to ``range(u)/range(θ)`` for σ0 when the input has
    no plateaus, and to a damping ratio of 0.5 for σ1 when no step response can be fitted.
    """
    md = as_measured(data, ("time", "input", "position"))
    t, u, th = md["time"], md["input"], md["position"]
    s0, plats = _sigma0_from_plateaus(u, th, static, min_plateau)
    if s0 is None or not math.isfinite(s0) or s0 <= 0:
        rng_th = float(np.ptp(th))
        s0 = float(np.ptp(u)) / rng_th if rng_th > 0 else 1.0
        s0 = max(s0, 1e-12)
    s1 = None
    # largest step between adjacent plateaus
    steps = [(abs(float(u[a1] - u[b0 - 1])), a1, b1)
             for (_a0, b0), (a1, b1) in zip(plats[:-1], plats[1:], strict=True) if a1 == b0]
    if steps:
        _, k0, k1 = max(steps)
        fitted = _second_order_fit(t, th, k0, k1)
        if fitted is not None:
            wn, zeta = fitted
            s1 = 2 * zeta * wn * inertia - static.sigma2
    if s1 is None or not math.isfinite(s1) or s1 <= 0:
        s1 = 2 * 0.5 * math.sqrt(s0 * inertia)
    return {"sigma0": float(s0), "sigma1": float(s1)}

