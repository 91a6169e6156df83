"""Chatter as an engineer measures it: the switching band of the control and what it shakes.

Total variation of ``u`` (:func:`smcdesign.sim.metrics.chatter_total_variation`) is ≈ 2K ×
the switching rate, so any controller with a larger or varying gain scores worse by
construction, and the share of power above a cutoff says nothing about *where* the power is
or what it does to the slide. :func:`chatter_metrics` reports instead

- the **frequency** of the switching band [Hz]: the dominant peak of the power spectrum of
  ``u`` above ``cutoff_hz``; the band is one octave around it, ``[f/√2, f·√2]`` (clipped to
  the Nyquist frequency), and its frequency is the power-weighted centroid inside it;
- its **amplitude** [V]: ``√2 × rms`` of ``u`` band-passed to that band, i.e. the peak
  amplitude of the sine of the same power (a sine of amplitude A gives A; a square wave
  ``±a`` whose fundamental is in the band gives that fundamental, ``4a/π``);
- ``hf_rms_V``: the rms of everything in ``u`` above ``cutoff_hz`` (a square wave ``±a``
  above the cutoff gives ``a``);
- the **vibration** it causes [nm]: the rms of the tracking error band-passed to the same
  band, and ``hf_error_nm``, the rms of the error above ``cutoff_hz`` (the same band for every
  controller, so it compares like with like);
- ``tv_V_per_s``, the total variation per unit time, alongside.

The filters are zero-phase Butterworth band-passes (``scipy.signal.sosfiltfilt``): unit gain
at the band centre, maximally flat around it, and the strong low-frequency tracking command
(2 Hz, tenths of a volt) is attenuated by many orders of magnitude at the band.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import signal as sps

from smcdesign._core.io import json_safe
from smcdesign.sim.metrics import _positive, _signal, _time, _uniform, chatter_total_variation

__all__ = ["ChatterMetrics", "chatter_metrics", "band_rms", "CHATTER_UNITS"]

FloatArray = NDArray[np.float64]

#: Fields of :class:`ChatterMetrics` and their units.
CHATTER_UNITS: dict[str, str] = {
    "frequency_hz": "Hz",
    "band_low_hz": "Hz",
    "band_high_hz": "Hz",
    "amplitude_V": "V",
    "hf_rms_V": "V",
    "vibration_nm": "nm",
    "hf_error_nm": "nm",
    "tv_V_per_s": "V/s",
}

#: Half-width of the switching band as a frequency ratio (one octave in all).
BAND_RATIO = math.sqrt(2.0)
#: Butterworth order of the band filters (sosfiltfilt doubles it): 8 poles per pass keeps
#: the passband flat within 1e-6 over the middle third of the octave.
_ORDER = 4
#: Fraction of the Nyquist frequency above which a band edge becomes a high-pass.
_NYQ_EDGE = 0.98


@dataclass(frozen=True)
class ChatterMetrics:
    """The switching band of a control signal and the vibration it causes.

    Parameters
    ----------
    frequency_hz : float
        Power-weighted centre of the switching band [Hz]; NaN when ``u`` has no content above
        the cutoff.
    band_low_hz, band_high_hz : float
        Edges of the band used [Hz] (one octave around the spectral peak).
    amplitude_V : float
        ``√2 × rms`` of ``u`` in the band [V] (sine-equivalent peak amplitude).
    hf_rms_V : float
        rms of ``u`` above the cutoff [V].
    vibration_nm : float
        rms of the tracking error in the band [nm] (NaN without an error signal).
    hf_error_nm : float
        rms of the tracking error above the cutoff [nm] (NaN without an error signal).
    tv_V_per_s : float
        Total variation of ``u`` per unit time [V/s].
    """

    frequency_hz: float
    band_low_hz: float
    band_high_hz: float
    amplitude_V: float
    hf_rms_V: float
    vibration_nm: float
    hf_error_nm: float
    tv_V_per_s: float

    def to_dict(self, prefix: str = "") -> dict[str, float | None]:
        """Plain floats keyed by ``prefix + field name``, NaN mapped to ``None``."""
        return {prefix + f.name: json_safe(float(getattr(self, f.name))) for f in fields(self)}


def _sos(lo: float | None, hi: float | None, fs: float) -> tuple[FloatArray, int]:
    """Second-order sections of the band filter and the padding its transients need."""
    nyq = 0.5 * fs
    if hi is not None and hi >= _NYQ_EDGE * nyq:
        hi = None
    if lo is None and hi is None:
        raise ValueError("a band needs at least one edge below the Nyquist frequency")
    # the filter's transients last a few periods of its lowest edge (or of its bandwidth, if
    # narrower): pad 5 of them (odd extension) so that the record's ends leak little
    edges = [e for e in (lo, hi) if e is not None]
    if lo is not None and hi is not None:
        edges.append(hi - lo)
    edge = min(edges)
    pad = max(27, int(math.ceil(5.0 * fs / edge)))
    if hi is None:
        sos = sps.butter(_ORDER, lo, btype="highpass", fs=fs, output="sos")
    elif lo is None:
        sos = sps.butter(_ORDER, hi, btype="lowpass", fs=fs, output="sos")
    else:
        sos = sps.butter(_ORDER, [lo, hi], btype="bandpass", fs=fs, output="sos")
    return np.asarray(sos), pad


def _filtered(x: FloatArray, filt: tuple[FloatArray, int]) -> FloatArray:
    sos, pad = filt
    return np.asarray(sps.sosfiltfilt(sos, x - np.mean(x), padlen=min(x.size - 1, pad)))


def band_rms(t: ArrayLike, x: ArrayLike, low_hz: float | None,
             high_hz: float | None = None) -> float:
    """rms of ``x`` band-passed (zero-phase Butterworth) to ``[low_hz, high_hz]`` [unit of x].

    ``high_hz=None`` (or an edge within 2 % of the Nyquist frequency) is a high-pass from
    ``low_hz``; ``low_hz=None`` a low-pass to ``high_hz``. Non-uniform ``t`` is resampled.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(5000) / 5000.0
    >>> x = 0.3 * np.sin(2 * np.pi * 2 * t) + 0.01 * np.sin(2 * np.pi * 750 * t)
    >>> print(round(band_rms(t, x, 530.0, 1060.0) * np.sqrt(2), 4))
    0.01
    """
    tt = _time(t)
    xx = _signal("x", x, "(signal unit)", tt.size)
    dt, (xx,) = _uniform(tt, xx)
    fs = 1.0 / dt
    lo = None if low_hz is None else _positive("low_hz", low_hz, "Hz")
    hi = None if high_hz is None else _positive("high_hz", high_hz, "Hz")
    if lo is not None and lo >= 0.5 * fs:
        raise ValueError(f"low_hz = {lo!r} Hz must be below the Nyquist frequency {0.5 * fs} Hz")
    if lo is not None and hi is not None and hi <= lo:
        raise ValueError(f"high_hz = {hi!r} Hz must exceed low_hz = {lo!r} Hz")
    if tt.size < 16:
        raise ValueError(f"t must contain at least 16 samples for a band filter, got {tt.size}")
    return float(np.sqrt(np.mean(_filtered(xx, _sos(lo, hi, fs)) ** 2)))


def chatter_metrics(t: ArrayLike, u: ArrayLike, e: ArrayLike | None = None, *,
                    cutoff_hz: float = 100.0, scale: float = 1e9,
                    nperseg: int = 1024) -> ChatterMetrics:
    """Frequency, amplitude and caused vibration of the switching band of ``u``.

    Parameters
    ----------
    t : array_like
        Sample times [s], strictly increasing, at least 16 samples.
    u : array_like
        Control signal [V].
    e : array_like, optional
        Tracking error ``r − y`` [m] (or rad); without it the vibration fields are NaN.
    cutoff_hz : float, default 100
        Lowest frequency of the switching band [Hz]: above the tracking command and the
        friction reversals it causes (a 2 Hz test), below the switching.
    scale : float, default 1e9
        Error unit conversion (m → nm).
    nperseg : int, default 1024
        Welch segment length [samples] of the spectrum that locates the band (at most the
        record length): 1024 at 5 kHz is a 4.9 Hz resolution.

    Returns
    -------
    ChatterMetrics

    Examples
    --------
    A ±20 mV square wave at 500 Hz riding on a 2 Hz command (sampled at 10 points per
    period, its fundamental is 4a/(10 sin(π/10)), 1.7 % above the continuous 4a/π):

    >>> import numpy as np
    >>> t = np.arange(5000) / 5000.0
    >>> u = 0.3 * np.sin(2 * np.pi * 2 * t) + 0.02 * np.sign(np.sin(2 * np.pi * 500 * t + 0.1))
    >>> m = chatter_metrics(t, u)
    >>> round(m.frequency_hz), round(m.amplitude_V / (4 * 0.02 / np.pi), 2)
    (500, 1.02)
    """
    tt = _time(t)
    uu = _signal("u", u, "V", tt.size)
    ee = None if e is None else _signal("e", e, "m", tt.size)
    if tt.size < 16:
        raise ValueError(f"t must contain at least 16 samples (s) for a spectrum, got {tt.size}")
    fc = _positive("cutoff_hz", cutoff_hz, "Hz")
    sc = _positive("scale", scale, "(output unit per input unit)")
    if isinstance(nperseg, bool) or not isinstance(nperseg, int) or nperseg < 16:
        raise ValueError(f"nperseg must be an integer >= 16 (samples), got {nperseg!r}")
    tv = chatter_total_variation(tt, uu)
    dt, sig = _uniform(tt, uu, *(() if ee is None else (ee,)))
    uu = sig[0]
    ee = sig[1] if ee is not None else None
    fs = 1.0 / dt
    nyq = 0.5 * fs
    if fc >= _NYQ_EDGE * nyq:
        raise ValueError(f"cutoff_hz = {fc!r} Hz must be below {_NYQ_EDGE:g} × the Nyquist "
                         f"frequency {nyq!r} Hz")
    f, p = sps.welch(uu, fs=fs, nperseg=min(nperseg, uu.size), detrend="constant")
    above = f > fc
    hf_sos = _sos(fc, None, fs)
    hf_rms = float(np.sqrt(np.mean(_filtered(uu, hf_sos) ** 2)))
    hf_err = (math.nan if ee is None
              else sc * float(np.sqrt(np.mean(_filtered(ee, hf_sos) ** 2))))
    nan = math.nan
    # nothing above the cutoff but rounding (a constant or purely slow command): no band
    if not above.any() or not hf_rms > 1e-12 * float(np.max(np.abs(uu))):
        return ChatterMetrics(nan, nan, nan, 0.0, hf_rms, 0.0 if ee is not None else nan,
                              hf_err, tv)
    f_pk = float(f[above][int(np.argmax(p[above]))])
    lo = max(fc, f_pk / BAND_RATIO)
    hi = f_pk * BAND_RATIO
    hi_edge = None if hi >= _NYQ_EDGE * nyq else hi
    band = (f >= lo) & (f <= (hi if hi_edge is not None else nyq))
    f_c = float(np.sum(f[band] * p[band]) / np.sum(p[band]))
    sos = _sos(lo, hi_edge, fs)
    amp = math.sqrt(2.0) * float(np.sqrt(np.mean(_filtered(uu, sos) ** 2)))
    vib = nan if ee is None else sc * float(np.sqrt(np.mean(_filtered(ee, sos) ** 2)))
    return ChatterMetrics(
        frequency_hz=f_c, band_low_hz=lo, band_high_hz=hi_edge if hi_edge is not None else nyq,
        amplitude_V=amp, hf_rms_V=hf_rms, vibration_nm=vib, hf_error_nm=hf_err,
        tv_V_per_s=tv,
    )
