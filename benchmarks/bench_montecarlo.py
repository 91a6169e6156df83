"""Benchmark: Monte Carlo throughput on 2 local Dask workers (smcdesign.sim.montecarlo).

Each run is 1 s (5000 samples) of the bundled configuration's loop — the paper's two-mass
ball screw with direction-biased LuGre friction, the causal variable-gain SMC with its
Kalman front end, the rig's instruments, a 1 µm 2 Hz sine — on a true plant drawn from the
``[uncertainty]`` box (inertia factor, σ0 and the static friction fields), each with its own
noise seed. For N = 10², 10³ (and 10⁴ with ``--full``) one :func:`montecarlo` call is timed
end to end, as the CLI runs it: start of a local cluster of 2 worker processes (one thread
each), the workers' imports and controller build, the runs, the chunk files, runs.csv and
summary.json. Printed per N: wall time, runs/s, CPU per run in the workers, and peak
resident memory of the driver and of the largest worker (``resource.getrusage``).

With ``--config STUDY.toml`` another configuration is run (e.g. one whose ``[rig.effects]``
are 0, so that the true friction is plain LuGre); the header says whether the rig's plant
has a parametric form — one compiled loop step for every draw — or is baked per draw (run
on CasADi's virtual machine: no compiler run per draw).

The last line is the target, ``target: montecarlo_1e4_wall = NUMBER s (goal <= 60)``: the
measured wall time of N = 10⁴ with ``--full``, otherwise extrapolated linearly from the
largest N run (said on the line before).

Run:  python benchmarks/bench_montecarlo.py [--full] [--chunk-size 20] [--config STUDY.toml]
"""

from __future__ import annotations

import argparse
import resource
import sys
import tempfile
import time
from pathlib import Path

from smcdesign.sim.montecarlo import montecarlo

TARGET_RUNS = 10_000
GOAL_S = 60.0


def _maxrss_mb(who: int) -> float:
    """Peak resident set size [MB] (ru_maxrss is in kB on Linux, bytes on macOS)."""
    rss = resource.getrusage(who).ru_maxrss
    return rss / (1024.0**2 if sys.platform == "darwin" else 1024.0)


def _children_cpu() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def bench(n: int, chunk_size: int, seed: int, config: str | None) -> dict[str, float]:
    """One timed Monte Carlo of ``n`` runs in a temporary folder."""
    cpu0 = _children_cpu()
    with tempfile.TemporaryDirectory(prefix="bench-mc-") as tmp:
        t0 = time.perf_counter()
        res = montecarlo(config, n, Path(tmp) / "mc", chunk_size=chunk_size, seed=seed)
        wall = time.perf_counter() - t0
    cpu = _children_cpu() - cpu0  # the worker processes, reaped when the cluster closed
    return {"n": n, "wall": wall, "rate": n / wall, "cpu_per_run": cpu / n,
            "failed": res.failed,
            "rms_median": res.summary["metrics"]["rms_error_nm"]["median"],
            "driver_mb": _maxrss_mb(resource.RUSAGE_SELF),
            "worker_mb": _maxrss_mb(resource.RUSAGE_CHILDREN)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--full", action="store_true", help="also run N = 10^4")
    ap.add_argument("--chunk-size", type=int, default=20, help="runs per chunk (default 20)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--config", default=None, help="configuration (default: the bundled one)")
    args = ap.parse_args(argv)
    sizes = [100, 1_000] + ([TARGET_RUNS] if args.full else [])
    from smcdesign.config import load_config
    from smcdesign.sim.parametric import loop_plant

    cfg = load_config(args.config) if args.config else load_config()
    par = loop_plant(cfg.plant).parametric
    print(f"Monte Carlo of {args.config or 'the bundled configuration'}: {cfg.duration:g} s "
          f"runs ({round(cfg.duration / cfg.sample_time)} samples), drawn inertia and "
          f"friction, 2 local workers x 1 thread, chunk size {args.chunk_size}; true friction "
          f"{type(cfg.plant.friction).__name__}: "
          + ("parametric, one compiled loop step for all draws" if par else
             "no parametric form, one baked graph per draw (CasADi VM)"))
    print(f"{'N':>7} {'wall [s]':>10} {'runs/s':>8} {'CPU/run [s]':>12} {'failed':>7} "
          f"{'rms med [nm]':>13} {'driver MB':>10} {'worker MB':>10}")
    rows = []
    for n in sizes:
        r = bench(n, args.chunk_size, args.seed, args.config)
        rows.append(r)
        print(f"{n:>7d} {r['wall']:>10.1f} {r['rate']:>8.2f} {r['cpu_per_run']:>12.3f} "
              f"{r['failed']:>7d} {r['rms_median']:>13.3f} {r['driver_mb']:>10.0f} "
              f"{r['worker_mb']:>10.0f}", flush=True)
    last = rows[-1]
    if last["n"] == TARGET_RUNS:
        wall = last["wall"]
        print(f"N = {TARGET_RUNS} measured (--full)")
    else:
        wall = last["wall"] * TARGET_RUNS / last["n"]
        print(f"N = {TARGET_RUNS} not run (no --full): extrapolated linearly from N = "
              f"{last['n']} ({last['wall']:.1f} s x {TARGET_RUNS // last['n']})")
    print(f"target: montecarlo_1e4_wall = {wall:.1f} s (goal <= {GOAL_S:.0f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
