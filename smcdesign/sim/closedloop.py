"""The digital control loop, compiled: controller + instruments + plant in one CasADi call.

Per sample k (period T, 5 kHz by default):

1. the interferometer measures the slide, y[k] = q·round((x2 + n[k]) / q) (noise n seeded);
2. the controller computes the command v[k] from (its state, y[k], ref[k]);
3. the DAC clips it to ±u_max; with a one-sample computation delay the value applied over
   [t_k, t_k+1) is v[k−1], otherwise v[k];
4. the amplifier gives torque K_u·v (the *true* K_u of the plant), held (ZOH) while the plant
   is integrated to t_k+1 by the substepped RK4 of :mod:`smcdesign.sim.openloop`.

The whole run is one ``mapaccum`` over N steps: no Python code runs per sample or substep.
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

from smcdesign._core.validate import integer_choice, real
from smcdesign.controllers.base import DiscreteController
from smcdesign.plants.base import PlantModel
from smcdesign.sim.integrators import default_substeps, refine_levels, refined_step, rk4_step
from smcdesign.sim.results import SimResult, check_finite

__all__ = ["Instruments", "ClosedLoop"]

FloatArray = NDArray[np.float64]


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
    """

    def __init__(
        self,
        plant: PlantModel,
        controller: DiscreteController,
        instruments: Instruments | None = None,
        substeps: int | None = None,
        *,
        refine: bool = True,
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
        self.substeps = substeps or default_substeps(plant, self.T)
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
        out = ca.vertcat(y, v_sat, v_app, log)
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
        """
        if n_steps is None:
            if t_final is None or not math.isfinite(t_final) or t_final <= 0:
                raise ValueError(f"t_final must be a duration > 0 [s], got {t_final!r}")
            n_steps = int(round(t_final / self.T))
        if not isinstance(n_steps, int) or n_steps < 1:
            raise ValueError(f"n_steps must be an integer >= 1, got {n_steps!r}")
        t = self.T * np.arange(n_steps + 1, dtype=np.float64)
        tk = t[:-1]
        if reference is None:
            ref = np.zeros((3, n_steps))
        else:
            r, rd, rdd = reference.evaluate(tk)
            ref = np.vstack([np.broadcast_to(r, tk.shape), np.broadcast_to(rd, tk.shape),
                             np.broadcast_to(rdd, tk.shape)]).astype(float)
            bad = np.argwhere(~np.isfinite(ref))
            if bad.size:
                raise ValueError(f"reference is not finite at sample {bad[0, 1]}")
        rng = np.random.default_rng(self.instruments.seed if seed is None else seed)
        noise = rng.normal(0.0, self.instruments.noise_std, n_steps) \
            if self.instruments.noise_std > 0 else np.zeros(n_steps)
        W = np.vstack([ref, noise[None, :]])
        xp0 = self.plant.initial_state() if x0 is None else np.asarray(x0, float).ravel()
        if xp0.size != self.plant.nx:
            raise ValueError(f"x0 must have {self.plant.nx} entries, got {xp0.size}")
        y0 = float(self.plant.h(xp0)[0])
        xc0 = self.controller.initial_state(y0)
        if self.controller.nc == 0:
            xc0 = np.zeros(1)
        X0 = np.concatenate([xp0, xc0, [0.0]])
        Xf, out = _mapped(self._step, n_steps)(X0, W)
        Xs = np.hstack([X0[:, None], np.asarray(Xf)]).T
        x = Xs[:, : self.plant.nx]
        check_finite(t, x, self.plant.states)
        out = np.asarray(out)
        y_plant = np.asarray(self.plant.h.map(n_steps + 1)(x.T)).T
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
