"""Sampled-data simulation engine.

Inputs are held (ZOH) over each sample period T; between samples the plant is integrated by
substepped classic RK4 built symbolically in CasADi, and the whole run is one call of a
``mapaccum`` over the samples, with no Python loop per sample (optionally compiled to C,
``Simulator(jit=True)``).

Substeps. Two rules set the base count n (:func:`default_substeps`), h = T/n:

* accuracy of the oscillatory modes, h·ρ <= 0.3 with ρ the largest eigenvalue modulus at
  rest (presliding pole pair ≈ 670 rad/s for the reduced model, nut mode ≈ 1.2e4 rad/s for
  the two-mass model); at least 4;
* stability of the sliding bristle mode, whose rate σ0|ω|/g(ω) grows with the speed:
  h·σ0·ω_max/g(ω_max) <= 2 (RK4 is stable to 2.785), ω_max the steady speed at the largest
  torque. :func:`default_substeps` uses the actuator limit (K_u·u_max = 1 N·m: 245 rad/s,
  3.5e5 1/s, n = 35 at 5 kHz for the testbed set); :class:`Simulator` uses by default the
  largest torque of each run (n = 4 for the reduced, 9 for the two-mass model below ≈ 0.1 N·m).
  Past the limit the result is wrong while finite (a 4-substep run at full torque is off by
  millimetres), so :func:`check_substeps` warns (:class:`SubstepWarning`) after each run.

Velocity reversals. At ω = 0 the LuGre model has a kink (|v| and the direction-dependent
terms) and near it the Stribeck curve is crossed in vs/|ω̇| (≈ 15 µs at 0.06 N·m), less than a
substep: plain RK4 loses its order there and the error of each reversal accumulates as drift
(plain, former default of 4 substeps: 3.2 nm after 1 s of a ±0.06 N·m, 20 Hz sine; 6.3 nm after
1 s of a ±0.1 N·m, 10 Hz square wave). By default the samples near zero speed are therefore
refined (:func:`refined_step`): 2^L times more substeps so that h·|ω̇| <= 0.5 vs, each split at
the predicted zero crossing; only those samples pay (0.6 % of them in the stick-slip case of
``benchmarks/bench_sim.py``).

Measured error of the slide position with the defaults, against a Radau reference of the same
ZOH problem (rtol 1e-11 per sample; ``tests/test_simulate.py``, testbed-like friction set,
T = 200 µs; the 1 s runs are the ``slow`` tests):

=======================================  ===============  ===============
case                                     reduced [nm]     two-mass [nm]
=======================================  ===============  ===============
0.01 N·m step, presliding, 0.1 s         8.2e-6           6.8e-6
0.05 N·m step, breakaway, 0.1 s          6.5e-6           1.9e-5
±0.06 N·m sine 20 Hz, 0.1 s / 1 s        3.7e-5 / 4.3e-4  7.9e-5 / 1.6e-4
±0.1 N·m square 10 Hz, 0.1 s / 1 s       5.0e-5 / 2.0e-4  7.7e-4 / 3.8e-3
-1 N·m (actuator limit), 0.1 s           8.2e-8           3.0e-6
=======================================  ===============  ===============

all below the 0.1 nm requirement. ``benchmarks/bench_sim.py`` compares the run time with a
solve_ivp loop at equal accuracy.
"""

from __future__ import annotations

import math
import numbers
import os
import tempfile
import warnings
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from smcdesign._io import atomic_write_csv
from smcdesign._validate import fmt, real
from smcdesign.plant import PlantModel

__all__ = [
    "SimResult",
    "Simulator",
    "rk4_step",
    "default_substeps",
    "NonFiniteStateError",
    "SubstepWarning",
    "DEFAULT_SAMPLE_TIME",
    "check_finite",
    "check_substeps",
    "sliding_bristle_rate",
    "max_steady_speed",
    "refined_step",
]

FloatArray = NDArray[np.float64]


#: The paper's 5 kHz control rate [s].
DEFAULT_SAMPLE_TIME = 2e-4


class NonFiniteStateError(FloatingPointError):
    """A simulated state became NaN or infinite; the message names the step and time."""


class SubstepWarning(RuntimeWarning):
    """The run reached speeds at which the fixed RK4 substep is unstable for the bristle mode."""


#: RK4's stability limit on the negative real axis, h·λ ≈ 2.785.
RK4_REAL_STABILITY_LIMIT = 2.785

#: Accuracy target for the oscillatory (linear) modes: h·ρ <= 0.3.
_OSC_HRHO = 0.3

#: Stability target for the bristle mode while sliding: h·λ_slide <= 2.0 (margin to 2.785).
_SLIDE_HLAMBDA = 2.0

#: Upper bound on the default number of substeps (degenerate friction sets, e.g. Fc = 0).
_MAX_DEFAULT_SUBSTEPS = 4096


def sliding_bristle_rate(model: PlantModel, speed: ArrayLike) -> FloatArray:
    """Rate |λ| = σ0 |ω| / g(ω) [1/s] of the bristle mode of the LuGre state at screw speed ω.

    While sliding, ż = ω − |ω| σ0 z / g(ω) is a stable first-order lag whose rate grows with
    the speed; it is the stiffest mode of the plant at high speed and sets the explicit step.
    """
    fp = model.friction
    w = np.asarray(speed, dtype=float)
    neg = w < 0
    fc = np.where(neg, fp.fc_negative, fp.fc)
    fs = np.where(neg, fp.fs_negative, fp.fs)
    vs = np.where(neg, fp.vs_negative, fp.vs)
    g = fc + (fs - fc) * np.exp(-(np.abs(w / vs) ** fp.delta))
    with np.errstate(divide="ignore", invalid="ignore"):
        rate = np.where(w == 0, 0.0, fp.sigma0 * np.abs(w) / g)
    return np.asarray(rate, dtype=float)


def _steady_speeds(model: PlantModel, torque: float) -> tuple[float, float]:
    """Steady sliding speed magnitudes (positive side, negative side) [rad/s] under |torque|."""
    fp = model.friction
    out = []
    for fc, s2 in ((fp.fc, fp.sigma2), (fp.fc_negative, fp.sigma2_negative)):
        if torque <= fc:
            out.append(0.0)
        elif s2 > 0:
            out.append((torque - fc) / s2)
        else:
            out.append(math.inf)
    return out[0], out[1]


def max_steady_speed(model: PlantModel, torque: float | None = None) -> float:
    """Largest steady sliding speed [rad/s] under a constant torque [N·m] (default: the
    actuator limit K_u·u_max), from torque = Fc + σ2 ω on each side; ``inf`` when σ2 = 0."""
    u = model.mech.k_u * model.mech.u_max if torque is None else abs(float(torque))
    return max(_steady_speeds(model, u))


def _oscillatory_rate(model: PlantModel) -> float:
    """Largest eigenvalue modulus [1/s] of the linearisation at rest with presliding friction."""
    return float(np.max(np.abs(np.linalg.eigvals(model.state_jacobian()))))


def _substeps_rule(model: PlantModel, T: float, rho: float, w_pos: float, w_neg: float) -> int:
    """The two rules of :func:`default_substeps` for top speeds ``w_pos``, ``w_neg`` [rad/s]."""
    n = max(4, int(math.ceil(T * rho / _OSC_HRHO)))
    speeds = np.array([w for w in (w_pos, -w_neg) if math.isfinite(w) and w != 0.0])
    if speeds.size:
        rate = float(np.max(sliding_bristle_rate(model, speeds)))
        if math.isfinite(rate):
            n = max(n, int(math.ceil(T * rate / _SLIDE_HLAMBDA)))
        else:
            n = _MAX_DEFAULT_SUBSTEPS
    return min(n, _MAX_DEFAULT_SUBSTEPS)


def _check_period(T: Any) -> float:
    return real("T", T, "s", minimum=0.0, strict=True, what="a finite sample period > 0")


def default_substeps(model: PlantModel, T: float, *, max_speed: float | None = None) -> int:
    """Default RK4 substeps for ``model`` at sample time ``T`` [s] (see module docstring).

    The substep h = T/n satisfies two rules, checked by the error study of
    ``tests/test_simulate.py``:

    * accuracy of the oscillatory modes: h·ρ <= 0.3, ρ the largest eigenvalue modulus of the
      linearisation at rest with presliding friction (presliding pole pair, flexure and nut
      modes);
    * stability of the bristle mode while sliding: h·σ0·ω_max/g(ω_max) <= 2 (RK4 is stable to
      2.785 on the real axis), with ω_max the steady sliding speed at the actuator limit
      K_u·u_max on each side (:func:`max_steady_speed`), or ``max_speed`` [rad/s] when given
      (an experiment that knows its speed range). Without viscous friction the speed is
      unbounded and only the run-time check of :func:`check_substeps` remains;

    and n >= 4. The result is capped at 4096.
    """
    T = _check_period(T)
    if max_speed is None:
        w_pos, w_neg = _steady_speeds(model, model.mech.k_u * model.mech.u_max)
    else:
        w_pos = w_neg = real("max_speed", max_speed, "rad/s", minimum=0.0,
                             what="finite and >= 0")
    return _substeps_rule(model, T, _oscillatory_rate(model), w_pos, w_neg)


def _rk4(f: ca.Function, x: Any, u: Any, h: Any, k1: Any = None) -> Any:
    """One classic RK4 step of length ``h`` (``k1`` = f(x, u) if already known)."""
    if k1 is None:
        k1 = f(x, u)
    k2 = f(x + 0.5 * h * k1, u)
    k3 = f(x + 0.5 * h * k2, u)
    k4 = f(x + h * k3, u)
    return x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)


def rk4_step(
    f: ca.Function, nx: int, T: float, substeps: int, *, kink_index: int | None = None
) -> ca.Function:
    """One ZOH sample of ``f(x, u)`` by ``substeps`` classic RK4 steps, as an SX Function.

    With ``kink_index`` (the screw-speed state), each substep is split at the zero crossing of
    that state predicted from its derivative at the substep start (Euler), so that the kink of
    the LuGre model at zero velocity (|v| and the direction-dependent terms) falls on a step
    boundary instead of inside an RK4 step; a substep without a predicted crossing is an
    ordinary RK4 step followed by one of zero length. This costs two RK4 steps per substep.
    """
    x = ca.SX.sym("x", nx)
    u = ca.SX.sym("u", f.size1_in(1))
    h = T / substeps
    xk = x
    for _ in range(substeps):
        if kink_index is None:
            xk = _rk4(f, xk, u, h)
            continue
        k1 = f(xk, u)
        w0 = xk[kink_index]
        w_pred = w0 + h * k1[kink_index]
        theta = ca.if_else(w0 * w_pred < 0, w0 / (w0 - w_pred), 1.0)
        xc = _rk4(f, xk, u, theta * h, k1)
        xk = _rk4(f, xc, u, (1.0 - theta) * h)
    name = "zoh_step" if kink_index is None else "zoh_step_split"
    return ca.Function(name, [x, u], [xk], ["x", "u"], ["xf"])


@lru_cache(maxsize=64)
def _cached_step(f: ca.Function, nx: int, T: float, substeps: int, kink: int | None) -> ca.Function:
    return rk4_step(f, nx, T, substeps, kink_index=kink)


#: Refinement near velocity reversals: substep h with h·|ω̇| <= 0.5·vs.
_REFINE_C = 0.5
#: ... inside the zone |ω| < 10·vs + 2·|ω̇|·T (Stribeck curve and kink at ω = 0).
_REFINE_BAND = 10.0


def _drive_inertia(model: PlantModel) -> float:
    return model.mech.j_rot if model.name == "two_mass" else model.mech.inertia


def _refine_index(model: PlantModel, T: float, substeps: int, levels: int, x: Any, u: Any) -> Any:
    """SX expression of the refinement level of a sample (-1: plain base step)."""
    fp = model.friction
    iw = model.states.index("omega")
    vs_min = min(fp.vs, fp.vs_negative)
    vs_max = max(fp.vs, fp.vs_negative)
    a = ca.fabs(model.f(x, u)[iw])
    w = ca.fabs(x[iw])
    need = T * a / (_REFINE_C * vs_min * substeps)
    level = ca.fmin(ca.ceil(ca.log(ca.fmax(need, 1.0)) / math.log(2.0)), levels)
    crossing = ca.logic_and(w < 3.0 * a * T, a * T > 1e-3 * vs_min)
    zone = ca.logic_and(w < _REFINE_BAND * vs_max + 2.0 * a * T, ca.logic_or(need > 1.0, crossing))
    return ca.if_else(zone, level, -1.0)


def _refine_switch(model: PlantModel, T: float, substeps: int, levels: int) -> ca.Function:
    """``(index, x, u) -> x_next``: base plain step for index < 0, else the split step of
    ``substeps · 2^index`` substeps (only the selected branch is evaluated)."""
    iw = model.states.index("omega")
    coarse = _cached_step(model.f, model.nx, T, substeps, None)
    fine = [
        _cached_step(model.f, model.nx, T, substeps * 2**lv, iw) for lv in range(levels + 1)
    ]
    return ca.Function.conditional("refine", fine, coarse)


def refined_step(model: PlantModel, T: float, substeps: int, levels: int) -> ca.Function:
    """ZOH step ``(x, u) -> x_next`` with substeps refined near velocity reversals (MX Function).

    Far from zero screw speed the sample is ``substeps`` plain RK4 substeps. In the zone
    |ω| < 10 vs + 2 |ω̇| T where the Stribeck curve and the kink of the LuGre model at ω = 0
    are met, and when the speed changes quickly there (|ω̇| T > 0.5 vs · substeps) or may
    cross zero within the sample (|ω| < 3 |ω̇| T, unless |ω̇| T < 1e-3 vs: at rest), it is
    ``substeps · 2^L`` substeps split at the zero crossings (:func:`rk4_step` with
    ``kink_index``), with the smallest L <= ``levels`` such that h |ω̇| <= 0.5 vs. ω̇ is
    evaluated at the sample start; only the selected branch is evaluated.
    """
    xs = ca.SX.sym("x", model.nx)
    us = ca.SX.sym("u", 1)
    select = ca.Function("select", [xs, us], [_refine_index(model, T, substeps, levels, xs, us)])
    switch = _refine_switch(model, T, substeps, levels)
    x = ca.MX.sym("x", model.nx)
    u = ca.MX.sym("u", 1)
    return ca.Function(
        "zoh_step_refined", [x, u], [switch(select(x, u), x, u)], ["x", "u"], ["xf"]
    )


def _per_sample(
    model: PlantModel, T: float, substeps: int, levels: int | None, jit: bool
) -> ca.Function:
    """``(x, u) -> (x_next, h(x))`` for one sample, with as few function calls as possible:
    one SX function without refinement; with it, an SX selector (that also evaluates h) and
    the switch. With ``jit`` the whole is compiled to C."""
    xs = ca.SX.sym("x", model.nx)
    us = ca.SX.sym("u", 1)
    if levels is None:
        step = _cached_step(model.f, model.nx, T, substeps, None)
        fn = ca.Function("zoh_step_y", [xs, us], [step(xs, us), model.h(xs)], ["x", "u"],
                         ["xf", "y"])
        if not jit:
            return fn
        x: Any = ca.MX.sym("x", model.nx)
        u: Any = ca.MX.sym("u", 1)
        outs = fn.call([x, u])
    else:
        sel_h = ca.Function(
            "select_y", [xs, us],
            [_refine_index(model, T, substeps, levels, xs, us), model.h(xs)],
        )
        switch = _refine_switch(model, T, substeps, levels)
        x = ca.MX.sym("x", model.nx)
        u = ca.MX.sym("u", 1)
        idx, y = sel_h(x, u)
        outs = [switch(idx, x, u), y]
    opts: dict[str, Any] = {}
    if jit:
        opts = {
            "jit": True,
            "compiler": "shell",
            "jit_cleanup": True,
            "jit_temp_suffix": True,
            "jit_options": {"flags": ["-O2"], "directory": _jit_directory(), "verbose": False},
        }
        try:
            return ca.Function("zoh_step_y_jit", [x, u], outs, ["x", "u"], ["xf", "y"], opts)
        except RuntimeError as exc:  # no working C compiler
            warnings.warn(
                f"JIT compilation failed, using CasADi's virtual machine instead ({exc})",
                RuntimeWarning,
                stacklevel=4,
            )
    return ca.Function("zoh_step_y", [x, u], outs, ["x", "u"], ["xf", "y"])


def _refine_levels(model: PlantModel, T: float, substeps: int, u_top: float) -> int:
    """Levels needed for accelerations up to 2 (|u|max + Fs)/J (factor 2: headroom)."""
    fp = model.friction
    a_max = 2.0 * (u_top + max(fp.fs, fp.fs_negative)) / _drive_inertia(model)
    need = T * a_max / (_REFINE_C * min(fp.vs, fp.vs_negative) * substeps)
    return max(0, min(10, int(math.ceil(math.log2(max(need, 1.0))))))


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


def check_finite(t: FloatArray, x: FloatArray, names: tuple[str, ...]) -> None:
    """Raise :class:`NonFiniteStateError` naming the first step with a non-finite state."""
    bad = np.argwhere(~np.isfinite(x))
    if bad.size:
        k, j = int(bad[0, 0]), int(bad[0, 1])
        raise NonFiniteStateError(
            f"state {names[j]!r} became non-finite at step {k} (t = {t[k]:.6g} s)"
        )


def check_substeps(
    model: PlantModel, T: float, substeps: int, omega: ArrayLike, *, stacklevel: int = 3
) -> None:
    """Warn (:class:`SubstepWarning`) if h·σ0|ω|/g(ω) exceeded RK4's stability limit 2.785.

    ``omega`` is the simulated screw speed [rad/s] at the sample times. Past that limit the
    fixed-step result is wrong (the bristle state oscillates), even while it stays finite.
    """
    rate = sliding_bristle_rate(model, omega)
    if rate.size == 0:
        return
    k = int(np.argmax(rate))
    h = T / substeps
    if h * rate[k] > RK4_REAL_STABILITY_LIMIT:
        need = int(math.ceil(T * rate[k] / _SLIDE_HLAMBDA))
        warnings.warn(
            f"screw speed reached {float(np.asarray(omega, float)[k]):.4g} rad/s at sample {k}: "
            f"the bristle mode (rate {rate[k]:.4g} 1/s) is beyond RK4's stability limit with "
            f"{substeps} substeps of {h:.3g} s; results are unreliable, use substeps >= {need}",
            SubstepWarning,
            stacklevel=stacklevel,
        )


_JIT_DIR: list[str] = []


def _jit_directory() -> str:
    """One private temporary folder per process for the generated C files (CasADi removes the
    files when the compiled functions are released)."""
    if not _JIT_DIR:
        _JIT_DIR.append(tempfile.mkdtemp(prefix="smcdesign-jit-"))
    return _JIT_DIR[0] + os.sep


class Simulator:
    """Open-loop sampled-data simulator of a :class:`~smcdesign.plant.PlantModel`.

    Parameters
    ----------
    model : PlantModel
        The plant (reduced-order or two-mass), input torque [N·m].
    T : float
        Sample period [s] (default 200 µs = 5 kHz).
    substeps : int, optional
        Base number of RK4 substeps per sample, fixed for every run. By default (``None``)
        each run uses the rule of :func:`default_substeps` for the top speed *that run* can
        reach: the steady sliding speed under its largest torque |u| (or the initial speed if
        higher). For any torque within the actuator range that is at most :attr:`substeps`,
        the count :func:`default_substeps` gives at the actuator limit.
    refine : bool
        Refine the substeps near velocity reversals (:func:`refined_step`; default). With
        ``False`` every sample is plain RK4 with the base count, as :attr:`step`.
    jit : bool
        Compile the per-sample step to C with the system C compiler (CasADi "shell"
        compiler, ``-O2``) the first time each configuration runs: about 3x faster runs for
        a one-off cost of 1-3 s. Falls back, with a warning, to CasADi's virtual machine if
        no compiler works. Default ``False``.

    Attributes
    ----------
    substeps : int
        The fixed base count, or (default) the count at the actuator limit.
    step : casadi.Function
        ``step(x, u) -> x_next``: one ZOH sample of :attr:`substeps` plain RK4 substeps, an SX
        Function for embedding in other compiled loops.

    Examples
    --------
    >>> from smcdesign.friction import LuGreParams
    >>> from smcdesign.plant import reduced_order_model
    >>> fp = LuGreParams(sigma0=30.0, sigma1=0.3, sigma2=0.01, fc=0.03, fs=0.04, vs=0.01)
    >>> sim = Simulator(reduced_order_model(friction=fp))
    >>> r = sim.simulate(np.full(100, 0.01))
    >>> r.t.shape, r.x.shape, r.substeps
    ((101,), (101, 3), 4)
    """

    def __init__(
        self,
        model: PlantModel,
        T: float = DEFAULT_SAMPLE_TIME,
        substeps: int | None = None,
        *,
        refine: bool = True,
        jit: bool = False,
    ):
        if not isinstance(model, PlantModel):
            raise TypeError(f"model must be a PlantModel, got {type(model).__name__}")
        T = _check_period(T)
        if substeps is not None and (
            not isinstance(substeps, numbers.Integral) or isinstance(substeps, bool)
            or substeps < 1
        ):
            raise ValueError(f"substeps must be an integer >= 1, got {fmt(substeps)}")
        for name, flag in (("refine", refine), ("jit", jit)):
            if not isinstance(flag, bool):
                raise ValueError(f"{name} must be True or False, got {fmt(flag)}")
        self.model: PlantModel = model
        self.T: float = T
        self.refine: bool = refine
        self.jit: bool = jit
        self._auto = substeps is None
        self._rho = _oscillatory_rate(model) if self._auto else math.nan
        if substeps is None:
            w_pos, w_neg = _steady_speeds(model, model.mech.k_u * model.mech.u_max)
            substeps = _substeps_rule(model, T, self._rho, w_pos, w_neg)
        self.substeps: int = int(substeps)
        self.step: ca.Function = _cached_step(model.f, model.nx, T, self.substeps, None)
        self._per_sample: dict[tuple[int, int | None], ca.Function] = {}
        self._runs: dict[tuple[int, int | None], dict[int, ca.Function]] = {}

    def substeps_for(self, u: ArrayLike, x0: ArrayLike | None = None) -> int:
        """Base substeps a run of torque ``u`` [N·m] from ``x0`` uses (see class docstring)."""
        if not self._auto:
            return self.substeps
        uu = np.asarray(u, dtype=float)
        u_top = float(np.max(np.abs(uu))) if uu.size else 0.0
        w_pos, w_neg = _steady_speeds(self.model, u_top)
        xs = self._x0(x0)
        w0 = abs(float(xs[self.model.states.index("omega")]))
        return _substeps_rule(self.model, self.T, self._rho, max(w_pos, w0), max(w_neg, w0))

    def _levels(self, n: int, u: FloatArray) -> int | None:
        if not self.refine:
            return None
        u_top = float(np.max(np.abs(u))) if u.size else 0.0
        return _refine_levels(self.model, self.T, n, u_top)

    def step_function(self, u: ArrayLike, x0: ArrayLike | None = None) -> ca.Function:
        """The ZOH step ``(x, u) -> x_next`` a run of torque ``u`` from ``x0`` uses."""
        uu = np.asarray(u, dtype=float)
        n = self.substeps_for(uu, x0)
        levels = self._levels(n, uu)
        if levels is None:
            return _cached_step(self.model.f, self.model.nx, self.T, n, None)
        return refined_step(self.model, self.T, n, levels)

    def _run_function(self, n: int, levels: int | None, n_samples: int) -> ca.Function:
        key = (n, levels)
        if key not in self._per_sample:
            self._per_sample[key] = _per_sample(self.model, self.T, n, levels, self.jit)
            self._runs[key] = {}
        runs = self._runs[key]
        if n_samples not in runs:
            if len(runs) >= 8:
                runs.pop(next(iter(runs)))
            runs[n_samples] = self._per_sample[key].mapaccum("run", n_samples, [0], [0])
        return runs[n_samples]

    def simulate(
        self, u: ArrayLike, x0: ArrayLike | None = None, *, t0: float = 0.0
    ) -> SimResult:
        """Simulate N samples of held torque ``u`` [N·m] from ``x0`` (default: rest at 0).

        Raises
        ------
        ValueError
            For a non-1-D, empty or non-finite ``u`` (naming the index), a bad ``x0`` or a
            non-finite ``t0``.
        NonFiniteStateError
            If the state blows up, naming the step.

        Warns
        -----
        SubstepWarning
            If the screw speed reached a value at which the base substep is beyond RK4's
            stability limit for the sliding bristle mode (see :func:`check_substeps`).
        """
        t0 = real("t0", t0, "s", what="a finite time")
        uu = np.asarray(u, dtype=float)
        if uu.ndim != 1 or uu.size == 0:
            raise ValueError(f"u must be a non-empty 1-D array, got shape {uu.shape}")
        bad = np.flatnonzero(~np.isfinite(uu))
        if bad.size:
            raise ValueError(f"u[{bad[0]}] is not finite ({fmt(uu[bad[0]])})")
        xs = self._x0(x0)
        n = uu.size
        substeps = self.substeps_for(uu, xs)
        run = self._run_function(substeps, self._levels(substeps, uu), n)
        xf, yk = run(xs, uu[None, :])
        x = np.vstack([xs, np.asarray(xf).T])
        t = t0 + self.T * np.arange(n + 1, dtype=float)
        check_finite(t, x, self.model.states)
        check_substeps(self.model, self.T, substeps, x[:, self.model.states.index("omega")])
        y = np.vstack([np.asarray(yk).T, np.asarray(self.model.h(x[-1])).ravel()])
        return SimResult(
            t=t,
            x=x,
            u=uu,
            slide_position=y[:, 0],
            velocity=y[:, 1],
            friction=y[:, 2],
            states=self.model.states,
            substeps=substeps,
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
