"""Tracking, positioning and chattering metrics on sampled signals.

All functions take sampled signals as 1-D arrays of equal length, with a time vector ``t`` (s)
that is finite and strictly increasing.  Positions ``r`` (reference) and ``y`` (measured
output) are in SI units (m for a linear axis, rad for a rotary one); the control ``u`` is in V
and the switching gain ``K`` of a variable-gain sliding mode controller is in V.  The tracking
error is always ``e = r - y``.

Invalid input (mismatched lengths, non-increasing ``t``, NaN or infinite samples) raises
``ValueError`` naming the argument and the first offending index.

Functions
---------
rms_error, max_abs_error, steady_state_error
    Error magnitudes.
tracking_lag
    Time shift between ``r`` and ``y`` maximising their normalised cross-correlation.
overshoot_pct, settling_time
    Step-response figures.
control_bounds, chatter_total_variation, high_frequency_power_share
    Control-effort and chattering figures.
gain_statistics
    Summary of a gain history.
tracking_metrics
    Bundle of the above as a JSON-safe ``TrackingMetrics`` record.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import signal as sps

from smcdesign._core.io import json_safe
from smcdesign._core.validate import positive, real

__all__ = [
    "GainStatistics",
    "TrackingMetrics",
    "chatter_total_variation",
    "control_bounds",
    "gain_statistics",
    "high_frequency_power_share",
    "max_abs_error",
    "overshoot_pct",
    "rms_error",
    "settling_time",
    "steady_state_error",
    "tracking_lag",
    "tracking_metrics",
]

FloatArray = NDArray[np.float64]

#: Relative deviation of the sample intervals from their mean below which ``t`` is treated as
#: uniformly sampled by the spectral and correlation metrics (otherwise they resample).
_UNIFORM_RTOL = 1e-6


# --------------------------------------------------------------------------------------------
# validation helpers
# --------------------------------------------------------------------------------------------
def _signal(name: str, x: ArrayLike, unit: str, n: int | None = None) -> FloatArray:
    """Return ``x`` as a finite 1-D float array (of length ``n`` if given)."""
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a 1-D array of numbers in {unit}: {exc}") from None
    if arr.ndim != 1:
        raise ValueError(f"{name} must be a 1-D array ({unit}), got shape {arr.shape}")
    if n is not None and arr.size != n:
        raise ValueError(
            f"{name} has length {arr.size} but t has length {n}; first unmatched index is "
            f"{min(arr.size, n)}"
        )
    if arr.size == 0:
        raise ValueError(f"{name} must contain at least one sample ({unit}), got an empty array")
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        i = int(bad[0])
        raise ValueError(f"{name} must be finite ({unit}); {name}[{i}] = {float(arr[i])!r}")
    return arr


def _time(t: ArrayLike) -> FloatArray:
    """Return ``t`` as a finite, strictly increasing 1-D float array with >= 2 samples."""
    arr = _signal("t", t, "s")
    if arr.size < 2:
        raise ValueError(f"t must contain at least 2 samples (s), got {arr.size}")
    bad = np.flatnonzero(np.diff(arr) <= 0.0)
    if bad.size:
        i = int(bad[0]) + 1
        raise ValueError(
            f"t must be strictly increasing (s); t[{i}] = {float(arr[i])!r} <= "
            f"t[{i - 1}] = {float(arr[i - 1])!r}"
        )
    return arr


def _real(name: str, value: object, unit: str) -> float:
    return real(name, value, unit, unit_suffix=True)


def _positive(name: str, value: object, unit: str) -> float:
    return positive(name, value, unit, unit_suffix=True)


def _from_mask(t: FloatArray, t_start: float | None) -> NDArray[np.bool_]:
    if t_start is None:
        return np.ones(t.shape, dtype=bool)
    ts = _real("t_start", t_start, "s")
    mask = t >= ts
    if not mask.any():
        raise ValueError(
            f"t_start = {ts!r} s leaves no samples (last sample at t = {float(t[-1])!r} s)"
        )
    return mask


def _uniform(t: FloatArray, *xs: FloatArray) -> tuple[float, list[FloatArray]]:
    """Sample interval (s) and the signals on a uniform grid over ``[t[0], t[-1]]``.

    Uniformly sampled input (intervals within ``_UNIFORM_RTOL`` of their mean) is returned
    unchanged; otherwise the signals are linearly interpolated onto ``len(t)`` equally spaced
    instants.
    """
    n = t.size
    dt = float(t[-1] - t[0]) / (n - 1)
    if float(np.max(np.abs(np.diff(t) - dt))) <= _UNIFORM_RTOL * dt:
        return dt, list(xs)
    tu = np.linspace(t[0], t[-1], n)
    return dt, [np.interp(tu, t, x) for x in xs]


# --------------------------------------------------------------------------------------------
# error metrics
# --------------------------------------------------------------------------------------------
def rms_error(t: ArrayLike, r: ArrayLike, y: ArrayLike, t_start: float | None = None) -> float:
    """Root-mean-square tracking error ``sqrt(mean((r - y)**2))`` over samples.

    The mean is the plain sample mean (appropriate for uniformly sampled records).

    Parameters
    ----------
    t : array_like
        Sample times in s, strictly increasing.
    r : array_like
        Reference in m (rad), same length as ``t``.
    y : array_like
        Output in m (rad), same length as ``t``.
    t_start : float, optional
        Only samples with ``t >= t_start`` (s) are used, e.g. to skip a transient.

    Returns
    -------
    float
        RMS error in the unit of ``r`` (m or rad).
    """
    tt = _time(t)
    e = _signal("r", r, "m", tt.size) - _signal("y", y, "m", tt.size)
    return float(np.sqrt(np.mean(e[_from_mask(tt, t_start)] ** 2)))


def max_abs_error(t: ArrayLike, r: ArrayLike, y: ArrayLike, t_start: float | None = None) -> float:
    """Maximum absolute tracking error ``max |r - y|``.

    Parameters
    ----------
    t : array_like
        Sample times in s, strictly increasing.
    r : array_like
        Reference in m (rad), same length as ``t``.
    y : array_like
        Output in m (rad), same length as ``t``.
    t_start : float, optional
        Only samples with ``t >= t_start`` (s) are used.

    Returns
    -------
    float
        Maximum absolute error in the unit of ``r`` (m or rad).
    """
    tt = _time(t)
    e = _signal("r", r, "m", tt.size) - _signal("y", y, "m", tt.size)
    return float(np.max(np.abs(e[_from_mask(tt, t_start)])))


def steady_state_error(
    t: ArrayLike, r: ArrayLike, y: ArrayLike, window: float | None = None
) -> float:
    """Mean (signed) tracking error ``mean(r - y)`` over the final part of the record.

    Parameters
    ----------
    t : array_like
        Sample times in s, strictly increasing.
    r : array_like
        Reference in m (rad), same length as ``t``.
    y : array_like
        Output in m (rad), same length as ``t``.
    window : float, optional
        Length of the final window in s: samples with ``t >= t[-1] - window`` are averaged.
        Must be > 0 and not longer than the record. Default: the last 10 % of the record
        duration.

    Returns
    -------
    float
        Mean error in the unit of ``r`` (m or rad); positive when ``y`` stays below ``r``.
    """
    tt = _time(t)
    e = _signal("r", r, "m", tt.size) - _signal("y", y, "m", tt.size)
    duration = float(tt[-1] - tt[0])
    if window is None:
        w = 0.1 * duration
    else:
        w = _positive("window", window, "s")
        if w > duration * (1.0 + 1e-12):
            raise ValueError(f"window = {w!r} s is longer than the record duration {duration!r} s")
    return float(np.mean(e[tt >= tt[-1] - w]))


def tracking_lag(
    t: ArrayLike,
    r: ArrayLike,
    y: ArrayLike,
    *,
    max_lag: float | None = None,
    peak_tolerance: float = 1e-3,
) -> float:
    """Time shift of ``y`` relative to ``r`` maximising their normalised cross-correlation.

    For every integer lag ``k`` (samples) the Pearson correlation coefficient ``rho[k]`` of the
    overlapping parts ``r[n]`` and ``y[n + k]`` is computed (normalising each lag by its own
    overlap removes the bias towards zero lag of the raw cross-correlation; an exact delayed
    copy ``y(t) = r(t - tau)`` gives ``rho = 1`` at ``k = tau / dt``).  The best integer lag is
    refined by fitting a parabola through ``rho`` at ``k - 1, k, k + 1``.

    Periodic signals have equally high peaks one period apart; among the local maxima whose
    ``rho`` is within ``peak_tolerance`` of the global maximum the one closest to zero lag is
    chosen.  Non-uniformly sampled records are first linearly interpolated onto a uniform grid
    with the same number of samples.

    Parameters
    ----------
    t : array_like
        Sample times in s, strictly increasing.
    r : array_like
        Reference in m (rad), same length as ``t``.
    y : array_like
        Output in m (rad), same length as ``t``.
    max_lag : float, optional
        Largest lag magnitude searched, in s. Default: a tenth of the record duration
        (long lags overlap few samples, and for a periodic reference a lag of one period
        can correlate as well as the true one).
    peak_tolerance : float, default 1e-3
        Tolerance on the (dimensionless) correlation coefficient for treating a peak as equal
        to the global maximum. Must be >= 0.

    Returns
    -------
    float
        Lag in s; positive when ``y`` lags (is delayed with respect to) ``r``. NaN when ``r``
        or ``y`` is constant, so that no correlation is defined.
    """
    tt = _time(t)
    x0 = _signal("r", r, "m", tt.size)
    z0 = _signal("y", y, "m", tt.size)
    tol = real("peak_tolerance", peak_tolerance, "(dimensionless)", minimum=0.0, unit_suffix=True)
    n = tt.size
    dt, (x, z) = _uniform(tt, x0, z0)
    if max_lag is None:
        kmax = n // 10
    else:
        ml = _positive("max_lag", max_lag, "s")
        kmax = int(math.floor(ml / dt * (1.0 + 1e-12)))
    kmax = max(1, min(kmax, n - 2))  # keep at least 2 overlapping samples

    # Centre and scale globally to limit cancellation in the per-lag sums below.
    x = x - np.mean(x)
    z = z - np.mean(z)
    sx, sz = float(np.std(x)), float(np.std(z))
    if sx == 0.0 or sz == 0.0:
        return math.nan
    x = x / sx
    z = z / sz

    lags = sps.correlation_lags(n, n, mode="full")
    keep = np.abs(lags) <= kmax
    sxz = sps.correlate(z, x, mode="full")[keep]  # sum_l z[l + k] x[l]
    k = lags[keep]

    # Segment sums: total minus the excluded head/tail (accurate for small |k|).
    def head(a: FloatArray) -> FloatArray:  # head(a)[m] = sum(a[:m]), m = 0..kmax
        return np.concatenate(([0.0], np.cumsum(a[:kmax])))

    def tail(a: FloatArray) -> FloatArray:  # tail(a)[m] = sum(a[n - m:]), m = 0..kmax
        return np.concatenate(([0.0], np.cumsum(a[::-1][:kmax])))

    kp = np.maximum(k, 0)  # y shifted later: x loses its tail, z its head
    km = np.maximum(-k, 0)  # y shifted earlier: x loses its head, z its tail
    m = n - np.abs(k)
    s_x = np.sum(x) - tail(x)[kp] - head(x)[km]
    s_xx = np.sum(x * x) - tail(x * x)[kp] - head(x * x)[km]
    s_z = np.sum(z) - head(z)[kp] - tail(z)[km]
    s_zz = np.sum(z * z) - head(z * z)[kp] - tail(z * z)[km]
    cov = sxz - s_x * s_z / m
    var = (s_xx - s_x * s_x / m) * (s_zz - s_z * s_z / m)
    ok = var > 1e-12 * m * m
    rho = np.full(k.shape, -np.inf)
    rho[ok] = cov[ok] / np.sqrt(var[ok])
    if not ok.any():
        return math.nan

    best = float(np.max(rho))
    interior = np.arange(1, rho.size - 1)
    is_peak = (
        (rho[interior] >= rho[interior - 1])
        & (rho[interior] >= rho[interior + 1])
        & (rho[interior] >= best - tol)
    )
    peaks = interior[is_peak]
    if peaks.size == 0:
        return float(k[int(np.argmax(rho))]) * dt
    order = np.lexsort((-rho[peaks], np.abs(k[peaks])))
    i = int(peaks[order[0]])
    y_m, y_0, y_p = rho[i - 1], rho[i], rho[i + 1]
    delta = 0.0
    denom = y_m - 2.0 * y_0 + y_p
    if np.isfinite(denom) and denom < 0.0:
        delta = float(np.clip(0.5 * (y_m - y_p) / denom, -0.5, 0.5))
    return (float(k[i]) + delta) * dt


# --------------------------------------------------------------------------------------------
# step response
# --------------------------------------------------------------------------------------------
def overshoot_pct(t: ArrayLike, y: ArrayLike, initial: float, final: float) -> float:
    """Overshoot of a step response in percent of the step size.

    ``100 * max(sign(final - initial) * (y - final)) / |final - initial|``, or 0 when ``y``
    never passes ``final``.  Works for negative steps.

    Parameters
    ----------
    t : array_like
        Sample times in s, strictly increasing (used for validation only).
    y : array_like
        Step response in m (rad), same length as ``t``.
    initial : float
        Value before the step in m (rad).
    final : float
        Commanded final value in m (rad); must differ from ``initial``.

    Returns
    -------
    float
        Overshoot in percent (>= 0).
    """
    tt = _time(t)
    yy = _signal("y", y, "m", tt.size)
    y0 = _real("initial", initial, "m")
    y1 = _real("final", final, "m")
    step = y1 - y0
    if step == 0.0:
        raise ValueError(f"final must differ from initial (m); both are {y1!r}")
    excess = float(np.max(np.sign(step) * (yy - y1)))
    return max(0.0, 100.0 * excess / abs(step))


def settling_time(
    t: ArrayLike,
    y: ArrayLike,
    final: float,
    band: float = 0.02,
    initial: float | None = None,
    *,
    t_step: float | None = None,
) -> float:
    """Time after the step from which ``y`` stays within ``band * |final - initial|`` of final.

    The last sample outside the band and the next one are linearly interpolated to locate the
    instant the band is entered for good.

    Parameters
    ----------
    t : array_like
        Sample times in s, strictly increasing.
    y : array_like
        Step response in m (rad), same length as ``t``.
    final : float
        Final value in m (rad).
    band : float, default 0.02
        Half-width of the settling band as a fraction of the step size (0.02 = 2 %). Must be in
        (0, 1).
    initial : float, optional
        Value before the step in m (rad). Default: ``y[0]``. Must differ from ``final``.
    t_step : float, optional
        Step instant in s; only samples with ``t >= t_step`` are considered and the result is
        measured from it. Default: ``t[0]``.

    Returns
    -------
    float
        Settling time in s; 0 if ``y`` is inside the band from ``t_step`` on, NaN if the last
        sample is still outside the band (not settled within the record).
    """
    tt = _time(t)
    yy = _signal("y", y, "m", tt.size)
    y1 = _real("final", final, "m")
    b = _real("band", band, "(fraction of step)")
    if not 0.0 < b < 1.0:
        raise ValueError(f"band must be in (0, 1) (fraction of step), got {b!r}")
    y0 = float(yy[0]) if initial is None else _real("initial", initial, "m")
    if y1 == y0:
        raise ValueError(f"final must differ from initial (m); both are {y1!r}")
    ts = float(tt[0]) if t_step is None else _real("t_step", t_step, "s")
    sel = tt >= ts
    if not sel.any():
        raise ValueError(f"t_step = {ts!r} s is after the last sample t = {float(tt[-1])!r} s")
    tt, e = tt[sel], yy[sel] - y1
    tol = b * abs(y1 - y0)
    outside = np.flatnonzero(np.abs(e) > tol)
    if outside.size == 0:
        return 0.0
    i = int(outside[-1])
    if i == e.size - 1:
        return math.nan
    bound = tol if e[i] > 0.0 else -tol
    frac = (e[i] - bound) / (e[i] - e[i + 1])
    return float(tt[i] + frac * (tt[i + 1] - tt[i]) - ts)


# --------------------------------------------------------------------------------------------
# control effort and chattering
# --------------------------------------------------------------------------------------------
def control_bounds(u: ArrayLike) -> tuple[float, float]:
    """Smallest and largest control value.

    Parameters
    ----------
    u : array_like
        Control signal in V, 1-D.

    Returns
    -------
    (float, float)
        ``(min(u), max(u))`` in V.
    """
    uu = _signal("u", u, "V")
    return float(np.min(uu)), float(np.max(uu))


def chatter_total_variation(t: ArrayLike, u: ArrayLike) -> float:
    """Total variation of the control per unit time, ``sum(|diff(u)|) / (t[-1] - t[0])``.

    Parameters
    ----------
    t : array_like
        Sample times in s, strictly increasing.
    u : array_like
        Control signal in V, same length as ``t``.

    Returns
    -------
    float
        Mean rate of control variation in V/s (a square wave of amplitude ``a`` and frequency
        ``f`` gives ``4 a f``).
    """
    tt = _time(t)
    uu = _signal("u", u, "V", tt.size)
    return float(np.sum(np.abs(np.diff(uu)))) / float(tt[-1] - tt[0])


def high_frequency_power_share(
    t: ArrayLike, u: ArrayLike, cutoff_hz: float, *, window: str = "hann"
) -> float:
    """Fraction of the power of ``u - mean(u)`` at frequencies above ``cutoff_hz``.

    Computed from a single periodogram (``scipy.signal.periodogram``, constant detrend) over
    the whole record: ``sum(P[f > cutoff]) / sum(P[f > 0])``.  The default Hann window keeps
    the leakage of strong low-frequency content (e.g. the tracking command) into the high band
    small.  Non-uniformly sampled records are first linearly interpolated onto a uniform grid.

    Parameters
    ----------
    t : array_like
        Sample times in s, strictly increasing, at least 4 samples.
    u : array_like
        Control signal in V, same length as ``t``.
    cutoff_hz : float
        Cutoff frequency in Hz, in (0, fs/2) with ``fs`` the sampling rate.
    window : str, default "hann"
        Window name understood by ``scipy.signal.get_window``.

    Returns
    -------
    float
        Power share in [0, 1] (dimensionless); NaN when ``u`` is constant.
    """
    tt = _time(t)
    uu = _signal("u", u, "V", tt.size)
    if tt.size < 4:
        raise ValueError(f"t must contain at least 4 samples (s) for a spectrum, got {tt.size}")
    fc = _positive("cutoff_hz", cutoff_hz, "Hz")
    dt, (uu,) = _uniform(tt, uu)
    fs = 1.0 / dt
    if fc >= 0.5 * fs:
        raise ValueError(
            f"cutoff_hz = {fc!r} Hz must be below the Nyquist frequency {0.5 * fs!r} Hz"
        )
    f, p = sps.periodogram(uu, fs=fs, window=window, detrend="constant", scaling="density")
    total = float(np.sum(p[f > 0.0]))
    if not total > 0.0:
        return math.nan
    return min(1.0, float(np.sum(p[f > fc])) / total)


# --------------------------------------------------------------------------------------------
# gain statistics
# --------------------------------------------------------------------------------------------
def _finite_or_nan(owner: str, name: str, value: object, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{owner}.{name} must be a real number in {unit}, got {value!r}")
    out = float(value)
    if math.isinf(out):
        raise ValueError(f"{owner}.{name} must be finite or NaN, got {out!r} {unit}")
    return out


@dataclass(frozen=True)
class GainStatistics:
    """Summary of a switching-gain history.

    Parameters
    ----------
    mean : float
        Mean gain in V.
    max : float
        Largest gain in V.
    min : float
        Smallest gain in V.
    std : float
        Population standard deviation (``ddof=0``) in V.
    final : float
        Last gain value in V.
    """

    mean: float
    max: float
    min: float
    std: float
    final: float

    def __post_init__(self) -> None:
        for f in fields(self):
            v = _real(f"GainStatistics.{f.name}", getattr(self, f.name), "V")
            object.__setattr__(self, f.name, v)
        if self.std < 0.0:
            raise ValueError(f"GainStatistics.std must be >= 0 V, got {self.std!r} V")
        if not self.min <= self.max:
            raise ValueError(
                f"GainStatistics.min = {self.min!r} V must not exceed max = {self.max!r} V"
            )

    def to_dict(self) -> dict[str, float]:
        """Plain floats keyed by field name (V)."""
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}


def gain_statistics(K: ArrayLike) -> GainStatistics:
    """Mean, max, min, standard deviation and final value of a gain history.

    Parameters
    ----------
    K : array_like
        Switching gain samples in V, 1-D, non-empty.

    Returns
    -------
    GainStatistics
        Statistics in V.
    """
    kk = _signal("K", K, "V")
    return GainStatistics(
        mean=float(np.mean(kk)),
        max=float(np.max(kk)),
        min=float(np.min(kk)),
        std=float(np.std(kk)),
        final=float(kk[-1]),
    )


# --------------------------------------------------------------------------------------------
# bundle
# --------------------------------------------------------------------------------------------
_UNITS = {
    "rms_error_nm": "nm",
    "max_error_nm": "nm",
    "steady_state_error_nm": "nm",
    "overshoot_pct": "%",
    "u_min_V": "V",
    "u_max_V": "V",
    "chatter_tv_V_per_s": "V/s",
    "K_mean_V": "V",
    "K_max_V": "V",
    "tracking_lag_s": "s",
    "settling_time_s": "s",
    "hf_power_share": "(fraction)",
}


@dataclass(frozen=True)
class TrackingMetrics:
    """Bundle of tracking, positioning and chattering figures for one experiment.

    Any field may be NaN when it does not apply (e.g. overshoot in a sine tracking test, gain
    figures without a gain history); ``to_dict`` maps NaN to ``None``.

    Parameters
    ----------
    rms_error_nm : float
        RMS tracking error in nm (unit of ``r`` times ``scale``), >= 0.
    max_error_nm : float
        Maximum absolute tracking error in nm, >= 0.
    steady_state_error_nm : float
        Mean signed error ``r - y`` over the final window, in nm.
    overshoot_pct : float
        Step overshoot in percent of the step size, >= 0.
    u_min_V : float
        Smallest control value in V.
    u_max_V : float
        Largest control value in V.
    chatter_tv_V_per_s : float
        Total variation of the control per unit time in V/s, >= 0.
    K_mean_V : float
        Mean switching gain in V.
    K_max_V : float
        Largest switching gain in V.
    tracking_lag_s : float
        Lag of ``y`` behind ``r`` in s (positive = ``y`` delayed).
    settling_time_s : float
        Settling time after the step in s, >= 0.
    hf_power_share : float
        Share of control power above the cutoff frequency, in [0, 1].
    """

    rms_error_nm: float
    max_error_nm: float
    steady_state_error_nm: float
    overshoot_pct: float
    u_min_V: float
    u_max_V: float
    chatter_tv_V_per_s: float
    K_mean_V: float
    K_max_V: float
    tracking_lag_s: float
    settling_time_s: float
    hf_power_share: float

    def __post_init__(self) -> None:
        for f in fields(self):
            v = _finite_or_nan("TrackingMetrics", f.name, getattr(self, f.name), _UNITS[f.name])
            object.__setattr__(self, f.name, v)
        for name in (
            "rms_error_nm",
            "max_error_nm",
            "overshoot_pct",
            "chatter_tv_V_per_s",
            "settling_time_s",
        ):
            v = getattr(self, name)
            if v < 0.0:  # False for NaN
                raise ValueError(f"TrackingMetrics.{name} must be >= 0 {_UNITS[name]}, got {v!r}")
        if not (math.isnan(self.hf_power_share) or 0.0 <= self.hf_power_share <= 1.0):
            raise ValueError(
                f"TrackingMetrics.hf_power_share must be in [0, 1] (fraction), "
                f"got {self.hf_power_share!r}"
            )
        if self.u_min_V > self.u_max_V:
            raise ValueError(
                f"TrackingMetrics.u_min_V = {self.u_min_V!r} V must not exceed "
                f"u_max_V = {self.u_max_V!r} V"
            )

    def to_dict(self) -> dict[str, float | None]:
        """Plain floats keyed by field name, NaN mapped to ``None`` (JSON-safe)."""
        return {f.name: json_safe(float(getattr(self, f.name))) for f in fields(self)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> TrackingMetrics:
        """Inverse of ``to_dict`` (``None`` becomes NaN); all fields required, no extras.

        Parameters
        ----------
        d : mapping
            Field name to value in the units listed in the class docstring.

        Returns
        -------
        TrackingMetrics
        """
        names = [f.name for f in fields(cls)]
        unknown = sorted(set(d) - set(names))
        missing = [n for n in names if n not in d]
        if unknown or missing:
            raise ValueError(
                f"TrackingMetrics.from_dict: unknown keys {unknown}, missing keys {missing}"
            )
        return cls(**{n: math.nan if d[n] is None else d[n] for n in names})


def tracking_metrics(
    t: ArrayLike,
    r: ArrayLike,
    y: ArrayLike,
    u: ArrayLike,
    K: ArrayLike | None = None,
    *,
    scale: float = 1e9,
    step: bool = True,
    initial: float | None = None,
    t_step: float | None = None,
    t_start: float | None = None,
    ss_window: float | None = None,
    band: float = 0.02,
    hf_cutoff_hz: float | None = None,
    max_lag: float | None = None,
) -> TrackingMetrics:
    """Compute the standard metric bundle of a closed-loop experiment.

    Parameters
    ----------
    t : array_like
        Sample times in s, strictly increasing.
    r : array_like
        Reference in m (rad), same length as ``t``.
    y : array_like
        Measured position in m (rad), same length as ``t``.
    u : array_like
        Control signal in V, same length as ``t``.
    K : array_like, optional
        Switching gain history in V, same length as ``t``. Without it the gain fields are NaN.
    scale : float, default 1e9
        Factor converting the unit of ``r``/``y`` to the reported error unit (1e9: m -> nm;
        for a rotary axis in rad it reports nrad). Must be > 0.
    step : bool, default True
        Step test: overshoot and settling time are computed relative to the step from
        ``initial`` (default ``r[0]``) to ``r[-1]``.  Use ``step=False`` for tracking tests
        (e.g. a sine); overshoot and settling time are then NaN.
    initial : float, optional
        Position before the step in m (rad); only with ``step=True``. Default ``r[0]``.
    t_step : float, optional
        Step instant in s; only with ``step=True``. Default: the first sample at which ``r``
        departs from ``initial`` (``t[0]`` if it already does there).
    t_start : float, optional
        RMS and maximum error use only samples with ``t >= t_start`` (s).
    ss_window : float, optional
        Final window for the steady-state error in s (default: last 10 % of the record).
    band : float, default 0.02
        Settling band as a fraction of the step size.
    hf_cutoff_hz : float, optional
        Cutoff for ``hf_power_share`` in Hz; NaN when not given.
    max_lag : float, optional
        Largest lag searched by ``tracking_lag`` in s (default: a tenth of the record).

    Returns
    -------
    TrackingMetrics
        The bundle; errors scaled by ``scale``, other fields in SI units.
    """
    tt = _time(t)
    n = tt.size
    rr = _signal("r", r, "m", n)
    yy = _signal("y", y, "m", n)
    uu = _signal("u", u, "V", n)
    kk = None if K is None else _signal("K", K, "V", n)
    sc = _positive("scale", scale, "(output unit per input unit)")
    if not isinstance(step, bool):
        raise ValueError(f"step must be a bool, got {step!r}")

    if step:
        y0 = float(rr[0]) if initial is None else _real("initial", initial, "m")
        y1 = float(rr[-1])
        if y1 == y0:
            raise ValueError(
                f"step=True but the initial value {y0!r} m equals r[-1] = {y1!r} m; pass "
                "initial= for a record starting after the step, or step=False for a tracking test"
            )
        if t_step is None:
            moved = np.flatnonzero(np.abs(rr - y0) > 1e-9 * abs(y1 - y0))
            ts = float(tt[int(moved[0])])
        else:
            ts = _real("t_step", t_step, "s")
        ov = overshoot_pct(tt, yy, y0, y1)
        st = settling_time(tt, yy, y1, band, y0, t_step=ts)
    else:
        for name, val in (("initial", initial), ("t_step", t_step)):
            if val is not None:
                raise ValueError(f"{name} = {val!r} only applies to step tests (step=True)")
        ov = st = math.nan

    u_min, u_max = control_bounds(uu)
    if kk is None:
        k_mean = k_max = math.nan
    else:
        gs = gain_statistics(kk)
        k_mean, k_max = gs.mean, gs.max
    hf = math.nan if hf_cutoff_hz is None else high_frequency_power_share(tt, uu, hf_cutoff_hz)
    return TrackingMetrics(
        rms_error_nm=sc * rms_error(tt, rr, yy, t_start),
        max_error_nm=sc * max_abs_error(tt, rr, yy, t_start),
        steady_state_error_nm=sc * steady_state_error(tt, rr, yy, ss_window),
        overshoot_pct=ov,
        u_min_V=u_min,
        u_max_V=u_max,
        chatter_tv_V_per_s=chatter_total_variation(tt, uu),
        K_mean_V=k_mean,
        K_max_V=k_max,
        tracking_lag_s=tracking_lag(tt, rr, yy, max_lag=max_lag),
        settling_time_s=st,
        hf_power_share=hf,
    )
