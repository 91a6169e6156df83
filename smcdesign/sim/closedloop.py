"""The digital control loop, compiled: controller + instruments + plant in one CasADi call.

Per sample k (period T, 5 kHz by default):

1. the interferometer measures the slide, y[k] = q·round((x2 + n[k]) / q) (noise n seeded);
2. the controller computes the command v[k] from (its state, y[k], ref[k]);
3. the DAC clips it to ±u_max; with a one-sample computation delay the value applied over
   [t_k, t_k+1) is v[k−1], otherwise v[k];
4. the amplifier gives torque K_u·v (the *true* K_u of the plant), held (ZOH) while the plant
   is integrated to t_k+1 by the substepped RK4 of :mod:`smcdesign.sim.openloop`.

The whole run is one ``mapaccum`` over N steps: no Python code runs per sample or substep.

Speed. Three things make the loop fast without giving up accuracy:

* **the speed rule**: the plant's RK4 substeps are sized for the speeds the run reaches,
  not for the actuator limit — the accuracy rule of the oscillatory modes and the bristle
  rule at :data:`REFERENCE_SPEED_MARGIN` times the reference's speed (6 substeps for the
  paper's loop instead of the 35–47 of the actuator limit). After the run a guard compares
  the drive speed reached with the speed that count supports
  (:func:`~smcdesign.sim.integrators.supported_speed`) and re-runs a run that went faster
  with the worst-case count; so a result is never computed with an unstable step;
* **compiled once**: the plant enters the graph with its parameters as inputs
  (:func:`~smcdesign.sim.parametric.loop_plant`), and graphs are cached per process by what
  determines them (plant structure, controller, instruments, T, substeps, levels): loops
  that differ by inertia, payload or friction values share one graph;
* **C**: the run is one C function (:mod:`smcdesign.sim.cdriver`: the step's generated
  parts and a plain C loop over the samples that writes into the result arrays), built
  once per graph and install (on-disk cache, ``jit``); CasADi's virtual machine runs the
  same graph when no compiler is present. A reversal sample's split substeps compute
  their second half only when a crossing is predicted.

Measured (``benchmarks/bench_closed_loop.py``, which prints the numbers of the machine it
runs on) and checked (``tests/sim/test_closedloop_accuracy.py``: the engine's trajectory
against Radau and DOP853 references, within 0.1 nm).

Divergence. After the run the whole trajectory is checked at once
(:func:`~smcdesign.sim.results.check_divergence`, no Python per sample):

* a non-finite plant or controller state, or a non-finite controller command;
* a drive speed beyond :func:`~smcdesign.sim.integrators.runaway_speed` at the DAC limit
  (10 times the steady speed there), or a measured position beyond ``position_bound`` (1 m);
* a controller command (before the loop's DAC) beyond ``command_bound`` (1000 times the DAC
  limit: the controller's demand has run away);
* a loop that has lost control: the DAC command sits at its limits on every sample for
  ``relay_time`` (0.1 s) while switching between them at least :data:`RELAY_REVERSALS`
  times. The controllers clip their own command at the DAC limit, so an unstable loop
  (e.g. PID kp = 1e9 V/m, kd = 1e7 V·s/m, or an SMC with λ = 1e12) does not run away in
  its states: the DAC bounds it to a full-scale relay oscillation, which this criterion
  reports at the step where the saturated stretch began. A saturated point-to-point move
  (one or two reversals) is not one;

each raises :class:`~smcdesign.errors.NonFiniteStateError` naming the first offending step
k, t_k, the signal and its value. The DAC bounds the torque, so the
substeps (:func:`~smcdesign.sim.integrators.default_substeps` at the actuator limit, at most
:data:`~smcdesign.sim.integrators.MAX_SUBSTEPS`) are bounded too, and a run costing more than
:data:`~smcdesign.sim.integrators.MAX_RUN_SUBSTEPS` samples × substeps is refused before it is
built.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from smcdesign._core.validate import fmt, integer_choice, real
from smcdesign.controllers.base import DiscreteController
from smcdesign.plants.base import PlantModel
from smcdesign.sim.integrators import (
    MAX_SUBSTEPS,
    _steady_speeds,
    _substeps_rule,
    check_run_cost,
    refine_levels,
    runaway_speed,
    supported_speed,
)
from smcdesign.sim.lifting import Lifted
from smcdesign.sim.loopgraph import JIT_BACKGROUND_WORK, JIT_MIN_WORK, LoopGraph, graph_stats
from smcdesign.sim.parametric import LoopPlant, baked_plant, loop_plant, oscillatory_rate
from smcdesign.sim.references import check_sampling, is_immutable
from smcdesign.sim.results import (
    DEFAULT_POSITION_BOUND,
    Bound,
    SimResult,
    check_divergence,
    positive_bound,
    relay_stretch,
)

__all__ = [
    "Instruments",
    "ClosedLoop",
    "COMMAND_BOUND_FACTOR",
    "REFERENCE_BOUND",
    "RELAY_TIME",
    "RELAY_REVERSALS",
    "JIT_MIN_WORK",
    "JIT_BACKGROUND_WORK",
    "graph_stats",
]

FloatArray = NDArray[np.float64]

#: Default ``command_bound`` of :class:`ClosedLoop`: this many times the DAC limit.
COMMAND_BOUND_FACTOR = 1e3

#: Default ``reference_bound`` of :class:`ClosedLoop` [m]: larger references are not
#: physical positions.
REFERENCE_BOUND = 1e3

#: Default ``relay_time`` of :class:`ClosedLoop` [s]: a loop whose DAC command sits at its
#: limits on every sample for this long, switching between them, has lost control.
RELAY_TIME = 0.1

#: Reversals between the DAC limits within such a stretch that make it a relay (a saturated
#: point-to-point move reverses once or twice).
RELAY_REVERSALS = 4


@dataclass(frozen=True)
class Instruments:
    """Measurement and actuation chain of the digital loop.

    Parameters
    ----------
    quantization : float
        Interferometer resolution q [m] (0 = none).
    noise_std : float
        Standard deviation of additive position noise [m] before quantization.
    delay : int
        Computation delay in samples (0 or 1).
    u_max : float
        DAC saturation [V] (> 0).
    seed : int
        Seed of the noise generator (runs are reproducible).
    """

    quantization: float = 0.0
    noise_std: float = 0.0
    delay: int = 1
    u_max: float = 10.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("quantization", "noise_std"):
            real(name, getattr(self, name), "m", minimum=0.0, what="finite and >= 0")
        integer_choice("delay", self.delay, (0, 1))
        real("u_max", self.u_max, "V", minimum=0.0, strict=True, what="finite and > 0")
        if not isinstance(self.seed, numbers.Integral) or isinstance(self.seed, (bool, np.bool_)):
            raise ValueError(f"seed must be an integer, got {self.seed!r}")


#: A run's substeps follow the speed its reference asks for, times this margin (the loop's
#: own vibration and switching: 2x the reference speed in the paper's loop).
REFERENCE_SPEED_MARGIN = 10.0


#: The checked samples of the last immutable references run (:meth:`ClosedLoop._reference`),
#: by id, each kept beside its reference so the id is not reused.
_REF_MEMO: dict[int, tuple[Any, ...]] = {}
class ClosedLoop(LoopGraph):
    """A controller in closed loop with a plant through the instruments.

    Parameters
    ----------
    plant : PlantModel
        The "true" plant (torque input).
    controller : DiscreteController
        The controller (voltage output); its sample period sets T.
    instruments : Instruments
        Quantization, noise, delay, saturation.
    substeps : int, optional
        Base RK4 substeps per sample, fixed. Default: the *speed rule* —
        :func:`~smcdesign.sim.integrators.default_substeps` for the speed the run's reference
        asks for (:data:`REFERENCE_SPEED_MARGIN` times its largest |ṙ|, on the drive), which
        for the paper's loop is the accuracy rule of the oscillatory modes alone; after the
        run a guard checks the drive speed it reached against the speed that count supports
        (:func:`~smcdesign.sim.integrators.supported_speed`) and re-runs it with the
        worst-case count at the actuator limit (:attr:`substeps_worst`) if it went faster.
    refine : bool
        Refine the substeps near velocity reversals, the same policy as
        :class:`~smcdesign.sim.Simulator` (:func:`~smcdesign.sim.integrators.refined_step`);
        default ``True``. ``False`` gives plain RK4 with the base count every sample.
    jit : bool, optional
        Compile the loop to C (:mod:`smcdesign.sim.cdriver`: on-disk cache, VM fallback).
        ``None`` (default): as ``SMCDESIGN_JIT`` says, else as
        :mod:`smcdesign.sim.loopgraph` decides: compile once the run's work (samples ×
        substeps) plus what its structure (every loop whose plant and controller differ
        only in their numbers) already ran on the VM in this process reaches
        :data:`~smcdesign.sim.loopgraph.JIT_MIN_WORK`, or use the cached kernel; from
        :data:`~smcdesign.sim.loopgraph.JIT_BACKGROUND_WORK` on (counting what earlier
        processes recorded) compile on a worker thread while the runs continue on the VM.
        The results are the same bits either way.
    parametric : bool
        Plant parameters as inputs of the graph (:func:`~smcdesign.sim.parametric.loop_plant`,
        default ``True``): loops on plants of one structure share one graph (and one C
        object). ``False`` bakes the plant's numbers in (fewer operations per sample).
    position_bound : float
        Largest admissible |measured position| [m] (default 1 m; ``math.inf``: none).
    command_bound : float, optional
        Largest admissible |controller command| before the DAC [V] (default
        :data:`COMMAND_BOUND_FACTOR` = 1000 times the DAC limit; ``math.inf``: none).
    reference_bound : float
        Largest admissible |r| [m] of a reference (default :data:`REFERENCE_BOUND` = 1e3 m).
    relay_time : float
        Duration [s] of full-scale switching at the DAC after which the loop has lost
        control (default :data:`RELAY_TIME` = 0.1 s; ``math.inf``: none).

    Attributes
    ----------
    substeps : int
        The base count for a reference at rest (the fixed count when given).
    substeps_worst : int
        The count at the actuator limit (the guard's re-run).
    last_substeps : int or None
        The base count the last :meth:`run` used (after any re-run).
    """

    def __init__(
        self,
        plant: PlantModel,
        controller: DiscreteController,
        instruments: Instruments | None = None,
        substeps: int | None = None,
        *,
        refine: bool = True,
        jit: bool | None = None,
        parametric: bool = True,
        position_bound: float = DEFAULT_POSITION_BOUND,
        command_bound: float | None = None,
        reference_bound: float = REFERENCE_BOUND,
        relay_time: float = RELAY_TIME,
    ):
        if not isinstance(plant, PlantModel):
            raise TypeError(f"plant must be a PlantModel, got {type(plant).__name__}")
        if not isinstance(controller, DiscreteController):
            raise TypeError(
                f"controller must be a DiscreteController, got {type(controller).__name__}"
            )
        self.plant = plant
        self.controller = controller
        self.instruments = instruments or Instruments()
        self.T = float(controller.T)
        if substeps is not None and (
            not isinstance(substeps, numbers.Integral) or isinstance(substeps, bool)
            or not 1 <= substeps <= MAX_SUBSTEPS
        ):
            raise ValueError(
                f"substeps must be an integer in [1, {MAX_SUBSTEPS}] (the step is unrolled "
                f"symbolically), got {fmt(substeps)}"
            )
        for name, flag in (("refine", refine), ("parametric", parametric)):
            if not isinstance(flag, bool):
                raise ValueError(f"{name} must be True or False, got {flag!r}")
        if jit is not None and not isinstance(jit, bool):
            raise ValueError(f"jit must be True, False or None, got {jit!r}")
        self.jit = jit
        self._fixed = substeps is not None
        self.loop_plant: LoopPlant = loop_plant(plant) if parametric else baked_plant(plant)
        self._rho = oscillatory_rate(plant, self.loop_plant)
        w_pos, w_neg = _steady_speeds(plant, plant.actuator_gain * plant.u_max)
        self.substeps_worst = _substeps_rule(plant, self.T, self._rho, w_pos, w_neg)
        self.substeps = int(substeps) if substeps else _substeps_rule(plant, self.T,
                                                                      self._rho, 0.0, 0.0)
        self.last_substeps: int | None = None
        self.position_bound = positive_bound("position_bound", position_bound, "m")
        self.command_bound = positive_bound(
            "command_bound",
            COMMAND_BOUND_FACTOR * self.instruments.u_max if command_bound is None
            else command_bound, "V",
        )
        self.reference_bound = positive_bound("reference_bound", reference_bound, "m")
        self.relay_time = positive_bound("relay_time", relay_time, "s")
        self.refine = refine and plant.friction is not None
        self._levels: dict[tuple[bool, int], int | None] = {}
        self.levels = self.levels_for(self.substeps)
        self._speeds: dict[int, float] = {}
        self._rule: dict[float, int] = {}
        # the checked samples of the last immutable reference (:meth:`_reference`)
        self._lifted: Lifted | None = None
        self._runaway: dict[tuple[float, float], tuple[float, str]] = {}

    def _supported(self, n: int) -> float:
        """:func:`~smcdesign.sim.integrators.supported_speed` of ``n`` (memoised)."""
        hit = self._speeds.get(n)
        if hit is None:
            hit = self._speeds[n] = supported_speed(self.plant, self.T, n)
        return hit

    def levels_for(self, n: int) -> int | None:
        """Refinement levels of a run with ``n`` base substeps (``None``: no refinement)."""
        if not self.refine:
            return None
        key = (self.refine, int(n))
        if key not in self._levels:  # memoised: a pure function of the plant, T and n
            p = self.plant
            self._levels[key] = refine_levels(p, self.T, n, p.actuator_gain * p.u_max)
        return self._levels[key]

    def run_substeps(self, r_dot: ArrayLike) -> int:
        """The base substeps a run starts with, from its reference speed samples ``r_dot``
        [m/s] (the speed rule; the fixed count if one was given)."""
        if self._fixed:
            return self.substeps
        rd = np.asarray(r_dot, dtype=float)
        speed = float(np.max(np.abs(rd), initial=0.0)) / self.plant.transmission
        if not speed > 0.0:
            return self.substeps
        w = REFERENCE_SPEED_MARGIN * speed
        hit = self._rule.get(w)
        if hit is None:  # memoised by the speed: a pure function of the plant, T and w
            if len(self._rule) > 64:
                self._rule.clear()
            hit = self._rule[w] = max(self.substeps,
                                      _substeps_rule(self.plant, self.T, self._rho, w, -w))
        return hit

    def run(
        self,
        t_final: float | None = None,
        reference: Any = None,
        *,
        n_steps: int | None = None,
        x0: ArrayLike | None = None,
        seed: int | None = None,
    ) -> SimResult:
        """Run the loop from rest.

        Parameters
        ----------
        t_final : float
            Duration [s]; the run has N = round(t_final / T) samples.
        reference : Reference or callable or None
            Slide reference: an object with ``evaluate(t) -> (r, r_dot, r_ddot)`` [m, m/s,
            m/s²], or ``None`` for r ≡ 0.
        n_steps : int, optional
            Number of samples instead of ``t_final``.
        x0 : array_like, optional
            Initial plant state (default rest at 0).
        seed : int, optional
            Overrides the instruments' seed for this run.

        Returns
        -------
        SimResult
            ``signals`` holds ``r`` [m], ``y`` (measured) [m], ``v_cmd`` [V], ``v_applied``
            [V] and each controller log (``S``, ``K``, ...), all per sample.

        Raises
        ------
        ValueError
            Bad duration, ``x0`` or reference: a reference whose ``frequency_hz`` is at or
            above the loop's Nyquist frequency 1/(2T)
            (:func:`~smcdesign.sim.references.check_sampling`), or whose value is non-finite
            or beyond :attr:`reference_bound` at some sample (named).
        ModelError
            A run costing more than :data:`~smcdesign.sim.integrators.MAX_RUN_SUBSTEPS`
            samples × substeps (before anything is built).
        NonFiniteStateError
            The loop diverged (see the module docstring), naming the first bad step.
        """
        if n_steps is None:
            if t_final is None or not math.isfinite(t_final) or t_final <= 0:
                raise ValueError(f"t_final must be a duration > 0 [s], got {t_final!r}")
            n_steps = int(round(t_final / self.T))
        if not isinstance(n_steps, int) or n_steps < 1:
            raise ValueError(f"n_steps must be an integer >= 1, got {n_steps!r}")
        t = self.T * np.arange(n_steps + 1, dtype=np.float64)
        ref = self._reference(reference, t[:-1])
        n_sub = self.run_substeps(ref[1])
        check_run_cost(n_steps, n_sub, "this closed-loop run")
        rng = np.random.default_rng(self.instruments.seed if seed is None else seed)
        # W (4, N) as the transpose of a C-ordered (N, 4) array: the C kernel reads the rows
        # of W.T in place (no per-run transposed copy); the values are those of
        # vstack([ref, noise])
        Wt = np.empty((n_steps, 4))
        Wt[:, :3] = ref.T
        if self.instruments.noise_std > 0:
            Wt[:, 3] = rng.normal(0.0, self.instruments.noise_std, n_steps)
        else:
            Wt[:, 3] = 0.0
        W = Wt.T
        xp0 = self.plant.initial_state() if x0 is None else np.asarray(x0, float).ravel()
        if xp0.size != self.plant.nx:
            raise ValueError(f"x0 must have {self.plant.nx} entries, got {xp0.size}")
        bad = np.flatnonzero(~np.isfinite(xp0))
        if bad.size:
            raise ValueError(f"x0[{bad[0]}] ({self.plant.states[bad[0]]}) is not finite")
        y0 = float(self.plant.h(xp0)[0])
        xc0 = self.controller.initial_state(y0)
        if self.controller.nc == 0:
            xc0 = np.zeros(1)
        X0 = np.concatenate([xp0, xc0, [0.0]])
        Xs, out = self._evaluate(n_sub, X0, W)
        if not self._fixed and n_sub < self.substeps_worst:
            w_top = float(np.max(np.abs(Xs[:, self.plant.drive_velocity]), initial=0.0))
            if not w_top <= self._supported(n_sub):  # NaN: re-run too
                n_sub = self.substeps_worst
                check_run_cost(n_steps, n_sub, "this closed-loop run")
                Xs, out = self._evaluate(n_sub, X0, W)
        self.last_substeps = n_sub
        return self._result(t, ref, Xs, out, xp0)

    def _result(self, t: FloatArray, ref: FloatArray, Xs: FloatArray, out: FloatArray,
                xp0: FloatArray) -> SimResult:
        x = Xs[:, : self.plant.nx]
        n_log = len(self.controller.log_names)
        # the plant's outputs at the samples: from the loop (k < N) and at the final state
        y_plant = np.vstack([out[4 + n_log : 7 + n_log].T,
                             np.asarray(self.plant.h(x[-1])).reshape(1, -1)])
        self._check(t, Xs, y_plant[:, 0], out[3 + n_log], out[1],
                    float(xp0[self.plant.drive_velocity]))
        signals: dict[str, FloatArray] = {
            "r": ref[0].copy(),
            "y": out[0],
            "v_cmd": out[1],
            "v_applied": out[2],
        }
        for i, name in enumerate(self.controller.log_names):
            signals[name] = out[3 + i]
        return SimResult(
            t=t,
            x=x,
            u=self.plant.actuator_gain * out[2],
            slide_position=y_plant[:, 0],
            velocity=y_plant[:, 1],
            friction=y_plant[:, 2],
            states=self.plant.states,
            signals=signals,
        )

    def _reference(self, reference: Any, tk: FloatArray) -> FloatArray:
        """(3, N) samples of r, r_dot, r_ddot, checked: sampling, finiteness, magnitude.

        The checked samples of an immutable reference
        (:func:`~smcdesign.sim.references.is_immutable`) are kept for the next run of the
        same object with the same samples, T and :attr:`reference_bound`, by any loop of
        the process (a Monte Carlo builds one loop per draw; read-only: the run copies
        what it keeps)."""
        n = tk.size
        if reference is None:
            return np.zeros((3, n))
        memo = _REF_MEMO.get(id(reference))
        if (memo is not None and memo[0] is reference and memo[1] == n
                and memo[2] == self.T and memo[3] == self.reference_bound):
            return memo[4]  # type: ignore[no-any-return]
        ref = self._checked_reference(reference, tk)
        if is_immutable(reference):
            ref.setflags(write=False)
            if len(_REF_MEMO) >= 16:
                _REF_MEMO.clear()
            _REF_MEMO[id(reference)] = (reference, n, self.T, self.reference_bound, ref)
        return ref

    def _checked_reference(self, reference: Any, tk: FloatArray) -> FloatArray:
        """The samples of :meth:`_reference`, evaluated and checked."""
        check_sampling(reference, self.T)
        with np.errstate(over="ignore", invalid="ignore"):  # non-finite values are named below
            r, rd, rdd = reference.evaluate(tk)
        ref = np.vstack([np.broadcast_to(r, tk.shape), np.broadcast_to(rd, tk.shape),
                         np.broadcast_to(rdd, tk.shape)]).astype(float)
        fin = np.isfinite(ref)
        if not fin.all():
            bad = np.argwhere(~fin)
            i, k = int(bad[0, 0]), int(bad[0, 1])
            raise ValueError(
                f"reference is not finite at sample {k} (t = {tk[k]:.6g} s): "
                f"{('r', 'r_dot', 'r_ddot')[i]} = {ref[i, k]}"
            )
        above = np.abs(ref[0]) > self.reference_bound
        if above.any():
            over = np.flatnonzero(above)
            k = int(over[0])
            raise ValueError(
                f"reference r = {ref[0, k]:.6g} m at sample {k} (t = {tk[k]:.6g} s) is beyond "
                f"±{self.reference_bound:.6g} m (reference_bound): not a physical position"
            )
        return ref

    def _check(self, t: FloatArray, Xs: FloatArray, position: FloatArray, v_cmd: FloatArray,
               v_dac: FloatArray, w0: float) -> None:
        """The divergence guard of the module docstring, on the whole run at once."""
        plant, ctrl, ins = self.plant, self.controller, self.instruments
        nx, iw = plant.nx, plant.drive_velocity
        names = plant.states + tuple(f"controller {s}" for s in ctrl.state_names)
        torque = plant.actuator_gain * ins.u_max
        rk = ((t.size - 1) * self.T, w0)
        hit = self._runaway.get(rk)
        if hit is None:
            hit = self._runaway[rk] = runaway_speed(plant, torque, rk[0], w0)
        w_max, why = hit
        check_divergence(t, Xs[:, : nx + ctrl.nc], names, (
            Bound(f"state {plant.states[iw]!r}", Xs[:, iw], w_max, f"{plant.drive_unit}/s",
                  f"{why}, the DAC limit"),
            Bound("measured position", position, self.position_bound, "m", "position_bound"),
            Bound("controller command (before the DAC)", v_cmd, self.command_bound, "V",
                  f"command_bound, {self.command_bound / ins.u_max:g} x the DAC limit "
                  f"{ins.u_max:g} V"),
        ), relay_stretch(t, v_dac, ins.u_max, self.relay_time, self.T, RELAY_REVERSALS))
