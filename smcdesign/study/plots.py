"""Matplotlib figures of the paper's experiments (Figs. 2–12) and more.

Every function takes result arrays in SI units (positions in m, or rad for a rotary axis;
velocities in m/s or rad/s; commands in V), returns a ``Figure`` and labels its axes with
units chosen from the data: :func:`si_scale` picks the SI prefix that puts the plotted
numbers between ~0.1 and ~1000 (a 1 µm sine in µm, its error in nm). Titles that name a
test are built from the data too (:func:`describe_sine`, :func:`describe_step`).

Figures are cheap to render: long traces are decimated to what the pixels show
(:func:`decimate`: the min and max of each pixel column, in time order, so every peak and
the switching band's envelope survive), and the margins are fixed in inches instead of
solved by constrained layout.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "FIGURE_FORMATS",
    "si_scale",
    "sine_parameters",
    "describe_sine",
    "describe_step",
    "friction_map_figure",
    "open_loop_figure",
    "tracking_figure",
    "voltage_figure",
    "gain_figure",
    "step_figure",
    "sine_experiment_figure",
    "comparison_figure",
    "regime_figure",
    "decimate",
]

#: File formats the study's figures can be written in (``run_study(fig_format=...)``).
FIGURE_FORMATS = ("png", "pdf", "svg")

_PREFIXES = {-15: "f", -12: "p", -9: "n", -6: "µ", -3: "m", 0: "", 3: "k", 6: "M"}


def si_scale(values: ArrayLike | float, unit: str = "m") -> tuple[float, str]:
    """Scale factor and unit label that put ``values`` between ~0.1 and ~1000.

    The magnitude is the largest finite ``|value|``; the prefix is the power of 1000 at or
    below it (``1e-9`` m → nm, ``5e-6`` m → µm, ``2e-3`` m → mm, ``0.4`` V → mV). All-zero
    or empty data keeps the unit as it is.

    Returns
    -------
    (float, str)
        Multiply the data by the factor and label it with the string (e.g. ``(1e6, "µm")``).
    """
    a = np.abs(np.asarray(values, dtype=float)).ravel()
    a = a[np.isfinite(a)]
    mag = float(a.max()) if a.size else 0.0
    if mag <= 0.0:
        return 1.0, unit
    exp = 3 * math.floor(math.log10(mag) / 3 + 1e-9)
    exp = min(max(exp, min(_PREFIXES)), max(_PREFIXES))
    return 10.0 ** -exp, f"{_PREFIXES[exp]}{unit}"


def _fmt_quantity(value: float, unit: str) -> str:
    scale, label = si_scale(value, unit)
    return f"{value * scale:.3g} {label}"


def sine_parameters(t: ArrayLike, r: ArrayLike) -> tuple[float, float]:
    """Peak amplitude and frequency [Hz] of a sampled sine reference ``r(t)``.

    A least-squares fit of ``c + a sin(2π f t) + b cos(2π f t)``: ``f`` refined around the
    peak of the zero-padded spectrum when the record holds at least 1.5 cycles, otherwise
    around the best point of a log grid from a quarter cycle per record to a tenth of the
    Nyquist frequency; the amplitude is ``hypot(a, b)``. Works on records shorter than a
    period.
    """
    from scipy.optimize import minimize_scalar

    tt = np.asarray(t, dtype=float)
    rr = np.asarray(r, dtype=float)
    ok = np.isfinite(rr) & np.isfinite(tt)
    tt, rr = tt[ok], rr[ok]
    if rr.size < 4 or float(np.ptp(rr)) <= 0 or float(np.ptp(tt)) <= 0:
        return 0.0, 0.0
    tt = tt - tt[0]
    span = float(tt[-1])
    dt = span / (tt.size - 1)

    def fit(f: float) -> tuple[float, NDArray[np.float64]]:
        w = 2 * np.pi * f * tt
        A = np.column_stack([np.ones_like(tt), np.sin(w), np.cos(w)])
        coef, *_ = np.linalg.lstsq(A, rr, rcond=None)
        return float(np.sum((A @ coef - rr) ** 2)), coef

    lo, hi = 0.25 / span, max(0.05 / dt, 0.5 / span)
    # a record of at least 1.5 cycles: the peak of the zero-padded spectrum is within half
    # a natural bin (1/span) of the frequency, so the refinement brackets it; shorter
    # records search the log grid (the spectral peak is then biased by the record's edges)
    nfft = 1 << int(np.ceil(np.log2(8 * rr.size)))
    spec = np.abs(np.fft.rfft(rr - rr.mean(), nfft))
    freqs = np.fft.rfftfreq(nfft, dt)
    k = int(np.argmax(spec[1:])) + 1
    f_peak = float(freqs[k])
    if f_peak * span >= 1.5 and lo <= f_peak <= hi:
        grid = np.array([f_peak])
        a, b = max(lo, f_peak - 0.5 / span), min(hi, f_peak + 0.5 / span)
        cost = [fit(f_peak)[0]]
        i = 0
    else:
        grid = np.geomspace(lo, hi, 400)
        cost = [fit(f)[0] for f in grid]
        i = int(np.argmin(cost))
        a, b = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    best = minimize_scalar(lambda f: fit(f)[0], bounds=(a, b), method="bounded",
                           options={"xatol": 1e-9 * b})
    f = float(best.x) if best.fun <= cost[i] else float(grid[i])
    coef = fit(f)[1]
    return float(np.hypot(coef[1], coef[2])), f


def describe_sine(t: ArrayLike, r: ArrayLike, unit: str = "m") -> str:
    """``"5 µm, 2 Hz sine"``: the amplitude and frequency of the reference in the data."""
    amp, f = sine_parameters(t, r)
    return f"{_fmt_quantity(amp, unit)}, {f:.3g} Hz sine"


def describe_step(r: ArrayLike, unit: str = "m") -> str:
    """``"2.5 µm step"``: the size of the step command in the data."""
    rr = np.asarray(r, dtype=float)
    rr = rr[np.isfinite(rr)]
    size = float(rr[-1] - rr[0]) if rr.size else 0.0
    return f"{_fmt_quantity(size, unit)} step"


#: Width of every figure [in] and the number of min/max buckets a trace is decimated to
#: (≥ the axes' width in pixels at the study's 110 dpi: 6.4 in × 110 ≈ 700 px).
FIG_WIDTH = 6.4
DECIMATE_BUCKETS = 800
#: Fixed margins [in]: left (y label and ticks), right, top (title), bottom (x label), gap.
_MARGINS = (0.85, 0.15, 0.4, 0.5, 0.45)


def decimate(t: ArrayLike, x: ArrayLike, buckets: int = DECIMATE_BUCKETS
             ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Min/max decimation of a trace: at most ``2 × buckets`` of its samples.

    Each of ``buckets`` equal runs of samples keeps its minimum and its maximum sample (in
    time order, with their own times), so a line drawn over ``buckets`` pixel columns looks
    the same as the full trace: every peak and the envelope of a switching band survive.
    Traces of at most ``2 × buckets`` samples are returned unchanged.

    Examples
    --------
    >>> t = np.arange(10_000) * 2e-4
    >>> x = np.sin(2 * np.pi * 2 * t) + 0.01 * (-1.0) ** np.arange(t.size)
    >>> td, xd = decimate(t, x, 500)
    >>> td.size, bool(xd.max() == x.max()), bool(xd.min() == x.min())
    (1000, True, True)
    """
    tt = np.asarray(t, dtype=float)
    xx = np.asarray(x, dtype=float)
    n = tt.size
    if n <= 2 * buckets:
        return tt, xx
    m = -(-n // buckets)  # samples per bucket (the last one padded with its last sample)
    rows = -(-n // m)
    pad = np.concatenate([xx, np.full(rows * m - n, xx[-1])]).reshape(rows, m)
    finite = np.isfinite(pad)
    i_lo = np.argmin(np.where(finite, pad, np.inf), axis=1)
    i_hi = np.argmax(np.where(finite, pad, -np.inf), axis=1)
    base = np.arange(rows) * m
    idx = np.sort(np.stack([base + i_lo, base + i_hi], axis=1), axis=1).ravel()
    idx = np.minimum(idx, n - 1)
    return tt[idx], xx[idx]


def _fig(nrows: int = 1, height: float = 3.2, ncols: int = 1,
         width: float = FIG_WIDTH) -> tuple[Any, Any]:
    # no matplotlib.use(): the caller's backend (inline in Jupyter, Agg headless) is kept
    import matplotlib.pyplot as plt

    h = height * nrows
    # columns of a grid show different quantities on x: share it within a column only
    fig, ax = plt.subplots(nrows, ncols, figsize=(width, h),
                           sharex="col" if ncols > 1 else nrows > 1,
                           squeeze=not (nrows > 1 and ncols > 1))
    from matplotlib.ticker import MaxNLocator

    # at most ~4 labelled y ticks per panel: enough to read a value, less text to render
    # (a log or symlog scale set later replaces the locator)
    for a in np.ravel(ax):
        a.yaxis.set_major_locator(MaxNLocator(nbins=4))
    left, right, top, bottom, gap = _MARGINS
    fig.subplots_adjust(left=left / width, right=1 - right / width, top=1 - top / h,
                        bottom=bottom / h, hspace=gap / (height - gap),
                        wspace=0.3 if ncols > 1 else 0.2)
    return fig, ax


def _window(t: NDArray[np.float64], window_s: float | None) -> int:
    """Samples of the smoothing window: ``window_s`` or 1/100 of the record (≤ 5 ms)."""
    if t.size < 2:
        return 1
    dt = float(np.median(np.diff(t)))
    if window_s is None:
        window_s = min(5e-3, float(t[-1] - t[0]) / 100)
    n = int(round(window_s / dt)) if dt > 0 else 1
    return max(1, n | 1)  # odd: centred


def _smooth_and_band(t: ArrayLike, x: ArrayLike, window_s: float | None = None
                     ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], int]:
    """Centred moving average and moving min/max envelope of ``x`` (edges padded)."""
    xx = np.asarray(x, dtype=float)
    n = _window(np.asarray(t, dtype=float), window_s)
    if n <= 1 or xx.size < n:
        return xx, xx, xx, 1
    pad = np.pad(xx, n // 2, mode="edge")
    win = np.lib.stride_tricks.sliding_window_view(pad, n)
    return win.mean(axis=1), win.min(axis=1), win.max(axis=1), n


def _plot_command(ax: Any, t: ArrayLike, v: ArrayLike, label: str = "control") -> None:
    """Switching command: light min/max band behind its low-passed trace, with a legend."""
    tt = np.asarray(t, dtype=float)
    mean, lo, hi, n = _smooth_and_band(tt, v)
    if n > 1:
        dt = float(np.median(np.diff(tt)))
        ms = n * dt * 1e3
        # the band is already a moving min/max: every stride-th sample of it is what the
        # pixels show (the window is wider than a pixel column)
        stride = max(1, tt.size // DECIMATE_BUCKETS)
        ax.fill_between(tt[::stride], lo[::stride], hi[::stride], color="C0", alpha=0.2,
                        lw=0, label=f"switching band (min–max over {ms:.3g} ms)")
        ax.plot(tt[::stride], mean[::stride], color="C0", lw=1.0,
                label=f"{label}, {ms:.3g} ms moving average")
    else:
        ax.plot(*decimate(tt, mean), color="C0", lw=1.0, label=label)
    ax.legend(fontsize=8, loc="best")


def _symlog_ticks(vmax: float, linthresh: float) -> tuple[list[float], list[str], list[float]]:
    """Major ticks (0 and ±decades from ``linthresh``), their labels, and the minor ticks."""
    k0 = int(math.floor(math.log10(linthresh) + 1e-9))
    k1 = int(math.ceil(math.log10(vmax) - 1e-9))
    decades = list(range(k0, max(k1, k0) + 1))
    step = max(1, math.ceil(len(decades) / 5))  # at most ~5 labels per side
    major = [10.0 ** k for k in decades[::step]]
    minor = [m * 10.0 ** k for k in decades for m in range(2, 10) if m * 10.0 ** k <= vmax]
    minor += [10.0 ** k for k in decades if 10.0 ** k not in major]

    def lab(x: float) -> str:
        return f"{x:g}" if 1e-3 <= x < 1e5 else f"$10^{{{int(round(math.log10(x)))}}}$"

    locs = [-x for x in major[::-1]] + [0.0] + major
    labels = ["−" + lab(x) for x in major[::-1]] + ["0"] + [lab(x) for x in major]
    return locs, labels, [-x for x in minor] + minor


def friction_map_figure(velocity: ArrayLike, volts: ArrayLike, title: str,
                        model_v: ArrayLike | None = None,
                        model_volts: ArrayLike | None = None, *, unit: str = "m") -> Any:
    """Fig. 2: steady control voltage against slide velocity [``unit``/s] (symmetric log).

    The linear part of the axis spans ±``linthresh``, the power of ten at or below the
    smallest measured |velocity|; ticks are explicit (0 and ±decades), so none overlap at
    zero.
    """
    fig, ax = _fig()
    vel = np.asarray(velocity, dtype=float)
    mv = None if model_v is None else np.asarray(model_v, dtype=float)
    allv = vel if mv is None else np.concatenate([vel, mv])
    mags = np.abs(allv[np.isfinite(allv) & (allv != 0)])
    if mags.size:
        scale, label = si_scale(math.sqrt(float(mags.min()) * float(mags.max())), unit)
    else:
        scale, label = 1.0, unit
    ax.plot(vel * scale, volts, "o", ms=4, label="virtual rig (PI velocity runs)")
    if mv is not None and model_volts is not None:
        ax.plot(mv * scale, model_volts, "-", lw=1, label="true steady-state friction")
    meas = np.abs(vel[np.isfinite(vel) & (vel != 0)]) * scale
    if meas.size:
        linthresh = 10.0 ** math.floor(math.log10(float(meas.min())) + 1e-9)
        vmax = float(mags.max()) * scale
        ax.set_xscale("symlog", linthresh=linthresh, linscale=1.0)
        locs, labels, minor = _symlog_ticks(vmax, linthresh)
        ax.set_xticks(locs, labels)
        ax.set_xticks(minor, minor=True)
        ax.set_xlim(-vmax * 1.3, vmax * 1.3)
    ax.axhline(0, color="k", lw=0.5)
    ax.axvline(0, color="k", lw=0.5)
    ax.set_xlabel(f"slide velocity [{label}/s]")
    ax.set_ylabel("control voltage [V]")
    ax.set_title(title)
    ax.legend(loc="upper left", fontsize=8)
    ax.grid(True, which="major", alpha=0.3)
    return fig


def open_loop_figure(t: ArrayLike, position: ArrayLike, volts: ArrayLike, title: str,
                     *, unit: str = "m") -> Any:
    """Fig. 3: open-loop slide displacement [``unit``, SI] under a small voltage."""
    fig, ax = _fig(2, 2.4)
    pos = np.asarray(position, dtype=float)
    scale, label = si_scale(pos, unit)
    ax[0].plot(*decimate(t, pos * scale))
    ax[0].set_ylabel(f"slide position [{label}]")
    ax[0].set_title(title)
    ax[1].plot(*decimate(t, volts))
    ax[1].set_ylabel("input [V]")
    ax[1].set_xlabel("time [s]")
    for a in ax:
        a.grid(True, alpha=0.3)
    return fig


def tracking_figure(t: ArrayLike, r: ArrayLike, y: ArrayLike, title: str,
                    *, unit: str = "m") -> Any:
    """Figs. 4/9: reference (dashed) and measured position (solid), with the error."""
    fig, ax = _fig(2, 2.6)
    tt = np.asarray(t)
    rr = np.asarray(r, dtype=float)
    yy = np.asarray(y, dtype=float)
    scale, label = si_scale(np.concatenate([rr, yy]), unit)
    ax[0].plot(*decimate(tt, rr * scale), "--", label="reference")
    ax[0].plot(*decimate(tt, yy * scale), "-", lw=1, label="measured")
    ax[0].set_ylabel(f"slide position [{label}]")
    ax[0].legend(fontsize=8)
    ax[0].set_title(title)
    err = rr - yy
    escale, elabel = si_scale(err, unit)
    ax[1].plot(*decimate(tt, err * escale), lw=0.8)
    ax[1].set_ylabel(f"error [{elabel}]")
    ax[1].set_xlabel("time [s]")
    for a in ax:
        a.grid(True, alpha=0.3)
    return fig


def voltage_figure(t: ArrayLike, v: ArrayLike, title: str) -> Any:
    """Figs. 5/10: control voltage: its switching band behind the low-passed command."""
    fig, ax = _fig(1, 2.8)
    _plot_command(ax, t, v, "control voltage")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("control voltage [V]")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    return fig


def gain_figure(t: ArrayLike, K: ArrayLike, title: str, K_fixed: float | None = None) -> Any:
    """Fig. 6: variable switching gain K itself (thin), its moving average, and the mean."""
    fig, ax = _fig(1, 2.8)
    tt = np.asarray(t, dtype=float)
    kk = np.asarray(K, dtype=float)
    mean, _, _, n = _smooth_and_band(tt, kk)
    ax.plot(*decimate(tt, kk), lw=0.5, color="C0", alpha=0.45, label="variable K (per sample)")
    if n > 1:
        ms = n * float(np.median(np.diff(tt))) * 1e3
        stride = max(1, tt.size // DECIMATE_BUCKETS)  # smooth: its samples are enough
        ax.plot(tt[::stride], mean[::stride], lw=1.2, color="C0",
                label=f"K, {ms:.3g} ms moving average")
    if K_fixed is not None:
        ax.axhline(K_fixed, color="C3", ls="--", label=f"mean = {K_fixed:.3f} V")
    ax.legend(fontsize=8)
    ax.set_ylim(bottom=min(0.0, float(np.nanmin(kk))) if kk.size else 0.0)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("switching gain K [V]")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    return fig


def sine_experiment_figure(t: ArrayLike, r: ArrayLike, y: ArrayLike, v: ArrayLike,
                           title: str, K: ArrayLike | None = None,
                           K_fixed: float | None = None, *, unit: str = "m") -> Any:
    """One tracking experiment in one figure: Figs. 4–6 (or 9–10) stacked on one time axis.

    Panels: reference (dashed) and measured position; tracking error; control voltage (its
    switching band behind the low-passed command); and, when ``K`` is given, the switching
    gain with its moving average and ``K_fixed`` (the mean) as a dashed line. One figure
    instead of three: the same traces for less than half the rendering cost (shared tick
    labels, one title, one file).
    """
    n = 4 if K is not None else 3
    fig, ax = _fig(n, 1.9)
    tt = np.asarray(t, dtype=float)
    rr = np.asarray(r, dtype=float)
    yy = np.asarray(y, dtype=float)
    scale, label = si_scale(np.concatenate([rr, yy]), unit)
    ax[0].plot(*decimate(tt, rr * scale), "--", label="reference")
    ax[0].plot(*decimate(tt, yy * scale), "-", lw=1, label="measured")
    ax[0].set_ylabel(f"position [{label}]")
    ax[0].legend(fontsize=7, loc="upper right")
    ax[0].set_title(title, fontsize=10)
    err = rr - yy
    escale, elabel = si_scale(err, unit)
    ax[1].plot(*decimate(tt, err * escale), lw=0.8)
    ax[1].set_ylabel(f"error [{elabel}]")
    _plot_command(ax[2], tt, v, "control voltage")
    ax[2].set_ylabel("control [V]")
    if K is not None:
        kk = np.asarray(K, dtype=float)
        mean, _, _, nw = _smooth_and_band(tt, kk)
        ax[3].plot(*decimate(tt, kk), lw=0.5, color="C0", alpha=0.45,
                   label="variable K (per sample)")
        if nw > 1:
            ms = nw * float(np.median(np.diff(tt))) * 1e3
            stride = max(1, tt.size // DECIMATE_BUCKETS)
            ax[3].plot(tt[::stride], mean[::stride], lw=1.2, color="C0",
                       label=f"K, {ms:.3g} ms moving average")
        if K_fixed is not None:
            ax[3].axhline(K_fixed, color="C3", ls="--", label=f"mean = {K_fixed:.3f} V")
        ax[3].legend(fontsize=7, loc="upper right")
        ax[3].set_ylim(bottom=min(0.0, float(np.nanmin(kk))) if kk.size else 0.0)
        ax[3].set_ylabel("gain K [V]")
    ax[-1].set_xlabel("time [s]")
    for a in ax:
        a.grid(True, alpha=0.3)
    return fig


def step_figure(t: ArrayLike, r: ArrayLike, y: ArrayLike, v: ArrayLike, title: str,
                *, unit: str = "m") -> Any:
    """Figs. 7/8/11/12: positioning response and its control voltage."""
    fig, ax = _fig(2, 2.6)
    rr = np.asarray(r, dtype=float)
    yy = np.asarray(y, dtype=float)
    scale, label = si_scale(np.concatenate([rr, yy]), unit)
    ax[0].plot(*decimate(t, rr * scale), "--", label="command")
    ax[0].plot(*decimate(t, yy * scale), "-", lw=1, label="measured")
    ax[0].set_ylabel(f"slide position [{label}]")
    ax[0].legend(fontsize=8)
    ax[0].set_title(title)
    _plot_command(ax[1], t, v, "control voltage")
    ax[1].set_ylabel("control voltage [V]")
    ax[1].set_xlabel("time [s]")
    for a in ax:
        a.grid(True, alpha=0.3)
    return fig


def comparison_figure(t: ArrayLike, r: ArrayLike, runs: dict[str, ArrayLike], title: str,
                      *, unit: str = "m") -> Any:
    """Tracking error of several controllers on the same test."""
    fig, ax = _fig(1, 3.0)
    rr = np.asarray(r, dtype=float)
    errs = {name: rr - np.asarray(y, dtype=float) for name, y in runs.items()}
    scale, label = si_scale(np.concatenate([*errs.values(), np.zeros(1)]), unit)
    for name, e in errs.items():
        ax.plot(*decimate(t, e * scale), lw=0.8, label=name)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"tracking error [{label}]")
    ax.set_title(title)
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    return fig


#: Line style of each regime-map controller: (colour, marker, label).
_REGIME_STYLE = {
    "vgsmc": ("C0", "o", "VGSMC (causal)"),
    "smc": ("C1", "s", "SMC, K = mean VGSMC gain"),
    "smc2x": ("C2", "^", "SMC, 2K"),
    "vgsmc_bl": ("C0", "o", "VGSMC + boundary layer"),
    "smc_bl": ("C1", "s", "SMC + boundary layer"),
}


def regime_figure(doc: dict[str, Any], title: str) -> Any:
    """The regime map: rms error (top row) and switching-band vibration (bottom row) of
    every controller against each sweep's level; boundary-layer runs dashed."""
    sweeps = doc["sweeps"]
    ncol = max(1, len(sweeps))
    fig, ax = _fig(2, 2.6, ncols=ncol, width=3.3 * ncol)
    ax = np.asarray(ax).reshape(2, ncol)
    for j, (name, sw) in enumerate(sweeps.items()):
        lv = np.asarray(sw["levels"], dtype=float)
        for c, (col, mk, lab) in _REGIME_STYLE.items():
            ls = "--" if c.endswith("_bl") else "-"
            for i, key in enumerate(("rms_error_nm", "chatter_vibration_nm")):
                vals = np.array([np.nan if v is None else v for v in sw["runs"][c][key]])
                ax[i, j].plot(lv, vals, ls=ls, color=col, marker=mk, ms=4, lw=1,
                              mfc="none" if c.endswith("_bl") else col, label=lab)
        ax[0, j].set_title(f"{name.replace('_', ' ')}", fontsize=9)
        ax[1, j].set_xlabel(sw["label"])
        for i in range(2):
            ax[i, j].set_yscale("log")
            ax[i, j].grid(True, which="both", alpha=0.3)
    ax[0, 0].set_ylabel("rms error [nm]")
    ax[1, 0].set_ylabel("band vibration [nm]")
    ax[0, 0].legend(fontsize=6, loc="best")
    fig.suptitle(title, fontsize=10)
    # room for the suptitle above the column titles
    fig.subplots_adjust(top=1 - 0.7 / fig.get_figheight())
    return fig
