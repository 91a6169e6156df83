"""Batched closed-loop runs: many parameter sets of one loop, reduced to per-run metrics.

:func:`run_batch` runs one rig's loop structure — its controller, instruments and reference
(:class:`~smcdesign.rig.testbed.Rig`) — on N variants of the true plant, each described by a
:class:`Draw` (inertia and friction scale factors of the rig's true plant, a payload and the
noise seed), and returns a :class:`BatchResult`: one row of metrics per run (rms and maximum
tracking error [nm], switching gain mean and maximum [V], command range [V], a finite flag
and the error message of a run that failed). Trajectories are reduced as soon as a run ends:
10⁴ runs hold 10⁴ rows, not 10⁴ trajectories.

**How a chunk runs: one compiled graph per structure, a loop over it.** The loop step of
:class:`~smcdesign.sim.closedloop.ClosedLoop` takes the plant's parameters as graph inputs
(:func:`~smcdesign.sim.parametric.loop_plant`): inertia, payload, friction fields and the
actuator gain change the input vector, not the graph. Loops are cached per process by what
determines them — plant structure, controller, instruments, sample time, substep count and
refinement levels — so the draws of a batch share one graph per substep need (the substeps
and levels follow the drawn plant: :func:`~smcdesign.sim.integrators.default_substeps`,
:func:`~smcdesign.sim.integrators.refine_levels`), compiled to C once
(:mod:`smcdesign.sim.compiled`, on-disk cache) when the batch's work is large enough
(``jit``). The draws then run one after another through that compiled function, each
reduced to its metrics as soon as it ends: a chunk holds one trajectory at a time. A plant
whose dynamics cannot be rewritten with parameter inputs (a friction model without a
parametric form) gets one baked graph per distinct plant, run on CasADi's virtual machine
unless its compiled object is cached. Parallelism across runs comes from processes
(:func:`smcdesign.sim.montecarlo.montecarlo` on Dask), not from threads here (the machine's
cores are the workers').

A draw's run is exactly the ``ClosedLoop.run`` a single
:meth:`Rig.run <smcdesign.rig.testbed.Rig.run>` does on the same plant with the same seed:
the same graph, evaluated compiled or by the virtual machine (the same IEEE operations in
the same order; ``tests/sim/test_batch.py`` checks the metrics of the two ways).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smcdesign._core.progress import Progress, track
from smcdesign._core.validate import real
from smcdesign.errors import ModelError, SmcDesignError
from smcdesign.friction import UNCERTAIN_FIELDS, FrictionModel
from smcdesign.plants.base import PlantModel

__all__ = [
    "Draw",
    "BatchResult",
    "run_batch",
    "run_metrics",
    "METRICS",
    "METRIC_UNITS",
    "FRICTION_FIELDS",
    "RUN_ERRORS",
]

FloatArray = NDArray[np.float64]

#: Per-run metrics of :func:`run_batch`, with their units.
METRIC_UNITS: dict[str, str] = {
    "rms_error_nm": "nm",
    "max_error_nm": "nm",
    "K_mean_V": "V",
    "K_max_V": "V",
    "u_min_V": "V",
    "u_max_V": "V",
}
#: Names of the per-run metrics (columns of :class:`BatchResult`), in order.
METRICS: tuple[str, ...] = tuple(METRIC_UNITS)

#: Friction fields a :class:`Draw` may scale (those of the ``[uncertainty]`` box).
FRICTION_FIELDS: tuple[str, ...] = UNCERTAIN_FIELDS

#: Exceptions that end one run of a batch as a failure (recorded, the batch goes on): the
#: toolbox's own errors (a non-finite state, a model that cannot be built), parameter
#: validation, floating-point trouble and CasADi evaluation errors. Anything else is a bug
#: and propagates.
RUN_ERRORS: tuple[type[BaseException], ...] = (SmcDesignError, ValueError, ArithmeticError,
                                               RuntimeError)


def _factor(name: str, value: Any, *, positive: bool = True) -> float:
    return real(name, value, "-", minimum=0.0, strict=positive,
                what="finite and > 0" if positive else "finite and >= 0")


@dataclass(frozen=True)
class Draw:
    """One variant of the rig's true plant and the noise seed of its run.

    Parameters
    ----------
    inertia_factor : float
        Rigid-body inertia of the run's plant as a multiple of the rig's true one [-] (> 0;
        1 = unchanged), applied with :meth:`PlantModel.with_rigid_inertia
        <smcdesign.plants.base.PlantModel.with_rigid_inertia>` (the family decides which
        body changes: the screw's own inertia for the ball screw).
    friction_scale : mapping of str to float
        Factors [-] (> 0, or >= 0 for ``fc`` and the viscous and damping terms) on fields of
        the rig's true friction (:data:`FRICTION_FIELDS`); fields not listed keep the rig's
        value. ``sigma0`` scales the small-motion stiffness (``friction.with_stiffness``).
        A negative-side field the rig leaves unset (``fc_neg = None``: same as ``fc``)
        follows its positive-side twin unless it is scaled itself, in which case the factor
        applies to the twin's value.
    payload_kg : float
        Payload [kg] added to the measured body (:meth:`PlantModel.with_payload
        <smcdesign.plants.base.PlantModel.with_payload>`), after the inertia factor.
    seed : int or None
        Seed of the measurement noise of the run (``None``: the configuration's seed, as
        :meth:`Rig.run <smcdesign.rig.testbed.Rig.run>`).

    Examples
    --------
    >>> d = Draw(inertia_factor=1.1, friction_scale={"fc": 0.9}, seed=3)
    >>> d.key()
    (1.1, (('fc', 0.9),), 0.0)
    """

    inertia_factor: float = 1.0
    friction_scale: Mapping[str, float] = field(default_factory=dict)
    payload_kg: float = 0.0
    seed: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "inertia_factor",
                           _factor("inertia_factor", self.inertia_factor))
        if not isinstance(self.friction_scale, Mapping):
            raise ValueError(f"friction_scale must be a mapping of field name to factor, got "
                             f"{self.friction_scale!r}")
        clean: dict[str, float] = {}
        for k, v in self.friction_scale.items():
            if k not in FRICTION_FIELDS:
                raise ValueError(f"friction_scale: unknown friction field {k!r}; expected one "
                                 f"of {', '.join(FRICTION_FIELDS)}")
            clean[k] = _factor(f"friction_scale[{k!r}]", v,
                               positive=k in ("sigma0", "fs", "vs", "fs_neg", "vs_neg"))
        object.__setattr__(self, "friction_scale", dict(sorted(clean.items())))
        object.__setattr__(self, "payload_kg",
                           real("payload_kg", self.payload_kg, "kg", minimum=0.0))
        if self.seed is not None and (not isinstance(self.seed, numbers.Integral)
                                      or isinstance(self.seed, (bool, np.bool_))):
            raise ValueError(f"seed must be an integer or None, got {self.seed!r}")
        if self.seed is not None:
            object.__setattr__(self, "seed", int(self.seed))

    def key(self) -> tuple[Any, ...]:
        """What determines the plant (draws with equal keys share one compiled loop)."""
        return (self.inertia_factor, tuple(self.friction_scale.items()), self.payload_kg)

    def friction(self, base: FrictionModel) -> FrictionModel:
        """The rig's friction ``base`` with this draw's factors
        (:meth:`FrictionModel.scaled <smcdesign.friction.FrictionModel.scaled>`)."""
        return base.scaled(self.friction_scale)

    def plant(self, base: PlantModel) -> PlantModel:
        """The rig's true plant ``base`` with this draw's friction, inertia and payload.

        A factor of exactly 1 (and no friction factors, no payload) leaves ``base`` itself,
        so the neutral draw is the rig's plant, not a rebuilt copy.
        """
        if not (self.friction_scale or self.inertia_factor != 1.0 or self.payload_kg):
            return base
        if base.rebuild is None:
            raise ModelError(f"plant {base.name!r} cannot be rebuilt (no rebuild function)")
        fr = base.friction
        if self.friction_scale:
            if fr is None:
                raise ModelError(f"plant {base.name!r} has no friction to scale "
                                 f"({', '.join(self.friction_scale)})")
            fr = self.friction(fr)
        # the mechanics as with_rigid_inertia then with_payload would change them, and the
        # plant built once from them (not once per change)
        mech = base.mech
        if self.inertia_factor != 1.0:
            if base.set_inertia is None:
                raise ModelError(f"plant {base.name!r} cannot change its inertia")
            mech = base.set_inertia(mech, self.inertia_factor * base.rigid_inertia)
        if self.payload_kg:
            if base.payload is None:
                raise ModelError(f"plant {base.name!r} does not say where a payload goes")
            mech = base.payload(mech, self.payload_kg)
        return base.rebuild(mech, fr)


def run_metrics(result: Any, *, t_start: float | None = None) -> dict[str, float]:
    """The per-run metrics (:data:`METRICS`) of one closed-loop :class:`~smcdesign.sim.SimResult`.

    The tracking error is e = r − y with y the *measured* slide position (the loop's
    signal ``y``, as ``smcdesign simulate`` reports it), over the samples with
    t >= ``t_start`` (default: all); K is the switching-gain log (NaN for a controller
    without one); u is the DAC output ``v_cmd`` [V].
    """
    from smcdesign.sim.metrics import control_bounds, gain_statistics, max_abs_error, rms_error

    s = result.signals
    t = result.t[:-1]
    r, y = s["r"], s["y"]
    out = {
        "rms_error_nm": 1e9 * rms_error(t, r, y, t_start),
        "max_error_nm": 1e9 * max_abs_error(t, r, y, t_start),
        "K_mean_V": math.nan,
        "K_max_V": math.nan,
    }
    if "K" in s:
        k = s["K"] if t_start is None else s["K"][t >= t_start]
        gs = gain_statistics(k)
        out["K_mean_V"], out["K_max_V"] = float(gs.mean), float(gs.max)
    out["u_min_V"], out["u_max_V"] = control_bounds(s["v_cmd"])
    return {k: float(v) for k, v in out.items()}


def _error_text(exc: BaseException) -> str:
    lines = [ln.strip() for ln in str(exc).strip().splitlines() if ln.strip()]
    return f"{type(exc).__name__}: {lines[0]}" if lines else type(exc).__name__


@dataclass(frozen=True)
class BatchResult:
    """Per-run metrics of :func:`run_batch`: one entry per draw, in the order of the draws.

    Attributes
    ----------
    columns : dict of str to ndarray
        ``inertia_factor``, ``payload_kg``, ``seed`` (the noise seed used), one
        ``scale_<field>`` per friction field any draw scales (1 where a draw does not), the
        metrics of :data:`METRICS` (NaN for a failed run) and ``finite`` (bool: the run
        ended with finite states and metrics).
    errors : tuple of str
        ``""`` for a run that completed, else ``"ExceptionType: message"`` (first line).
    """

    columns: dict[str, NDArray[Any]]
    errors: tuple[str, ...]

    def __len__(self) -> int:
        return len(self.errors)

    def __getitem__(self, name: str) -> NDArray[Any]:
        return self.columns[name]

    @property
    def n_failed(self) -> int:
        """Number of runs that did not complete with finite results."""
        return int(np.count_nonzero(~self.columns["finite"]))

    def rows(self) -> list[dict[str, Any]]:
        """One plain dict per run (columns and ``error``), JSON-safe."""
        from smcdesign._core.io import json_safe

        names = list(self.columns)
        return [
            {**{k: json_safe(self.columns[k][i].item()) for k in names},
             "error": self.errors[i]}
            for i in range(len(self))
        ]


def _as_rig(config_or_rig: Any) -> Any:
    from smcdesign.config import Config
    from smcdesign.rig.testbed import Rig

    if isinstance(config_or_rig, Rig):
        return config_or_rig
    if isinstance(config_or_rig, Config):
        return Rig(config_or_rig)
    raise TypeError(f"config_or_rig must be a Config or a Rig, got {type(config_or_rig).__name__}")


def _chunks(n: int, size: int) -> list[range]:
    return [range(a, min(a + size, n)) for a in range(0, n, size)]


def run_batch(
    config_or_rig: Any,
    draws: Iterable[Draw],
    *,
    duration: float | None = None,
    chunk_size: int = 16,
    progress: Progress = None,
    controller: Any = None,
    reference: Any = None,
    t_start: float | None = None,
    jit: bool | None = None,
) -> BatchResult:
    """Run the rig's loop on every draw and reduce each run to its metrics.

    Parameters
    ----------
    config_or_rig : Config or Rig
        The loop: true plant (varied by the draws), instruments, controller and reference
        (:class:`~smcdesign.rig.testbed.Rig`).
    draws : iterable of Draw
        The variants, one run each.
    duration : float, optional
        Length of each run [s] (default: the configuration's ``duration``).
    chunk_size : int
        Draws per chunk (>= 1): each chunk compiles one loop per distinct plant among its
        draws and reports progress once (module docstring: chunks run their draws in a
        loop).
    progress : bool or callable, optional
        ``(i, n)`` after each chunk, or a bar on a terminal (:mod:`smcdesign._core.progress`).
    controller : DiscreteController, optional
        The controller of every run (default: the configuration's, built once here from the
        nominal plant).
    reference : Reference, optional
        Default: the configuration's.
    t_start : float, optional
        Errors and gain statistics over t >= ``t_start`` [s] only (default: the whole run).
    jit : bool, optional
        Compile the loop step to C. Default: when the rig's plant has a parametric form
        (one graph for all draws) and the batch's work, draws × samples × substeps, is at
        least :data:`~smcdesign.sim.loopgraph.JIT_MIN_WORK`; otherwise per run as
        :class:`~smcdesign.sim.closedloop.ClosedLoop` decides.

    Returns
    -------
    BatchResult
        One row per draw; a run that raised one of :data:`RUN_ERRORS` (e.g.
        :class:`~smcdesign.errors.NonFiniteStateError`, an invalid parameter set) is a row
        with ``finite = False``, NaN metrics and its error message.
    """
    from smcdesign.sim.closedloop import ClosedLoop
    from smcdesign.sim.integrators import default_substeps
    from smcdesign.sim.loopgraph import JIT_MIN_WORK
    from smcdesign.sim.parametric import loop_plant

    draws = list(draws)
    for i, d in enumerate(draws):
        if not isinstance(d, Draw):
            raise TypeError(f"draws[{i}] must be a Draw, got {type(d).__name__}")
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, numbers.Integral) \
            or chunk_size < 1:
        raise ValueError(f"chunk_size must be an integer >= 1, got {chunk_size!r}")
    rig = _as_rig(config_or_rig)
    cfg = rig.config
    dur = cfg.duration if duration is None else real("duration", duration, "s", minimum=0.0,
                                                      strict=True)
    ref = cfg.reference if reference is None else reference
    n = len(draws)
    ctrl = None
    if n:
        ctrl = rig.controller() if controller is None else controller
    has_gain = ctrl is not None and "K" in getattr(ctrl, "log_names", ())

    metrics = {m: np.full(n, np.nan) for m in METRICS}
    finite = np.zeros(n, dtype=bool)
    seeds = np.zeros(n, dtype=np.int64)
    errors = [""] * n
    default_seed = cfg.seed if cfg.seed is not None else rig.instruments.seed
    if jit is not None and not isinstance(jit, bool):
        raise ValueError(f"jit must be True, False or None, got {jit!r}")
    if jit is None and n and ctrl is not None:
        work = n * round(dur / float(ctrl.T)) * default_substeps(rig.plant, float(ctrl.T),
                                                                 max_speed=0.0)
        if work >= JIT_MIN_WORK and loop_plant(rig.plant).parametric:
            jit = True
    for chunk in track(_chunks(n, int(chunk_size)), progress, desc="runs"):
        loops: dict[tuple[Any, ...], ClosedLoop] = {}  # one compiled loop per distinct plant
        for i in chunk:
            d = draws[i]
            seed = default_seed if d.seed is None else d.seed
            seeds[i] = seed
            try:
                loop = loops.get(d.key())
                if loop is None:
                    loop = loops[d.key()] = ClosedLoop(d.plant(rig.plant), ctrl,
                                                       rig.instruments, jit=jit)
                vals = run_metrics(loop.run(dur, ref, seed=seed), t_start=t_start)
            except RUN_ERRORS as exc:
                errors[i] = _error_text(exc)
                continue
            for k, v in vals.items():
                metrics[k][i] = v
            bad = [k for k, v in vals.items() if not math.isfinite(v)
                   and not (k.startswith("K_") and not has_gain)]
            finite[i] = not bad
            if bad:
                errors[i] = "non-finite metric: " + ", ".join(bad)
    fields = sorted({k for d in draws for k in d.friction_scale},
                    key=FRICTION_FIELDS.index)
    columns: dict[str, NDArray[Any]] = {
        "inertia_factor": np.array([d.inertia_factor for d in draws], dtype=float),
        "payload_kg": np.array([d.payload_kg for d in draws], dtype=float),
        "seed": seeds,
    }
    for f in fields:
        columns[f"scale_{f}"] = np.array([d.friction_scale.get(f, 1.0) for d in draws],
                                         dtype=float)
    columns.update(metrics)
    columns["finite"] = finite
    return BatchResult(columns=columns, errors=tuple(errors))
