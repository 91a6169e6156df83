"""The whole chain on the virtual rig: measure → identify → (design → simulate).

:func:`identify_testbed` runs the three virtual experiments of the identification module on
the testbed's *true* plant through its instruments (constant-velocity PI sweep, presliding
open-loop steps, a closed-loop PD trajectory), fits the static map, the drive inertia and
the presliding dynamics, and returns the values a controller may use. The truth is only
used to generate the data, as a rig would.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

from smcdesign.friction.lugre import LuGreParams
from smcdesign.rig.testbed import Testbed

__all__ = ["IdentifiedModel", "identify_testbed"]


@dataclass(frozen=True)
class IdentifiedModel:
    """Identified friction and inertia of a testbed.

    Attributes
    ----------
    friction : LuGreParams
        Identified LuGre parameters (asymmetric static map, σ0, σ1), torque units.
    inertia : float
        Identified drive inertia [kg·m²].
    static_fit, drive_fit, dynamic_fit : dict
        The fit JSON documents (``to_dict()`` of each result).
    sweep : MeasuredData or None
        The constant-velocity sweep the static map was fitted to (paper Fig. 2 data).
    warnings : list of str
        Identification warnings raised on the way (e.g. a poorly determined vs).
    """

    friction: LuGreParams
    inertia: float
    static_fit: dict[str, Any]
    drive_fit: dict[str, Any]
    dynamic_fit: dict[str, Any]
    warnings: tuple[str, ...] = ()
    sweep: Any = None

    def to_dict(self) -> dict[str, Any]:
        """Plain dict."""
        return {
            "friction": self.friction.to_dict(),
            "inertia": self.inertia,
            "static_fit": self.static_fit,
            "drive_fit": self.drive_fit,
            "dynamic_fit": self.dynamic_fit,
            "warnings": list(self.warnings),
        }


def identify_testbed(
    tb: Testbed,
    *,
    seed: int = 11,
    torque_noise_std: float = 2e-3,
    sweep_bandwidth_hz: float = 50.0,
) -> IdentifiedModel:
    """Run the virtual experiments on ``tb`` and identify friction and inertia.

    Parameters
    ----------
    tb : Testbed
        The rig (its true plant generates the data).
    seed : int
        Seed of the measurement noise (the three experiments use seed, seed+1, seed+2).
    torque_noise_std : float
        Noise on the recorded torque [N·m] (current sensing).
    sweep_bandwidth_hz : float
        Velocity-loop bandwidth of the PI sweep [Hz]. 50 Hz is stable on the two-mass rig
        (its structural modes are notched by the experiment); 100 Hz is not.

    Returns
    -------
    IdentifiedModel
    """
    from smcdesign.identification import DriveFit, DynamicFrictionFit, StaticFrictionFit
    from smcdesign.rig.experiments import (
        Instrument,
        closed_loop_trajectory,
        constant_velocity_sweep,
        presliding_experiment,
        sweep_velocities,
    )

    plant = tb.true_plant()
    q, noise = tb.instruments.quantization, tb.instruments.noise_std

    def inst(k: int, torque: bool) -> Any:
        return Instrument(quantization=q, noise_std=noise,
                          torque_noise_std=torque_noise_std if torque else 0.0, seed=seed + k)

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sweep = constant_velocity_sweep(plant, tb.T, inst(0, True),
                                        sweep_velocities(0.005, 1.5, 10),
                                        bandwidth_hz=sweep_bandwidth_hz)
        static = StaticFrictionFit(asymmetric=True, robust=True).fit(sweep)
        traj = closed_loop_trajectory(plant, tb.T, inst(2, True), duration=3.0)
        drive = DriveFit().fit(traj)
        inertia = float(drive.params_["inertia"])
        pre = presliding_experiment(plant, tb.T, inst(1, False))
        dyn = DynamicFrictionFit(static.params_, inertia,
                                 static_stderr=static.stderr_).fit(pre)
    msgs = tuple(str(w.message) for w in caught)
    return IdentifiedModel(
        friction=dyn.params_,
        inertia=inertia,
        static_fit=static.result_.to_dict(),
        drive_fit=drive.result_.to_dict(),
        dynamic_fit=dyn.result_.to_dict(),
        warnings=msgs,
        sweep=sweep,
    )
