"""Sub-commands ``analyze``, ``gains`` and ``codegen`` (registered by :func:`register`).

Each runs on the bundled default study (``smcdesign/data/default.toml``) unless ``--config``
names another; only ``--out`` is required::

    smcdesign analyze --out A.json        # linear analysis + robust certificate (JSON)
    smcdesign gains --out T.csv|T.json|T.h   # gain table over the study grid
    smcdesign codegen --out DIR           # C code of the controller step + harness

The work is done by the library (:func:`smcdesign.analysis.report.analysis_report`,
:func:`smcdesign.design.gain_table`, :func:`smcdesign.export.ccode.study_controller_c`).
A bad configuration raises :class:`~smcdesign.errors.ConfigError` naming the file, table
and key before anything is written (the CLI prints one line and exits with status 2).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from smcdesign.cli import add_output_options, description, summary

__all__ = ["register"]

_GAIN_SUFFIXES = (".csv", ".json", ".h")
_CFG_HELP = "study configuration TOML (default: the bundled smcdesign/data/default.toml)"


def _load(args: argparse.Namespace) -> Any:
    from smcdesign.design import load_study

    return load_study(args.config)


def _cmd_analyze(args: argparse.Namespace) -> int:
    """``smcdesign analyze``: write the analysis report (JSON) to ``--out``."""
    from smcdesign._core.io import atomic_write_text
    from smcdesign.analysis.report import analysis_report, report_summary

    out = Path(args.out)
    if out.suffix.lower() != ".json":
        raise ValueError(f"--out must be a .json file, got {str(out)!r}")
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
    study = _load(args)
    t0 = time.perf_counter()

    def progress(i: int, n: int) -> None:
        if not args.quiet:
            print(f"  row {i}/{n}", file=sys.stderr)

    table = gain_table(study, progress=progress)
    write_gain_table(table, out, prefix=args.prefix)
    summary(args, f"wrote {out}: {len(table.rows)} rows ({time.perf_counter() - t0:.1f} s)")
    return 0


def _cmd_codegen(args: argparse.Namespace) -> int:
    """``smcdesign codegen``: C code of the default design's controller into ``--out``."""
    from smcdesign.export.ccode import study_controller_c

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out must be a directory, got the file {str(out)!r}")
    study = _load(args)
    code = study_controller_c(study, out, name=args.name, with_main=not args.no_main)
    summary(args, f"wrote {', '.join(str(f) for f in code.files())}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``analyze``, ``gains`` and ``codegen`` sub-commands."""
    p = sub.add_parser(
        "analyze", help="linearised analysis and robust certificate (JSON)",
        description=f"{description(_cmd_analyze)} Units: torque N·m, angle rad, time s, "
        "slide m, command V; margins in dB and deg.",
    )
    add_output_options(p, metavar="A.json",
                       out_help="analysis report to write (.json; numbers in SI units)")
    p.add_argument("--config", default=None, metavar="STUDY.toml", help=_CFG_HELP)
    p.set_defaults(func=_cmd_analyze)

    p = sub.add_parser("gains", help="gain table over the study grid (CSV, JSON or C header)",
                       description=description(_cmd_gains))
    add_output_options(p, metavar="TABLE", out_help="gain table to write: .csv, .json or .h "
                       "(columns state their units, e.g. lambda_per_s, eta_V)")
    p.add_argument("--config", default=None, metavar="STUDY.toml", help=_CFG_HELP)
    p.add_argument("--prefix", default="smc_gains",
                   help="C identifier prefix of the header (default smc_gains)")
    p.set_defaults(func=_cmd_gains)

    p = sub.add_parser("codegen", help="C code of the controller step (CasADi) + harness",
                       description=description(_cmd_codegen))
    add_output_options(p, metavar="DIR", out_help="output directory (created if missing); "
                       "the C step takes y in m and returns the command in V")
    p.add_argument("--config", default=None, metavar="STUDY.toml", help=_CFG_HELP)
    p.add_argument("--name", default=None,
                   help="C function name (default: the controller's, e.g. vgsmc_step)")
    p.add_argument("--no-main", action="store_true", help="do not write the test harness")
    p.set_defaults(func=_cmd_codegen)
