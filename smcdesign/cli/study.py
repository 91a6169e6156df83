"""Sub-commands ``reproduce`` and ``simulate`` (registered by :func:`register`).

::

    smcdesign reproduce --out DIR [--config RIG.toml] [--quick] [--nominal identified|config]
                        [--eta data|config] [--format png|pdf|svg]
    smcdesign simulate  --config RUN.toml --out RUN.csv

The work is done by :func:`smcdesign.study.run.run_study` and
:meth:`smcdesign.rig.testbed.Rig.run`. Before anything runs the outputs are checked
(:func:`smcdesign.cli.check_outputs`): ``simulate --out`` is neither ``--config`` nor the
bundled configuration every config falls back to, and its folder exists; ``reproduce --out``
is a folder (created if missing, its parent must exist), not an existing file, and none of
the files it writes is the configuration it reads.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from smcdesign.cli import (
    OUT_FOLDER_NOTE,
    add_output_options,
    check_outputs,
    description,
    refuse_overwriting_inputs,
    summary,
)

__all__ = ["register"]


def _cmd_reproduce(args: argparse.Namespace) -> int:
    """``smcdesign reproduce``: the paper's Section 4 on the virtual testbed, into ``--out``."""
    from smcdesign.config import default_config_path
    from smcdesign.rig.testbed import Testbed
    from smcdesign.study.run import run_study

    out = Path(args.out)
    inputs = [("--config", args.config), ("the bundled configuration", default_config_path())]
    check_outputs([("--out", out)], inputs, folders=("--out",))
    # the files reproduce writes into --out must not be the configuration either
    written = [("--out", out / "report.md"), ("--out", out / "metrics.json")]
    refuse_overwriting_inputs(written, inputs)
    if args.config is not None:
        cfg = Path(args.config).resolve()
        for sub in ("figures", "identification", "calibration"):
            if (out / sub).resolve() in cfg.parents:
                raise ValueError(f"--out {str(out)!r} would overwrite an input (--config "
                                 f"{str(args.config)!r} is inside {str(out / sub)!r}, "
                                 "which reproduce writes)")
    tb = Testbed.load(args.config) if args.config else None
    res = run_study(args.out, testbed=tb, quick=args.quick, nominal=args.nominal,
                    fig_format=args.format, progress=not args.quiet, eta=args.eta)
    n_yes = sum(c["reproduced"] == "yes" for c in res.claims)
    summary(args, f"wrote {Path(args.out) / 'report.md'}: {n_yes}/{len(res.claims)} claims "
                  "reproduced")
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    """``smcdesign simulate``: one closed-loop run from ``--config``, one CSV row per sample."""
    from smcdesign.config import default_config_path, load_config
    from smcdesign.rig.testbed import Rig
    from smcdesign.sim.metrics import rms_error

    check_outputs([("--out", args.out)],
                  [("--config", args.config), ("the bundled configuration",
                                               default_config_path())])
    res = Rig(load_config(args.config)).run()
    res.to_csv(args.out)
    s = res.signals
    rms = rms_error(res.t[:-1], s["r"], s["y"])
    from smcdesign._core.io import json_safe

    summary(args, json.dumps(json_safe({"out": str(args.out), "samples": int(res.u.size),
                                        "rms_error_nm": 1e9 * rms}), allow_nan=False))
    return 0


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``reproduce`` and ``simulate`` sub-commands."""
    p = sub.add_parser("reproduce", help="run the paper's Section 4 on the virtual testbed",
                       description=description(_cmd_reproduce))
    add_output_options(p, type=Path, metavar="DIR",
                       out_help="output folder (created if missing; its parent folder must "
                       "exist; not an existing file): report.md, metrics.json (SI units; "
                       "errors in nm, commands in V), figures/, identification/")
    p.add_argument("--config", type=Path, default=None, metavar="RIG.toml",
                   help="configuration TOML of a ball-screw rig (default: the bundled paper rig)")
    p.add_argument("--testbed", dest="config", type=Path, help=argparse.SUPPRESS)  # former name
    p.add_argument("--quick", action="store_true", help="fewer friction-map points")
    p.add_argument("--nominal", choices=("identified", "config"), default="identified",
                   help="controller model: identified on the rig first (default) or the "
                   "testbed's [nominal] hand estimate")
    p.add_argument("--eta", choices=("data", "config"), default="data",
                   help="η and the conventional K: from a calibration run's measured "
                   "|u - u_m| (default; design.rules.gains_from_data) or [controller] eta "
                   "with K = mean of the variable gain (the paper's rule)")
    p.add_argument("--format", choices=("png", "pdf", "svg"), default="png",
                   help="file format of the figures in figures/ (default: png); the report "
                   "links the files written")
    p.set_defaults(func=_cmd_reproduce)

    s = sub.add_parser("simulate", help="one closed-loop run from a TOML config, to CSV",
                       description=description(_cmd_simulate))
    s.add_argument("--config", required=True, type=Path, metavar="RUN.toml",
                   help="configuration TOML (any plant; omitted tables: the bundled default)")
    add_output_options(s, type=Path, metavar="RUN.csv",
                       out_help="CSV to write, one row per sample: t [s], plant states, "
                       "slide_position [m], friction and torque [N·m], controller signals "
                       f"(r, y [m]; v_cmd, K [V] ...); {OUT_FOLDER_NOTE}")
    s.set_defaults(func=_cmd_simulate)
