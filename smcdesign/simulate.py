"""Sampled-data simulation engine.

Inputs are held (ZOH) over each sample period T; between samples the plant is integrated by a
fixed-step scheme built symbolically and compiled with CasADi (substepped classic RK4 by
default), and the whole run is one call of a ``mapaccum`` over the steps, with no Python loop
per sample. The default number of substeps comes from a measured error study against a
tight Radau reference (``tests/test_simulate.py``; benchmark ``benchmarks/bench_sim.py``):

* reduced-order model, T = 200 µs: the stiffest mode is the presliding/LuGre pole pair
  (≈ 100 Hz for the testbed set), 4 RK4 substeps give < 1e-3 nm slide-position error;
* two-mass model: the nut mode (≈ 1.9 kHz, |λ| ≈ 1.2e4 rad/s) needs h·|λ| ≲ 0.3 for
  sub-0.1 nm error, i.e. 16 substeps of 12.5 µs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from smcdesign._io import atomic_write_text
from smcdesign.plant import PlantModel

__all__ = [
    "SimResult",
    "Simulator",
    "rk4_step",
    "default_substeps",
    "NonFiniteStateError",
    "DEFAULT_SAMPLE_TIME",
]

FloatArray = NDArray[np.float64]

#: The paper's 5 kHz control rate [s].
DEFAULT_SAMPLE_TIME = 2e-4


class NonFiniteStateError(FloatingPointError):
    """A simulated state became NaN or infinite; the message names the step and time."""


def default_substeps(model: PlantModel, T: float) -> int:
    """Default RK4 substeps for ``model`` at sample time ``T`` [s] (see module docstring).

    Chosen so that h·ρ <= 0.3 where ρ is the largest modal frequency [rad/s] of the
    frictionless linear model (and of the presliding LuGre oscillation), at least 4.
    """
    lin = model.linearize(friction="presliding")
    rho = float(np.max(np.abs(np.linalg.eigvals(np.asarray(lin.A)))))
    return max(4, int(math.ceil(T * rho / 0.3)))


def rk4_step(f: ca.Function, nx: int, T: float, substeps: int) -> ca.Function:
    """One ZOH sample of ``f(x, u)`` by ``substeps`` classic RK4 steps, as an SX Function."""
    x = ca.SX.sym("x", nx)
    u = ca.SX.sym("u", f.size1_in(1))
    h = T / substeps
    xk = x
    for _ in range(substeps):
        k1 = f(xk, u)
        k2 = f(xk + 0.5 * h * k1, u)
        k3 = f(xk + 0.5 * h * k2, u)
        k4 = f(xk + h * k3, u)
        xk = xk + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("zoh_step", [x, u], [xk], ["x", "u"], ["xf"])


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
    """

    t: FloatArray
    x: FloatArray
    u: FloatArray
    slide_position: FloatArray
    velocity: FloatArray
    friction: FloatArray
    states: tuple[str, ...]
    signals: dict[str, FloatArray] = field(default_factory=dict)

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
        header = ",".join(cols)
        data = np.column_stack(list(cols.values()))
        lines = [header] + [",".join(f"{x:.12g}" for x in row) for row in data]
        return atomic_write_text(path, "\n".join(lines) + "\n")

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


def check_finite(t: FloatArray, x: FloatArray, names: tuple[str, ...]) -> None:
    """Raise :class:`NonFiniteStateError` naming the first step with a non-finite state."""
    bad = np.argwhere(~np.isfinite(x))
    if bad.size:
        k, j = int(bad[0, 0]), int(bad[0, 1])
        raise NonFiniteStateError(
            f"state {names[j]!r} became non-finite at step {k} (t = {t[k]:.6g} s)"
        )


@lru_cache(maxsize=32)
def _compiled_run(step: ca.Function, n: int) -> ca.Function:
    return step.mapaccum("run", n)


class Simulator:
    """Open-loop sampled-data simulator of a :class:`~smcdesign.plant.PlantModel`.

    Parameters
    ----------
    model : PlantModel
        The plant (reduced-order or two-mass), input torque [N·m].
    T : float
        Sample period [s] (default 200 µs = 5 kHz).
    substeps : int, optional
        RK4 substeps per sample; default from :func:`default_substeps`.

    Examples
    --------
    >>> from smcdesign.friction import LuGreParams
    >>> from smcdesign.plant import reduced_order_model
    >>> fp = LuGreParams(sigma0=30.0, sigma1=0.3, sigma2=0.01, fc=0.03, fs=0.04, vs=0.01)
    >>> sim = Simulator(reduced_order_model(friction=fp))
    >>> r = sim.simulate(np.full(100, 0.01))
    >>> r.t.shape, r.x.shape
    ((101,), (101, 3))
    """

    def __init__(self, model: PlantModel, T: float = DEFAULT_SAMPLE_TIME, substeps: int | None = None):
        if not isinstance(model, PlantModel):
            raise TypeError(f"model must be a PlantModel, got {type(model).__name__}")
        if not (isinstance(T, (int, float)) and math.isfinite(T) and T > 0):
            raise ValueError(f"T must be a finite sample period > 0 [s], got {T!r}")
        if substeps is None:
            substeps = default_substeps(model, float(T))
        if not isinstance(substeps, int) or isinstance(substeps, bool) or substeps < 1:
            raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
        self.model = model
        self.T = float(T)
        self.substeps = substeps
        self.step = rk4_step(model.f, model.nx, self.T, substeps)

    def simulate(
        self, u: ArrayLike, x0: ArrayLike | None = None, *, t0: float = 0.0
    ) -> SimResult:
        """Simulate N samples of held torque ``u`` [N·m] from ``x0`` (default: rest at 0).

        Raises
        ------
        ValueError
            For a non-1-D, empty or non-finite ``u`` (naming the index) or a bad ``x0``.
        NonFiniteStateError
            If the state blows up, naming the step.
        """
        uu = np.asarray(u, dtype=float)
        if uu.ndim != 1 or uu.size == 0:
            raise ValueError(f"u must be a non-empty 1-D array, got shape {uu.shape}")
        bad = np.flatnonzero(~np.isfinite(uu))
        if bad.size:
            raise ValueError(f"u[{bad[0]}] is not finite ({uu[bad[0]]!r})")
        xs = self._x0(x0)
        n = uu.size
        run = _compiled_run(self.step, n)
        xf = np.asarray(run(xs, uu[None, :])).T
        x = np.vstack([xs, xf])
        t = t0 + self.T * np.arange(n + 1)
        check_finite(t, x, self.model.states)
        y = np.asarray(self.model.h.map(n + 1)(x.T)).T
        return SimResult(
            t=t,
            x=x,
            u=uu,
            slide_position=y[:, 0],
            velocity=y[:, 1],
            friction=y[:, 2],
            states=self.model.states,
        )

    def _x0(self, x0: ArrayLike | None) -> FloatArray:
        if x0 is None:
            return self.model.initial_state()
        xs = np.asarray(x0, dtype=float).ravel()
        if xs.size != self.model.nx:
            raise ValueError(
                f"x0 must have {self.model.nx} entries {self.model.states}, got {xs.size}"
            )
        bad = np.flatnonzero(~np.isfinite(xs))
        if bad.size:
            raise ValueError(f"x0[{bad[0]}] ({self.model.states[bad[0]]}) is not finite")
        return xs
