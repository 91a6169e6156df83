"""The digital control loop, compiled: controller + instruments + plant in one CasADi call.

Per sample k (period T, 5 kHz by default):

1. the interferometer measures the slide, y[k] = q·round((x2 + n[k]) / q) (noise n seeded);
2. the controller computes the command v[k] from (its state, y[k], ref[k]);
3. the DAC clips it to ±u_max; with a one-sample computation delay the value applied over
   [t_k, t_k+1) is v[k−1], otherwise v[k];
4. the amplifier gives torque K_u·v (the *true* K_u of the plant), held (ZOH) while the plant
   is integrated to t_k+1 by the substepped RK4 of :mod:`smcdesign.sim.openloop`.

The whole run is one ``mapaccum`` over N steps: no Python code runs per sample or substep.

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
from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from smcdesign._core.validate import fmt, integer_choice, real
from smcdesign.controllers.base import DiscreteController
from smcdesign.plants.base import PlantModel
from smcdesign.sim.integrators import (
    MAX_SUBSTEPS,
    check_run_cost,
    default_substeps,
    refine_levels,
    refined_step,
    rk4_step,
    runaway_speed,
)
from smcdesign.sim.references import check_sampling
from smcdesign.sim.results import (
    DEFAULT_POSITION_BOUND,
    Bound,
    SimResult,
    check_divergence,
    positive_bound,
)

__all__ = [
    "Instruments",
    "ClosedLoop",
    "COMMAND_BOUND_FACTOR",
    "REFERENCE_BOUND",
    "RELAY_TIME",
    "RELAY_REVERSALS",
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


@lru_cache(maxsize=16)
def _mapped(step: ca.Function, n: int) -> ca.Function:
    return step.mapaccum("closed_loop", n)


class ClosedLoop:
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
        Base RK4 substeps per sample (default: :func:`smcdesign.sim.integrators.default_substeps`
        at the actuator limit: the loop's torque is not known before the run).
    refine : bool
        Refine the substeps near velocity reversals, the same policy as
        :class:`~smcdesign.sim.Simulator` (:func:`~smcdesign.sim.integrators.refined_step`);
        default ``True``. ``False`` gives plain RK4 with the base count every sample.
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
    """

    def __init__(
        self,
        plant: PlantModel,
        controller: DiscreteController,
        instruments: Instruments | None = None,
        substeps: int | None = None,
        *,
        refine: bool = True,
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
        self.substeps = int(substeps) if substeps else default_substeps(plant, self.T)
        self.position_bound = positive_bound("position_bound", position_bound, "m")
        self.command_bound = positive_bound(
            "command_bound",
            COMMAND_BOUND_FACTOR * self.instruments.u_max if command_bound is None
            else command_bound, "V",
        )
        self.reference_bound = positive_bound("reference_bound", reference_bound, "m")
        self.relay_time = positive_bound("relay_time", relay_time, "s")
        if not isinstance(refine, bool):
            raise ValueError(f"refine must be True or False, got {refine!r}")
        self.refine = refine and plant.friction is not None
        self.levels = (
            refine_levels(plant, self.T, self.substeps, plant.actuator_gain * plant.u_max)
            if self.refine else None
        )
        self._step = self._build_step()

    def _build_step(self) -> ca.Function:
        plant, ctrl, ins = self.plant, self.controller, self.instruments
        nx, nc = plant.nx, max(ctrl.nc, 1)
        X = ca.SX.sym("X", nx + nc + 1)
        x, xc, v_pend = X[:nx], X[nx : nx + nc], X[nx + nc]
        w = ca.SX.sym("w", 4)  # r, r_dot, r_ddot [m...], noise [m]
        x2 = plant.h(x)[0]
        y_raw = x2 + w[3]
        q = ins.quantization
        y = q * ca.floor(y_raw / q + 0.5) if q > 0 else y_raw
        xc_n, v_cmd, log = ctrl.step_function()(xc, y, w[:3])
        v_sat = ca.fmax(-ins.u_max, ca.fmin(ins.u_max, v_cmd))
        v_app = v_pend if ins.delay == 1 else v_sat
        out = ca.vertcat(y, v_sat, v_app, log, v_cmd)
        u = plant.actuator_gain * v_app
        if self.levels is None:
            plant_step = rk4_step(plant.f, nx, self.T, self.substeps)
            Xn = ca.vertcat(plant_step(x, u), xc_n, v_sat)
            return ca.Function("loop_step", [X, w], [Xn, out], ["X", "w"], ["X_next", "out"])
        # controller and instruments in one SX function, the plant's refined ZOH step (an MX
        # switch that evaluates only the selected branch) after it
        pre = ca.Function("loop_pre", [X, w], [x, u, ca.vertcat(xc_n, v_sat), out])
        Xm = ca.MX.sym("X", X.numel())
        wm = ca.MX.sym("w", 4)
        xm, um, tail, outm = pre(Xm, wm)
        x_n = refined_step(plant, self.T, self.substeps, self.levels)(xm, um)
        return ca.Function("loop_step", [Xm, wm], [ca.vertcat(x_n, tail), outm], ["X", "w"],
                           ["X_next", "out"])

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
        check_run_cost(n_steps, self.substeps, "this closed-loop run")
        t = self.T * np.arange(n_steps + 1, dtype=np.float64)
        tk = t[:-1]
        ref = self._reference(reference, tk)
        rng = np.random.default_rng(self.instruments.seed if seed is None else seed)
        noise = rng.normal(0.0, self.instruments.noise_std, n_steps) \
            if self.instruments.noise_std > 0 else np.zeros(n_steps)
        W = np.vstack([ref, noise[None, :]])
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
        Xf, out = _mapped(self._step, n_steps)(X0, W)
        Xs = np.hstack([X0[:, None], np.asarray(Xf)]).T
        x = Xs[:, : self.plant.nx]
        out = np.asarray(out)
        y_plant = np.asarray(self.plant.h.map(n_steps + 1)(x.T)).T
        self._check(t, Xs, y_plant[:, 0], out[-1], out[1],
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
        """(3, N) samples of r, r_dot, r_ddot, checked: sampling, finiteness, magnitude."""
        n = tk.size
        if reference is None:
            return np.zeros((3, n))
        check_sampling(reference, self.T)
        with np.errstate(over="ignore", invalid="ignore"):  # non-finite values are named below
            r, rd, rdd = reference.evaluate(tk)
        ref = np.vstack([np.broadcast_to(r, tk.shape), np.broadcast_to(rd, tk.shape),
                         np.broadcast_to(rdd, tk.shape)]).astype(float)
        bad = np.argwhere(~np.isfinite(ref))
        if bad.size:
            i, k = int(bad[0, 0]), int(bad[0, 1])
            raise ValueError(
                f"reference is not finite at sample {k} (t = {tk[k]:.6g} s): "
                f"{('r', 'r_dot', 'r_ddot')[i]} = {ref[i, k]}"
            )
        over = np.flatnonzero(np.abs(ref[0]) > self.reference_bound)
        if over.size:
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
        w_max, why = runaway_speed(plant, torque, (t.size - 1) * self.T, w0)
        check_divergence(t, Xs[:, : nx + ctrl.nc], names, (
            Bound(f"state {plant.states[iw]!r}", Xs[:, iw], w_max, f"{plant.drive_unit}/s",
                  f"{why}, the DAC limit"),
            Bound("measured position", position, self.position_bound, "m", "position_bound"),
            Bound("controller command (before the DAC)", v_cmd, self.command_bound, "V",
                  f"command_bound, {self.command_bound / ins.u_max:g} x the DAC limit "
                  f"{ins.u_max:g} V"),
        ), self._relay(t, v_dac))

    def _relay(self, t: FloatArray, v: FloatArray) -> list[tuple[int, str]]:
        """The first full-scale relay stretch of the DAC command ``v`` (see the module
        docstring), vectorised: ``[(k0, message)]`` or ``[]``."""
        u_max = self.instruments.u_max
        need = self.relay_time / self.T
        if not math.isfinite(need) or v.size < need:
            return []
        idx = np.arange(v.size)
        sat = np.abs(v) >= u_max
        start = np.maximum.accumulate(np.where(sat, 0, idx + 1))  # stretch start per sample
        flip = np.zeros(v.size, dtype=np.int64)
        flip[1:] = sat[1:] & sat[:-1] & (v[1:] != v[:-1])
        flips = np.cumsum(flip)
        start_c = np.minimum(start, v.size - 1)
        hit = np.flatnonzero(sat & (idx - start + 1 >= need)
                             & (flips - flips[start_c] >= RELAY_REVERSALS))
        if not hit.size:
            return []
        k1 = int(hit[0])
        k0 = int(start[k1])
        n_rev = int(flips[k1] - flips[k0])
        return [(k0, (
            f"the loop lost control at step {k0} (t = {t[k0]:.6g} s): the DAC command sat at "
            f"its limits ±{u_max:g} V on every sample from there to step {k1} "
            f"({t[k1] - t[k0]:.6g} s), switching between them {n_rev} times; the controller "
            f"acts as a full-scale relay (relay_time = {self.relay_time:g} s): its gains or "
            "demand have run away"
        ))]
