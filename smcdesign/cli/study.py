"""Sub-commands ``reproduce`` and ``simulate``."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

__all__ = ["register", "simulate_from_config"]


def _reproduce(args: argparse.Namespace) -> int:
    from smcdesign.rig.testbed import Testbed
    from smcdesign.study.run import run_study

    tb = Testbed.load(args.testbed) if args.testbed else None
    res = run_study(args.out, testbed=tb, quick=args.quick, nominal=args.nominal)
    n_yes = sum(c["reproduced"] == "yes" for c in res.claims)
    print(f"wrote {Path(args.out) / 'report.md'}: {n_yes}/{len(res.claims)} claims reproduced")
    return 0


def simulate_from_config(cfg: dict[str, Any], source: str = "<config>") -> Any:
    """One closed-loop run described by a TOML table (see ``smcdesign simulate --help``)."""
    from smcdesign.errors import ConfigError
    from smcdesign.rig.testbed import Testbed
    from smcdesign.sim.references import reference_from_dict

    known = {"testbed", "controller", "reference", "duration", "seed"}
    unknown = sorted(set(cfg) - known)
    if unknown:
        raise ConfigError(f"{source}: unknown key(s) {', '.join(unknown)}")
    tb = Testbed.load(cfg["testbed"]) if "testbed" in cfg else Testbed.load()
    c = dict(cfg.get("controller", {}))
    kind = c.pop("kind", "vgsmc")
    ctrl: Any
    try:
        if kind == "vgsmc":
            ctrl = tb.smc(gain="variable", **c)
        elif kind == "smc":
            ctrl = tb.smc(gain="fixed", **c)
        elif kind == "pid":
            ctrl = tb.pid(**c)
        else:
            raise ConfigError(
                f"{source}: [controller] kind must be vgsmc, smc or pid, got {kind!r}"
            )
    except TypeError as exc:
        raise ConfigError(f"{source}: [controller]: {exc}") from None
    if "reference" not in cfg:
        raise ConfigError(f"{source}: missing table [reference]")
    try:
        ref = reference_from_dict(cfg["reference"])
    except (ValueError, TypeError, KeyError) as exc:
        raise ConfigError(f"{source}: [reference]: {exc}") from None
    duration = cfg.get("duration", 1.0)
    if not isinstance(duration, (int, float)) or duration <= 0:
        raise ConfigError(f"{source}: duration must be > 0 [s], got {duration!r}")
    return tb.run(ctrl, ref, float(duration), seed=cfg.get("seed"))


def _simulate(args: argparse.Namespace) -> int:
    from smcdesign.rig.testbed import load_toml

    cfg = load_toml(args.config)
    res = simulate_from_config(cfg, str(args.config))
    res.to_csv(args.out)
    s = res.signals
    err = (s["r"] - s["y"]) * 1e9
    print(json.dumps({"out": str(args.out), "samples": int(res.u.size),
                      "rms_error_nm": float((err**2).mean() ** 0.5)}))
    return 0


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the study commands."""
    p = sub.add_parser("reproduce", help="run the paper's Section 4 on the virtual testbed")
    p.add_argument("--out", required=True, type=Path, help="output folder")
    p.add_argument("--testbed", type=Path, default=None, help="testbed TOML (default: bundled)")
    p.add_argument("--quick", action="store_true", help="fewer friction-map points")
    p.add_argument("--nominal", choices=("identified", "config"), default="identified",
                   help="controller model: identified on the rig first (default) or the "
                   "testbed's [nominal] hand estimate")
    p.set_defaults(func=_reproduce)
    s = sub.add_parser("simulate", help="one closed-loop run from a TOML config, to CSV")
    s.add_argument("--config", required=True, type=Path, help="run config TOML")
    s.add_argument("--out", required=True, type=Path, help="CSV output")
    s.set_defaults(func=_simulate)
