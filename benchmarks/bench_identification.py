"""Timing of the identification estimators.

* static fit of a 10 000-point friction-velocity map (asymmetric, plain and robust);
* pairs bootstrap (200 resamples) of the bundled 24-point example map;
* dynamic (σ0, σ1) fit on 2 s of 5 kHz presliding data (10 000 samples);
* drive fit on 4 s of 5 kHz closed-loop data.

Run: ``python benchmarks/bench_identification.py``.
"""

from __future__ import annotations

import time
import warnings
from importlib import resources

import numpy as np

from smcdesign.friction import LuGreParams
from smcdesign.identification import (
    DriveFit,
    DynamicFrictionFit,
    StaticFrictionFit,
    StaticFrictionParams,
    load_data,
)
from smcdesign.plants import reduced_order_model
from smcdesign.rig.experiments import Instrument, closed_loop_trajectory, presliding_experiment

TRUE = LuGreParams(sigma0=30.0, sigma1=0.04, sigma2=0.004, fc=0.03, fs=0.04, vs=0.02,
                   fc_neg=0.021, fs_neg=0.028)
T = 2e-4


def _timed(label: str, fn):  # type: ignore[no-untyped-def]
    t0 = time.perf_counter()
    out = fn()
    print(f"{label:<58s} {time.perf_counter() - t0:8.3f} s")
    return out


def main() -> None:
    static = StaticFrictionParams.from_lugre(TRUE)
    rng = np.random.default_rng(0)
    a = np.geomspace(2e-3, 5.0, 5000)
    v = np.concatenate([a, -a])
    f = static.steady_state(v) + rng.normal(0.0, 2e-4, v.size)
    data = {"velocity": v, "force": f}
    StaticFrictionFit(asymmetric=True).fit({"velocity": v[::100], "force": f[::100]})  # warm
    fit = _timed("static fit, 10 000 points, asymmetric (least squares)",
                 lambda: StaticFrictionFit(asymmetric=True).fit(data))
    print(f"    fc={fit.params_.fc:.5g} fs={fit.params_.fs:.5g} vs={fit.params_.vs:.4g}")
    rob = _timed("static fit, 10 000 points, asymmetric, robust (Huber)",
                 lambda: StaticFrictionFit(asymmetric=True, robust=True).fit(data))
    print(f"    fc={rob.params_.fc:.5g} fs={rob.params_.fs:.5g} vs={rob.params_.vs:.4g}")

    example = load_data(resources.files("smcdesign") / "data" / "example_static_map.csv",
                        {"velocity": "velocity_rad_s", "force": "torque_Nm"})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        boot = _timed("static bootstrap, 200 resamples, 24-point example map",
                      lambda: StaticFrictionFit(asymmetric=True, bootstrap=200,
                                                random_state=1).fit(example))
    info = boot.bootstrap_info_ or {}
    print(f"    fs_neg={boot.params_.fs_neg:.5g} ± {boot.stderr_['fs_neg']:.2g} "
          f"({info.get('discarded')} of {info.get('resamples')} resamples discarded)")

    plant = reduced_order_model(friction=TRUE)
    pre = presliding_experiment(plant, T, Instrument(seed=0), hold=0.15, ramp_time=0.65)
    print(f"    presliding data: {len(pre)} samples = {len(pre) * T:.2f} s at {1 / T:.0f} Hz")
    dyn = _timed("dynamic fit (sigma0, sigma1), 2 s at 5 kHz, IPOPT",
                 lambda: DynamicFrictionFit(static, plant.mech.inertia).fit(pre))
    r = dyn.result_
    print(f"    sigma0={r.params.sigma0:.5g} sigma1={r.params.sigma1:.5g} "
          f"({r.iterations} iterations, NLP {r.solve_time:.2f} s)")

    traj = closed_loop_trajectory(plant, T, Instrument(seed=0, torque_noise_std=2e-3),
                                  duration=4.0)
    drv = _timed("drive fit, 4 s at 5 kHz", lambda: DriveFit().fit(traj))
    print(f"    J={drv.params_['inertia']:.5g} ± {drv.stderr_['inertia']:.2g} "
          f"(true {plant.mech.inertia:.5g})")


if __name__ == "__main__":
    main()
