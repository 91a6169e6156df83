"""The virtual experiment: the "true" ball-screw slide and the instruments the paper used.

The values live in one config file, ``smcdesign/data/default.toml`` (each with a one-line
reason). :class:`Testbed` loads it, builds the true two-mass plant with direction-biased LuGre
friction and the rig's unmodelled effects (:class:`~smcdesign.rig.effects.RigEffects`:
friction varying along the screw and drifting, a payload, an amplifier gain error), and
builds controllers from *nominal or identified* values, never from the truth.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from smcdesign.controllers import PIDController, SlidingModeController
from smcdesign.controllers.registry import ControllerContext, build_controller
from smcdesign.errors import ConfigError
from smcdesign.friction.lugre import LuGreParams
from smcdesign.plants.ballscrew import BallScrewParams, PlantModel, two_mass_model
from smcdesign.rig.effects import RigEffects
from smcdesign.sim import SimResult, Simulator
from smcdesign.sim.closedloop import ClosedLoop, Instruments

__all__ = ["Rig", "Testbed", "ControllerDesign", "default_testbed_path"]


def default_testbed_path() -> Path:
    """Path of the bundled default configuration (the paper's rig)."""
    from smcdesign.config import default_config_path

    return default_config_path()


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
        True mechanics as ``[rig.plant]`` gives them (before the effects' payload and gain
        error; :attr:`true_inertia`, :attr:`true_k_u` include them).
    friction : LuGreParams
        True (direction-biased) friction law, torque units (before the effects' position and
        drift modulation: its steady-state map is the travel and time mean).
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
    effects : RigEffects
        What the rig has and the nominal model lacks (``[rig.effects]``); applied by
        :meth:`true_plant`.
    """

    mech: BallScrewParams
    friction: LuGreParams
    instruments: Instruments
    T: float
    j_hat: float
    k_u_hat: float
    friction_hat: LuGreParams
    design: ControllerDesign
    effects: RigEffects = dataclasses.field(default_factory=RigEffects.off)

    @classmethod
    def load(cls, path: str | Path | None = None) -> Testbed:
        """Load the rig from a configuration file (default: the bundled one, the paper's rig).

        Any file of the one schema (:mod:`smcdesign.config`) or a former ``testbed.toml``.
        """
        from smcdesign.config import load_config

        return cls.from_config(load_config(path))

    @classmethod
    def from_dict(cls, cfg: Mapping[str, Any], source: str = "<config>") -> Testbed:
        """Build from a parsed configuration (the one schema, or a former testbed file)."""
        from smcdesign.config import config_from_dict

        return cls.from_config(config_from_dict(cfg, source))

    @classmethod
    def from_config(cls, config: Any) -> Testbed:
        """The paper's testbed from a :class:`~smcdesign.config.Config`.

        The paper's study runs on a ball-screw rig: the rig's plant must be a ball screw
        (``kind = "ball_screw_two_mass"``). Other rigs are simulated, designed and analysed
        through :mod:`smcdesign.config` directly.
        """
        src = config.source
        mech = config.plant.mech
        if not isinstance(mech, BallScrewParams):
            raise ConfigError(
                f"{src}: [rig.plant] the paper's testbed (reproduce) is a ball-screw rig; got "
                f"kind {config.tables['rig']['plant'].get('kind')!r}"
            )
        ct = config.controller
        try:
            des = ControllerDesign(**{k: ct[k] for k in (
                "lam", "eta", "phi", "kalman_process_noise", "kalman_measurement_noise",
                "kalman_disturbance_noise") if k in ct})
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"{src}: [controller] {exc}") from None
        nominal = config.nominal_plant
        base = config.base_plant or config.plant
        mech = base.mech
        effects = config.effects if config.effects is not None else RigEffects.off()
        return cls(mech=mech, friction=base.friction.params, effects=effects,
                   instruments=config.instruments, T=config.sample_time,
                   j_hat=nominal.rigid_inertia, k_u_hat=nominal.actuator_gain,
                   friction_hat=nominal.friction.params, design=des)

    # plants --------------------------------------------------------------------------------
    def true_plant(self) -> PlantModel:
        """The true two-mass plant with the true friction and the rig's effects."""
        return self.effects.apply(two_mass_model(self.mech, self.friction))

    @property
    def true_inertia(self) -> float:
        """Rigid-body inertia of the true plant, payload included [kg·m²]."""
        return self.mech.inertia + self.effects.payload_kg * self.mech.lead**2

    @property
    def true_k_u(self) -> float:
        """True amplifier gain K_u (1 + amplifier_gain_error) [N·m/V]."""
        return self.mech.k_u * (1.0 + self.effects.amplifier_gain_error)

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
    def context(self) -> ControllerContext:
        """What controllers are built from: the nominal plant, T, delay, DAC and the design."""
        return ControllerContext.from_design(
            self.nominal_plant(), self.T, delay=self.instruments.delay,
            u_max=self.instruments.u_max, design=self.design,
        )

    def smc(self, *, gain: str = "variable", pairing: str = "causal", K: float = 0.0,
            eta: float | None = None, phi: float | None = None, lam: float | None = None,
            kalman: bool = True, K_max: float | None = None,
            disturbance_noise: float | None = None,
            name: str | None = None, preset_integral: bool = False,
            preset_jump: float | None = None) -> SlidingModeController:
        """A sliding mode controller built by the registry from nominal values and the design.

        ``gain="variable"`` is kind ``vgsmc``, ``"fixed"`` kind ``smc``. ``disturbance_noise``
        [N·m per sample] overrides the design's Kalman disturbance state (0 = none: the
        filter treats the friction error as white process noise). ``preset_integral``: S = 0
        at the start and at each reference jump (more than ``preset_jump`` [m] in a sample).
        """
        if gain not in ("variable", "fixed"):
            raise ValueError(f"gain must be 'variable' or 'fixed', got {gain!r}")
        opts: dict[str, Any] = {"kalman": kalman, "preset_integral": preset_integral}
        for key, val in (("eta", eta), ("phi", phi), ("lam", lam),
                         ("disturbance_noise", disturbance_noise), ("name", name),
                         ("preset_jump", preset_jump)):
            if val is not None:
                opts[key] = val
        if gain == "variable":
            opts["pairing"] = pairing
            if K_max is not None:
                opts["K_max"] = K_max
            kind = "vgsmc"
        else:
            opts["K"] = K
            kind = "smc"
        ctrl = build_controller(kind, opts, self.context())
        assert isinstance(ctrl, SlidingModeController)
        return ctrl

    def pid(self, kp: float, ki: float = 0.0, kd: float = 0.0, tf: float = 0.0,
            feedforward: bool = False) -> PIDController:
        """A PID controller on the slide position (optionally with friction feedforward)."""
        ctrl = build_controller("pid", {"kp": kp, "ki": ki, "kd": kd, "tf": tf,
                                        "feedforward": feedforward}, self.context())
        assert isinstance(ctrl, PIDController)
        return ctrl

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
        plant = self.true_plant()
        res = Simulator(plant, self.T).simulate(plant.actuator_gain * v)
        res.signals["v_cmd"] = v
        return res


_CONTEXT_KEYS = ("lam", "eta", "phi", "kalman", "kalman_process_noise",
                 "kalman_measurement_noise", "kalman_disturbance_noise")


class Rig:
    """A virtual rig of any plant, from a :class:`~smcdesign.config.Config`.

    The true plant and the instruments come from ``[rig]``; controllers are built by the
    registry (:func:`smcdesign.controllers.registry.build_controller`) from what the
    controller is told (``[nominal]``), never from the truth. :class:`Testbed` is the paper's
    ball-screw study on top of the same configuration.

    Parameters
    ----------
    config : Config
        A loaded configuration (:func:`smcdesign.config.load_config`).

    Examples
    --------
    >>> rig = Rig.load()                       # the bundled default: the paper's rig
    >>> res = rig.run(duration=0.01)            # the config's controller and reference
    >>> res.signals["y"].shape
    (50,)
    """

    def __init__(self, config: Any):
        from smcdesign.config import Config

        if not isinstance(config, Config):
            raise TypeError(f"config must be a Config, got {type(config).__name__}")
        self.config = config
        self.plant: PlantModel = config.plant
        #: The rig's unmodelled effects (``[rig.effects]``), already in :attr:`plant`.
        self.effects: RigEffects = (config.effects if config.effects is not None
                                    else RigEffects.off())
        #: ``[rig.plant]`` with ``[rig.friction]``, before the effects.
        self.base_plant: PlantModel = config.base_plant or config.plant
        self.nominal_plant: PlantModel = config.nominal_plant
        self.instruments: Instruments = config.instruments
        self.T: float = config.sample_time

    @classmethod
    def load(cls, path: str | Path | None = None) -> Rig:
        """The rig of a configuration file (default: the bundled one)."""
        from smcdesign.config import load_config

        return cls(load_config(path))

    def context(self, nominal_plant: PlantModel | None = None) -> Any:
        """The :class:`~smcdesign.controllers.registry.ControllerContext` of this rig: the
        nominal plant (or ``nominal_plant``, e.g. identified), T, delay, DAC limit and the
        design values of ``[controller]``."""
        from smcdesign.controllers.registry import ControllerContext

        ct = self.config.controller
        return ControllerContext(
            nominal_plant or self.nominal_plant, T=self.T, delay=self.instruments.delay,
            u_max=self.instruments.u_max, **{k: ct[k] for k in _CONTEXT_KEYS if k in ct},
        )

    def controller(self, kind: str | None = None, options: Mapping[str, Any] | None = None,
                   *, nominal_plant: PlantModel | None = None) -> Any:
        """A controller of ``kind`` (default: the config's) with ``options`` (default: the
        config's ``[controller]`` options when ``kind`` is the config's, else none)."""
        from smcdesign.controllers.registry import build_controller

        ct = self.config.controller
        k = ct["kind"] if kind is None else kind
        if options is None:
            options = {key: v for key, v in ct.items()
                       if key != "kind" and key not in _CONTEXT_KEYS} if k == ct["kind"] else {}
        return build_controller(k, options, self.context(nominal_plant))

    def closed_loop(self, controller: Any = None) -> ClosedLoop:
        """The controller (default: the config's) on the true plant through the instruments."""
        return ClosedLoop(self.plant, controller if controller is not None
                          else self.controller(), self.instruments)

    def run(self, controller: Any = None, reference: Any = None, duration: float | None = None,
            seed: int | None = None) -> SimResult:
        """One closed-loop run (defaults: the config's controller, reference, duration and
        seed)."""
        cfg = self.config
        seed = cfg.seed if seed is None else seed
        return self.closed_loop(controller).run(
            cfg.duration if duration is None else duration,
            cfg.reference if reference is None else reference, seed=seed,
        )

    def open_loop(self, volts: Any) -> SimResult:
        """Open-loop response to a sampled command voltage sequence [V] (held per sample)."""
        v = np.clip(np.asarray(volts, float), -self.instruments.u_max, self.instruments.u_max)
        res = Simulator(self.plant, self.T).simulate(self.plant.actuator_gain * v)
        res.signals["v_cmd"] = v
        return res
