"""What the canonical experiments of a friction model take and return: time-series
validation and the response objects (:class:`FrictionResponse`, :class:`MassResponse`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from smcdesign._core.validate import fmt
from smcdesign.errors import NonFiniteStateError

__all__ = ["FrictionResponse", "MassResponse", "validate_time_series"]

FloatArray = NDArray[np.float64]


def validate_time_series(
    t: ArrayLike, **signals: ArrayLike
) -> tuple[FloatArray, dict[str, FloatArray]]:
    """Check a time vector and signals sampled on it; raise ``ValueError`` naming the field.

    ``t`` must be 1-D, finite, strictly increasing with at least two samples; each signal
    must be 1-D, the same length and finite (a scalar is broadcast).
    """
    tt = np.asarray(t, dtype=float)
    if tt.ndim != 1:
        raise ValueError(f"t must be a 1-D array, got shape {tt.shape}")
    if tt.size < 2:
        raise ValueError(f"t must have at least 2 samples, got {tt.size}")
    bad = np.flatnonzero(~np.isfinite(tt))
    if bad.size:
        raise ValueError(f"t[{bad[0]}] is not finite ({fmt(tt[bad[0]])})")
    dt = np.diff(tt)
    bad = np.flatnonzero(dt <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise ValueError(
            f"t must be strictly increasing: t[{i}]={fmt(tt[i])} <= t[{i - 1}]={fmt(tt[i - 1])}"
        )
    out: dict[str, FloatArray] = {}
    for name, sig in signals.items():
        s = np.asarray(sig, dtype=float)
        if s.ndim == 0:
            s = np.full_like(tt, float(s))
        if s.ndim != 1:
            raise ValueError(f"{name} must be a 1-D array, got shape {s.shape}")
        if s.shape != tt.shape:
            raise ValueError(
                f"{name} has {s.size} samples but t has {tt.size}: lengths must match"
            )
        bad = np.flatnonzero(~np.isfinite(s))
        if bad.size:
            raise ValueError(f"{name}[{bad[0]}] is not finite ({fmt(s[bad[0]])})")
        out[name] = s
    return tt, out


@dataclass(frozen=True)
class FrictionResponse:
    """Response to a prescribed velocity: samples at the input times.

    Attributes
    ----------
    t : ndarray
        Time [s].
    v : ndarray
        Prescribed velocity [m/s].
    z : ndarray
        Internal state [m]: shape (N,) for one-state models, (N, nz) otherwise.
    force : ndarray
        Friction force [N].
    """

    t: FloatArray
    v: FloatArray
    z: FloatArray
    force: FloatArray

    def to_dict(self) -> dict[str, list[Any]]:
        """Arrays as lists."""
        return {k: getattr(self, k).tolist() for k in ("t", "v", "z", "force")}

    def to_csv(self, path: Any) -> None:
        """Write ``t,v,z...,force`` columns (atomic)."""
        from smcdesign._core.io import atomic_write_csv

        cols: dict[str, Any] = {"t": self.t, "v": self.v}
        if self.z.ndim == 1:
            cols["z"] = self.z
        else:
            cols.update({f"z{i + 1}": self.z[:, i] for i in range(self.z.shape[1])})
        cols["force"] = self.force
        atomic_write_csv(path, cols)

    def plot(self, ax: Any = None) -> Any:
        """Friction force against velocity (hysteresis loop). Returns the axes."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots()
        ax.plot(self.v, self.force)
        ax.set_xlabel("velocity [m/s]")
        ax.set_ylabel("friction force [N]")
        return ax


@dataclass(frozen=True)
class MassResponse:
    """Response of a mass driven by a force and sliding on a friction model.

    Attributes
    ----------
    t : ndarray
        Time [s].
    applied : ndarray
        Applied force [N] (the input).
    position, velocity : ndarray
        Mass position [m] and velocity [m/s].
    z : ndarray
        Internal friction state(s) [m] (shape (N,) or (N, nz)).
    force : ndarray
        Friction force [N].
    """

    t: FloatArray
    applied: FloatArray
    position: FloatArray
    velocity: FloatArray
    z: FloatArray
    force: FloatArray

    _fields: ClassVar[tuple[str, ...]] = ("t", "applied", "position", "velocity", "z", "force")

    def to_dict(self) -> dict[str, list[Any]]:
        """Arrays as lists."""
        return {k: getattr(self, k).tolist() for k in self._fields}

    def to_csv(self, path: Any) -> None:
        """Write all columns (atomic)."""
        from smcdesign._core.io import atomic_write_csv

        cols: dict[str, Any] = {}
        for k in self._fields:
            if k == "z" and self.z.ndim == 2:
                cols.update({f"z{i + 1}": self.z[:, i] for i in range(self.z.shape[1])})
            else:
                cols[k] = getattr(self, k)
        atomic_write_csv(path, cols)

    def plot(self, ax: Any = None) -> Any:
        """Position against time. Returns the axes."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots()
        ax.plot(self.t, self.position)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("position [m]")
        return ax


def _check_finite_states(t: FloatArray, states: FloatArray, names: tuple[str, ...]) -> None:
    bad = np.argwhere(~np.isfinite(states))
    if bad.size:
        k, j = int(bad[0, 0]), int(bad[0, 1])
        raise NonFiniteStateError(
            f"state {names[j]} became non-finite at step {k} (t={t[k]:.6g} s)"
        )
