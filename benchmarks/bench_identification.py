"""Timing of the identification estimators.

* static fit of a 10 000-point friction-velocity map (asymmetric, plain and robust);
* pairs bootstrap (200 resamples) of the bundled 24-point example map;
* dynamic (σ0, σ1) fit on 2 s of 1 kHz (≈ 2 000 samples) and 2 s of 5 kHz presliding data
  (≈ 10 000 samples);
* drive fit on 4 s of 5 kHz closed-loop data.

Times are CPU time of this process (``time.process_time``; IPOPT and numpy run
single-threaded here), so they do not depend on what else the 2-core machine runs. The issue's
goals are printed as ``target: NAME = VALUE s (goal <= GOAL)`` lines.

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


def _timed(label: str, fn, target: tuple[str, float] | None = None):  # type: ignore[no-untyped-def]
    t0 = time.process_time()
    out = fn()
    cpu = time.process_time() - t0
    print(f"{label:<58s} {cpu:8.3f} s CPU")
    if target is not None:
        print(f"target: {target[0]} = {cpu:.3g} s (goal <= {target[1]:g})")
    return out


def _repeated(label: str, fn, target: tuple[str, float], repeats: int):  # type: ignore[no-untyped-def]
    """:func:`_timed` over ``repeats`` runs: the median is the target value (the machine is
    shared: CPU time still varies with the other load), min and max its spread."""
    times = []
    for _ in range(repeats):
        t0 = time.process_time()
        out = fn()
        times.append(time.process_time() - t0)
    med = float(np.median(times))
    print(f"{label:<58s} {med:8.3f} s CPU (median of {repeats}; "
          f"{min(times):.3f}-{max(times):.3f})")
    print(f"target: {target[0]} = {med:.3g} s (goal <= {target[1]:g})")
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
    rob = _repeated("static fit, 10 000 points, asymmetric, robust (Huber)",
                    lambda: StaticFrictionFit(asymmetric=True, robust=True).fit(data),
                    ("static_fit_10k", 0.2), repeats=7)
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
    for ts, name, goal in ((1e-3, "dynamic_fit_2000", 30.0), (T, "dynamic_fit_5khz_2s", 5.0)):
        pre = presliding_experiment(plant, ts, Instrument(seed=0), hold=0.15, ramp_time=0.5)
        print(f"    presliding data: {len(pre)} samples = {len(pre) * ts:.2f} s at "
              f"{1 / ts:.0f} Hz")
        dyn = _timed(f"dynamic fit (sigma0, sigma1), {len(pre)} samples, IPOPT",
                     lambda pre=pre: DynamicFrictionFit(static, plant.mech.inertia).fit(pre),
                     (name, goal))
        r = dyn.result_
        print(f"    sigma0={r.params.sigma0:.5g} sigma1={r.params.sigma1:.5g} "
              f"({r.iterations} iterations, NLP {r.solve_time:.2f} s wall; {r.message})")

    traj = closed_loop_trajectory(plant, T, Instrument(seed=0, torque_noise_std=2e-3),
                                  duration=4.0)
    drv = _timed("drive fit, 4 s at 5 kHz", lambda: DriveFit().fit(traj))
    print(f"    J={drv.params_['inertia']:.5g} ± {drv.stderr_['inertia']:.2g} "
          f"(true {plant.mech.inertia:.5g})")


if __name__ == "__main__":
    main()
