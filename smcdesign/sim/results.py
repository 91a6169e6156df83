"""Result objects of the simulation engine (aligned, labelled signals; CSV; plot)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smcdesign._core.io import atomic_write_csv
from smcdesign.errors import NonFiniteStateError

__all__ = [
    "SimResult",
    "Bound",
    "check_finite",
    "check_divergence",
    "relay_stretch",
    "positive_bound",
    "NonFiniteStateError",
    "DEFAULT_POSITION_BOUND",
]

FloatArray = NDArray[np.float64]

#: Default bound on the measured position [m] of the engines (``position_bound``).
DEFAULT_POSITION_BOUND = 1.0


@dataclass(frozen=True)
class SimResult:
    """Result of a sampled-data run.

    Attributes
    ----------
    t : ndarray, shape (N+1,)
        Sample times [s].
    x : ndarray, shape (N+1, nx)
        Plant states at the sample times (state names in ``states``).
    u : ndarray, shape (N,)
        Motor torque held over [t_k, t_k+1) [N·m].
    slide_position : ndarray, shape (N+1,)
        True slide position x2 [m].
    velocity : ndarray, shape (N+1,)
        Screw speed [rad/s].
    friction : ndarray, shape (N+1,)
        Friction torque [N·m].
    states : tuple of str
        State names.
    signals : dict of str -> ndarray
        Extra per-sample signals (closed loop: command voltage, K, S, measurements, ...),
        each of length N.
    substeps : int or None
        RK4 substeps per sample used by the run (``None`` if not recorded).
    """

    t: FloatArray
    x: FloatArray
    u: FloatArray
    slide_position: FloatArray
    velocity: FloatArray
    friction: FloatArray
    states: tuple[str, ...]
    signals: dict[str, FloatArray] = field(default_factory=dict)
    substeps: int | None = None

    @property
    def position(self) -> FloatArray:
        """Measured body's true position [m] at the samples (alias of ``slide_position``)."""
        return self.slide_position

    @property
    def time(self) -> FloatArray:
        """Sample times [s] (python-control's name for ``t``)."""
        return self.t

    @property
    def sample_times(self) -> FloatArray:
        """The N sample instants t_k (k = 0..N-1) at which ``u`` and ``signals`` are given
        [s]; ``t`` has one more entry, the end of the last sample."""
        return self.t[: self.u.size]

    def to_timeresponse(self) -> Any:
        """The run as a ``control.TimeResponseData``, every signal aligned on
        :attr:`sample_times`: outputs ``position``, ``velocity``, ``friction`` and each entry
        of ``signals``; input ``u``; the states at t_k."""
        import control

        n = self.u.size
        names = ["position", "velocity", "friction", *self.signals]
        outs = np.vstack([self.slide_position[:n], self.velocity[:n], self.friction[:n],
                          *[np.asarray(v, float)[:n] for v in self.signals.values()]])
        return control.TimeResponseData(
            self.t[:n], outs, self.x[:n].T, self.u[None, :], output_labels=names,
            input_labels=["u"], state_labels=list(self.states),
        )

    def state(self, name: str) -> FloatArray:
        """State trajectory by name."""
        if name not in self.states:
            raise KeyError(f"no state {name!r}; states are {self.states}")
        return self.x[:, self.states.index(name)]

    def to_dict(self) -> dict[str, Any]:
        """Arrays as lists, keyed by name."""
        out: dict[str, Any] = {
            "t": self.t.tolist(),
            "u": self.u.tolist(),
            "slide_position": self.slide_position.tolist(),
            "velocity": self.velocity.tolist(),
            "friction": self.friction.tolist(),
        }
        for i, s in enumerate(self.states):
            out[f"x_{s}"] = self.x[:, i].tolist()
        for k, v in self.signals.items():
            out[k] = v.tolist()
        return out

    def to_csv(self, path: str | Path) -> Path:
        """Write one row per sample k = 0..N-1 (atomic). Columns: t, states, u, signals."""
        n = self.u.size
        cols: dict[str, FloatArray] = {"t": self.t[:n]}
        for i, s in enumerate(self.states):
            cols[s] = self.x[:n, i]
        cols["slide_position"] = self.slide_position[:n]
        cols["friction"] = self.friction[:n]
        cols["torque"] = self.u
        for k, v in self.signals.items():
            cols[k] = np.asarray(v)[:n]
        return atomic_write_csv(path, cols, digits=12)

    def plot(self, axes: Any = None) -> Any:
        """Slide position [µm] and torque [N·m] against time. Returns the axes."""
        import matplotlib.pyplot as plt

        if axes is None:
            _, axes = plt.subplots(2, 1, sharex=True)
        axes[0].plot(self.t, self.slide_position * 1e6)
        axes[0].set_ylabel("slide position [µm]")
        axes[1].step(self.t[:-1], self.u, where="post")
        axes[1].set_ylabel("torque [N·m]")
        axes[1].set_xlabel("time [s]")
        return axes


def positive_bound(name: str, value: object, unit: str) -> float:
    """A bound > 0 [``unit``] of a divergence check, as a float; ``math.inf`` switches the
    check off. Raises ``ValueError`` naming ``name`` otherwise."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
        raise ValueError(f"{name} must be a number > 0 [{unit}] (inf: none), got {value!r}")
    v = float(value)
    if not v > 0:
        raise ValueError(f"{name} must be a number > 0 [{unit}] (inf: none), got {v!r}")
    return v


def check_finite(t: FloatArray, x: FloatArray, names: tuple[str, ...]) -> None:
    """Raise :class:`NonFiniteStateError` naming the first step with a non-finite state."""
    check_divergence(t, x, names)


@dataclass(frozen=True)
class Bound:
    """A physical bound on one signal of a run, for :func:`check_divergence`.

    Attributes
    ----------
    label : str
        What the signal is, for the message (``"state 'omega'"``, ``"measured position"``).
    values : ndarray
        The signal at the samples (index = step k; may be shorter than ``t``).
    limit : float
        Largest admissible magnitude (``inf``: only finiteness is checked).
    unit : str
        Unit of the signal.
    why : str
        Where the limit comes from (``"10 x the steady speed at 1 N·m"``).
    """

    label: str
    values: FloatArray
    limit: float
    unit: str
    why: str = ""


def _violation(t: FloatArray, b: Bound) -> tuple[int, int, str] | None:
    v = np.asarray(b.values, dtype=float).ravel()
    ok = np.abs(v) <= b.limit  # NaN compares False: caught here too
    if ok.all():
        return None
    over = np.flatnonzero(~ok)
    k = int(over[0])
    val = float(v[k])
    where = f"at step {k} (t = {t[k]:.6g} s)"
    if not math.isfinite(val):
        return k, 0, f"{b.label} became non-finite {where} ({val})"
    why = f" ({b.why})" if b.why else ""
    return k, 1, (f"{b.label} ran away {where}: {val:.6g} {b.unit}, beyond "
                  f"±{b.limit:.6g} {b.unit}{why}")


def check_divergence(
    t: FloatArray, x: FloatArray, names: Sequence[str], bounds: Sequence[Bound] = (),
    events: Sequence[tuple[int, str]] = (),
) -> None:
    """Check a whole trajectory at once; raise :class:`NonFiniteStateError` at its first bad
    sample.

    The run diverged at the first step k where a state of ``x`` (shape (N+1, n), columns
    ``names``) is NaN or infinite, or a signal of ``bounds`` is non-finite or beyond its
    limit, or at the step of one of ``events`` (``(k, message)`` pairs found by the caller's
    own vectorised checks). The message names the step k, the time t_k, the signal and its
    value (one line); at equal steps a non-finite state is reported first. Vectorised: no
    Python loop over the samples.
    """
    found: list[tuple[int, int, str]] = [(int(k), 2, msg) for k, msg in events]
    xx = np.asarray(x, dtype=float)
    fin = np.isfinite(xx.reshape(xx.shape[0], -1))
    bad = np.argwhere(~fin) if not fin.all() else np.empty((0, 2), dtype=np.intp)
    if bad.size:
        k, j = int(bad[0, 0]), int(bad[0, 1])
        found.append((k, -1, f"state {names[j]!r} became non-finite at step {k} "
                             f"(t = {t[k]:.6g} s; value {float(xx[k, j])})"))
    for b in bounds:
        hit = _violation(t, b)
        if hit is not None:
            found.append(hit)
    if found:
        raise NonFiniteStateError(min(found, key=lambda f: (f[0], f[1]))[2])


def relay_stretch(t: FloatArray, v: FloatArray, u_max: float, relay_time: float, T: float,
                  reversals: int) -> list[tuple[int, str]]:
    """The first full-scale relay stretch of the DAC command ``v`` (see
    :mod:`smcdesign.sim.closedloop`): at least ``relay_time`` [s] of samples at ±``u_max``
    switching between the limits at least ``reversals`` times, vectorised: ``[(k0,
    message)]`` (k0 the stretch's first step) or ``[]``."""
    need = relay_time / T
    if not math.isfinite(need) or v.size < need:
        return []
    sat = np.abs(v) >= u_max
    if np.count_nonzero(sat) < need:  # no saturated stretch can be long enough
        return []
    idx = np.arange(v.size)
    start = np.maximum.accumulate(np.where(sat, 0, idx + 1))  # stretch start per sample
    flip = np.zeros(v.size, dtype=np.int64)
    flip[1:] = sat[1:] & sat[:-1] & (v[1:] != v[:-1])
    flips = np.cumsum(flip)
    start_c = np.minimum(start, v.size - 1)
    hit = np.flatnonzero(sat & (idx - start + 1 >= need)
                         & (flips - flips[start_c] >= reversals))
    if not hit.size:
        return []
    k1 = int(hit[0])
    k0 = int(start[k1])
    n_rev = int(flips[k1] - flips[k0])
    return [(k0, (
        f"the loop lost control at step {k0} (t = {t[k0]:.6g} s): the DAC command sat at "
        f"its limits ±{u_max:g} V on every sample from there to step {k1} "
        f"({t[k1] - t[k0]:.6g} s), switching between them {n_rev} times; the controller "
        f"acts as a full-scale relay (relay_time = {relay_time:g} s): its gains or "
        "demand have run away"
    ))]
