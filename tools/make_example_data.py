"""Make the small example data sets of ``smcdesign/data`` from known parameters.

Run ``python tools/make_example_data.py`` (a developer script, not in the wheel). It writes
into ``smcdesign/data/``:

* ``example_static_map.csv`` — friction-velocity map from a virtual constant-velocity PI
  sweep (columns ``velocity_rad_s``, ``torque_Nm``; 12 speeds per side, 5 mm/s … 4 µm/s on
  the slide);
* ``example_presliding.npz`` — open-loop torque steps and a ramp below breakaway, 1.7 s at
  5 kHz (arrays ``t_s``, ``torque_Nm``, ``theta_rad``);
* ``example_drive.mat`` — PD position control tracking a multi-sine, 2 s at 5 kHz
  (variables ``t``, ``theta``, ``torque``, single precision);
* ``example_truth.json`` — the true parameters, sample time, instrument and the columns.

The true plant is the reduced-order ball-screw model with ``BallScrewParams()`` (J ≈ 6.728e-5
kg·m²) and a testbed-like LuGre set in torque units (N·m, rad). Measurement: HeNe
interferometer on the slide, 632.8 nm / 512 ≈ 1.236 nm resolution, 1 nm rms additive noise
before quantization; torque records carry 2 mN·m rms noise (current sensing). Fixed seeds
make the files reproducible.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from smcdesign import __version__
from smcdesign._core.io import atomic_write_bytes, atomic_write_text
from smcdesign.friction.lugre import LuGreParams
from smcdesign.plants.ballscrew import BallScrewParams, reduced_order_model
from smcdesign.rig.experiments import (
    Instrument,
    closed_loop_trajectory,
    constant_velocity_sweep,
    presliding_experiment,
    sweep_velocities,
)

__all__ = ["TRUE_FRICTION", "SAMPLE_TIME", "INSTRUMENT", "make_all"]

#: Testbed-like true friction (torque units: N·m, rad, rad/s).
TRUE_FRICTION = LuGreParams(
    sigma0=30.0, sigma1=0.04, sigma2=0.004, fc=0.03, fs=0.04, vs=0.02, fc_neg=0.021,
    fs_neg=0.028,
)
#: Sample time [s] (5 kHz).
SAMPLE_TIME = 2e-4
#: Interferometer on the slide and torque-record noise.
INSTRUMENT = Instrument(quantization=632.8e-9 / 512, noise_std=1e-9, torque_noise_std=2e-3)

HERE = Path(__file__).resolve().parents[1] / "smcdesign" / "data"


def make_all(folder: str | Path = HERE) -> dict[str, Path]:
    """Generate the example files into ``folder``; returns their paths by name."""
    out = Path(folder)
    mech = BallScrewParams()
    plant = reduced_order_model(mech, TRUE_FRICTION)
    inst = INSTRUMENT
    paths: dict[str, Path] = {}

    sweep = constant_velocity_sweep(
        plant, SAMPLE_TIME, Instrument(inst.quantization, inst.noise_std,
                                       inst.torque_noise_std, seed=1),
        sweep_velocities(0.005, 4.0, 12),
    )
    lines = ["velocity_rad_s,torque_Nm"]
    lines += [f"{v:.9g},{f:.9g}" for v, f in zip(sweep["velocity"], sweep["force"], strict=True)]
    paths["static"] = atomic_write_text(out / "example_static_map.csv", "\n".join(lines) + "\n")

    pre = presliding_experiment(
        plant, SAMPLE_TIME, Instrument(inst.quantization, inst.noise_std, 0.0, seed=2)
    )
    buf = io.BytesIO()
    np.savez_compressed(
        buf, t_s=pre["time"], torque_Nm=pre["input"], theta_rad=pre["position"]
    )
    paths["dynamic"] = atomic_write_bytes(out / "example_presliding.npz", buf.getvalue())

    traj = closed_loop_trajectory(
        plant, SAMPLE_TIME, Instrument(inst.quantization, inst.noise_std,
                                       inst.torque_noise_std, seed=3),
        duration=2.0,
    )
    from scipy.io import savemat

    buf = io.BytesIO()
    savemat(
        buf,
        {
            "t": traj["time"][:, None],
            "theta": traj["position"].astype(np.float32)[:, None],
            "torque": traj["force"].astype(np.float32)[:, None],
        },
        do_compression=True,
    )
    paths["drive"] = atomic_write_bytes(out / "example_drive.mat", buf.getvalue())

    fp = TRUE_FRICTION
    truth = {
        "smcdesign": __version__,
        "description": "true parameters of the example data sets (reduced-order model)",
        "units": {"position": "rad", "velocity": "rad/s", "force": "N·m", "time": "s",
                  "inertia": "kg·m²"},
        "friction": fp.to_dict(),
        "mechanics": mech.to_dict(),
        "inertia": mech.inertia,
        "sample_time": SAMPLE_TIME,
        "instrument": {
            "quantization_m": inst.quantization, "noise_std_m": inst.noise_std,
            "torque_noise_std_Nm": inst.torque_noise_std, "seeds": [1, 2, 3],
        },
        "drive_truth": {
            "inertia": mech.inertia, "viscous": fp.sigma2,
            "coulomb": 0.5 * (fp.fc + fp.fc_negative),
            "offset": 0.5 * (fp.fc - fp.fc_negative),
        },
        "files": {
            "example_static_map.csv": {"velocity": "velocity_rad_s", "force": "torque_Nm"},
            "example_presliding.npz": {"time": "t_s", "input": "torque_Nm",
                                       "position": "theta_rad"},
            "example_drive.mat": {"time": "t", "position": "theta", "force": "torque"},
        },
    }
    paths["truth"] = atomic_write_text(
        out / "example_truth.json", json.dumps(truth, indent=2) + "\n"
    )
    return paths


if __name__ == "__main__":  # pragma: no cover
    for name, path in make_all().items():
        print(f"{name}: {path} ({path.stat().st_size / 1024:.1f} kB)")
