"""Benchmark: the closed-loop engine (ClosedLoop.run) against what a user would otherwise write.

The loop: the bundled rig's true two-mass plant, the causal variable-gain SMC with its
Kalman front end, the rig's instruments (quantization, noise, one-sample delay, ±10 V DAC), a
1 µm 2 Hz sine at 5 kHz. Three implementations, timed in ONE process, interleaved (engine,
scipy, python-control, engine on CasADi's VM; repeated, medians), in CPU time
(``time.process_time``: the machine is shared):

* engine:  ``ClosedLoop(jit=True).run`` — the run as one C function (the loop step's parts
  and a C driver loop, :mod:`smcdesign.sim.cdriver`, on-disk cache; the first call pays the
  compiler once per install), plant by RK4 substeps from the speed rule with refinement at
  reversals; the C call alone is timed too (the rest is the Python around it);
* scipy:   a Python loop per sample — quantized noisy measurement, ``controller.step``, delay
  and DAC clip, then ``solve_ivp`` (RK45, restarted every sample: the input is
  discontinuous there) over the sample with ``plant.dynamics``;
* python-control: the same loop as a discrete-time ``nlsys`` interconnect (plant ZOH update
  = the engine's own plant step evaluated per sample, so its accuracy is the engine's;
  DAC/delay; controller with the sensor), run by ``input_output_response``.

The slow ones run a shorter horizon (``--scipy-duration``, ``--control-duration``); all rates
are CPU seconds per simulated second.

Accuracy (equal accuracy is the point of the ratios): the applied torque sequence of the
engine's run is replayed open loop by DOP853 at rtol 1e-12 (the reference) and by RK45 at
the scipy loop's tolerances; printed: the maximum slide-position error of the engine's *own*
closed-loop trajectory and of the RK45 replay against the reference over
``--accuracy-duration``; and the largest difference between the python-control loop and the
engine (same arithmetic: rounding only).

The last lines are the targets, ``target: realtime_factor = NUMBER x (goal >= 300)`` and
``target: vs_scipy_loop = NUMBER x (goal >= 1000)``.

Run:  python benchmarks/bench_closed_loop.py [--duration 1.0] [--repeat 3]
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from smcdesign.rig import Testbed
from smcdesign.sim import ClosedLoop
from smcdesign.sim.integrators import refined_step
from smcdesign.sim.references import Sine

#: State scales of the two-mass plant [θ rad, ω rad/s, x1 m, v1 m/s, x2 m, v2 m/s, z rad,
#: (τ s)] for a 1 µm motion (θ = x/l_p ~ 1e-3 rad); absolute tolerances are relative to these.
SCALE = np.array([1e-3, 1e-2, 1e-6, 1e-5, 1e-6, 1e-5, 1e-3, 1.0])
RK45_RTOL = 1e-8
REF_RTOL = 1e-12


def _atol(nx: int, factor: float) -> np.ndarray:
    return factor * SCALE[:nx]


def scipy_closed_loop(loop: ClosedLoop, reference: Any, n: int, seed: int) -> dict[str, Any]:
    """The loop of :mod:`smcdesign.sim.closedloop`, sample by sample, plant by solve_ivp."""
    plant, ctrl, ins, T = loop.plant, loop.controller, loop.instruments, loop.T
    tk = T * np.arange(n)
    ref = np.vstack(reference.evaluate(tk))
    noise = (np.random.default_rng(seed).normal(0.0, ins.noise_std, n)
             if ins.noise_std > 0 else np.zeros(n))
    x = plant.initial_state()
    xc = ctrl.initial_state(float(plant.output(x)[0]))
    v_pend, q, k_u = 0.0, ins.quantization, plant.actuator_gain
    atol = _atol(plant.nx, RK45_RTOL)
    xs = np.empty((n + 1, plant.nx))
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
        sol = solve_ivp(plant.dynamics, (tk[k], tk[k] + T), x, method="RK45", rtol=RK45_RTOL,
                        atol=atol, args=([k_u * v_app],))
        x = sol.y[:, -1]
        nfev += sol.nfev
        xs[k + 1] = x
    return {"x": xs, "nfev": nfev}


def control_loop(loop: ClosedLoop, reference: Any, n: int, seed: int) -> np.ndarray:
    """The same loop as a python-control discrete ``nlsys`` interconnect; returns y (the
    measured position) per sample."""
    import control as ct

    plant, ctrl, ins, T = loop.plant, loop.controller, loop.instruments, loop.T
    n_sub = loop.run_substeps(reference.evaluate(T * np.arange(n))[1])
    levels = loop.levels_for(n_sub)
    step = refined_step(plant, T, n_sub, levels) if levels is not None else None
    k_u, q, u_max = plant.actuator_gain, ins.quantization, ins.u_max

    def plant_upd(t, x, u, p):
        return np.asarray(step(x, k_u * u[0])).ravel()

    def plant_out(t, x, u, p):
        return [float(plant.h(x)[0])]

    psys = ct.nlsys(plant_upd, plant_out, dt=T, inputs=["v_app"], outputs=["x2"],
                    states=plant.nx, name="plant")
    dac = ct.nlsys(lambda t, x, u, p: [min(u_max, max(-u_max, u[0]))],
                   lambda t, x, u, p: [x[0]], dt=T, inputs=["v_cmd"], outputs=["v_app"],
                   states=1, name="dac")

    def measure(u):
        y = u[0] + u[1]
        return q * np.floor(y / q + 0.5) if q > 0 else y

    def ctrl_upd(t, x, u, p):
        return ctrl.step(x, measure(u), u[2:5])[0]

    def ctrl_out(t, x, u, p):
        return [ctrl.step(x, measure(u), u[2:5])[1]]

    csys = ct.nlsys(ctrl_upd, ctrl_out, dt=T, inputs=["x2", "noise", "r", "rd", "rdd"],
                    outputs=["v_cmd"], states=max(ctrl.nc, 1), name="controller")
    sys = ct.interconnect([psys, dac, csys], inputs=["noise", "r", "rd", "rdd"],
                          outputs=["x2", "v_cmd"])
    tk = T * np.arange(n)
    noise = (np.random.default_rng(seed).normal(0.0, ins.noise_std, n)
             if ins.noise_std > 0 else np.zeros(n))
    U = np.vstack([noise, np.vstack(reference.evaluate(tk))])
    x0 = np.concatenate([plant.initial_state(), [0.0],
                         ctrl.initial_state(float(plant.output(plant.initial_state())[0]))])
    resp = ct.input_output_response(sys, tk, U, x0)
    x2 = np.asarray(resp.outputs)[0]
    return np.asarray(measure(np.vstack([x2, noise])))


def replay(plant: Any, T: float, torque: np.ndarray, method: str, rtol: float,
           atol: np.ndarray) -> np.ndarray:
    """Open-loop integration of a held torque sequence by solve_ivp, restarted per sample."""
    x = plant.initial_state()
    xs = [x]
    for k, u in enumerate(torque):
        sol = solve_ivp(plant.dynamics, (k * T, (k + 1) * T), x, method=method, rtol=rtol,
                        atol=atol, args=([u],))
        x = sol.y[:, -1]
        xs.append(x)
    return np.array(xs)


def _cpu(fn: Any) -> tuple[float, Any]:
    t0 = time.process_time()
    out = fn()
    return time.process_time() - t0, out


def main(argv: list[str] | None = None) -> dict[str, float]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=1.0, help="engine run [s]")
    ap.add_argument("--scipy-duration", type=float, default=0.05, help="scipy loop run [s]")
    ap.add_argument("--control-duration", type=float, default=0.05,
                    help="python-control loop run [s]")
    ap.add_argument("--accuracy-duration", type=float, default=0.2,
                    help="horizon of the DOP853 replay [s]")
    ap.add_argument("--repeat", type=int, default=3, help="interleaved repetitions (median)")
    args = ap.parse_args(argv)

    tb = Testbed.load()
    ref = Sine(1e-6, 2.0)
    seed = tb.instruments.seed
    ctrl = tb.smc()
    loop = ClosedLoop(tb.true_plant(), ctrl, tb.instruments, jit=True)
    vm = ClosedLoop(tb.true_plant(), ctrl, tb.instruments, jit=False)
    T = loop.T
    n = int(round(args.duration / T))
    n_sp = int(round(args.scipy_duration / T))
    n_ct = int(round(args.control_duration / T))

    t_first, res = _cpu(lambda: loop.run(args.duration, ref))  # build (+ compile once)
    vm.run(args.duration, ref)
    n_sub = loop.last_substeps or loop.substeps
    kern = loop.kernel(n_sub)
    compiled = kern is not None
    X0 = np.concatenate([loop.plant.initial_state(), ctrl.initial_state(0.0)
                         if ctrl.nc else np.zeros(1), [0.0]])
    W = np.vstack([np.vstack(ref.evaluate(T * np.arange(n))),
                   np.random.default_rng(seed).normal(0.0, tb.instruments.noise_std, n)])
    P = loop.graph_parameters(n_sub)
    eng, vms, sps, cts, kcs = [], [], [], [], []
    y_ct = None
    for _ in range(args.repeat):  # interleaved: the same load for all of them
        t, res = _cpu(lambda: loop.run(args.duration, ref))
        eng.append(t / args.duration)
        if kern is not None:  # the C call alone (the run's kernel on the same inputs)
            t, _ = _cpu(lambda: kern.run(X0, W, P))
            kcs.append(t / args.duration)
        t, sp = _cpu(lambda: scipy_closed_loop(loop, ref, n_sp, seed))
        sps.append(t / args.scipy_duration)
        t, y_ct = _cpu(lambda: control_loop(loop, ref, n_ct, seed))
        cts.append(t / args.control_duration)
        t, _ = _cpu(lambda: vm.run(args.duration, ref))
        vms.append(t / args.duration)
    r_eng, r_vm, r_sp, r_ct = (statistics.median(v) for v in (eng, vms, sps, cts))
    r_k = statistics.median(kcs) if kcs else float("nan")

    # accuracy ------------------------------------------------------------------------------
    plant = loop.plant
    n_acc = min(n, int(round(args.accuracy_duration / T)))
    u = res.u[:n_acc]
    t0 = time.perf_counter()
    x_ref = replay(plant, T, u, "DOP853", REF_RTOL, _atol(plant.nx, 1e-15))
    t_ref = time.perf_counter() - t0
    x_rk45 = replay(plant, T, u, "RK45", RK45_RTOL, _atol(plant.nx, RK45_RTOL))
    i2 = plant.states.index("x2")
    err_eng = float(np.max(np.abs(res.x[: n_acc + 1, i2] - x_ref[:, i2])))
    err_rk45 = float(np.max(np.abs(x_rk45[:, i2] - x_ref[:, i2])))
    diff_ct = float(np.max(np.abs(np.asarray(y_ct) - res.signals["y"][:n_ct])))

    out = {
        "samples": float(n),
        "substeps": float(loop.last_substeps or 0),
        "engine_cpu_per_s": r_eng,
        "kernel_cpu_per_s": r_k,
        "vm_cpu_per_s": r_vm,
        "scipy_cpu_per_s": r_sp,
        "control_cpu_per_s": r_ct,
        "realtime_factor": 1.0 / r_eng,
        "vs_scipy_loop": r_sp / r_eng,
        "vs_control_loop": r_ct / r_eng,
        "err_engine_nm": err_eng * 1e9,
        "err_rk45_nm": err_rk45 * 1e9,
        "diff_control_nm": diff_ct * 1e9,
        "first_call_s": t_first,
    }
    print(f"closed loop: {plant.name} plant of the bundled rig, VGSMC (causal) + Kalman, "
          f"1 µm 2 Hz sine, {1 / T:.0f} Hz; engine RK4 x {loop.last_substeps} substeps "
          f"(speed rule; worst case {loop.substeps_worst}), refinement levels "
          f"{loop.levels_for(loop.last_substeps)}, step {'compiled to C' if compiled else 'VM'}")
    print(f"CPU time per simulated second, median of {args.repeat} interleaved repetitions:")
    print(f"  engine (C)           : {r_eng * 1e3:10.2f} ms/s  = {1 / r_eng:7.1f} x real time "
          f"(first call incl. build{'/compile' if compiled else ''} {t_first:.2f} s)")
    print(f"    of which the C run : {r_k * 1e3:10.2f} ms/s  = {r_k / n * 1e9 * args.duration:.0f} "
          f"ns per sample; Python around it (reference, noise, checks, result) "
          f"{(r_eng - r_k) * 1e3:.2f} ms/s")
    print(f"  engine (CasADi VM)   : {r_vm * 1e3:10.2f} ms/s  = {1 / r_vm:7.1f} x real time")
    print(f"  python-control nlsys : {r_ct * 1e3:10.0f} ms/s  ({args.control_duration:g} s "
          f"run)  -> engine {r_ct / r_eng:8.0f} x faster")
    print(f"  scipy solve_ivp loop : {r_sp * 1e3:10.0f} ms/s  ({args.scipy_duration:g} s "
          f"run, RK45 rtol {RK45_RTOL:g}, {sp['nfev'] / n_sp:.0f} RHS calls/sample)  -> engine "
          f"{r_sp / r_eng:8.0f} x faster")
    print(f"accuracy over {n_acc * T:g} s, slide position vs a DOP853 rtol {REF_RTOL:g} replay "
          f"of the engine's torque ({t_ref:.0f} s): engine's own trajectory "
          f"{err_eng * 1e9:.2e} nm, RK45 at the scipy loop's tolerance {err_rk45 * 1e9:.2e} nm; "
          f"python-control loop vs engine: max |Δy| {diff_ct * 1e9:.2e} nm (same plant step)")
    print(f"target: realtime_factor = {1 / r_eng:.1f} x (goal >= 300)")
    print(f"target: vs_scipy_loop = {r_sp / r_eng:.0f} x (goal >= 1000)")
    return out


if __name__ == "__main__":
    main()
