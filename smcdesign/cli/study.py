"""Sub-commands ``reproduce`` and ``simulate``."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

__all__ = ["register"]


def _reproduce(args: argparse.Namespace) -> int:
    from smcdesign.rig.testbed import Testbed
    from smcdesign.study.run import run_study

    path = args.config or args.testbed
    tb = Testbed.load(path) if path else None
    res = run_study(args.out, testbed=tb, quick=args.quick, nominal=args.nominal)
    n_yes = sum(c["reproduced"] == "yes" for c in res.claims)
    print(f"wrote {Path(args.out) / 'report.md'}: {n_yes}/{len(res.claims)} claims reproduced")
    return 0


def _simulate(args: argparse.Namespace) -> int:
    from smcdesign.config import load_config
    from smcdesign.rig.testbed import Rig
    from smcdesign.sim.metrics import rms_error

    res = Rig(load_config(args.config)).run()
    res.to_csv(args.out)
    s = res.signals
    rms = rms_error(res.t[:-1], s["r"], s["y"])
    print(json.dumps({"out": str(args.out), "samples": int(res.u.size),
                      "rms_error_nm": 1e9 * rms}))
    return 0


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the study commands."""
    p = sub.add_parser("reproduce", help="run the paper's Section 4 on the virtual testbed")
    p.add_argument("--out", required=True, type=Path, help="output folder")
    p.add_argument("--config", type=Path, default=None,
                   help="configuration TOML of a ball-screw rig (default: the bundled paper rig)")
    p.add_argument("--testbed", type=Path, default=None, help=argparse.SUPPRESS)  # former name
    p.add_argument("--quick", action="store_true", help="fewer friction-map points")
    p.add_argument("--nominal", choices=("identified", "config"), default="identified",
                   help="controller model: identified on the rig first (default) or the "
                   "testbed's [nominal] hand estimate")
    p.set_defaults(func=_reproduce)
    s = sub.add_parser("simulate", help="one closed-loop run from a TOML config, to CSV")
    s.add_argument("--config", required=True, type=Path,
                   help="configuration TOML (any plant; omitted tables: the bundled default)")
    s.add_argument("--out", required=True, type=Path, help="CSV output")
    s.set_defaults(func=_simulate)
