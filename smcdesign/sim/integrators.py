"""The one integrator of the toolbox: substep rule, RK4 ZOH step, refinement at reversals.

Inputs are held (ZOH) over each sample period T; between samples the plant is integrated by
substepped classic RK4 built symbolically in CasADi, and the whole run is one call of a
``mapaccum`` over the samples, with no Python loop per sample (optionally compiled to C,
``Simulator(jit=True)``).

Substeps. Two rules set the base count n (:func:`default_substeps`), h = T/n:

* accuracy of the oscillatory modes, h·ρ <= 0.45 (:data:`_OSC_HRHO`: the error study)
  with ρ the largest eigenvalue modulus at
  rest (presliding pole pair ≈ 670 rad/s for the reduced model, nut mode ≈ 1.2e4 rad/s for
  the two-mass model); at least :data:`MIN_SUBSTEPS` = 6 (with 4, a flexible
  linear-motor stage at 10 kHz drifted 0.13 nm in 0.1 s of sliding against Radau; 6 gives
  0.027 nm, ``tests/test_plants_generic.py``);
* stability of the sliding bristle mode, whose rate σ0|ω|/g(ω) grows with the speed:
  h·σ0·ω_max/g(ω_max) <= 2 (RK4 is stable to 2.785), ω_max the steady speed at the largest
  torque. :func:`default_substeps` uses the actuator limit (K_u·u_max = 1 N·m: 245 rad/s,
  3.5e5 1/s, n = 35 at 5 kHz for the testbed set); :class:`Simulator` uses by default the
  largest torque of each run (n = 4 for the reduced, 6 for the two-mass model below ≈ 0.1 N·m)
  and :class:`~smcdesign.sim.ClosedLoop` the speed its reference asks for, with a guard
  that re-runs a run whose drive went faster than the count supports
  (:func:`supported_speed`).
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

Cost and runaway. A run is refused before anything is built when it would cost more than
:data:`MAX_RUN_SUBSTEPS` samples × base substeps (:func:`check_run_cost`); a sample has at most
:data:`MAX_SUBSTEPS` base and :data:`MAX_REFINED_SUBSTEPS` refined substeps, and
:class:`~smcdesign.sim.Simulator` refuses inputs beyond :data:`INPUT_RANGE_FACTOR` times the
actuator range. After each run the engines check the trajectory at once (no per-sample
Python): a non-finite state, a drive speed beyond :func:`runaway_speed` or a measured position
beyond the engine's ``position_bound`` raises :class:`~smcdesign.errors.NonFiniteStateError`
naming the first offending step (:func:`smcdesign.sim.results.check_divergence`).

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
import warnings
from collections.abc import Callable
from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from smcdesign._core.validate import real
from smcdesign.errors import ModelError
from smcdesign.plants.base import PlantModel
from smcdesign.sim.compiled import compile_function

__all__ = [
    "MAX_SUBSTEPS",
    "MAX_REFINED_SUBSTEPS",
    "MAX_RUN_SUBSTEPS",
    "INPUT_RANGE_FACTOR",
    "SPEED_BOUND_FACTOR",
    "check_run_cost",
    "runaway_speed",
    "rk4",
    "rk4_step",
    "default_substeps",
    "SubstepWarning",
    "check_substeps",
    "sliding_bristle_rate",
    "max_steady_speed",
    "refined_step",
    "sample_step",
    "refine_levels",
    "max_refine_levels",
    "refine_index_expr",
    "refine_switch",
    "split_parts",
    "supported_speed",
    "RK4_REAL_STABILITY_LIMIT",
]

FloatArray = NDArray[np.float64]


class SubstepWarning(RuntimeWarning):
    """The run reached speeds at which the fixed RK4 substep is unstable for the bristle mode."""


#: RK4's stability limit on the negative real axis, h·λ ≈ 2.785.
RK4_REAL_STABILITY_LIMIT = 2.785

#: Accuracy target for the oscillatory (linear) modes: h·ρ <= 0.45. The error study
#: (``tests/sim/test_closedloop_accuracy.py``; the paper's two-mass loop, ρT = 2.42 at
#: 5 kHz, slide position against Radau replays, 0.1 s of a 1 µm/2 Hz and a 5 µm/5 Hz sine
#: and of 1 µm and 2.5 µm steps) measured at most 5.5e-2, 2.7e-2, 6.8e-3, 3.0e-3 and
#: 1.7e-3 nm with 2, 3, 4, 5 and 6 substeps, and over 1 s with 6: 1.8e-3, 1.9e-4, 1.1e-3
#: and 8.1e-3 nm. 0.45 gives 6 (h·ρ = 0.40): the count whose error stays below 0.01 nm, a
#: tenth of the 0.1 nm requirement, over 1 s of every standard case (the former 0.3 gave
#: 9; :data:`MIN_SUBSTEPS` is 6 anyway).
_OSC_HRHO = 0.45

#: Stability target for the bristle mode while sliding: h·λ_slide <= 2.0 (margin to 2.785).
_SLIDE_HLAMBDA = 2.0

#: Smallest default number of substeps per sample (see the module docstring).
MIN_SUBSTEPS = 6

#: Largest number of base RK4 substeps of one sample: the default rule is capped there
#: (degenerate friction sets) and a larger explicit count is refused. The sample's step is
#: unrolled symbolically: 4096 substeps of the two-mass plant take about 0.6 GB to build.
MAX_SUBSTEPS = 4096
_MAX_DEFAULT_SUBSTEPS = MAX_SUBSTEPS

#: Largest number of substeps of a refined sample, ``substeps · 2^L``: :func:`refine_levels`
#: lowers L to fit (only degenerate sets reach it; the testbed needs 35 · 2^5 at the actuator
#: limit and 3571 · 2^5 at 100 times it).
MAX_REFINED_SUBSTEPS = 2**17

#: Largest cost of one run, samples × base substeps, checked before anything is built
#: (:func:`check_run_cost`). The engine runs about 1e6 substeps/s for the two-mass plant, so
#: the limit is of the order of a minute; a 1 s closed-loop run of the testbed costs 1.75e5.
#: Refined samples (near velocity reversals, usually < 1 % of them) cost up to 2^(L+1) times
#: their base count on top.
MAX_RUN_SUBSTEPS = 50_000_000

#: :class:`~smcdesign.sim.Simulator` refuses inputs beyond this multiple of the actuator
#: range K_u·u_max: the plant cannot produce them, and the substep rule (which follows the
#: steady speed the largest input reaches) would explode.
INPUT_RANGE_FACTOR = 100.0

#: A drive speed beyond this multiple of :func:`runaway_speed`'s reference speed is a runaway.
SPEED_BOUND_FACTOR = 10.0


def sliding_bristle_rate(model: PlantModel, speed: ArrayLike) -> FloatArray:
    """Rate |λ| = σ0 |ω| / g(ω) [1/s] of the bristle mode of the LuGre state at screw speed ω.

    While sliding, ż = ω − |ω| σ0 z / g(ω) is a stable first-order lag whose rate grows with
    the speed; it is the stiffest mode of the plant at high speed and sets the explicit step.
    """
    w = np.asarray(speed, dtype=float)
    if model.friction is None:
        return np.zeros_like(w)
    return model.friction.sliding_rate(w)


def _steady_speeds(model: PlantModel, torque: float) -> tuple[float, float]:
    """Steady sliding speed magnitudes (positive side, negative side) [rad/s] under |torque|."""
    if model.friction is None:
        return math.inf, math.inf
    return model.friction.steady_speeds(torque)


def runaway_speed(
    model: PlantModel, torque: float, duration: float, initial_speed: float = 0.0
) -> tuple[float, str]:
    """Drive speed [drive unit/s] beyond which a run of ``duration`` [s] under inputs up to
    |``torque``| has run away, and the reason (for messages).

    :data:`SPEED_BOUND_FACTOR` (10) times the reference speed: the steady sliding speed under
    ``torque`` (:meth:`~smcdesign.friction.base.FrictionModel.steady_speeds`, the larger
    side). When that is infinite (no viscous friction, or no friction) or zero (``torque``
    below the Coulomb level), the reference is the speed a free drive body reaches in
    ``duration`` at full ``torque``, ``torque · duration / drive_inertia``: no dissipative
    friction lets the drive go faster. The initial speed |``initial_speed``| is the
    reference when it is larger.
    """
    torque = abs(float(torque))
    w_ss = max(_steady_speeds(model, torque))
    unit = model.input_unit
    if 0.0 < w_ss < math.inf:
        ref = w_ss
        why = f"the steady speed at {torque:.4g} {unit}"
    else:
        ref = torque * float(duration) / model.drive_inertia
        why = f"the speed a free drive reaches in {float(duration):.4g} s at {torque:.4g} {unit}"
    if abs(initial_speed) > ref:
        ref = abs(float(initial_speed))
        why = "the initial speed"
    return SPEED_BOUND_FACTOR * ref, f"{SPEED_BOUND_FACTOR:g} x {why}"


def check_run_cost(n_samples: int, substeps: int, what: str = "the run") -> None:
    """Refuse (:class:`~smcdesign.errors.ModelError`) a run whose cost, samples × base
    substeps, exceeds :data:`MAX_RUN_SUBSTEPS`, before anything is built."""
    cost = int(n_samples) * int(substeps)
    if cost > MAX_RUN_SUBSTEPS:
        raise ModelError(
            f"{what} would cost {n_samples} samples x {substeps} RK4 substeps = {cost:.3g} "
            f"substeps, beyond the limit of {MAX_RUN_SUBSTEPS:.3g} (MAX_RUN_SUBSTEPS); shorten "
            "the run, or lower the inputs (the substeps follow the largest speed they reach)"
        )


def max_steady_speed(model: PlantModel, torque: float | None = None) -> float:
    """Largest steady sliding speed [rad/s] under a constant torque [N·m] (default: the
    actuator limit K_u·u_max), from torque = Fc + σ2 ω on each side; ``inf`` when σ2 = 0."""
    u = model.actuator_gain * model.u_max if torque is None else abs(float(torque))
    return max(_steady_speeds(model, u))


def _oscillatory_rate(model: PlantModel) -> float:
    """Largest eigenvalue modulus [1/s] of the linearisation at rest with presliding friction."""
    return model.oscillatory_rate()


def _substeps_rule(model: PlantModel, T: float, rho: float, w_pos: float, w_neg: float) -> int:
    """The two rules of :func:`default_substeps` for top speeds ``w_pos``, ``w_neg`` [rad/s]."""
    n = max(MIN_SUBSTEPS, int(math.ceil(T * rho / _OSC_HRHO)))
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

    * accuracy of the oscillatory modes: h·ρ <= 0.45, ρ the largest eigenvalue modulus of the
      linearisation at rest with presliding friction (presliding pole pair, flexure and nut
      modes);
    * stability of the bristle mode while sliding: h·σ0·ω_max/g(ω_max) <= 2 (RK4 is stable to
      2.785 on the real axis), with ω_max the steady sliding speed at the actuator limit
      K_u·u_max on each side (:func:`max_steady_speed`), or ``max_speed`` [rad/s] when given
      (an experiment that knows its speed range). Without viscous friction the speed is
      unbounded and only the run-time check of :func:`check_substeps` remains;

    and n >= :data:`MIN_SUBSTEPS`. The result is capped at :data:`MAX_SUBSTEPS` (4096).
    """
    T = _check_period(T)
    if max_speed is None:
        w_pos, w_neg = _steady_speeds(model, model.actuator_gain * model.u_max)
    else:
        w_pos = w_neg = real("max_speed", max_speed, "rad/s", minimum=0.0,
                             what="finite and >= 0")
    return _substeps_rule(model, T, _oscillatory_rate(model), w_pos, w_neg)


_SPEED_GRID = np.geomspace(1e-12, 1e12, 2401)


def supported_speed(model: PlantModel, T: float, substeps: int) -> float:
    """Largest drive speed magnitude [drive unit/s] up to which ``substeps`` RK4 substeps per
    sample ``T`` [s] keep the sliding bristle mode within the rule of
    :func:`default_substeps`, h·σ0|ω|/g(ω) <= 2, in both directions (``inf`` without
    friction or when no speed reaches it). The engines re-run a run whose drive went faster
    with the worst-case count (:class:`~smcdesign.sim.ClosedLoop`)."""
    if model.friction is None:
        return math.inf
    h = _check_period(T) / int(substeps)
    grid = _SPEED_GRID  # 2.3 % apart, then 1e-5 relative inside
    m = grid.size
    # both directions in one evaluation of the rate: [+grid, -grid]
    bad = (h * sliding_bristle_rate(model, np.concatenate([grid, -grid]))
           > _SLIDE_HLAMBDA).reshape(2, m)
    fines, los = [], []
    for row, sign in zip(bad, (1.0, -1.0), strict=True):
        if not np.any(row):
            continue
        k = int(np.argmax(row))
        lo = 0.0 if k == 0 else float(grid[k - 1])
        fines.append(sign * np.linspace(lo, float(grid[k]), 2001))
        los.append(lo)
    if not fines:
        return math.inf
    rows = (h * sliding_bristle_rate(model, np.concatenate(fines))
            > _SLIDE_HLAMBDA).reshape(len(fines), -1)
    best = math.inf
    for row, fine, lo in zip(rows, fines, los, strict=True):
        j = int(np.argmax(row))
        best = min(best, abs(float(fine[j - 1])) if j > 0 else lo)  # the last speed within
    return best


def rk4(rhs: Callable[[Any], Any], x: Any, h: Any, k1: Any = None) -> Any:
    """One classic RK4 step of length ``h`` of dx/dt = rhs(x) on CasADi expressions (or
    numbers): the one RK4 of the toolbox (``k1`` = rhs(x) if already known). The engine and
    the dynamic fit's multiple-shooting model both use it."""
    if k1 is None:
        k1 = rhs(x)
    k2 = rhs(x + 0.5 * h * k1)
    k3 = rhs(x + 0.5 * h * k2)
    k4 = rhs(x + h * k3)
    return x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)


def _rk4(f: ca.Function, x: Any, u: Any, h: Any, k1: Any = None) -> Any:
    """One RK4 step of ``f(x, u)`` with ``u`` held (:func:`rk4`)."""
    return rk4(lambda xx: f(xx, u), x, h, k1)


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


def _refine_index(model: PlantModel, T: float, substeps: int, levels: int, x: Any, u: Any) -> Any:
    """SX expression of the refinement level of a sample (-1: plain base step)."""
    fm = model.friction
    if fm is None:
        raise ValueError("refinement at velocity reversals needs a plant with friction")
    return refine_index_expr(model.f(x, u)[model.drive_velocity], x[model.drive_velocity], T,
                             substeps, levels, fm.velocity_scale(), fm.velocity_scale_max())


def refine_index_expr(accel: Any, speed: Any, T: float, substeps: int, levels: Any,
                      vs_min: Any, vs_max: Any) -> Any:
    """The refinement level of a sample (-1: plain base step) from the drive acceleration
    and speed at its start and the smallest/largest Stribeck velocity (expressions or
    numbers): the rule of :func:`refined_step`; ``levels`` caps it (a number, or an
    expression: a graph input)."""
    a = ca.fabs(accel)
    w = ca.fabs(speed)
    need = T * a / (_REFINE_C * vs_min * substeps)
    level = ca.fmin(ca.ceil(ca.log(ca.fmax(need, 1.0)) / math.log(2.0)), levels)
    crossing = ca.logic_and(w < 3.0 * a * T, a * T > 1e-3 * vs_min)
    zone = ca.logic_and(w < _REFINE_BAND * vs_max + 2.0 * a * T, ca.logic_or(need > 1.0, crossing))
    return ca.if_else(zone, level, -1.0)


@lru_cache(maxsize=64)
def split_parts(f: ca.Function, nx: int, kink: int
                ) -> tuple[ca.Function, ca.Function, ca.Function]:
    """The pieces of one split substep of :func:`rk4_step` (``kink_index``), with the substep
    length ``h`` an input, as SX functions:

    * ``split_head(x, u, h) -> (k1, theta, cross)``: the derivative at the substep start,
      the predicted crossing fraction and whether a crossing is predicted (0 or 1);
    * ``split_plain(x, u, k1, theta, h) -> x_next``: the RK4 step (no crossing: the second
      part has zero length, and x + 0·(…) is x);
    * ``split_cross(x, u, k1, theta, h) -> x_next``: the two RK4 steps split at theta·h.

    One set serves every refinement level (h = T / (substeps·2^level)), in the MX graph of
    :func:`_split_substep` and in the C driver of :mod:`smcdesign.sim.cdriver` alike, so
    both run the same generated arithmetic."""
    x = ca.SX.sym("x", nx)
    u = ca.SX.sym("u", f.size1_in(1))
    h = ca.SX.sym("h")
    k1 = f(x, u)
    w0 = x[kink]
    w_pred = w0 + h * k1[kink]
    cross = w0 * w_pred < 0
    theta = ca.if_else(cross, w0 / (w0 - w_pred), 1.0)
    head = ca.Function("split_head", [x, u, h], [k1, theta, cross])
    k1s, ths = ca.SX.sym("k1", nx), ca.SX.sym("theta")
    plain = ca.Function("split_plain", [x, u, k1s, ths, h], [_rk4(f, x, u, h, k1s)])
    xc = _rk4(f, x, u, ths * h, k1s)
    split = ca.Function("split_cross", [x, u, k1s, ths, h], [_rk4(f, xc, u, (1.0 - ths) * h)])
    return head, plain, split


def _split_substep(f: ca.Function, nx: int, h: float, kink: int) -> ca.Function:
    """One substep of :func:`rk4_step` with ``kink_index`` (length ``h``), evaluating the
    second RK4 step only when a crossing is predicted: without one it has zero length, and
    x + 0·(…) is x, so skipping it gives the same numbers at half the cost (an MX
    ``Function.conditional`` over the pieces of :func:`split_parts`: only the selected
    branch runs)."""
    head, plain, split = split_parts(f, nx, kink)
    branch = ca.Function.conditional("split_branch", [plain, split], plain)
    xm = ca.MX.sym("x", nx)
    um = ca.MX.sym("u", f.size1_in(1))
    hm = ca.MX(float(h))
    k1m, thm, crm = head(xm, um, hm)
    return ca.Function("zoh_substep_split", [xm, um], [branch(crm, xm, um, k1m, thm, hm)],
                       ["x", "u"], ["xf"])


@lru_cache(maxsize=64)
def _split_fold(f: ca.Function, nx: int, T: float, substeps: int, kink: int) -> ca.Function:
    """The split step of :func:`rk4_step` with ``substeps`` substeps, as a loop (MX ``mapaccum``
    over one SX substep) instead of an unrolled graph: the same arithmetic, built in
    milliseconds however fine the level (the unrolled 1120-substep graph took seconds)."""
    one = _split_substep(f, nx, T / substeps, kink)
    acc = one.mapaccum("substeps", substeps)
    x = ca.MX.sym("x", nx)
    u = ca.MX.sym("u", f.size1_in(1))
    xs = acc(x, ca.repmat(u, 1, substeps))
    return ca.Function("zoh_step_split", [x, u], [xs[:, -1]], ["x", "u"], ["xf"])


def refine_switch(f: ca.Function, nx: int, iw: int, T: float, substeps: int,
                  levels: int) -> ca.Function:
    """``(index, x, u) -> x_next`` for ``f(x, u)``: the base plain step of ``substeps`` RK4
    substeps for index < 0, else the split step of ``substeps · 2^index`` substeps (only the
    selected branch runs)."""
    coarse = _cached_step(f, nx, T, substeps, None)
    fine = [_split_fold(f, nx, T, substeps * 2**lv, iw) for lv in range(levels + 1)]
    return ca.Function.conditional("refine", fine, coarse)


def _refine_switch(model: PlantModel, T: float, substeps: int, levels: int) -> ca.Function:
    """:func:`refine_switch` of the plant's ``f``."""
    return refine_switch(model.f, model.nx, model.drive_velocity, T, substeps, levels)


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


def sample_step(
    model: PlantModel, T: float, substeps: int, levels: int | None, jit: bool
) -> ca.Function:
    """``(x, u) -> (x_next, h(x))`` for one sample, with as few function calls as possible:
    one SX function without refinement; with it, an SX selector (that also evaluates h) and
    the switch. With ``jit`` the whole is compiled to C
    (:func:`~smcdesign.sim.compiled.compile_function`: on-disk cache, VM fallback)."""
    xs = ca.SX.sym("x", model.nx)
    us = ca.SX.sym("u", 1)
    if levels is None:
        step = _cached_step(model.f, model.nx, T, substeps, None)
        fn = ca.Function("zoh_step_y", [xs, us], [step(xs, us), model.h(xs)], ["x", "u"],
                         ["xf", "y"])
    else:
        sel_h = ca.Function(
            "select_y", [xs, us],
            [_refine_index(model, T, substeps, levels, xs, us), model.h(xs)],
        )
        switch = _refine_switch(model, T, substeps, levels)
        x = ca.MX.sym("x", model.nx)
        u = ca.MX.sym("u", 1)
        idx, y = sel_h(x, u)
        fn = ca.Function("zoh_step_y", [x, u], [switch(idx, x, u), y], ["x", "u"],
                         ["xf", "y"])
    return compile_function(fn) if jit else fn


def refine_levels(model: PlantModel, T: float, substeps: int, u_top: float) -> int:
    """Levels needed for accelerations up to 2 (|u|max + Fs)/J (factor 2: headroom), at most
    10 and at most what keeps ``substeps · 2^L`` within :data:`MAX_REFINED_SUBSTEPS`."""
    fm = model.friction
    if fm is None:
        return 0
    a_max = 2.0 * (u_top + fm.peak_force()) / model.drive_inertia
    need = T * a_max / (_REFINE_C * fm.velocity_scale() * substeps)
    cap = int(math.floor(math.log2(max(MAX_REFINED_SUBSTEPS / substeps, 1.0))))
    return max(0, min(10, cap, int(math.ceil(math.log2(max(need, 1.0))))))


def max_refine_levels(substeps: int) -> int:
    """The most levels :func:`refine_levels` gives for ``substeps`` base substeps (its caps:
    10, and ``substeps · 2^L`` within :data:`MAX_REFINED_SUBSTEPS`): the structural size of a
    refinement switch whose actual cap is a graph input (one graph for every plant)."""
    cap = int(math.floor(math.log2(max(MAX_REFINED_SUBSTEPS / substeps, 1.0))))
    return max(0, min(10, cap))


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
