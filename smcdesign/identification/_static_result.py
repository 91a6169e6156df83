"""Result of a static friction fit: :class:`StaticFrictionResult` (fit JSON, plot, loading).

Imported from :mod:`smcdesign.identification.static` (its public home).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smcdesign.identification._common import (
    VERSION,
    new_figure,
    read_fit_json,
    save_or_return,
    write_json,
)
from smcdesign.identification._static_params import StaticFrictionParams
from smcdesign.identification.base import FitResult

__all__ = ["StaticFrictionResult"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class StaticFrictionResult(FitResult):
    """Result of a static friction fit (maps to the ``static-friction-fit`` JSON).

    Attributes
    ----------
    params : StaticFrictionParams
        Estimated map.
    stderr : dict of str to float
        Standard errors, keys ``fc, fs, vs, sigma2`` (+ ``delta`` if fitted) and, when
        asymmetric, ``fc_neg, fs_neg, vs_neg, sigma2_neg``; same units as the parameters.
    velocity, force : ndarray
        The data [m/s or rad/s], [N or N·m].
    residuals : ndarray
        ``force - F_ss(velocity)``.
    rmse, r2 : float
        Root-mean-square residual [N or N·m] and coefficient of determination.
    n : int
        Number of points.
    robust : bool
        Whether the Huber loss was used.
    units : dict
        Unit labels of velocity and force.
    support : dict or None
        Data support of the fit (JSON ``fit.support``): per side (``map`` or
        ``positive`` / ``negative``) the Stribeck ``shape``, ``vs_edge`` (``"low"``: vs on
        the lowest value the data support, ``"high"``: on the fastest speed, ``""``:
        inside), ``peak_speeds`` (distinct speeds seeing half the term or more),
        ``vs_floor``, the slowest and fastest speed; ``delta`` ``"free"`` or ``"fixed"``;
        ``excluded`` points at unresolved speeds and ``excluded_why``.
    bootstrap : dict or None
        With a bootstrap: ``resamples``, ``used``, ``discarded`` and the reasons
        (``failed``, ``grid_edge``, ``bound``, ``below_data``) and the ``spread`` measure
        (scaled MAD).
    success : bool
        Whether every final cvxpy solve (one per side, at the selected vs) returned
        ``optimal`` and, for a robust fit, the residual-scale iteration settled. False when a
        solver stopped early with ``optimal_inaccurate`` (iteration limit or reduced
        accuracy) or the scale had not settled after its iterations.
    message : str
        The solver, the status of each side's solve, and the reason of a failure.
    covariance : ndarray or None
        In the order of the ``stderr`` keys (:attr:`param_names`): the Gauss-Newton
        covariance ``s² (Jᵀ W J)⁻¹`` of the full nonlinear model (Huber weights when
        robust; ``inf`` where the Jacobian is singular), or with a bootstrap the scaled MAD
        of each parameter combined with the correlation of the used resamples (``None``
        when fewer than two resamples were usable).
    """

    params: StaticFrictionParams
    stderr: Mapping[str, float]
    velocity: FloatArray
    force: FloatArray
    residuals: FloatArray
    rmse: float
    r2: float
    n: int
    robust: bool = False
    units: Mapping[str, str] = dataclasses.field(
        default_factory=lambda: {"velocity": "rad/s", "force": "N·m"}
    )
    bootstrap: Mapping[str, Any] | None = None
    support: Mapping[str, Any] | None = None

    KIND = "static-friction-fit"
    OUTPUT = "force"  # the measured output of the residuals (FitResult.quality)

    def interval(self, name: str, k: float = 3.0) -> tuple[float, float]:
        """``value ± k·stderr`` of a parameter (e.g. ``"fc"``, ``"vs_neg"``)."""
        val = self.params.to_dict()[name]
        s = self.stderr[name]
        return (val - k * s, val + k * s)

    def to_dict(self) -> dict[str, Any]:
        """The fit JSON structure (``covariance`` rows/columns in the ``stderr`` key order)."""
        p = self.params
        out: dict[str, Any] = {
            "kind": self.KIND,
            "smcdesign": VERSION,
            "units": dict(self.units),
            "params": {"fc": p.fc, "fs": p.fs, "vs": p.vs, "sigma2": p.sigma2, "delta": p.delta},
        }
        if p.asymmetric:
            fc, fs, vs, s2 = p.side(True)
            out["params_negative"] = {"fc": fc, "fs": fs, "vs": vs, "sigma2": s2}
        out["stderr"] = {k: float(v) for k, v in self.stderr.items()}
        out["stribeck"] = p.shape()
        if p.asymmetric:
            out["stribeck_negative"] = p.shape(negative=True)
        out["fit"] = {"rmse": self.rmse, "r2": self.r2, "n": self.n, "robust": self.robust}
        if self.support is not None:
            out["fit"]["support"] = dict(self.support)
        if self.bootstrap is not None:
            out["fit"]["bootstrap"] = dict(self.bootstrap)
        out.update(self._status_dict())
        return out

    def save(self, path: str | Path) -> Path:
        """Write :meth:`to_dict` as JSON (atomic)."""
        return write_json(path, self.to_dict())

    @staticmethod
    def load_params(path: str | Path) -> tuple[StaticFrictionParams, dict[str, float]]:
        """Static parameters and their standard errors from a static or dynamic fit file."""
        data = read_fit_json(path, ("static-friction-fit", "dynamic-friction-fit"))
        params = StaticFrictionParams.from_fit_dict(data, str(path))
        raw = data.get("stderr") or {}
        stderr = {}
        if isinstance(raw, Mapping):
            for k, v in raw.items():
                if isinstance(v, (int, float)) and not isinstance(v, bool):
                    stderr[str(k)] = float(v)
        return params, stderr

    def plot(self, path: str | Path | None = None) -> Any:
        """Data, fitted map and residuals against velocity; saved to ``path`` if given.

        Returns the matplotlib ``Figure`` (built without pyplot).
        """
        fig, (ax, axr) = new_figure(2, sharex=True)
        v, f = self.velocity, self.force
        vmin = float(np.min(np.abs(v)))
        vmax = float(np.max(np.abs(v)))
        ax.plot(v, f, "o", ms=4, label="data")
        for sgn, label in ((1.0, "fit"), (-1.0, None)):
            if np.any(np.sign(v) == sgn):
                vv = sgn * np.geomspace(vmin, vmax, 200)
                ax.plot(vv, self.params.steady_state(vv), "-", color="C1", label=label)
        ax.set_xscale("symlog", linthresh=vmin)
        ax.set_ylabel(f"friction [{self.units.get('force', '')}]")
        ax.legend()
        ax.grid(True, alpha=0.3)
        axr.plot(v, self.residuals, "o", ms=3)
        axr.axhline(0.0, color="k", lw=0.8)
        axr.set_xlabel(f"velocity [{self.units.get('velocity', '')}]")
        axr.set_ylabel("residual")
        axr.grid(True, alpha=0.3)
        ax.set_title(f"static friction fit: RMSE {self.rmse:.3g}, R² {self.r2:.5f}, n={self.n}")
        return save_or_return(fig, path)

