"""What a real rig has and the controller's model lacks: the ``[rig.effects]`` table.

A rig whose friction is exactly the family the identification fits hands the controller a
perfect model ("inverse crime"). :class:`RigEffects` adds, on top of ``[rig.plant]`` and
``[rig.friction]``, what a real machine carries (each 0 = off, sources and magnitudes in the
bundled ``default.toml``):

* ``position_friction_amplitude`` [-], ``position_friction_period`` [m of measured travel]:
  the friction level varies along the travel as 1 + a cos(2π x/P) (ball recirculation and
  preload variation along a screw);
* ``drift_amplitude`` [-], ``drift_period`` [s]: the level drifts as 1 + a sin(2π t/P)
  (lubricant temperature); t from the start of each run;
* ``payload_kg`` [kg]: a mass on the measured body that ``[nominal]`` does not know;
* ``amplifier_gain_error`` [-]: true K_u = data-sheet K_u × (1 + error). The drive's current
  sensor measures the true current, so recorded torques are true torques (the error is in the
  amplifier's transconductance): identification does not remove it.

The friction law outside the fitted family is a choice of ``[rig.friction]`` itself (the
default: a Tustin-exponential Stribeck curve, δ = 1, where the fit assumes δ = 2).

:meth:`RigEffects.apply` turns the plant of ``[rig.plant]`` + ``[rig.friction]`` into the
rig's true plant; :func:`residual_disturbance` measures the model error a controller faced
along a closed-loop run.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from smcdesign._core.validate import real
from smcdesign.errors import ConfigError
from smcdesign.friction.modulated import Modulation, modulate
from smcdesign.plants.base import PlantModel

__all__ = ["RigEffects", "EFFECT_FIELDS", "scale_actuator_gain", "residual_disturbance"]

#: The fields of ``[rig.effects]`` with their units.
EFFECT_FIELDS: dict[str, str] = {
    "position_friction_amplitude": "-",
    "position_friction_period": "m",
    "drift_amplitude": "-",
    "drift_period": "s",
    "payload_kg": "kg",
    "amplifier_gain_error": "-",
}


@dataclass(frozen=True)
class RigEffects:
    """The rig's unmodelled effects (module docstring); every amplitude 0 = off.

    Parameters
    ----------
    position_friction_amplitude : float
        Relative amplitude a_p of the friction variation along the travel [-], >= 0.
    position_friction_period : float
        Its period P_p [m of measured travel], > 0.
    drift_amplitude : float
        Relative amplitude a_d of the slow drift [-], >= 0 (a_p + a_d < 1).
    drift_period : float
        Its period P_d [s], > 0; the initial ramp rate is 2π a_d / P_d per second.
    payload_kg : float
        Mass on the measured body unknown to the nominal model [kg], >= 0.
    amplifier_gain_error : float
        Relative error of the data-sheet actuator gain [-], > −1.

    Examples
    --------
    >>> RigEffects.off().is_off
    True
    >>> RigEffects(payload_kg=2.0).to_dict()["payload_kg"]
    2.0
    """

    position_friction_amplitude: float = 0.0
    position_friction_period: float = 5e-3
    drift_amplitude: float = 0.0
    drift_period: float = 60.0
    payload_kg: float = 0.0
    amplifier_gain_error: float = 0.0

    def __post_init__(self) -> None:
        for name, unit in EFFECT_FIELDS.items():
            v = getattr(self, name)
            if name == "amplifier_gain_error":
                v = real(name, v, unit)
                if v <= -1.0:
                    raise ValueError(f"amplifier_gain_error must be > -1 [-] (the true gain "
                                     f"K_u (1 + error) stays positive), got {v!r}")
            else:
                v = real(name, v, unit, minimum=0.0, strict=name.endswith("_period"))
            object.__setattr__(self, name, float(v))
        if self.position_friction_amplitude + self.drift_amplitude >= 1.0:
            raise ValueError(
                "position_friction_amplitude + drift_amplitude must be < 1 [-] (the friction "
                f"factor stays positive), got {self.position_friction_amplitude!r} + "
                f"{self.drift_amplitude!r}"
            )

    @classmethod
    def off(cls) -> RigEffects:
        """No effect: the plant of ``[rig.plant]`` and ``[rig.friction]`` as given."""
        return cls()

    @property
    def is_off(self) -> bool:
        """True when every effect is 0."""
        return (self.position_friction_amplitude == 0 and self.drift_amplitude == 0
                and self.payload_kg == 0 and self.amplifier_gain_error == 0)

    def to_dict(self) -> dict[str, float]:
        """The ``[rig.effects]`` table."""
        return {k: float(getattr(self, k)) for k in EFFECT_FIELDS}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RigEffects:
        """From a mapping; unknown keys raise ``ValueError`` naming them."""
        if not isinstance(data, Mapping):
            raise ValueError(f"rig effects must be a table, got {data!r}")
        unknown = sorted(set(data) - set(EFFECT_FIELDS))
        if unknown:
            raise ValueError(f"unknown rig effect(s): {', '.join(unknown)} (known: "
                             f"{', '.join(EFFECT_FIELDS)})")
        return cls(**dict(data))

    @classmethod
    def from_table(cls, table: Any) -> RigEffects:
        """From a config table (:class:`~smcdesign._core.tomlconfig.Table`): typed fields,
        unknown keys refused, errors as :class:`~smcdesign.errors.ConfigError` naming the
        file, table and key."""
        d0 = cls()
        vals: dict[str, float] = {}
        for name, unit in EFFECT_FIELDS.items():
            if name == "amplifier_gain_error":
                vals[name] = table.number(name, d0.amplifier_gain_error, unit)
            else:
                vals[name] = table.number(name, getattr(d0, name), unit,
                                          positive=name.endswith("_period"),
                                          nonneg=not name.endswith("_period"))
        table.finish()
        try:
            return cls(**vals)
        except ValueError as exc:
            key = next((k for k in EFFECT_FIELDS if str(exc).startswith(k)), None)
            raise ConfigError(f"{table.where(key)}: {exc}") from None

    # ---- the true plant ---------------------------------------------------------------------
    def modulation(self, plant: PlantModel) -> Modulation:
        """The friction factor of these effects in ``plant``'s drive units (the position
        period P_p [m] divided by the plant's transmission)."""
        return Modulation(
            position_amplitude=self.position_friction_amplitude,
            position_period=self.position_friction_period / plant.transmission,
            drift_amplitude=self.drift_amplitude, drift_period=self.drift_period,
        )

    def apply(self, plant: PlantModel) -> PlantModel:
        """The rig's true plant: ``plant`` with the payload, the modulated friction and the
        amplifier gain error (in that order); ``plant`` itself when every effect is 0."""
        out = plant.with_payload(self.payload_kg) if self.payload_kg > 0 else plant
        mod = self.modulation(plant)
        if not mod.off and out.friction is not None:
            out = out.with_friction(modulate(out.friction, mod))
        if self.amplifier_gain_error != 0:
            out = scale_actuator_gain(out, 1.0 + self.amplifier_gain_error)
        return out


def scale_actuator_gain(plant: PlantModel, factor: float) -> PlantModel:
    """``plant`` with its actuator gain multiplied by ``factor`` (> 0); rebuilds of it
    (:meth:`~smcdesign.plants.PlantModel.with_friction`, ``with_payload``, ...) keep the
    factor. The dynamics take the actuator output, so only the volts-to-output map changes."""
    factor = real("factor", factor, "-", minimum=0.0, strict=True)
    base = plant.rebuild

    def rebuild(mech: Any, friction: Any) -> PlantModel:
        assert base is not None
        return scale_actuator_gain(base(mech, friction), factor)

    return dataclasses.replace(plant, actuator_gain=plant.actuator_gain * factor,
                               rebuild=rebuild if base is not None else None)


def _true_plant(rig: Any) -> PlantModel:
    if isinstance(rig, PlantModel):
        return rig
    if hasattr(rig, "true_plant"):
        return rig.true_plant()  # type: ignore[no-any-return]
    plant = getattr(rig, "plant", None)
    if isinstance(plant, PlantModel):
        return plant
    raise TypeError(f"rig must be a Rig, a Testbed or a PlantModel, got {type(rig).__name__}")


def residual_disturbance(rig: Any, nominal_plant: PlantModel, result: Any) -> dict[str, Any]:
    """The model error |J̃θ̈ + F̃| a controller faced along a closed-loop run, in V of command.

    With θ the drive coordinate of the true plant (its drive-velocity state ω), the
    controller's model says u = (Ĵ θ̈ + F̂(θ̇))/K̂_u; the rest of the applied command,

        d = v − (Ĵ θ̈ + F̂)/K̂_u   [V],

    is what the switching term must dominate (eq. 13; in the reduced model
    K_u v = J θ̈ + F this is ((J − Ĵ)θ̈ + (F − F̂) − (K_u − K̂_u) v)/K̂_u). Along the run,
    θ̈ over sample k is the mean (ω[k+1] − ω[k])/T, v the applied command held over it, F̂ the
    nominal friction model driven by the *true* drive velocity (its own state from rest,
    :meth:`~smcdesign.friction.FrictionModel.simulate_velocity`) and F the true friction,
    both averaged over the sample's two ends.

    Parameters
    ----------
    rig : Rig, Testbed or PlantModel
        The rig (its true plant gives J and K_u).
    nominal_plant : PlantModel
        What the controller was told (Ĵ = ``rigid_inertia``, K̂_u = ``actuator_gain``,
        F̂ = ``friction``; ``None`` friction = no feedforward).
    result : SimResult
        A closed-loop run on that rig (``signals["v_applied"]``, the states).

    Returns
    -------
    dict
        ``rms_V``, ``max_V`` of |d|; the parts ``inertia_rms_V`` ((J − Ĵ)θ̈/K̂_u),
        ``friction_rms_V`` ((F − F̂)/K̂_u), ``gain_rms_V`` ((K̂_u − K_u) v/K̂_u) and
        ``other_rms_V`` (the rest: flexible modes, what the rigid view leaves out); ``n``.
    """
    plant = _true_plant(rig)
    if not isinstance(nominal_plant, PlantModel):
        raise TypeError(f"nominal_plant must be a PlantModel, got {type(nominal_plant).__name__}")
    v = np.asarray(result.signals["v_applied"], float)
    n = v.size
    t = np.asarray(result.t, float)
    if n < 2 or t.size < n + 1:
        raise ValueError(f"result must have at least 2 samples and N+1 states, got {n}")
    T = float(t[1] - t[0])
    w = np.asarray(result.x[:, plant.drive_velocity], float)[: n + 1]
    acc = np.diff(w) / T
    f_true = np.asarray(result.friction, float)[: n + 1]
    if nominal_plant.friction is None:
        f_hat = np.zeros(n + 1)
    else:
        f_hat = np.asarray(nominal_plant.friction.simulate_velocity(t[: n + 1], w).force)
    f_bar = 0.5 * (f_true[1:] + f_true[:-1])
    fh_bar = 0.5 * (f_hat[1:] + f_hat[:-1])
    j_hat, k_hat = nominal_plant.rigid_inertia, nominal_plant.actuator_gain
    d = v - (j_hat * acc + fh_bar) / k_hat
    inertia = (plant.rigid_inertia - j_hat) * acc / k_hat
    fric = (f_bar - fh_bar) / k_hat
    gain = (k_hat - plant.actuator_gain) * v / k_hat
    other = d - inertia - fric - gain

    def rms(a: Any) -> float:
        return float(math.sqrt(np.mean(np.square(a))))

    return {"rms_V": rms(d), "max_V": float(np.max(np.abs(d))), "mean_abs_V":
            float(np.mean(np.abs(d))), "inertia_rms_V": rms(inertia),
            "friction_rms_V": rms(fric), "gain_rms_V": rms(gain), "other_rms_V": rms(other),
            "n": int(n)}
