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
from dataclasses import dataclass, field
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
        Identification warnings raised on the way (e.g. a poorly determined vs), including
        one per fit that did not converge.
    convergence : dict
        Fit name (``"static"``, ``"drive"``, ``"dynamic"``) → ``{"success": bool,
        "message": str}`` of that fit's result (:attr:`success` is their conjunction).
    """

    friction: LuGreParams
    inertia: float
    static_fit: dict[str, Any]
    drive_fit: dict[str, Any]
    dynamic_fit: dict[str, Any]
    warnings: tuple[str, ...] = ()
    sweep: Any = None
    convergence: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        """True when every fit reported convergence (``success``)."""
        return all(bool(c.get("success")) for c in self.convergence.values())

    def to_dict(self) -> dict[str, Any]:
        """Plain dict."""
        return {
            "success": self.success,
            "convergence": {k: dict(v) for k, v in self.convergence.items()},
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
    of 0.005–1.5 rad/s of screw speed (4 µm/s – 1.2 mm/s of slide), 2 mN·m of torque
    noise and a presliding experiment of 50 ms per level and a 0.3 s ramp.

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
    # presliding: 50 ms per level and a 0.3 s ramp (4000 samples, half of identify_rig's
    # default, half the dynamic fit's cost): the presliding mode (≈ 100 Hz, ζ ≈ 0.07 at the
    # slide) has rung down within 50 ms; σ0, σ1 stay within two standard errors of those
    # from the default-length experiment (tests/rig/test_experiments.py checks it)
    return identify_rig(tb.true_plant(), tb.T, tb.instruments, speeds=(0.005, 1.5),
                        seed=seed, force_noise_std=torque_noise_std,
                        sweep_bandwidth_hz=sweep_bandwidth_hz, presliding_hold=0.05,
                        presliding_ramp=0.3)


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
        ``tol``, ``shooting_interval``, ...). Whether each fit converged is in
        :attr:`IdentifiedModel.convergence` (and each fit's ``"success"``/``"message"``);
        a fit that did not converge is also a warning (and in ``warnings``).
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
    msgs = [str(w.message) for w in caught]
    convergence = {name: _convergence(fit) for name, fit in
                   (("static", static), ("drive", drive), ("dynamic", dyn))}
    for name, c in convergence.items():
        if not c["success"]:
            msg = (f"the {name} fit did not converge ({c['message']}); its parameters are "
                   "the last iterate, not a converged estimate")
            warnings.warn(msg, stacklevel=2)
            msgs.append(msg)
    return IdentifiedModel(
        convergence=convergence,
        friction=dyn.params_,
        inertia=inertia,
        static_fit=static.result_.to_dict(),
        drive_fit=drive.result_.to_dict(),
        dynamic_fit=dyn.result_.to_dict(),
        warnings=tuple(msgs),
        sweep=sweep,
    )


def _convergence(fit: Any) -> dict[str, Any]:
    """``success`` and ``message`` of a fitted estimator's result (False if it has none)."""
    res = getattr(fit, "result_", None)
    return {"success": bool(getattr(res, "success", False)),
            "message": str(getattr(res, "message", "no convergence report"))}
