"""Benchmark: the compiled closed loop (ClosedLoop.run) against the same loop in scipy.

The loop: the testbed's true two-mass plant, the causal variable-gain SMC with its Kalman
front end, the rig's instruments (1.24 nm quantization, 0.5 nm noise, one-sample delay,
±10 V DAC), a 1 µm 2 Hz sine, 1 s at 5 kHz.

* engine: ``ClosedLoop.run`` (one CasADi ``mapaccum``; plant by substepped RK4);
* scipy:  a Python loop per sample — quantized noisy measurement, ``controller.step``
  (numeric), delay and DAC clip, then ``solve_ivp`` over the sample with the held torque
  and ``plant.dynamics`` as right-hand side (RK45, restarted every sample since the input
  is discontinuous there).

Accuracy is measured on a replay (the closed loop's switching makes trajectories of two
different integrators drift apart by whole quantization counts, which says nothing about
either): the engine's applied-torque sequence is integrated open loop by the engine's RK4
step, by RK45 at the benchmark tolerances, and by DOP853 at rtol 1e-12 as the reference;
the maximum slide-position error of each is printed. RK45's tolerances were chosen so its
error is of the same order as the engine's.

Run:  python benchmarks/bench_closed_loop.py [--duration 1.0] [--repeat 5]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from scipy.integrate import solve_ivp

from smcdesign.rig import Testbed
from smcdesign.sim import Simulator
from smcdesign.sim.references import Sine

#: State scales of the two-mass plant [θ rad, ω rad/s, x1 m, v1 m/s, x2 m, v2 m/s, z rad]
#: for a 1 µm motion (θ = x/l_p ~ 1e-3 rad); absolute tolerances are relative to these.
SCALE = np.array([1e-3, 1e-2, 1e-6, 1e-5, 1e-6, 1e-5, 1e-3])
RK45_RTOL = 1e-8
RK45_ATOL = 1e-8 * SCALE
REF_RTOL = 1e-12
REF_ATOL = 1e-15 * SCALE


def scipy_closed_loop(loop, reference, n: int, seed: int, method: str = "RK45",
                      rtol: float = RK45_RTOL, atol=RK45_ATOL) -> dict[str, np.ndarray]:
    """The loop of :mod:`smcdesign.sim.closedloop`, sample by sample, plant by solve_ivp."""
    plant, ctrl, ins, T = loop.plant, loop.controller, loop.instruments, loop.T
    tk = T * np.arange(n)
    ref = np.vstack(reference.evaluate(tk))
    noise = (np.random.default_rng(seed).normal(0.0, ins.noise_std, n)
             if ins.noise_std > 0 else np.zeros(n))
    x = plant.initial_state()
    xc = ctrl.initial_state(float(plant.output(x)[0]))
    v_pend, q, k_u = 0.0, ins.quantization, plant.mech.k_u
    xs, vs = np.empty((n + 1, plant.nx)), np.empty(n)
    xs[0] = x
    nfev = 0
    for k in range(n):
        y = float(plant.output(x)[0]) + noise[k]
        if q > 0:
            y = q * np.floor(y / q + 0.5)
        xc, v, _ = ctrl.step(xc, y, ref[:, k])
        v = min(ins.u_max, max(-ins.u_max, v))
        v_app = v_pend if ins.delay == 1 else v
        v_pend = v
        sol = solve_ivp(plant.dynamics, (tk[k], tk[k] + T), x, method=method, rtol=rtol,
                        atol=atol, args=([k_u * v_app],))
        x = sol.y[:, -1]
        nfev += sol.nfev
        xs[k + 1] = x
        vs[k] = v
    return {"x": xs, "v_cmd": vs, "nfev": np.array(nfev)}


def replay(plant, T: float, torque: np.ndarray, method: str, rtol: float, atol) -> np.ndarray:
    """Open-loop integration of a held torque sequence by solve_ivp, restarted per sample."""
    x = plant.initial_state()
    xs = [x]
    for k, u in enumerate(torque):
        sol = solve_ivp(plant.dynamics, (k * T, (k + 1) * T), x, method=method, rtol=rtol,
                        atol=atol, args=([u],))
        x = sol.y[:, -1]
        xs.append(x)
    return np.array(xs)


def main(argv: list[str] | None = None) -> dict[str, float]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=1.0, help="simulated time [s]")
    ap.add_argument("--repeat", type=int, default=5, help="engine repetitions (median)")
    args = ap.parse_args(argv)

    tb = Testbed.load()
    ref = Sine(1e-6, 2.0)
    seed = tb.instruments.seed

    # engine ------------------------------------------------------------------------------
    t0 = time.perf_counter()
    loop = tb.closed_loop(tb.smc())
    res = loop.run(args.duration, ref)  # includes building and first evaluation
    t_first = time.perf_counter() - t0
    n = res.u.size
    times = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        res = loop.run(args.duration, ref)
        times.append(time.perf_counter() - t0)
    t_engine = statistics.median(times)

    # scipy loop --------------------------------------------------------------------------
    t0 = time.perf_counter()
    sp = scipy_closed_loop(loop, ref, n, seed)
    t_scipy = time.perf_counter() - t0

    # accuracy on a replay of the engine's torque -----------------------------------------
    plant, T = loop.plant, loop.T
    t0 = time.perf_counter()
    x_ref = replay(plant, T, res.u, "DOP853", REF_RTOL, REF_ATOL)
    t_ref = time.perf_counter() - t0
    x_eng = Simulator(plant, T, substeps=loop.substeps).simulate(res.u).x
    x_rk45 = replay(plant, T, res.u, "RK45", RK45_RTOL, RK45_ATOL)
    i2 = plant.states.index("x2")
    err_eng = float(np.max(np.abs(x_eng[:, i2] - x_ref[:, i2])))
    err_rk45 = float(np.max(np.abs(x_rk45[:, i2] - x_ref[:, i2])))

    # closed-loop comparison --------------------------------------------------------------
    r = res.signals["r"]

    def rms_nm(x2):
        return float(np.sqrt(np.mean((r - x2[:-1]) ** 2)) * 1e9)

    out = {
        "samples": float(n),
        "substeps": float(loop.substeps),
        "engine_first_s": t_first,
        "engine_s": t_engine,
        "scipy_s": t_scipy,
        "ratio": t_scipy / t_engine,
        "ratio_incl_build": t_scipy / t_first,
        "err_engine_nm": err_eng * 1e9,
        "err_rk45_nm": err_rk45 * 1e9,
        "rms_engine_nm": rms_nm(res.slide_position),
        "rms_scipy_nm": rms_nm(sp["x"][:, i2]),
        "max_diff_nm": float(np.max(np.abs(res.slide_position - sp["x"][:, i2])) * 1e9),
    }
    print(f"closed loop: two-mass testbed plant, VGSMC (causal) + Kalman, 1 µm 2 Hz sine, "
          f"{args.duration:g} s = {n} samples at {1 / T:.0f} Hz")
    print(f"engine  ClosedLoop.run   : {t_engine * 1e3:9.1f} ms  (median of {args.repeat}; "
          f"first call incl. build {t_first * 1e3:.1f} ms; RK4 x {loop.substeps} substeps)")
    print(f"scipy   solve_ivp RK45   : {t_scipy * 1e3:9.1f} ms  (rtol {RK45_RTOL:g}, atol "
          f"{RK45_RTOL:g} x state scale; {int(sp['nfev']) / n:.0f} RHS calls/sample)")
    print(f"speed-up                 : {out['ratio']:9.0f} x  "
          f"({out['ratio_incl_build']:.0f} x against the first call)  [target >= 30 x]")
    print(f"slide-position error vs DOP853 rtol {REF_RTOL:g} replay ({t_ref:.0f} s): "
          f"engine {out['err_engine_nm']:.2e} nm, RK45 {out['err_rk45_nm']:.2e} nm")
    print(f"tracking RMS error: engine {out['rms_engine_nm']:.2f} nm, scipy loop "
          f"{out['rms_scipy_nm']:.2f} nm; max |x2 engine − x2 scipy| {out['max_diff_nm']:.2f} "
          f"nm (closed loops with switching and 1.24 nm quantization part by whole counts)")
    return out


if __name__ == "__main__":
    main()
