"""The one Stribeck map of the toolbox (numpy and CasADi), two-sided.

g(v) = Fc + (Fs − Fc) exp(−|v/vs|^δ) is the velocity-weakening (or, with Fs < Fc,
velocity-strengthening) part of the steady friction; the steady-state friction of every model
here is F_ss(v) = sign(v) g_side(v) + σ2_side v, with separate terms for v < 0 when the
friction is direction-biased. Every module that needs the map (friction models, observers,
design bounds, identification) calls :func:`stribeck` or :func:`steady_state_map`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["stribeck", "steady_state_map", "StribeckSide"]

FloatArray = NDArray[np.float64]


def _symbolic(*xs: Any) -> bool:
    return any(isinstance(x, (ca.SX, ca.MX, ca.DM)) for x in xs)


def stribeck(v: Any, fc: Any, fs: Any, vs: Any, delta: Any = 2.0) -> Any:
    """g(v) = Fc + (Fs − Fc) exp(−|v/vs|^δ): numpy in, numpy out; CasADi in, CasADi out.

    Parameters
    ----------
    v : array_like or casadi expression
        Velocity [m/s] (rad/s for a screw).
    fc, fs : float or expression
        Coulomb and static levels [N] (N·m).
    vs : float or expression
        Stribeck velocity [m/s] (rad/s), > 0.
    delta : float or expression
        Stribeck exponent δ [-]. For ``delta == 2`` exactly the smooth form (v/vs)² is used so
        that derivatives exist at v = 0.

    Examples
    --------
    >>> float(stribeck(0.0, 1.0, 1.5, 1e-3))
    1.5
    >>> round(float(stribeck(1e-3, 1.0, 1.5, 1e-3, delta=1.0)), 6)
    1.18394
    """
    if _symbolic(v, fc, fs, vs, delta):
        if isinstance(delta, (int, float)) and float(delta) == 2.0:
            expo = (v / vs) ** 2
        else:
            expo = ca.fabs(v / vs) ** delta
        return fc + (fs - fc) * ca.exp(-expo)
    vv = np.asarray(v, dtype=float)
    return fc + (fs - fc) * np.exp(-(np.abs(vv / vs) ** delta))


@dataclass(frozen=True)
class StribeckSide:
    """The static terms of one direction of motion (all magnitudes).

    Attributes
    ----------
    fc : float
        Coulomb level [N].
    fs : float
        Static level [N].
    vs : float
        Stribeck velocity [m/s].
    sigma2 : float
        Viscous coefficient [N·s/m].
    """

    fc: float
    fs: float
    vs: float
    sigma2: float


def steady_state_map(
    v: ArrayLike, pos: StribeckSide, neg: StribeckSide, delta: float = 2.0
) -> FloatArray:
    """F_ss(v) = sign(v) g_side(v) + σ2_side v [N] (numpy), the side chosen by sign(v).

    Examples
    --------
    >>> s = StribeckSide(fc=1.0, fs=1.5, vs=1e-3, sigma2=0.4)
    >>> steady_state_map([-1.0, 0.0, 1.0], s, s).tolist()
    [-1.4, 0.0, 1.4]
    """
    vv = np.asarray(v, dtype=float)
    gp = stribeck(vv, pos.fc, pos.fs, pos.vs, delta)
    gn = stribeck(vv, neg.fc, neg.fs, neg.vs, delta)
    g = np.where(vv >= 0, gp, gn)
    s2 = np.where(vv >= 0, pos.sigma2, neg.sigma2)
    return np.asarray(np.sign(vv) * g + s2 * vv, dtype=float)
