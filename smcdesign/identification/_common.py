"""Helpers shared by the estimators: fit-JSON I/O, solver choice, metrics, plotting, warnings.

Covariance, bootstrap and jackknife helpers are in :mod:`smcdesign.identification.uncertainty`.
"""

from __future__ import annotations

import errno
import json
import math
import os
import stat
import sys
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smcdesign import __version__
from smcdesign._core.io import atomic_savefig, atomic_write_text, json_safe
from smcdesign.errors import DataError, SolverError

__all__ = [
    "IdentificationWarning",
    "FitSolverError",
    "missing_file",
    "check_regular_file",
    "read_regular_file",
    "size_text",
    "MAX_FIT_BYTES",
    "pick_solver",
    "write_json",
    "read_fit_json",
    "new_figure",
    "save_or_return",
    "fit_metrics",
    "warn",
    "VERSION",
]

FloatArray = NDArray[np.float64]
VERSION = __version__

#: Largest fit JSON file :func:`read_fit_json` reads (bytes): 16 MiB (a fit file is a few kB).
MAX_FIT_BYTES = 16 << 20


class IdentificationWarning(UserWarning):
    """A fit succeeded but something deserves attention (ill-conditioning, edge of grid...)."""


class FitSolverError(SolverError, FloatingPointError):
    """The solver of a fit (IPOPT, cvxpy) failed: a :class:`~smcdesign.errors.SolverError`.

    Also a ``FloatingPointError``, which these fits raised before ``SolverError`` existed.
    """


def missing_file(path: str | os.PathLike[str], what: str) -> FileNotFoundError:
    """``FileNotFoundError`` with ``filename`` and ``strerror`` set (``no such <what> file``).

    ``str()`` of it is ``[Errno 2] no such <what> file: '<path>'``; the CLI prints
    ``<path>: no such <what> file``.
    """
    return FileNotFoundError(errno.ENOENT, f"no such {what} file", str(path))


def pick_solver(preferred: str | None = None) -> str:
    """An installed cvxpy solver for a small QP/conic problem.

    ``preferred`` is used if installed; otherwise the first of CLARABEL, ECOS, OSQP, SCS
    that is installed (OSQP only handles QPs, which both of our problems are).
    """
    import cvxpy as cp

    installed = cp.installed_solvers()
    if preferred is not None:
        if preferred.upper() not in installed:
            raise ValueError(
                f"solver {preferred!r} is not installed; installed cvxpy solvers: "
                f"{', '.join(installed)}"
            )
        return preferred.upper()
    for name in ("CLARABEL", "ECOS", "OSQP", "SCS"):
        if name in installed:
            return name
    raise SolverError(f"no suitable cvxpy solver installed (have: {', '.join(installed)})")


def fit_metrics(y: FloatArray, residuals: FloatArray) -> dict[str, float]:
    """RMSE, R² and n of a fit."""
    n = int(y.size)
    rss = float(np.sum(residuals**2))
    tss = float(np.sum((y - np.mean(y)) ** 2))
    return {
        "rmse": math.sqrt(rss / n) if n else math.nan,
        "r2": 1.0 - rss / tss if tss > 0 else math.nan,
        "n": n,
    }


def write_json(path: str | Path, payload: Mapping[str, Any]) -> Path:
    """Write a fit dict as JSON atomically (non-finite numbers become ``null``)."""
    text = json.dumps(json_safe(payload), indent=2, allow_nan=False)
    return atomic_write_text(path, text + "\n")


def read_fit_json(
    path: str | Path, kinds: tuple[str, ...], *, max_bytes: int | None = None
) -> dict[str, Any]:
    """Read a fit JSON file and check its ``kind`` is one of ``kinds``.

    The file must be a regular file (a FIFO, device or directory is refused before it is
    opened) of at most ``max_bytes`` (default :data:`MAX_FIT_BYTES`). Every problem — not
    UTF-8, not JSON, nested too deeply, not an object, wrong ``kind``, no ``params`` —
    raises :class:`~smcdesign.errors.DataError` naming the file; a missing file raises
    ``FileNotFoundError`` (see :func:`missing_file`).
    """
    p = Path(path)
    blob = read_regular_file(p, "fit", MAX_FIT_BYTES if max_bytes is None else max_bytes)
    try:
        text = blob.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = blob[: exc.start].count(b"\n") + 1
        raise DataError(
            f"{p}: not a valid JSON fit file (line {line} is not UTF-8 text: {exc.reason})"
        ) from None
    try:
        data = json.loads(text)
    except RecursionError:
        raise DataError(
            f"{p}: not a valid JSON fit file (arrays/objects nested too deeply)"
        ) from None
    except json.JSONDecodeError as exc:
        raise DataError(
            f"{p}: not a valid JSON fit file ({exc.msg} at line {exc.lineno} column "
            f"{exc.colno})"
        ) from None
    except ValueError as exc:  # e.g. an integer literal of more than 4300 digits
        raise DataError(f"{p}: not a valid JSON fit file ({_first_line(exc)})") from None
    if not isinstance(data, dict):
        raise DataError(f"{p}: a fit file must hold a JSON object")
    kind = data.get("kind")
    if kind not in kinds:
        if isinstance(kind, (dict, list)):  # not echoed: it may be huge
            shown = "a JSON object" if isinstance(kind, dict) else "a JSON array"
        else:
            shown = repr(kind)[:80]
        raise DataError(
            f"{p}: kind is {shown}, expected {' or '.join(repr(k) for k in kinds)}"
        )
    if not isinstance(data.get("params"), dict):
        raise DataError(f"{p}: missing 'params' object")
    return data


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def size_text(n: int) -> str:
    """``n`` bytes for messages: ``"3221225472 bytes (3 GiB)"``, ``"12 bytes"``."""
    for unit, k in (("TiB", 40), ("GiB", 30), ("MiB", 20), ("KiB", 10)):
        if n >= 1 << k:
            return f"{n} bytes ({n / (1 << k):.4g} {unit})"
    return f"{n} bytes"


_SPECIAL_KINDS = (
    (stat.S_ISDIR, "a directory"),
    (stat.S_ISFIFO, "a named pipe (FIFO)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def _require_regular(p: Path, mode: int, what: str) -> None:
    if stat.S_ISREG(mode):
        return
    kind = next((name for test, name in _SPECIAL_KINDS if test(mode)), "not a regular file")
    real = os.path.realpath(p)
    via = f" ({real})" if os.path.abspath(p) != real else ""
    raise DataError(f"{p}: is {kind}{via}, not a regular {what} file; refused without reading")


def check_regular_file(path: str | os.PathLike[str], what: str, max_bytes: int) -> None:
    """Refuse, without opening it, anything but a regular file of at most ``max_bytes``.

    ``os.stat`` follows symlinks, so a symlink to ``/dev/zero`` is a character device.
    Raises as :func:`read_regular_file`.
    """
    p = Path(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise missing_file(p, what) from None
    except (OSError, ValueError) as exc:  # ValueError: embedded NUL in the path
        raise DataError(f"{p}: cannot access the {what} file ({_os_reason(exc)})") from None
    _require_regular(p, st.st_mode, what)
    _check_size(p, st.st_size, what, max_bytes)


def read_regular_file(path: str | os.PathLike[str], what: str, max_bytes: int) -> bytes:
    """The bytes of the regular file ``path``, at most ``max_bytes`` of them.

    Special files are refused *before* they are opened for reading (``os.stat`` of the
    path, symlinks followed, must be ``S_ISREG``), so a FIFO without a writer cannot block
    and ``/dev/zero`` cannot be read until memory runs out; the file is then opened
    non-blocking and checked again (``fstat``) in case it was replaced in between. A file
    larger than ``max_bytes`` (by ``stat`` or while reading) is refused.

    Raises ``FileNotFoundError`` (:func:`missing_file`) if there is no such file and
    :class:`~smcdesign.errors.DataError` naming the file for everything else (special
    file, too large, permission denied, I/O error).
    """
    p = Path(path)
    check_regular_file(p, what, max_bytes)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0) \
        | getattr(os, "O_BINARY", 0)
    try:
        fd = os.open(p, flags)
    except FileNotFoundError:
        raise missing_file(p, what) from None
    except OSError as exc:
        raise DataError(f"{p}: cannot open the {what} file ({_os_reason(exc)})") from None
    try:
        st = os.fstat(fd)
        _require_regular(p, st.st_mode, what)
        _check_size(p, st.st_size, what, max_bytes)
        chunks: list[bytes] = []
        total = 0
        while True:
            chunk = os.read(fd, min(1 << 24, max_bytes + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
            if total > max_bytes:  # the file grew while being read
                _check_size(p, total, what, max_bytes)
    except OSError as exc:
        raise DataError(f"{p}: cannot read the {what} file ({_os_reason(exc)})") from None
    finally:
        os.close(fd)
    return b"".join(chunks)


def _check_size(p: Path, size: int, what: str, max_bytes: int) -> None:
    if size > max_bytes:
        raise DataError(
            f"{p}: the {what} file is {size_text(size)}, more than the limit of "
            f"{size_text(max_bytes)}"
        )


def _os_reason(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.strerror:
        return exc.strerror
    return _first_line(exc)


def new_figure(nrows: int, **subplot_options: Any) -> tuple[Any, Any]:
    """A matplotlib Figure (no pyplot, no global state) with ``nrows`` stacked axes."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 2.6 * nrows + 0.6), layout="constrained")
    axes = fig.subplots(nrows, 1, **subplot_options)
    return fig, axes


def save_or_return(fig: Any, path: str | Path | None) -> Any:
    """Save ``fig`` atomically to ``path`` if given; return the figure."""
    if path is not None:
        atomic_savefig(fig, path, dpi=110)
    return fig


def warn(msg: str) -> None:
    """Emit an :class:`IdentificationWarning` attributed to the caller of the estimator.

    The warning points at the first frame outside this package (the user's ``fit(...)``
    call, or the CLI's), however deeply inside the estimator it is raised.
    """
    frame = sys._getframe(1)
    level = 2
    while frame.f_back is not None and _in_package(frame.f_code.co_filename):
        frame = frame.f_back
        level += 1
    warnings.warn(msg, IdentificationWarning, stacklevel=level)


_PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__))


def _in_package(filename: str) -> bool:
    return os.path.dirname(os.path.abspath(filename)) == _PACKAGE_DIR
