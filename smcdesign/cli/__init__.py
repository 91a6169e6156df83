"""The ``smcdesign`` command line.

Every sub-command is registered by the module that implements it (``register(subparsers)``),
so this file only wires them together and turns errors into one line on stderr + exit 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from smcdesign import __version__

__all__ = ["main", "build_parser", "COMMAND_MODULES"]

#: Modules that define ``register(subparsers)``: one per group of commands.
COMMAND_MODULES = (
    "smcdesign.cli.identify",
    "smcdesign.cli.study",
    "smcdesign.cli.design",
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with all sub-commands."""
    parser = argparse.ArgumentParser(
        prog="smcdesign",
        description="Friction identification, variable-gain sliding mode design, "
        "sampled-data simulation and export for precision ball-screw drives.",
    )
    parser.add_argument("--version", action="version", version=f"smcdesign {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    import importlib

    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point. Returns the exit status (0 ok, 2 bad input or usage)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        status = args.func(args)
    except (ValueError, KeyError, FileNotFoundError, IsADirectoryError, PermissionError,
            FloatingPointError) as exc:
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        print(f"smcdesign {args.command}: error: {msg}", file=sys.stderr)
        return 2
    return int(status or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
