"""Matplotlib figures of the paper's experiments (Figs. 2–12) and more.

Every function takes result objects, returns a ``Figure`` and labels axes with units in the
paper's conventions (slide position in µm, control in volts).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "friction_map_figure",
    "open_loop_figure",
    "tracking_figure",
    "voltage_figure",
    "gain_figure",
    "step_figure",
    "comparison_figure",
]


def _fig(nrows: int = 1, height: float = 3.2) -> tuple[Any, Any]:
    # no matplotlib.use(): the caller's backend (inline in Jupyter, Agg headless) is kept
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(nrows, 1, figsize=(6.4, height * nrows), sharex=nrows > 1,
                           constrained_layout=True)
    return fig, ax


def friction_map_figure(velocity_um_s: ArrayLike, volts: ArrayLike, title: str,
                        model_v: ArrayLike | None = None,
                        model_volts: ArrayLike | None = None) -> Any:
    """Fig. 2: steady control voltage against slide velocity (log-symmetric axis)."""
    fig, ax = _fig()
    ax.plot(velocity_um_s, volts, "o", ms=4, label="virtual rig (PI velocity runs)")
    if model_v is not None and model_volts is not None:
        ax.plot(model_v, model_volts, "-", lw=1, label="true steady-state friction")
    ax.set_xscale("symlog", linthresh=1.0)
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("slide velocity [µm/s]")
    ax.set_ylabel("control voltage [V]")
    ax.set_title(title)
    ax.legend(loc="upper left", fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    return fig


def open_loop_figure(t: ArrayLike, position_um: ArrayLike, volts: ArrayLike, title: str) -> Any:
    """Fig. 3: open-loop slide displacement under a small voltage."""
    fig, ax = _fig(2, 2.4)
    ax[0].plot(t, position_um)
    ax[0].set_ylabel("slide position [µm]")
    ax[0].set_title(title)
    ax[1].plot(t, volts)
    ax[1].set_ylabel("input [V]")
    ax[1].set_xlabel("time [s]")
    for a in ax:
        a.grid(True, alpha=0.3)
    return fig


def tracking_figure(t: ArrayLike, r: ArrayLike, y: ArrayLike, title: str) -> Any:
    """Figs. 4/9: reference (dashed) and measured position (solid), with the error."""
    fig, ax = _fig(2, 2.6)
    tt = np.asarray(t)
    rr = np.asarray(r) * 1e6
    yy = np.asarray(y) * 1e6
    ax[0].plot(tt, rr, "--", label="reference")
    ax[0].plot(tt, yy, "-", lw=1, label="measured")
    ax[0].set_ylabel("slide position [µm]")
    ax[0].legend(fontsize=8)
    ax[0].set_title(title)
    ax[1].plot(tt, (rr - yy) * 1e3, lw=0.8)
    ax[1].set_ylabel("error [nm]")
    ax[1].set_xlabel("time [s]")
    for a in ax:
        a.grid(True, alpha=0.3)
    return fig


def voltage_figure(t: ArrayLike, v: ArrayLike, title: str) -> Any:
    """Figs. 5/10: control voltage."""
    fig, ax = _fig(1, 2.8)
    ax.plot(t, v, lw=0.7)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("control voltage [V]")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    return fig


def gain_figure(t: ArrayLike, K: ArrayLike, title: str, K_fixed: float | None = None) -> Any:
    """Fig. 6: variable switching gain (and the fixed gain chosen from its mean)."""
    fig, ax = _fig(1, 2.8)
    ax.plot(t, K, lw=0.7, label="variable K")
    if K_fixed is not None:
        ax.axhline(K_fixed, color="C3", ls="--", label=f"mean = {K_fixed:.3f} V")
        ax.legend(fontsize=8)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("switching gain K [V]")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    return fig


def step_figure(t: ArrayLike, r: ArrayLike, y: ArrayLike, v: ArrayLike, title: str) -> Any:
    """Figs. 7/8/11/12: positioning response and its control voltage."""
    fig, ax = _fig(2, 2.6)
    ax[0].plot(t, np.asarray(r) * 1e6, "--", label="command")
    ax[0].plot(t, np.asarray(y) * 1e6, "-", lw=1, label="measured")
    ax[0].set_ylabel("slide position [µm]")
    ax[0].legend(fontsize=8)
    ax[0].set_title(title)
    ax[1].plot(t, v, lw=0.7)
    ax[1].set_ylabel("control voltage [V]")
    ax[1].set_xlabel("time [s]")
    for a in ax:
        a.grid(True, alpha=0.3)
    return fig


def comparison_figure(t: ArrayLike, r: ArrayLike, runs: dict[str, ArrayLike], title: str) -> Any:
    """Tracking error of several controllers on the same test [nm]."""
    fig, ax = _fig(1, 3.0)
    rr = np.asarray(r)
    for name, y in runs.items():
        ax.plot(t, (rr - np.asarray(y)) * 1e9, lw=0.8, label=name)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("tracking error [nm]")
    ax.set_title(title)
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    return fig
