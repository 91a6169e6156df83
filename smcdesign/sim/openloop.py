"""Open-loop sampled-data simulator (inputs held per sample), on :mod:`smcdesign.sim.integrators`.

The whole run is one ``mapaccum`` over the samples, with no Python loop per sample
(optionally compiled to C, ``Simulator(jit=True)``). See :mod:`smcdesign.sim.integrators` for
the substep and refinement policy and its measured error.
"""

from __future__ import annotations

import math
import numbers

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from smcdesign._core.validate import fmt, real
from smcdesign.errors import ModelError
from smcdesign.plants.base import PlantModel
from smcdesign.sim.integrators import (
    INPUT_RANGE_FACTOR,
    MAX_SUBSTEPS,
    _cached_step,
    _check_period,
    _steady_speeds,
    _substeps_rule,
    check_run_cost,
    check_substeps,
    refine_levels,
    refined_step,
    runaway_speed,
    sample_step,
)
from smcdesign.sim.results import (
    DEFAULT_POSITION_BOUND,
    Bound,
    SimResult,
    check_divergence,
    positive_bound,
)

__all__ = ["Simulator", "DEFAULT_SAMPLE_TIME"]

FloatArray = NDArray[np.float64]

#: The paper's 5 kHz control rate [s].
DEFAULT_SAMPLE_TIME = 2e-4


class Simulator:
    """Open-loop sampled-data simulator of a :class:`~smcdesign.plants.ballscrew.PlantModel`.

    Parameters
    ----------
    model : PlantModel
        The plant (reduced-order or two-mass), input torque [N·m].
    T : float
        Sample period [s] (default 200 µs = 5 kHz).
    substeps : int, optional
        Base number of RK4 substeps per sample, fixed for every run (at most
        :data:`~smcdesign.sim.integrators.MAX_SUBSTEPS`). By default (``None``) each run
        uses the rule of :func:`default_substeps` for the top speed *that run* can reach: the
        steady sliding speed under its largest torque |u| (or the initial speed if higher).
        For any torque within the actuator range that is at most :attr:`substeps`, the count
        :func:`default_substeps` gives at the actuator limit.
    refine : bool
        Refine the substeps near velocity reversals (:func:`refined_step`; default). With
        ``False`` every sample is plain RK4 with the base count, as :attr:`step`.
    jit : bool
        Compile the per-sample step to C with the system C compiler (CasADi "shell"
        compiler, ``-O2``) the first time each configuration runs: about 3x faster runs for
        a one-off cost of 1-3 s. Falls back, with a warning, to CasADi's virtual machine if
        no compiler works. Default ``False``.
    position_bound : float
        Largest admissible |measured position| [m] (default 1 m; ``math.inf``: none). A run
        beyond it has run away (see :meth:`simulate`).

    Attributes
    ----------
    substeps : int
        The fixed base count, or (default) the count at the actuator limit.
    step : casadi.Function
        ``step(x, u) -> x_next``: one ZOH sample of :attr:`substeps` plain RK4 substeps, an SX
        Function for embedding in other compiled loops.

    Examples
    --------
    >>> from smcdesign.friction.lugre import LuGreParams
    >>> from smcdesign.plants.ballscrew import reduced_order_model
    >>> fp = LuGreParams(sigma0=30.0, sigma1=0.3, sigma2=0.01, fc=0.03, fs=0.04, vs=0.01)
    >>> sim = Simulator(reduced_order_model(friction=fp))
    >>> r = sim.simulate(np.full(100, 0.01))
    >>> r.t.shape, r.x.shape, r.substeps
    ((101,), (101, 3), 6)
    """

    def __init__(
        self,
        model: PlantModel,
        T: float = DEFAULT_SAMPLE_TIME,
        substeps: int | None = None,
        *,
        refine: bool = True,
        jit: bool = False,
        position_bound: float = DEFAULT_POSITION_BOUND,
    ):
        if not isinstance(model, PlantModel):
            raise TypeError(f"model must be a PlantModel, got {type(model).__name__}")
        T = _check_period(T)
        if substeps is not None and (
            not isinstance(substeps, numbers.Integral) or isinstance(substeps, bool)
            or substeps < 1
        ):
            raise ValueError(f"substeps must be an integer >= 1, got {fmt(substeps)}")
        if substeps is not None and substeps > MAX_SUBSTEPS:
            raise ValueError(
                f"substeps must be <= {MAX_SUBSTEPS} (the step is unrolled symbolically), "
                f"got {fmt(substeps)}"
            )
        for name, flag in (("refine", refine), ("jit", jit)):
            if not isinstance(flag, bool):
                raise ValueError(f"{name} must be True or False, got {fmt(flag)}")
        self.model: PlantModel = model
        self.T: float = T
        self.refine: bool = refine
        self.jit: bool = jit
        self.position_bound: float = positive_bound("position_bound", position_bound, "m")
        self._auto = substeps is None
        self._rho = model.oscillatory_rate() if self._auto else math.nan
        if substeps is None:
            w_pos, w_neg = _steady_speeds(model, model.actuator_gain * model.u_max)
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
        w0 = abs(float(xs[self.model.drive_velocity]))
        return _substeps_rule(self.model, self.T, self._rho, max(w_pos, w0), max(w_neg, w0))

    def _levels(self, n: int, u: FloatArray) -> int | None:
        if not self.refine:
            return None
        u_top = float(np.max(np.abs(u))) if u.size else 0.0
        return refine_levels(self.model, self.T, n, u_top)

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
            self._per_sample[key] = sample_step(self.model, self.T, n, levels, self.jit)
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
        ModelError
            Before anything is built, for an input beyond
            :data:`~smcdesign.sim.integrators.INPUT_RANGE_FACTOR` (100) times the actuator
            range K_u·u_max (naming the index and value: the plant cannot produce it), or a
            run costing more than :data:`~smcdesign.sim.integrators.MAX_RUN_SUBSTEPS`
            samples × substeps.
        NonFiniteStateError
            If the run diverged, naming the first bad step k, t_k, the signal and its value:
            a non-finite state, a drive speed beyond
            :func:`~smcdesign.sim.integrators.runaway_speed` (10 times the steady speed at
            the larger of the actuator limit and the largest |u|; without viscous friction,
            10 times the speed a free drive reaches in the run at that torque), or a measured
            position beyond :attr:`position_bound`.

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
        model = self.model
        limit = model.actuator_gain * model.u_max
        bad = np.flatnonzero(np.abs(uu) > INPUT_RANGE_FACTOR * limit)
        if bad.size:
            k = int(bad[0])
            raise ModelError(
                f"u[{k}] = {uu[k]:.6g} {model.input_unit} is beyond {INPUT_RANGE_FACTOR:g} x "
                f"the actuator range K_u*u_max = {limit:.6g} {model.input_unit} of plant "
                f"{model.name!r}: the plant cannot produce it"
            )
        xs = self._x0(x0)
        n = uu.size
        substeps = self.substeps_for(uu, xs)
        check_run_cost(n, substeps, f"this run of plant {model.name!r}")
        run = self._run_function(substeps, self._levels(substeps, uu), n)
        xf, yk = run(xs, uu[None, :])
        x = np.vstack([xs, np.asarray(xf).T])
        t = t0 + self.T * np.arange(n + 1, dtype=float)
        y = np.vstack([np.asarray(yk).T, np.asarray(model.h(x[-1])).ravel()])
        iw = model.drive_velocity
        w_max, why = runaway_speed(model, max(limit, float(np.max(np.abs(uu)))), n * self.T,
                                   float(xs[iw]))
        check_divergence(t, x, model.states, (
            Bound(f"state {model.states[iw]!r}", x[:, iw], w_max, f"{model.drive_unit}/s", why),
            Bound("measured position", y[:, 0], self.position_bound, "m", "position_bound"),
        ))
        check_substeps(model, self.T, substeps, x[:, iw])
        return SimResult(
            t=t,
            x=x,
            u=uu,
            slide_position=y[:, 0],
            velocity=y[:, 1],
            friction=y[:, 2],
            states=model.states,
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
