"""The friction-model interface every part of the toolbox uses (plant, engine, observer, analysis,
design bounds, identification).

A friction model has internal states z (LuGre: one bristle; GMS: N elements; Dahl: one), a
CasADi right-hand side ``rhs(z, v) -> (dz/dt, F)`` at sliding velocity v, a steady-state map,
the small-motion stiffness and damping at rest, the rate of its fastest state while sliding
(what an explicit integrator must resolve) and a stable discrete-time observer update. The
canonical experiments (:meth:`FrictionModel.simulate_velocity`,
:meth:`FrictionModel.simulate_mass`) are implemented here once, on the model's ``rhs``, with an
adaptive BDF integrator (CVODES through CasADi), so accuracy does not depend on the input grid.

Adding a model: one file with a frozen parameter dataclass and a ``FrictionModel`` subclass,
plus one line in :data:`smcdesign.friction.MODELS`.

Units are generic: for a linear contact z, v are m and m/s and F is N; for a screw they are rad,
rad/s and N·m.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from abc import ABC, abstractmethod
from collections.abc import Mapping
from functools import lru_cache
from typing import Any, ClassVar

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from smcdesign._core.validate import fmt, positive, real
from smcdesign.errors import SolverError
from smcdesign.friction.results import (  # the experiments' inputs and results
    FrictionResponse,
    MassResponse,
    _check_finite_states,
    validate_time_series,
)
from smcdesign.friction.stribeck import StribeckSide

__all__ = [
    "UNCERTAIN_FIELDS",
    "FrictionModel",
    "FrictionParams",
    "FrictionResponse",
    "MassResponse",
    "validate_time_series",
]

FloatArray = NDArray[np.float64]

#: The friction quantities an uncertainty box or a Monte Carlo draw may vary: the presliding
#: stiffness σ0, the micro-damping σ1 and the steady-state map's terms of each side.
UNCERTAIN_FIELDS: tuple[str, ...] = ("sigma0", "sigma1", "fc", "fs", "vs", "sigma2", "fc_neg",
                                     "fs_neg", "vs_neg", "sigma2_neg")


class FrictionParams:
    """Mixin of the frozen parameter dataclasses: dict/JSON/TOML round trip, validation of keys.

    Subclasses are frozen dataclasses whose fields are floats (or ``None`` for optional ones),
    except where a model documents a tuple field (GMS element lists).
    """

    #: Name used in messages ("LuGre", "Dahl", ...).
    label: ClassVar[str] = "friction"

    def __post_init__(self) -> None:  # pragma: no cover - overridden
        pass

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of the set fields (``None`` fields are omitted)."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            v = getattr(self, f.name)
            if v is None:
                continue
            out[f.name] = [float(x) for x in v] if isinstance(v, tuple) else float(v)
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Any:
        """Build from a mapping; unknown or missing keys raise ``ValueError`` naming them."""
        if not isinstance(data, Mapping):
            raise ValueError(f"{cls.label} parameters must be a table, got {data!r}")
        fields = dataclasses.fields(cls)  # type: ignore[arg-type]
        names = {f.name for f in fields}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"unknown {cls.label} parameter field(s): {', '.join(unknown)}")
        missing = sorted(
            f.name for f in fields
            if f.default is dataclasses.MISSING and f.name not in data
        )
        if missing:
            raise ValueError(f"missing {cls.label} parameter field(s): {', '.join(missing)}")
        kwargs: dict[str, Any] = {}
        for k, v in data.items():
            if v is None:
                kwargs[k] = None
            elif isinstance(v, (list, tuple)):
                kwargs[k] = tuple(v)
            elif isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
                raise ValueError(f"{k} must be a number, got {v!r}")
            else:
                kwargs[k] = float(v)
        return cls(**kwargs)

    def to_json(self) -> str:
        """JSON text of :meth:`to_dict`."""
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> Any:
        """Inverse of :meth:`to_json`."""
        return cls.from_dict(json.loads(text))

    def to_toml(self) -> str:
        """TOML text (one ``key = value`` per line) of :meth:`to_dict`."""
        return "".join(f"{k} = {v!r}\n" for k, v in self.to_dict().items())

    @classmethod
    def from_toml(cls, text: str) -> Any:
        """Inverse of :meth:`to_toml`."""
        try:
            import tomllib
        except ModuleNotFoundError:  # pragma: no cover - Python 3.10
            import tomli as tomllib  # type: ignore[no-redef]
        return cls.from_dict(tomllib.loads(text))


def _solver_reason(exc: RuntimeError) -> str:
    """The integrator's own reason from a CasADi error (its last line, e.g. ``CVode returned
    "CV_CONV_FAILURE"``)."""
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    last = lines[-1] if lines else type(exc).__name__
    m = re.search(r'CVode returned "(\w+)"', last)
    return f"CVODES returned {m.group(1)}" if m else last


def _integrate(model: FrictionModel, experiment: str, integ: ca.Function, x0: FloatArray,
               par: FloatArray, describe: Any) -> FloatArray:
    """Run the interval integrator over every column of ``par`` (one ``mapaccum`` call);
    return the scaled states at the interval ends, shape (nx, n).

    If the integrator fails (CasADi raises ``RuntimeError``), find the first failing interval
    (chunks restarted from the last good state, halved down to one interval: the cost of the
    run up to the failure plus a logarithmic search) and raise
    :class:`~smcdesign.errors.SolverError` naming the model, the interval k, its times and
    the inputs there, ``describe(k, x_k)`` (x_k the scaled state at its start).
    """
    n = par.shape[1]
    try:
        return np.asarray(integ.mapaccum("acc", n)(x0=x0, p=par)["xf"]).reshape(-1, n)
    except RuntimeError as first:
        exc: RuntimeError = first
    lo, x, size = 0, np.asarray(x0, dtype=float), max(1, n // 16)
    while lo < n:
        hi = min(n, lo + size)
        try:
            xf = np.asarray(integ.mapaccum("acc", hi - lo)(x0=x, p=par[:, lo:hi])["xf"])
        except RuntimeError as err:
            exc = err
            if hi - lo == 1:
                raise SolverError(
                    f"{model!r}.{experiment}: the CVODES integrator failed on interval {lo} "
                    f"{describe(lo, x)}: {_solver_reason(exc)} (rtol={model.rtol:g}, "
                    f"atol={model.atol:g})"
                ) from None
            size = max(1, (hi - lo) // 2)
            continue
        x = xf.reshape(-1, hi - lo)[:, -1]
        lo = hi
    # the failure did not recur interval by interval (should not happen): report the run
    raise SolverError(
        f"{model!r}.{experiment}: the CVODES integrator failed: {_solver_reason(exc)}"
    ) from None


class FrictionModel(ABC):
    """A friction model bound to a parameter set (see module docstring).

    Subclasses set :attr:`kind` and :attr:`params_type` and implement :meth:`state_names`,
    :meth:`rhs`, :meth:`steady_state` (usually through :meth:`sides`), :meth:`stiffness`,
    :meth:`damping` and :meth:`sliding_rate`; :meth:`observer_update` has a stable default.

    Parameters
    ----------
    params : FrictionParams
        The model's parameter set.
    rtol, atol : float
        Tolerances of the adaptive integrator of the canonical experiments; states are scaled
        to O(1) internally (deflections by :meth:`deflection_scale`, velocity by
        :meth:`velocity_scale`), so ``atol`` is relative to those scales.
    """

    #: Registry key (``[rig.friction] model = ...``).
    kind: ClassVar[str] = ""
    #: The parameter dataclass the model takes.
    params_type: ClassVar[type] = object
    #: The parameter set (an instance of :attr:`params_type`).
    params: Any

    def __init__(self, params: Any, *, rtol: float = 1e-10, atol: float = 1e-10):
        if not isinstance(params, self.params_type):
            raise TypeError(
                f"params must be a {self.params_type.__name__}, got {type(params).__name__}"
            )
        positive("rtol", rtol, "1")
        positive("atol", atol, "1")
        self.params = params
        self.rtol = float(rtol)
        self.atol = float(atol)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.params!r})"

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self) and other.params == self.params  # type: ignore[attr-defined]

    def __hash__(self) -> int:
        return hash((type(self).__name__, self.params))

    # ---- what every model defines -----------------------------------------------------
    @property
    @abstractmethod
    def state_names(self) -> tuple[str, ...]:
        """Names of the internal states (``("z",)`` for one-state models)."""

    @property
    def nz(self) -> int:
        """Number of internal states."""
        return len(self.state_names)

    @abstractmethod
    def rhs(self, z: Any, v: Any) -> tuple[Any, Any]:
        """(dz/dt, F) as CasADi expressions for state vector ``z`` (nz) and velocity ``v``."""

    @abstractmethod
    def sides(self) -> tuple[StribeckSide, StribeckSide]:
        """Static terms (positive side, negative side) of the steady-state map."""

    def stribeck_exponent(self) -> float:
        """δ of the steady-state map's Stribeck curve."""
        return 2.0

    def steady_state(self, v: ArrayLike) -> FloatArray:
        """Steady-state friction F_ss(v) [N] at constant velocity v [m/s]."""
        from smcdesign.friction.stribeck import steady_state_map

        pos, neg = self.sides()
        return steady_state_map(v, pos, neg, self.stribeck_exponent())

    @abstractmethod
    def stiffness(self) -> float:
        """Small-motion (presliding) stiffness ∂F/∂x at rest [N/m]."""

    @abstractmethod
    def damping(self) -> float:
        """Small-motion damping ∂F/∂v at rest [N·s/m]."""

    @abstractmethod
    def sliding_rate(self, v: ArrayLike) -> FloatArray:
        """Rate [1/s] of the fastest internal state while sliding at constant velocity v.

        The stiffest mode of the plant at high speed: an explicit integrator's step must
        satisfy h·rate below its stability limit. 0 at v = 0.
        """

    # ---- derived quantities with generic definitions ----------------------------------
    def initial_state(self) -> FloatArray:
        """Internal state at rest, unloaded (zeros)."""
        return np.zeros(self.nz)

    def peak_force(self) -> float:
        """Largest steady friction magnitude at low speed (breakaway level) [N]."""
        pos, neg = self.sides()
        return float(max(pos.fs, pos.fc, neg.fs, neg.fc))

    def velocity_scale(self) -> float:
        """Smallest characteristic velocity of the static map (the Stribeck velocity) [m/s]."""
        pos, neg = self.sides()
        return float(min(pos.vs, neg.vs))

    def velocity_scale_max(self) -> float:
        """Largest Stribeck velocity of either side [m/s]."""
        pos, neg = self.sides()
        return float(max(pos.vs, neg.vs))

    def deflection_scale(self) -> FloatArray:
        """Typical magnitude of each internal state (for scaling integrators) [m]."""
        return np.full(self.nz, self.peak_force() / self.stiffness())

    def steady_speeds(self, force: float) -> tuple[float, float]:
        """Steady sliding speed magnitudes (positive, negative side) [m/s] under |force| [N].

        Solves F_ss(v) = force on the viscous branch (Fc + σ2 v); 0 below the Coulomb level,
        ``inf`` without viscous friction.
        """
        out = []
        for side in self.sides():
            if force <= side.fc:
                out.append(0.0)
            elif side.sigma2 > 0:
                out.append((force - side.fc) / side.sigma2)
            else:
                out.append(math.inf)
        return out[0], out[1]

    def observer_update(self, z: Any, v: Any, T: float) -> tuple[Any, Any]:
        """One sample of a friction observer driven by the measured velocity ``v`` (held).

        Default: a linearly implicit (Rosenbrock–Euler) step per state with the diagonal of
        ∂ż/∂z, stable for any T for the dissipative models here. Returns
        ``(z_next, F_hat)``, F̂ evaluated with the state at the end of the sample.
        """
        zs = ca.SX.sym("z", self.nz)
        vs = ca.SX.sym("v")
        dz, _ = self.rhs(zs, vs)
        jd = ca.diag(ca.jacobian(dz, zs))
        fn = ca.Function("obs", [zs, vs], [dz, jd])
        dz0, jd0 = fn(z, v)
        z_next = z + T * dz0 / (1.0 - T * jd0)
        _, f_hat = self.rhs(z_next, v)
        return z_next, f_hat

    @property
    def clock_states(self) -> tuple[int, ...]:
        """Indices (within this model's states) of states that carry time rather than motion,
        e.g. the ``tau`` of a drifting friction (:mod:`smcdesign.friction.modulated`); they
        have dτ/dt = 1 and are not presliding states. None by default."""
        return ()

    def parameter_vector(self) -> FloatArray | None:
        """The numeric parameters :meth:`parametric_rhs` takes, or ``None`` (default): the
        model has no parametric form, and the engines bake its numbers into their graphs.

        With it, one compiled simulation graph serves every parameter set of the model's
        structure (:meth:`parametric_key`): Monte Carlo draws change inputs, not graphs.
        """
        return None

    def parametric_key(self) -> tuple[Any, ...]:
        """What, besides :meth:`parameter_vector`, determines :meth:`parametric_rhs` (the
        model's structural choices, e.g. LuGre's Stribeck exponent)."""
        return (self.kind, self.nz)

    def parametric_rhs(self, z: Any, v: Any, p: Any) -> tuple[Any, Any]:
        """``rhs(z, v)`` with the parameters as the CasADi vector ``p`` (the layout of
        :meth:`parameter_vector`); only for models that define :meth:`parameter_vector`."""
        raise NotImplementedError(f"{type(self).__name__} has no parametric form")

    def with_stiffness(self, stiffness: float) -> FrictionModel:
        """The same model with small-motion stiffness :meth:`stiffness` = ``stiffness``
        [N/m] (robustness boxes over the presliding stiffness). Models override this."""
        from smcdesign.errors import ModelError

        raise ModelError(f"{type(self).__name__} cannot change its stiffness")

    def scaled(self, factors: Mapping[str, float]) -> FrictionModel:
        """The same model with parameter fields multiplied by ``factors``.

        ``sigma0`` scales the small-motion stiffness (:meth:`with_stiffness`); any other key
        is a field of the parameter set. A negative-side field left unset (``fc_neg = None``:
        same as ``fc``) is scaled from its positive-side twin's value.

        Raises
        ------
        ModelError
            If the parameter set has no such field.
        ValueError
            If the scaled set is not valid (the parameter class's own validation).
        """
        from smcdesign.errors import ModelError

        fm: FrictionModel = self
        rest = {k: v for k, v in factors.items() if k != "sigma0"}
        if "sigma0" in factors:
            fm = fm.with_stiffness(factors["sigma0"] * fm.stiffness())
        if not rest:
            return fm
        params = fm.params
        names = {f.name for f in dataclasses.fields(params)}
        changes: dict[str, float] = {}
        for k, s in rest.items():
            if k not in names:
                raise ModelError(f"friction model {fm.kind!r} has no field {k!r} to scale "
                                 f"(fields: {', '.join(sorted(names))})")
            v = getattr(params, k)
            if v is None and k.endswith("_neg"):  # unset negative side: the twin's value
                v = getattr(params, k[: -len("_neg")])
            changes[k] = s * float(v)
        return type(fm)(dataclasses.replace(params, **changes), rtol=fm.rtol, atol=fm.atol)

    def to_dict(self) -> dict[str, Any]:
        """``{"model": kind, **params}`` (the config's ``[rig.friction]`` table)."""
        return {"model": self.kind, **self.params.to_dict()}

    # ---- numeric helpers on the CasADi definition -------------------------------------
    def _numeric(self) -> ca.Function:
        fn = self.__dict__.get("_num_fn")
        if fn is None:
            zs = ca.SX.sym("z", self.nz)
            vs = ca.SX.sym("v")
            dz, fr = self.rhs(zs, vs)
            fn = ca.Function("fr", [zs, vs], [dz, fr])
            self.__dict__["_num_fn"] = fn
        return fn

    def force(self, z: ArrayLike, v: ArrayLike) -> FloatArray:
        """Friction force [N] for state(s) ``z`` [m] ((N,) or (N, nz)) and velocity v [m/s]."""
        vv = np.atleast_1d(np.asarray(v, dtype=float))
        zz = np.asarray(z, dtype=float).reshape(vv.size, self.nz)
        fn = self._numeric().map(vv.size)
        _, fr = fn(zz.T, vv[None, :])
        out = np.asarray(fr).ravel()
        return out if np.ndim(v) else out[:1].reshape(())

    # ---- canonical experiments ------------------------------------------------------------
    def _key(self) -> Any:
        return self

    def simulate_velocity(self, t: ArrayLike, v: ArrayLike, z0: Any = 0.0) -> FrictionResponse:
        """Friction under a prescribed velocity, held piecewise-linear between samples.

        Parameters
        ----------
        t : array_like
            Sample times [s], strictly increasing.
        v : array_like
            Velocity [m/s] at ``t``.
        z0 : float or array_like
            Initial internal state [m] (a scalar fills every state).

        Returns
        -------
        FrictionResponse
            z and friction force at ``t``. The integrator is adaptive (CVODES), so the
            accuracy does not depend on the spacing of ``t``.

        Raises
        ------
        ValueError
            Bad ``t``, ``v`` or ``z0`` (naming the field and index).
        SolverError
            The integrator failed (parameters or inputs it cannot handle, e.g. a stiffness
            beyond its step control): the message names the model, the interval k, its times,
            the velocities and the state at its start, and CVODES's reason.
        NonFiniteStateError
            A state became non-finite, naming the sample.
        """
        tt, sig = validate_time_series(t, v=v)
        vv = sig["v"]
        z0v = self._state0(z0)
        zs = self.deflection_scale()
        integ = _interval_integrator(self, "velocity", self.rtol, self.atol)
        par = np.vstack([np.diff(tt), vv[:-1], vv[1:]])

        def describe(k: int, x: FloatArray) -> str:
            return (f"(t = {tt[k]:.6g} to {tt[k + 1]:.6g} s, v = {vv[k]:.6g} to "
                    f"{vv[k + 1]:.6g}, state {self.state_names} = "
                    f"{np.array2string(x * zs, precision=6)} at its start)")

        xf = _integrate(self, "simulate_velocity", integ, z0v / zs, par, describe)
        z = np.vstack([z0v, xf.T * zs])
        _check_finite_states(tt, z, self.state_names)
        fr = self.force(z, vv)
        return FrictionResponse(t=tt, v=vv, z=z[:, 0] if self.nz == 1 else z, force=fr)

    def simulate_mass(
        self,
        t: ArrayLike,
        force: ArrayLike,
        mass: float = 1.0,
        *,
        x0: float = 0.0,
        v0: float = 0.0,
        z0: Any = 0.0,
    ) -> MassResponse:
        """A mass pushed by ``force`` (piecewise-linear between samples) on this friction.

        Solves m ẍ = force − F(v, z) with the friction states, adaptively (CVODES).

        Parameters
        ----------
        t : array_like
            Sample times [s], strictly increasing.
        force : array_like
            Applied force [N] at ``t``.
        mass : float
            Mass [kg], > 0.
        x0, v0 : float
            Initial position [m] and velocity [m/s].
        z0 : float or array_like
            Initial internal state(s) [m].

        Returns
        -------
        MassResponse
            ``position``, ``velocity``, ``z`` and friction ``force`` at ``t``.

        Raises
        ------
        ValueError
            Bad ``t``, ``force``, ``mass`` or initial state (naming the field).
        SolverError
            The integrator failed: the message names the model, the interval k, its times,
            the applied forces, the mass and the state at its start, and CVODES's reason.
        NonFiniteStateError
            A state became non-finite, naming the sample.
        """
        tt, sig = validate_time_series(t, force=force)
        fa = sig["force"]
        positive("mass", mass, "kg")
        for name, val, unit in (("x0", x0, "m"), ("v0", v0, "m/s")):
            real(name, val, unit)
        z0v = self._state0(z0)
        zs = self.deflection_scale()
        xsc = float(np.max(zs))
        vsc = self.velocity_scale()
        scale = np.concatenate([[xsc, vsc], zs])
        integ = _interval_integrator(self, "mass", self.rtol, self.atol)
        n = tt.size - 1
        par = np.vstack([np.diff(tt), fa[:-1], fa[1:], np.full(n, float(mass))])
        xs0 = np.concatenate([[float(x0), float(v0)], z0v]) / scale
        names = ("position", "velocity") + self.state_names

        def describe(k: int, x: FloatArray) -> str:
            return (f"(t = {tt[k]:.6g} to {tt[k + 1]:.6g} s, force = {fa[k]:.6g} to "
                    f"{fa[k + 1]:.6g}, mass = {float(mass):.6g}, state {names} = "
                    f"{np.array2string(x * scale, precision=6)} at its start)")

        xf = _integrate(self, "simulate_mass", integ, xs0, par, describe)
        states = np.vstack([xs0, xf.T]) * scale
        _check_finite_states(tt, states, names)
        z = states[:, 2:]
        fr = self.force(z, states[:, 1])
        return MassResponse(
            t=tt,
            applied=fa,
            position=states[:, 0],
            velocity=states[:, 1],
            z=z[:, 0] if self.nz == 1 else z,
            force=fr,
        )

    def _state0(self, z0: Any) -> FloatArray:
        arr = np.asarray(z0, dtype=float)
        if arr.ndim == 0:
            real("z0", float(arr), "m")
            return np.full(self.nz, float(arr)) if self.nz == 1 else np.zeros(self.nz) + arr
        arr = arr.ravel()
        if arr.size != self.nz:
            raise ValueError(f"z0 must have {self.nz} entries {self.state_names}, got {arr.size}")
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            raise ValueError(f"z0[{bad[0]}] is not finite ({fmt(arr[bad[0]])})")
        return arr


@lru_cache(maxsize=64)
def _interval_integrator(model: FrictionModel, kind: str, rtol: float, atol: float) -> ca.Function:
    """CVODES integrator over one input interval, normalised time τ ∈ [0, 1].

    States are scaled to O(1). Inputs are held piecewise-linear over the interval: the
    parameter vector is [h, u0, u1] (plus the mass for ``kind == "mass"``). Keyed on the
    model (type and parameter values), which fully determines the function.
    """
    zs = ca.DM(model.deflection_scale())
    tau = ca.SX.sym("tau")
    nz = model.nz
    if kind == "velocity":
        x = ca.SX.sym("x", nz)
        par = ca.SX.sym("par", 3)
        h, v0, v1 = par[0], par[1], par[2]
        v = v0 + (v1 - v0) * tau
        dz, _ = model.rhs(x * zs, v)
        ode = h * dz / zs
    else:
        xsc = float(np.max(model.deflection_scale()))
        vsc = model.velocity_scale()
        x = ca.SX.sym("x", 2 + nz)
        par = ca.SX.sym("par", 4)
        h, f0, f1, m = par[0], par[1], par[2], par[3]
        fa = f0 + (f1 - f0) * tau
        vel = x[1] * vsc
        dz, fr = model.rhs(x[2:] * zs, vel)
        ode = h * ca.vertcat(vel / xsc, (fa - fr) / m / vsc, dz / zs)
    dae = {"x": x, "p": par, "t": tau, "ode": ode}
    # failures are raised as SolverError (see _integrate): keep CVODES's and CasADi's own
    # diagnostics off the console
    opts = {"abstol": atol, "reltol": rtol, "max_num_steps": 200000,
            "disable_internal_warnings": True, "show_eval_warnings": False}
    return ca.integrator(f"{model.kind}_{kind}", "cvodes", dae, 0.0, 1.0, opts)
