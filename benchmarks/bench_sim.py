"""Benchmark: the compiled sampled-data engine against a plain solve_ivp-per-sample loop.

Case: 1 s at 5 kHz (5000 samples) of the reduced-order plant with the testbed-like LuGre set
under a held command voltage V = 0.3 + 0.2 sin(2π·2 t) V, torque = K_u·V (K_u = 0.1 N·m/V):
the screw alternately sticks and slides forward.

Both integrate the same ZOH problem (torque held over each sample). Accuracy is measured
against a tight reference (Radau, rtol = 1e-12, per sample, plain numpy right-hand side).
The solve_ivp baseline uses the same plain-numpy right-hand side and, among a ladder of
methods and tolerances, the fastest configuration whose slide-position error is no larger
than the engine's ("equal accuracy"). Everything runs in this one process; the engine time
is the best of 5 warm runs (the one-off build is printed separately). The engine is run as
users get it (CasADi virtual machine) and, for information, compiled to C (``jit=True``).

Run:  .venv/bin/python benchmarks/bench_sim.py
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from smcdesign.friction import LuGreParams
from smcdesign.plants import BallScrewParams, reduced_order_model
from smcdesign.sim import Simulator

T = 2e-4
N = 5000
FRICTION = dict(
    sigma0=30.0, sigma1=0.04, sigma2=0.004, fc=0.03, fs=0.04, vs=0.02, fc_neg=0.021,
    fs_neg=0.028,
)
MECH = BallScrewParams()
J = MECH.inertia
LEAD = MECH.lead
SCALE = np.array([1e-3, 1.0, 1e-3])  # θ [rad], ω [rad/s], z [rad]: atol = rtol × scale


def rhs(t: float, x: np.ndarray, u: float) -> list[float]:
    """J θ̈ + F = u with LuGre friction (direction-biased), plain numpy/Python."""
    del t
    w, z = x[1], x[2]
    p = FRICTION
    if w >= 0:
        fc, fs = p["fc"], p["fs"]
    else:
        fc, fs = p["fc_neg"], p["fs_neg"]
    g = fc + (fs - fc) * math.exp(-((w / p["vs"]) ** 2))
    dz = w - abs(w) * p["sigma0"] * z / g
    fr = p["sigma0"] * z + p["sigma1"] * dz + p["sigma2"] * w
    return [w, (u - fr) / J, dz]


def solve_ivp_loop(u: np.ndarray, method: str, rtol: float) -> np.ndarray:
    """One solve_ivp call per sample with the torque held; returns θ at the samples."""
    x = np.zeros(3)
    theta = np.empty(u.size + 1)
    theta[0] = 0.0
    atol = rtol * SCALE
    for k, uk in enumerate(u):
        sol = solve_ivp(rhs, (0.0, T), x, method=method, rtol=rtol, atol=atol, args=(uk,))
        x = sol.y[:, -1]
        theta[k + 1] = x[0]
    return theta


def time_engine(build: Any, u: np.ndarray) -> tuple[Any, float, float]:
    """(result, build + first run [s], best of 5 warm runs [s]) of ``build().simulate(u)``."""
    t0 = time.perf_counter()
    sim = build()
    res = sim.simulate(u)
    t_first = time.perf_counter() - t0
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        res = sim.simulate(u)
        times.append(time.perf_counter() - t0)
    return res, t_first, min(times)


def main() -> None:
    t = T * np.arange(N)
    volts = 0.3 + 0.2 * np.sin(2 * np.pi * 2.0 * t)
    u = MECH.k_u * volts

    t0 = time.perf_counter()
    ref = LEAD * solve_ivp_loop(u, "Radau", 1e-12)
    t_ref = time.perf_counter() - t0

    model = reduced_order_model(MECH, LuGreParams(**FRICTION))
    res, t_first, t_engine = time_engine(lambda: Simulator(model, T), u)
    err_engine = float(np.max(np.abs(res.slide_position - ref)))

    print(f"case: reduced-order plant + LuGre, {N} samples at {1 / T:.0f} Hz, "
          "V = 0.3 + 0.2 sin(2π·2t) V, torque = 0.1·V")
    print(f"reference: Radau rtol=1e-12 per sample ({t_ref:.1f} s); slide travel "
          f"{np.max(np.abs(ref)) * 1e6:.0f} µm")
    print(f"engine: {res.substeps} base RK4 substeps (refined near reversals); "
          f"build + first run {t_first * 1e3:.0f} ms; warm {t_engine * 1e3:.2f} ms; "
          f"error {err_engine * 1e9:.3e} nm")
    print("solve_ivp ladder (method, rtol: time, slide-position error):")
    best: tuple[float, str, float, float] | None = None
    for method in ("RK45", "DOP853", "LSODA", "Radau"):
        for rtol in (1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11):
            t0 = time.perf_counter()
            theta = solve_ivp_loop(u, method, rtol)
            dt = time.perf_counter() - t0
            err = float(np.max(np.abs(LEAD * theta - ref)))
            ok = err <= err_engine
            print(f"  {method:6s} {rtol:.0e}: {dt:6.2f} s  {err * 1e9:.3e} nm"
                  f"{'  <= engine error' if ok else ''}")
            if ok:
                t0 = time.perf_counter()
                solve_ivp_loop(u, method, rtol)  # time it twice, keep the faster
                dt = min(dt, time.perf_counter() - t0)
                if best is None or dt < best[0]:
                    best = (dt, method, rtol, err)
                break  # tighter tolerances of this method are only slower
    if best is None:
        print("no solve_ivp configuration reached the engine's accuracy")
        return
    dt, method, rtol, err = best
    print(f"equal accuracy: solve_ivp {method} rtol={rtol:.0e}: {dt:.3f} s, error "
          f"{err * 1e9:.3e} nm; engine {t_engine * 1e3:.2f} ms, error {err_engine * 1e9:.3e} nm")
    print(f"speed-up (warm engine): {dt / t_engine:.0f}x; including the engine's one-off "
          f"build: {dt / t_first:.0f}x")

    # optional: the same engine compiled to C (Simulator(jit=True))
    res_jit, t_compile, t_jit = time_engine(lambda: Simulator(model, T, jit=True), u)
    err_jit = float(np.max(np.abs(res_jit.slide_position - ref)))
    print(f"engine with jit=True: compile + first run {t_compile:.1f} s; "
          f"warm {t_jit * 1e3:.2f} ms; error {err_jit * 1e9:.3e} nm; speed-up {dt / t_jit:.0f}x")


if __name__ == "__main__":
    main()
