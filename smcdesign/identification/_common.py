"""Helpers shared by the estimators: fit-JSON I/O, solver choice, metrics, plotting, warnings.

Covariance, bootstrap and jackknife helpers are in :mod:`smcdesign.identification.uncertainty`.
"""

from __future__ import annotations

import errno
import json
import math
import os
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


def read_fit_json(path: str | Path, kinds: tuple[str, ...]) -> dict[str, Any]:
    """Read a fit JSON file and check its ``kind`` is one of ``kinds``."""
    p = Path(path)
    if not p.exists():
        raise missing_file(p, "fit")
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DataError(f"{p}: not a valid JSON fit file ({exc})") from None
    if not isinstance(data, dict):
        raise DataError(f"{p}: a fit file must hold a JSON object")
    kind = data.get("kind")
    if kind not in kinds:
        raise DataError(
            f"{p}: kind is {kind!r}, expected {' or '.join(repr(k) for k in kinds)}"
        )
    if not isinstance(data.get("params"), dict):
        raise DataError(f"{p}: missing 'params' object")
    return data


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
