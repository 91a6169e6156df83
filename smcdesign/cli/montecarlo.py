"""Sub-command ``montecarlo`` (registered by :func:`register`)::

    smcdesign montecarlo --config C.toml --runs N --out DIR [--scheduler tcp://H:P]
                         [--chunk-size K] [--seed S] [--resume] [--quiet]

N closed-loop runs of the configuration's rig, each on a true plant drawn from its
``[uncertainty]`` box, on Dask (:func:`smcdesign.sim.montecarlo.montecarlo`): a local
cluster of 2 worker processes unless ``--scheduler`` names one. ``DIR`` receives
``chunks/chunk_<k>.npz`` as chunks finish, then ``runs.csv`` and ``summary.json``.
Library errors (a bad configuration, Dask not installed, a scheduler that cannot be
reached) go to the CLI's one error mapping (:func:`smcdesign.cli.main`).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

from smcdesign.cli import OUT_FOLDER_NOTE, add_output_options, check_outputs, description, summary

__all__ = ["register"]

#: Files ``montecarlo`` writes into ``--out`` (none may be the configuration).
_WRITTEN = ("summary.json", "runs.csv", "manifest.json")


def _int_at_least(lo: int) -> Callable[[str], int]:
    """An argparse type: an integer >= ``lo``."""
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer >= {lo}, got {text!r}") from None
        if v < lo:
            raise argparse.ArgumentTypeError(f"must be an integer >= {lo}, got {text!r}")
        return v
    return parse


_positive_int = _int_at_least(1)
_seed = _int_at_least(0)


def _cmd_montecarlo(args: argparse.Namespace) -> int:
    """``smcdesign montecarlo``: N runs over the ``[uncertainty]`` box of ``--config`` on
    Dask; per-run metrics to ``--out``/runs.csv, quantiles and failures to
    ``--out``/summary.json."""
    from smcdesign.config import default_config_path
    from smcdesign.sim.montecarlo import montecarlo

    out = Path(args.out)
    inputs = [("--config", args.config), ("the bundled configuration", default_config_path())]
    check_outputs([("--out", out)], inputs, folders=("--out",))
    cfg = Path(args.config).resolve()
    for name in _WRITTEN:
        if (out / name).resolve() == cfg:
            raise ValueError(f"--out {str(out)!r} would overwrite an input (--config "
                             f"{str(args.config)!r} is its {name})")
    if (out / "chunks").resolve() in cfg.parents:
        raise ValueError(f"--out {str(out)!r} would overwrite an input (--config "
                         f"{str(args.config)!r} is inside {str(out / 'chunks')!r})")
    res = montecarlo(args.config, args.runs, out, scheduler=args.scheduler,
                     chunk_size=args.chunk_size, seed=args.seed, resume=args.resume,
                     progress=not args.quiet)
    s = res.summary
    rms = s["metrics"]["rms_error_nm"]
    err = ("rms error median {:.4g} nm, q95 {:.4g} nm".format(rms["median"], rms["q95"])
           if rms["n"] else "no completed run")
    resumed = res.chunks - res.chunks_run
    summary(args, f"wrote {out / 'summary.json'}: {s['runs']} runs, {s['failed']} failed "
                  f"({res.chunks_run} chunks computed, {resumed} resumed, "
                  f"{res.wall_time_s:.1f} s); {err}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``montecarlo`` sub-command."""
    p = sub.add_parser("montecarlo", help="Monte Carlo over the [uncertainty] box, on Dask",
                       description=description(_cmd_montecarlo))
    p.add_argument("--config", required=True, type=Path, metavar="C.toml",
                   help="configuration TOML: rig, controller, reference, duration of a run "
                   "and the [uncertainty] box (omitted tables: the bundled default)")
    p.add_argument("--runs", required=True, type=_positive_int, metavar="N",
                   help="number of runs")
    add_output_options(p, type=Path, metavar="DIR",
                       out_help="output folder, created if missing: chunks/chunk_<k>.npz "
                       "as they finish, then runs.csv (one row "
                       "per run: drawn values, errors in nm, commands in V) and summary.json "
                       f"(quantiles, failures); {OUT_FOLDER_NOTE}")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="address of a running Dask scheduler (default: a local cluster of 2 "
                   "worker processes for this command)")
    p.add_argument("--chunk-size", type=_positive_int, default=20, metavar="K",
                   help="runs per task and per chunk file (default 20)")
    p.add_argument("--seed", type=_seed, default=None, metavar="S",
                   help="root seed of the draws (default: the configuration's seed)")
    p.add_argument("--resume", action="store_true",
                   help="keep the chunk files of the same run already in --out and compute "
                   "only the missing ones")
    p.set_defaults(func=_cmd_montecarlo)
