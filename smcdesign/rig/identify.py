"""The whole chain on the virtual rig: measure → identify → (design → simulate).

:func:`identify_testbed` runs the three virtual experiments of the identification module on
the testbed's *true* plant through its instruments (constant-velocity PI sweep, presliding
open-loop steps, a closed-loop PD trajectory), fits the static map, the drive inertia and
the presliding dynamics, and returns the values a controller may use. The truth is only
used to generate the data, as a rig would.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from smcdesign.friction.lugre import LuGreParams
from smcdesign.rig.testbed import Testbed

__all__ = ["IdentifiedModel", "identify_testbed", "identify_rig"]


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
    """Run the virtual experiments on the paper's testbed and identify friction and inertia.

    :func:`identify_rig` with the testbed's true plant, sample time and instruments, a sweep
    of 0.005–1.5 rad/s of screw speed (4 µm/s – 1.2 mm/s of slide) and 2 mN·m of torque
    noise.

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
    return identify_rig(tb.true_plant(), tb.T, tb.instruments, speeds=(0.005, 1.5),
                        seed=seed, force_noise_std=torque_noise_std,
                        sweep_bandwidth_hz=sweep_bandwidth_hz)


def identify_rig(
    plant: Any,
    T: float,
    instruments: Any,
    *,
    speeds: tuple[float, float],
    n_speeds: int = 10,
    seed: int = 11,
    force_noise_std: float = 0.0,
    sweep_bandwidth_hz: float = 50.0,
    trajectory_duration: float = 3.0,
    trajectory_amplitudes: tuple[float, ...] = (0.5, 0.15, 0.15),
    presliding_hold: float = 0.1,
    presliding_ramp: float = 0.6,
    dynamic_options: Mapping[str, Any] | None = None,
    progress: Any = None,
) -> IdentifiedModel:
    """Measure → identify on any rig: the three virtual experiments, then the three fits.

    A constant-velocity PI sweep (static map, both directions), a closed-loop PD trajectory
    (drive inertia) and open-loop presliding steps (σ0, σ1 of a LuGre model) on ``plant``
    through ``instruments``. The truth only generates the data, as a rig would; what is
    fitted is the LuGre family whatever friction the plant really has.

    Parameters
    ----------
    plant : PlantModel
        The rig's true plant.
    T : float
        Sample period [s].
    instruments : Instruments
        The rig's instruments (quantization and noise of the position measurement).
    speeds : (float, float)
        Lowest and highest drive speed of the sweep [drive units/s] (e.g. rad/s, m/s).
    n_speeds : int
        Speeds per direction (log-spaced).
    seed : int
        Seed of the measurement noise (the experiments use seed, seed+1, seed+2).
    force_noise_std : float
        Noise on the recorded drive force or torque [N or N·m] (current sensing).
    sweep_bandwidth_hz : float
        Velocity-loop bandwidth of the sweep [Hz].
    trajectory_duration : float
        Length of the inertia experiment [s].
    trajectory_amplitudes : tuple of float
        Amplitudes of its multi-sine (1, 3, 8 Hz) [drive units]: the default suits the
        ball screw (rad of screw: 0.4 mm of slide); a linear stage needs millimetres.
    presliding_hold, presliding_ramp : float
        Hold time of each torque level and length of the triangular ramp of the presliding
        experiment [s] (the dynamic fit's cost grows with the number of samples).
    dynamic_options : mapping, optional
        Options of :class:`~smcdesign.identification.DynamicFrictionFit` (``max_iter``,
        ``tol``, ``shooting_interval``, ...). Whether that fit converged is in
        ``dynamic_fit["success"]`` and ``["message"]`` of the result.
    progress : bool or callable, optional
        Progress over the six stages (three experiments, three fits): ``True`` for a bar on
        stderr when it is a terminal, or a callable ``(i, n)``.
    """
    from smcdesign._core.progress import Stages
    from smcdesign.identification import DriveFit, DynamicFrictionFit, StaticFrictionFit
    from smcdesign.rig.experiments import (
        Instrument,
        closed_loop_trajectory,
        constant_velocity_sweep,
        presliding_experiment,
        sweep_velocities,
    )

    q, noise = instruments.quantization, instruments.noise_std

    def inst(k: int, torque: bool) -> Any:
        return Instrument(quantization=q, noise_std=noise,
                          torque_noise_std=force_noise_std if torque else 0.0, seed=seed + k)

    stages = Stages(progress, total=6, desc="identify")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sweep = constant_velocity_sweep(plant, T, inst(0, True),
                                        sweep_velocities(speeds[0], speeds[1], n_speeds),
                                        bandwidth_hz=sweep_bandwidth_hz)
        stages.step("static fit")
        static = StaticFrictionFit(asymmetric=True, robust=True).fit(sweep)
        stages.step("inertia experiment")
        traj = closed_loop_trajectory(plant, T, inst(2, True), duration=trajectory_duration,
                                      amplitudes=trajectory_amplitudes)
        stages.step("drive fit")
        drive = DriveFit().fit(traj)
        inertia = float(drive.params_["inertia"])
        stages.step("presliding experiment")
        pre = presliding_experiment(plant, T, inst(1, False), hold=presliding_hold,
                                    ramp_time=presliding_ramp)
        stages.step("dynamic fit")
        dyn = DynamicFrictionFit(static.params_, inertia, static_stderr=static.stderr_,
                                 **dict(dynamic_options or {})).fit(pre)
        stages.step()
    stages.close()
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
