"""The ``smcdesign`` command line.

A thin layer over the library, with one convention for every sub-command:

* each module in :data:`COMMAND_MODULES` defines ``register(subparsers)``, and its handlers
  are ``_cmd_<name>(args) -> int``; a handler parses options, calls the library and prints;
* outputs are named by ``--out`` and written atomically (:mod:`smcdesign._core.io`);
  config-driven commands read ``--config``; every command accepts ``--quiet``
  (:func:`add_output_options`, :func:`summary`);
* before any work a handler checks its outputs (:func:`check_outputs`): an output that is
  the same file as one of the command's inputs (also through a symlink or hard link, and
  the bundled configuration every config-driven run reads) is refused, and so is an output
  whose folder does not exist — nothing is created silently;
* errors are mapped to exit statuses in one place, :func:`main` (see :data:`EXIT_STATUS`);
* library warnings raised while a command runs are collected; on success they follow the
  summary on stderr, one line each, deduplicated and capped (:data:`MAX_WARNINGS`); on an
  error only the error line is printed.
"""

from __future__ import annotations

import argparse
import errno
import importlib
import os
import secrets
import sys
import textwrap
import warnings
from collections.abc import Iterable, Sequence
from pathlib import Path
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
    "check_outputs",
    "refuse_overwriting_inputs",
    "write_files",
    "MAX_WARNINGS",
    "OUT_FOLDER_NOTE",
]

#: At most this many warning lines follow a command's summary ("… and N more" after them).
MAX_WARNINGS = 5

#: What the ``--out`` help of a command checked by :func:`check_outputs` says.
OUT_FOLDER_NOTE = "its folder must exist; never one of the command's inputs"

#: Modules that define ``register(subparsers)``: one per group of commands.
COMMAND_MODULES = (
    "smcdesign.cli.identify",
    "smcdesign.cli.study",
    "smcdesign.cli.design",
    "smcdesign.cli.montecarlo",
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
) + "\n  any other failure is a bug in smcdesign and ends with a Python traceback" + (
    "\n\noutputs:\n" + textwrap.fill(
        "identify, reproduce, simulate, analyze, gains and montecarlo refuse (exit 2, "
        "before anything "
        "runs) an output that is one of the command's inputs (also through a symlink, and "
        "the bundled configuration the run reads) and an output whose folder does not "
        "exist (missing folders are not created; reproduce creates its output folder "
        "itself, not its parent). Files are written atomically, once everything is "
        "computed. Library warnings follow the summary on stderr, one line each, at most "
        f"{MAX_WARNINGS} (then '… and N more').",
        width=78, initial_indent="  ", subsequent_indent="  ")
)


def add_output_options(p: argparse.ArgumentParser, *, out_help: str,
                       metavar: str | None = None, **out_options: Any) -> None:
    """Add the required ``--out`` (help ``out_help``) and ``--quiet`` to a sub-command.

    Commands that check their outputs with :func:`check_outputs` say so in ``out_help``
    (:data:`OUT_FOLDER_NOTE`).
    """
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


# ---------------------------------------------------------------------------------------
# outputs: never an input, never in a folder that does not exist, written all or nothing
# ---------------------------------------------------------------------------------------
PathLike = str | os.PathLike[str]


def _same_file(a: PathLike, b: PathLike) -> bool:
    """Whether ``a`` and ``b`` are the same file (symlinks, hard links, ``..`` resolved)."""
    try:
        return os.path.samefile(a, b)
    except OSError:  # one of them does not exist (yet): compare the resolved paths
        # realpath never raises (a symlink loop stays unresolved; Path.resolve raises)
        return os.path.realpath(a) == os.path.realpath(b)


def _check_folder(option: str, path: Path, *, is_folder: bool = False) -> None:
    """The folder that will hold ``path`` exists and is a writable directory.

    With ``is_folder`` the output is a folder itself (created if missing), so its parent is
    checked, and an existing non-directory at ``path`` is refused.
    """
    if is_folder and path.exists() and not path.is_dir():
        raise ValueError(f"{option} {str(path)!r} is an existing file, not a folder")
    if not is_folder and path.is_dir():
        raise ValueError(f"{option} {str(path)!r} is a folder, not a file")
    parent = path.parent
    if not parent.exists():
        raise ValueError(
            f"{option} {str(path)!r}: the folder {str(parent)!r} does not exist (create it "
            "first; smcdesign does not create it)"
        )
    if not parent.is_dir():
        raise FileExistsError(errno.EEXIST, f"{os.strerror(errno.EEXIST)}, not a folder "
                              f"(it cannot hold {option} {path})", str(parent))
    if not os.access(parent, os.W_OK | os.X_OK):
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(parent))


def refuse_overwriting_inputs(outputs: Iterable[tuple[str, PathLike | None]],
                              inputs: Iterable[tuple[str, PathLike | None]]) -> None:
    """Raise ``ValueError`` naming both files if an output is the same file as an input.

    ``outputs`` and ``inputs`` are ``(option, path)`` pairs (``None`` paths are skipped);
    an input's option may be a description such as ``"the bundled configuration"``. The
    same file: :func:`os.path.samefile` (symlinks and hard links), else — when one does
    not exist yet — the resolved paths. Two outputs that are the same file are refused too.
    """
    outs = [(o, Path(p)) for o, p in outputs if p is not None]
    ins = [(o, Path(p)) for o, p in inputs if p is not None]
    for k, (opt, out) in enumerate(outs):
        for iopt, inp in ins:
            if _same_file(out, inp):
                raise ValueError(
                    f"{opt} {str(out)!r} would overwrite an input ({iopt} {str(inp)!r}); "
                    "choose another output"
                )
        for opt2, out2 in outs[:k]:
            if _same_file(out, out2):
                raise ValueError(f"{opt2} {str(out2)!r} and {opt} {str(out)!r} are the same "
                                 "file")


def check_outputs(outputs: Iterable[tuple[str, PathLike | None]],
                  inputs: Iterable[tuple[str, PathLike | None]], *,
                  folders: Iterable[str] = ()) -> None:
    """Refuse, before anything runs, outputs that would destroy an input or need a folder.

    :func:`refuse_overwriting_inputs`, then each output's folder must exist and be
    writable (``ValueError`` / ``OSError``: exit status 2); nothing is created. Outputs
    whose option is in ``folders`` are folders themselves (created later by the command:
    their parent must exist, and they must not be an existing file).
    """
    outs = [(o, Path(p)) for o, p in outputs if p is not None]
    refuse_overwriting_inputs(outs, inputs)
    is_folder = set(folders)
    for opt, out in outs:
        _check_folder(opt, out, is_folder=opt in is_folder)


def write_files(files: Sequence[tuple[PathLike, bytes]]) -> list[Path]:
    """Write several files all or nothing, in order (put the main result last).

    Each is first written completely to a temporary name beside its target
    (:func:`smcdesign._core.io.atomic_write_bytes`, so permissions are those of a plain
    ``open``); only when every one is written are they renamed to their targets. A failure
    while writing leaves no new file and every existing target untouched.
    """
    from smcdesign._core.io import atomic_write_bytes

    staged: list[tuple[Path, Path]] = []
    try:
        for path, data in files:
            target = Path(path)
            tmp = target.with_name(f".{target.name}.{secrets.token_hex(4)}.part")
            staged.append((atomic_write_bytes(tmp, data), target))
    except BaseException:
        for tmp, _target in staged:
            tmp.unlink(missing_ok=True)
        raise
    for k, (tmp, target) in enumerate(staged):
        try:
            os.replace(tmp, target)
        except BaseException:
            for t, _ in staged[k:]:
                t.unlink(missing_ok=True)
            raise
    return [target for _tmp, target in staged]


def _warning_lines(command: str, caught: Sequence[warnings.WarningMessage]) -> list[str]:
    """One line per distinct warning, at most :data:`MAX_WARNINGS`, then "… and N more"."""
    seen: dict[str, None] = {}
    for w in caught:
        text = _first_line(str(w.message)) or w.category.__name__
        seen.setdefault(text, None)
    texts = list(seen)
    lines = [f"smcdesign {command}: warning: {t}" for t in texts[:MAX_WARNINGS]]
    if len(texts) > MAX_WARNINGS:
        more = len(texts) - MAX_WARNINGS
        lines.append(f"smcdesign {command}: … and {more} more warning{'s' * (more > 1)}")
    return lines


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: run one command and return its exit status.

    Exit statuses (:data:`EXIT_STATUS`): 0 success; 2 bad input — the toolbox's own errors
    (:class:`~smcdesign.errors.SmcDesignError`: data, configuration, model, fit, non-finite
    state), ``OSError`` (the message names the file) and ``ValueError`` (parameter
    validation names the field), as well as argparse usage errors; 3 a
    :class:`~smcdesign.errors.SolverError`. Every other exception is a bug and propagates.

    Warnings raised while the command runs (``IdentificationWarning``, numpy's
    ``RuntimeWarning`` ...; not the developers' ``DeprecationWarning``) are collected: after
    a success they are printed on stderr below the summary (:func:`_warning_lines`), after
    an error only the one error line is.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            for category in (DeprecationWarning, PendingDeprecationWarning, ImportWarning):
                warnings.simplefilter("ignore", category)
            status = args.func(args)
    except SolverError as exc:
        print(f"smcdesign {args.command}: solver failed: {error_message(exc)}", file=sys.stderr)
        return 3
    except (SmcDesignError, OSError, ValueError) as exc:
        print(f"smcdesign {args.command}: error: {error_message(exc)}", file=sys.stderr)
        return 2
    for line in _warning_lines(args.command, caught):
        print(line, file=sys.stderr)
    return int(status or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
