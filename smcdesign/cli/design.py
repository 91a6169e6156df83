"""Sub-commands ``analyze``, ``gains`` and ``codegen`` (registered by :func:`register`).

Each runs on the bundled default study (``smcdesign/data/default.toml``) unless ``--config``
names another; only ``--out`` is required::

    smcdesign analyze --out A.json        # linear analysis + robust certificate (JSON)
    smcdesign gains --out T.csv|T.json|T.h   # gain table over the study grid
    smcdesign codegen --out DIR           # firmware C of the controller step + harness

The work is done by the library (:func:`smcdesign.analysis.report.analysis_report`,
:func:`smcdesign.design.gain_table`, :mod:`smcdesign.export.firmware`).
A bad configuration raises :class:`~smcdesign.errors.ConfigError` naming the file, table
and key before anything is written (the CLI prints one line and exits with status 2).
``analyze`` and ``gains`` check their output before reading the configuration
(:func:`smcdesign.cli.check_outputs`: not ``--config``, not the bundled configuration every
study falls back to, its folder exists), and ``gains`` its ``--prefix`` (a C identifier).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from smcdesign.cli import (
    OUT_FOLDER_NOTE,
    add_output_options,
    check_outputs,
    description,
    summary,
)

__all__ = ["register"]

_GAIN_SUFFIXES = (".csv", ".json", ".h")
_CFG_HELP = "study configuration TOML (default: the bundled smcdesign/data/default.toml)"


def _load(args: argparse.Namespace) -> Any:
    from smcdesign.design import load_study

    return load_study(args.config)


def _check_out(args: argparse.Namespace) -> None:
    """``--out`` is not an input of the run and its folder exists (before any work)."""
    from smcdesign.config import default_config_path

    check_outputs([("--out", args.out)],
                  [("--config", args.config), ("the bundled configuration",
                                               default_config_path())])


def _cmd_analyze(args: argparse.Namespace) -> int:
    """``smcdesign analyze``: write the analysis report (JSON) to ``--out``."""
    from smcdesign._core.io import atomic_write_text
    from smcdesign.analysis.report import analysis_report, report_summary

    out = Path(args.out)
    if out.suffix.lower() != ".json":
        raise ValueError(f"--out must be a .json file, got {str(out)!r}")
    _check_out(args)
    study = _load(args)
    t0 = time.perf_counter()
    rep = analysis_report(study)
    atomic_write_text(out, json.dumps(rep, indent=2, allow_nan=False) + "\n")
    summary(args, f"wrote {out} ({time.perf_counter() - t0:.1f} s): {report_summary(rep)}")
    return 0


def _cmd_gains(args: argparse.Namespace) -> int:
    """``smcdesign gains``: gain table to ``--out`` (.csv, .json or .h)."""
    from smcdesign.design import gain_table
    from smcdesign.export.tables import write_gain_table

    out = Path(args.out)
    if out.suffix.lower() not in _GAIN_SUFFIXES:
        raise ValueError(
            f"--out must end in {', '.join(_GAIN_SUFFIXES)}, got {str(out)!r}"
        )
    from smcdesign.export._common import _ident

    try:
        _ident(args.prefix)
    except ValueError as exc:
        raise ValueError(f"--prefix: {exc}") from None
    _check_out(args)
    study = _load(args)
    t0 = time.perf_counter()

    # a tqdm bar on stderr when it is a terminal and --quiet is not given
    table = gain_table(study, progress=not args.quiet)
    write_gain_table(table, out, prefix=args.prefix)
    summary(args, f"wrote {out}: {len(table.rows)} rows ({time.perf_counter() - t0:.1f} s)")
    return 0


def _cmd_codegen(args: argparse.Namespace) -> int:
    """``smcdesign codegen``: firmware C of the default design's controller into ``--out``
    (``<name>.h/.c`` with init/reset/step and a params struct, a stdin/stdout harness, a
    JSON manifest; with ``--gain-table`` a gain schedule), written as one set."""
    from smcdesign.export._common import _ident
    from smcdesign.export.firmware import study_firmware
    from smcdesign.export.tables import read_gain_table

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out must be a directory, got the file {str(out)!r}")
    if args.name is not None:
        try:
            _ident(args.name)
        except ValueError as exc:
            raise ValueError(f"--name: {exc}") from None
    if args.resolution is not None and not args.resolution > 0:
        raise ValueError(f"--resolution must be > 0 [m per count], got {args.resolution!r}")
    study = _load(args)
    table = read_gain_table(args.gain_table) if args.gain_table is not None else None
    code = study_firmware(study, out, name=args.name, with_main=not args.no_main,
                          gain_table=table, resolution_m=args.resolution)
    summary(args, f"wrote {out}: {', '.join(f.name for f in code.files())}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``analyze``, ``gains`` and ``codegen`` sub-commands."""
    p = sub.add_parser(
        "analyze", help="linearised analysis and robust certificate (JSON)",
        description=f"{description(_cmd_analyze)} Units: torque N·m, angle rad, time s, "
        "slide m, command V; margins in dB and deg.",
    )
    add_output_options(p, metavar="A.json",
                       out_help="analysis report to write (.json; numbers in SI units); "
                       f"{OUT_FOLDER_NOTE}")
    p.add_argument("--config", default=None, metavar="STUDY.toml", help=_CFG_HELP)
    p.set_defaults(func=_cmd_analyze)

    p = sub.add_parser("gains", help="gain table over the study grid (CSV, JSON or C header)",
                       description=description(_cmd_gains))
    add_output_options(p, metavar="TABLE", out_help="gain table to write: .csv, .json or .h "
                       "(columns state their units, e.g. lambda_per_s, eta_V); "
                       f"{OUT_FOLDER_NOTE}")
    p.add_argument("--config", default=None, metavar="STUDY.toml", help=_CFG_HELP)
    p.add_argument("--prefix", default="smc_gains",
                   help="C identifier prefix of the header (default smc_gains; checked "
                   "before the table is computed)")
    p.set_defaults(func=_cmd_gains)

    p = sub.add_parser("codegen", help="firmware C of the controller (init/reset/step, "
                       "params struct, float32 build) + harness",
                       description=description(_cmd_codegen))
    add_output_options(p, metavar="DIR", out_help="output directory (created if missing, "
                       "replaced as one set); the C step takes the measured position in "
                       "counts and returns the command in V")
    p.add_argument("--config", default=None, metavar="STUDY.toml", help=_CFG_HELP)
    p.add_argument("--name", default=None,
                   help="C identifier prefix of files, types and functions (default: the "
                   "controller's, e.g. vgsmc: vgsmc.h, vgsmc_step)")
    p.add_argument("--no-main", action="store_true", help="do not write the test harness")
    p.add_argument("--gain-table", default=None, metavar="T.json",
                   help="gain table (smcdesign gains --out T.json, same study) to schedule "
                   "lambda, phi, eta, K from: writes <name>_gains.h and <name>_schedule.h")
    p.add_argument("--resolution", default=None, type=float, metavar="M",
                   help="measured position per count [m] (default: the study's "
                   "[rig.instruments] quantization)")
    p.set_defaults(func=_cmd_codegen)
