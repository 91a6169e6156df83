"""Helpers shared by the estimators: fit-JSON I/O, covariance, solver choice, plotting."""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smcdesign import __version__
from smcdesign._io import atomic_savefig, atomic_write_text
from smcdesign.errors import DataError

__all__ = [
    "IdentificationWarning",
    "covariance_from_jacobian",
    "pick_solver",
    "write_json",
    "read_fit_json",
    "new_figure",
    "save_or_return",
    "fit_metrics",
    "VERSION",
]

FloatArray = NDArray[np.float64]
VERSION = __version__


class IdentificationWarning(UserWarning):
    """A fit succeeded but something deserves attention (ill-conditioning, edge of grid...)."""


def covariance_from_jacobian(
    jac: FloatArray, residuals: FloatArray, weights: FloatArray | None = None
) -> FloatArray:
    """Gauss-Newton covariance s² (Jᵀ W J)⁻¹ with s² = Σ w r² / (Σ w − p).

    ``jac`` is the Jacobian of the *model* (or residual) with respect to the parameters
    (shape n × p). Singular directions get infinite variance (pseudo-inverse is not used
    so that non-identifiable parameters are not silently reported as well determined).
    """
    n, p = jac.shape
    w = np.ones(n) if weights is None else np.asarray(weights, float)
    dof = float(np.sum(w)) - p
    s2 = float(np.sum(w * residuals**2)) / dof if dof > 0 else math.inf
    # column scaling for a well-conditioned inverse
    colscale = np.sqrt(np.sum(w[:, None] * jac**2, axis=0))
    colscale[colscale == 0] = 1.0
    js = jac / colscale
    info = js.T @ (w[:, None] * js)
    try:
        cond = np.linalg.cond(info)
    except np.linalg.LinAlgError:  # pragma: no cover - defensive
        cond = math.inf
    if not np.isfinite(cond) or cond > 1e14:
        cov = np.full((p, p), math.inf)
        u, sv, vt = np.linalg.svd(info)
        good = sv > sv[0] * 1e-14
        inv = (vt[good].T / sv[good]) @ u[:, good].T
        diag_ok = np.all(np.abs(vt[~good]) < 1e-8, axis=0) if np.any(~good) else np.ones(p, bool)
        for i in np.flatnonzero(diag_ok):
            cov[i, i] = inv[i, i]
        return cov * s2 / np.outer(colscale, colscale)
    return np.linalg.inv(info) * s2 / np.outer(colscale, colscale)


def pick_solver(preferred: str | None = None, *, huber: bool = False) -> str:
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
    del huber
    for name in ("CLARABEL", "ECOS", "OSQP", "SCS"):
        if name in installed:
            return name
    raise ValueError(f"no suitable cvxpy solver installed (have: {', '.join(installed)})")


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


def _clean(obj: Any) -> Any:
    if isinstance(obj, Mapping):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    return obj


def write_json(path: str | Path, payload: Mapping[str, Any]) -> Path:
    """Write a fit dict as JSON atomically (non-finite numbers become ``null``)."""
    text = json.dumps(_clean(payload), indent=2, allow_nan=False)
    return atomic_write_text(path, text + "\n")


def read_fit_json(path: str | Path, kinds: tuple[str, ...]) -> dict[str, Any]:
    """Read a fit JSON file and check its ``kind`` is one of ``kinds``."""
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"{p}: no such fit file")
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


def warn(msg: str, stacklevel: int = 3) -> None:
    """Emit an :class:`IdentificationWarning` at the caller of the estimator.

    ``stacklevel`` 3 is right when called from the estimator's public method itself.
    """
    warnings.warn(msg, IdentificationWarning, stacklevel=stacklevel)
