"""The ``smcdesign`` command line.

A thin layer over the library, with one convention for every sub-command:

* each module in :data:`COMMAND_MODULES` defines ``register(subparsers)``, and its handlers
  are ``_cmd_<name>(args) -> int``; a handler parses options, calls the library and prints;
* outputs are named by ``--out`` and written atomically (:mod:`smcdesign._core.io`);
  config-driven commands read ``--config``; every command accepts ``--quiet``
  (:func:`add_output_options`, :func:`summary`);
* errors are mapped to exit statuses in one place, :func:`main` (see :data:`EXIT_STATUS`).
"""

from __future__ import annotations

import argparse
import importlib
import sys
import textwrap
from collections.abc import Sequence
from typing import Any

from smcdesign import __version__
from smcdesign.errors import SmcDesignError, SolverError

__all__ = [
    "main",
    "build_parser",
    "COMMAND_MODULES",
    "EXIT_STATUS",
    "add_output_options",
    "summary",
    "description",
    "error_message",
]

#: Modules that define ``register(subparsers)``: one per group of commands.
COMMAND_MODULES = (
    "smcdesign.cli.identify",
    "smcdesign.cli.study",
    "smcdesign.cli.design",
)

#: Exit statuses of :func:`main` (also in ``smcdesign --help``).
EXIT_STATUS = {
    0: "success",
    2: "bad input: usage, option value, configuration, data or parameter error, or a file "
       "that cannot be read or written (one line 'smcdesign COMMAND: error: ...' on stderr)",
    3: "a numerical solver failed (IPOPT, a conic solver, an integrator) on valid input "
       "(one line 'smcdesign COMMAND: solver failed: ...' on stderr)",
}

_EPILOG = "exit status:\n" + "\n".join(
    textwrap.fill(text, width=78, initial_indent=f"  {code}  ", subsequent_indent="     ")
    for code, text in EXIT_STATUS.items()
) + "\n  any other failure is a bug in smcdesign and ends with a Python traceback"


def add_output_options(p: argparse.ArgumentParser, *, out_help: str,
                       metavar: str | None = None, **out_options: Any) -> None:
    """Add the required ``--out`` (help ``out_help``) and ``--quiet`` to a sub-command."""
    p.add_argument("--out", required=True, metavar=metavar, help=out_help, **out_options)
    p.add_argument("--quiet", action="store_true",
                   help="print nothing on stdout (and no progress); errors still go to stderr")


def summary(args: argparse.Namespace, line: str) -> None:
    """Print the command's one-line summary on stdout, unless ``--quiet``."""
    if not getattr(args, "quiet", False):
        print(line)


def description(handler: Any) -> str:
    """The help description of a sub-command: its handler's docstring, without RST quotes."""
    return " ".join((handler.__doc__ or "").replace("``", "").split())


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with all sub-commands."""
    parser = argparse.ArgumentParser(
        prog="smcdesign",
        description="Friction identification, variable-gain sliding mode design,\n"
        "sampled-data simulation and export for precision ball-screw drives.\n"
        "Units are SI throughout (torque N·m, angle rad, time s, slide m, command V).",
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"smcdesign {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def _first_line(text: str) -> str:
    lines = [ln.strip() for ln in text.strip().splitlines() if ln.strip()]
    return lines[0] if lines else ""


def error_message(exc: BaseException) -> str:
    """One line describing ``exc`` (an ``OSError`` names its file and ``strerror``)."""
    if isinstance(exc, OSError) and exc.filename is not None:
        where = str(exc.filename)
        if exc.filename2 is not None:
            where += f" -> {exc.filename2}"
        return f"{where}: {exc.strerror or type(exc).__name__}"
    return _first_line(str(exc)) or type(exc).__name__


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: run one command and return its exit status.

    Exit statuses (:data:`EXIT_STATUS`): 0 success; 2 bad input — the toolbox's own errors
    (:class:`~smcdesign.errors.SmcDesignError`: data, configuration, model, fit, non-finite
    state), ``OSError`` (the message names the file) and ``ValueError`` (parameter
    validation names the field), as well as argparse usage errors; 3 a
    :class:`~smcdesign.errors.SolverError`. Every other exception is a bug and propagates.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        status = args.func(args)
    except SolverError as exc:
        print(f"smcdesign {args.command}: solver failed: {error_message(exc)}", file=sys.stderr)
        return 3
    except (SmcDesignError, OSError, ValueError) as exc:
        print(f"smcdesign {args.command}: error: {error_message(exc)}", file=sys.stderr)
        return 2
    return int(status or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
