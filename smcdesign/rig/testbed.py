"""The virtual experiment: the "true" ball-screw slide and the instruments the paper used.

The values live in one config file, ``smcdesign/data/testbed.toml`` (each with a one-line
reason). :class:`Testbed` loads it, builds the true two-mass plant with direction-biased LuGre
friction, and builds controllers from *nominal or identified* values, never from the truth.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from smcdesign.controllers import (
    PIDController,
    PIDParams,
    SlidingModeController,
    SMCParams,
    design_kalman,
)
from smcdesign.errors import ConfigError
from smcdesign.friction.lugre import LuGreParams
from smcdesign.plants.ballscrew import BallScrewParams, PlantModel, two_mass_model
from smcdesign.sim import SimResult, Simulator
from smcdesign.sim.closedloop import ClosedLoop, Instruments

__all__ = ["Testbed", "ControllerDesign", "load_toml", "default_testbed_path"]


def default_testbed_path() -> Path:
    """Path of the bundled ``testbed.toml``."""
    return Path(str(resources.files("smcdesign") / "data" / "testbed.toml"))


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file; errors name the file (:class:`ConfigError`)."""
    try:
        import tomllib
    except ModuleNotFoundError:  # pragma: no cover - Python 3.10
        import tomli as tomllib  # type: ignore[no-redef]
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"config file not found: {p}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: invalid TOML: {exc}") from None


def _table(cfg: Mapping[str, Any], key: str, source: str) -> dict[str, Any]:
    node: Any = cfg
    for part in key.split("."):
        if not isinstance(node, Mapping) or part not in node:
            raise ConfigError(f"{source}: missing table [{key}]")
        node = node[part]
    if not isinstance(node, Mapping):
        raise ConfigError(f"{source}: [{key}] must be a table")
    return dict(node)


def _wrap(source: str, table: str, fn: Any, data: Mapping[str, Any]) -> Any:
    try:
        return fn(data)
    except ConfigError:
        raise
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"{source}: [{table}]: {exc}") from None


@dataclass(frozen=True)
class ControllerDesign:
    """Design values shared by the paper's controllers.

    Parameters
    ----------
    lam : float
        λ [1/s].
    eta : float
        η [V].
    phi : float
        Boundary layer [rad/s] (0 = sign).
    kalman_process_noise : float
        Kalman process noise [N·m].
    kalman_measurement_noise : float
        Kalman measurement noise [m].
    kalman_disturbance_noise : float
        Random-walk increment of the Kalman filter's input-disturbance state [N·m per
        sample]; 0 = no disturbance state (see :func:`~smcdesign.controllers.design_kalman`).
    """

    lam: float = 150.0
    eta: float = 0.01
    phi: float = 0.0
    kalman_process_noise: float = 1e-3
    kalman_measurement_noise: float = 1e-9
    kalman_disturbance_noise: float = 0.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"{f.name} must be a finite number, got {v!r}")
        if self.lam <= 0:
            raise ValueError(f"lam must be > 0 [1/s], got {self.lam!r}")
        for name in ("eta", "phi", "kalman_disturbance_noise"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        for name in ("kalman_process_noise", "kalman_measurement_noise"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class Testbed:
    """The virtual rig.

    Attributes
    ----------
    mech : BallScrewParams
        True mechanics.
    friction : LuGreParams
        True (direction-biased) friction, torque units.
    instruments : Instruments
        Interferometer, noise, delay, DAC.
    T : float
        Sample period [s].
    j_hat : float
        Nominal inertia given to controllers [kg·m²].
    k_u_hat : float
        Nominal amplifier gain [N·m/V].
    friction_hat : LuGreParams
        Nominal friction given to controllers (replaced by identified values when run).
    design : ControllerDesign
        λ, η, φ and Kalman tuning.
    """

    mech: BallScrewParams
    friction: LuGreParams
    instruments: Instruments
    T: float
    j_hat: float
    k_u_hat: float
    friction_hat: LuGreParams
    design: ControllerDesign

    @classmethod
    def load(cls, path: str | Path | None = None) -> Testbed:
        """Load a testbed config (default: the bundled one)."""
        src = Path(path) if path is not None else default_testbed_path()
        cfg = load_toml(src)
        return cls.from_dict(cfg, source=str(src))

    @classmethod
    def from_dict(cls, cfg: Mapping[str, Any], source: str = "<config>") -> Testbed:
        """Build from a parsed config (see ``testbed.toml``)."""
        mech = _wrap(source, "true.mech", BallScrewParams.from_dict,
                     _table(cfg, "true.mech", source))
        fr = _wrap(source, "true.friction", LuGreParams.from_dict,
                   _table(cfg, "true.friction", source))
        ins_d = _table(cfg, "instruments", source)
        ins = _wrap(source, "instruments", lambda d: Instruments(**d), ins_d)
        samp = _table(cfg, "sampling", source)
        T = samp.get("T")
        if not isinstance(T, (int, float)) or not math.isfinite(T) or T <= 0:
            raise ConfigError(f"{source}: [sampling] T must be a period > 0 [s], got {T!r}")
        nom = _table(cfg, "nominal", source)
        fr_hat = _wrap(source, "nominal.friction", LuGreParams.from_dict,
                       _table(cfg, "nominal.friction", source))
        for key in ("j_hat", "k_u"):
            v = nom.get(key)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise ConfigError(f"{source}: [nominal] {key} must be a number > 0, got {v!r}")
        des = _wrap(source, "controller", lambda d: ControllerDesign(**d),
                    _table(cfg, "controller", source))
        return cls(mech=mech, friction=fr, instruments=ins, T=float(T),
                   j_hat=float(nom["j_hat"]), k_u_hat=float(nom["k_u"]),
                   friction_hat=fr_hat, design=des)

    # plants --------------------------------------------------------------------------------
    def true_plant(self) -> PlantModel:
        """The true two-mass plant with the true friction."""
        return two_mass_model(self.mech, self.friction)

    def nominal_mech(self) -> BallScrewParams:
        """Table-1 mechanics with the nominal inertia (what the designer believes)."""
        j_rot = self.j_hat - (self.mech.m1 + self.mech.m2) * self.mech.lead**2
        return dataclasses.replace(self.mech, j_rot=j_rot, k_u=self.k_u_hat)

    def nominal_plant(self, friction: LuGreParams | None = None) -> PlantModel:
        """The designer's two-mass model (nominal inertia and friction)."""
        return two_mass_model(self.nominal_mech(), friction or self.friction_hat)

    def with_nominal(self, *, j_hat: float | None = None,
                     friction_hat: LuGreParams | None = None) -> Testbed:
        """Copy with other (e.g. identified) values given to the controllers."""
        return dataclasses.replace(
            self,
            j_hat=self.j_hat if j_hat is None else float(j_hat),
            friction_hat=self.friction_hat if friction_hat is None else friction_hat,
        )

    # controllers -----------------------------------------------------------------------------
    def smc(self, *, gain: str = "variable", pairing: str = "causal", K: float = 0.0,
            eta: float | None = None, phi: float | None = None, lam: float | None = None,
            kalman: bool = True, K_max: float | None = None,
            disturbance_noise: float | None = None,
            name: str | None = None) -> SlidingModeController:
        """A sliding mode controller built from nominal values and the design.

        ``disturbance_noise`` [N·m per sample] overrides the design's Kalman disturbance
        state (0 = none: the filter treats the friction error as white process noise).
        """
        d = self.design
        kf = None
        if kalman:
            dn = d.kalman_disturbance_noise if disturbance_noise is None else disturbance_noise
            kf = design_kalman(self.nominal_plant(), self.T,
                               process_noise_torque=d.kalman_process_noise,
                               measurement_noise=d.kalman_measurement_noise,
                               disturbance_noise=dn if dn > 0 else None)
        params = SMCParams(
            lam=d.lam if lam is None else lam,
            j_hat=self.j_hat,
            k_u=self.k_u_hat,
            lead=self.mech.lead,
            gain=gain,  # type: ignore[arg-type]
            K=K,
            eta=d.eta if eta is None else eta,
            pairing=pairing,  # type: ignore[arg-type]
            phi=d.phi if phi is None else phi,
            K_max=K_max,
            friction=self.friction_hat,
            delay=self.instruments.delay,
            u_max=self.instruments.u_max,
            T=self.T,
            kalman=kf,
        )
        return SlidingModeController(params, name=name)

    def pid(self, kp: float, ki: float = 0.0, kd: float = 0.0, tf: float = 0.0,
            feedforward: bool = False) -> PIDController:
        """A PID controller on the slide position (optionally with LuGre feedforward)."""
        return PIDController(PIDParams(
            kp=kp, ki=ki, kd=kd, tf=tf, u_max=self.instruments.u_max, T=self.T,
            friction=self.friction_hat if feedforward else None,
            k_u=self.k_u_hat, lead=self.mech.lead))

    # experiments ------------------------------------------------------------------------------
    def closed_loop(self, controller: Any) -> ClosedLoop:
        """The controller on the true plant through the instruments."""
        return ClosedLoop(self.true_plant(), controller, self.instruments)

    def run(self, controller: Any, reference: Any, t_final: float,
            seed: int | None = None) -> SimResult:
        """One closed-loop experiment."""
        return self.closed_loop(controller).run(t_final, reference, seed=seed)

    def open_loop(self, volts: Any) -> SimResult:
        """Open-loop response to a sampled command voltage sequence [V] (held per sample)."""
        v = np.clip(np.asarray(volts, float), -self.instruments.u_max, self.instruments.u_max)
        sim = Simulator(self.true_plant(), self.T)
        res = sim.simulate(self.mech.k_u * v)
        res.signals["v_cmd"] = v
        return res
