"""Result of a dynamic friction fit: :class:`DynamicFrictionResult` (fit JSON, plot).

Imported from :mod:`smcdesign.identification.dynamic` (its public home).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smcdesign.friction.lugre import LuGreParams
from smcdesign.identification._common import VERSION, new_figure, save_or_return, write_json
from smcdesign.identification.base import FitResult
from smcdesign.identification.data import MeasuredData

__all__ = ["DynamicFrictionResult"]

FloatArray = NDArray[np.float64]


# ---------------------------------------------------------------------------------------
# result
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class DynamicFrictionResult(FitResult):
    """Result of a dynamic friction fit (maps to the ``dynamic-friction-fit`` JSON).

    Attributes
    ----------
    params : LuGreParams
        Complete LuGre set (static part as given unless freed).
    stderr : dict of str to float
        Standard errors of the free parameters (including propagated static uncertainty).
    stderr_conditional : dict of str to float
        Standard errors conditional on the fixed parameters being exact.
    free : tuple of str
        Names of the estimated parameters.
    inertia : float
        The given inertia [kg·m²].
    time, input, position, predicted : ndarray
        Data [s], [N·m], measured and simulated position [rad].
    residuals : ndarray
        ``position − predicted`` [rad].
    rmse, r2 : float
        Position RMSE [rad] and R².
    n : int
        Number of samples.
    initial_guess : dict
        Starting values of the free parameters.
    iterations : int
        IPOPT iterations.
    solve_time : float
        Wall time of the NLP solve [s].
    drift : float
        Estimated linear drift of the position sensor [rad/s] (0 unless ``drift``);
        included in ``predicted``.
    offset : float
        Position offset removed before solving (the first sample) [rad]; ``predicted``
        includes it.
    units : dict
        Unit labels of ``time``, ``input``, ``position`` (the data's units row, else SI) and
        of the static map's ``velocity`` and ``force``; used by the JSON and :meth:`plot`.
    success : bool
        Whether IPOPT converged: ``Solve_Succeeded``, or (the problem is non-smooth at
        rest) ``Solved_To_Acceptable_Level`` / ``Search_Direction_Becomes_Too_Small`` /
        ``User_Requested_Stop`` by :class:`_StallStop` (objective flat to 1e-7 and
        parameters to 1e-4 over the last 5 iterations), with the shooting gaps below 1e-6. False
        when IPOPT stopped at its iteration limit (``max_iter``; the fit returns the last
        iterate when its trajectory is continuous, and raises otherwise, as for any other
        IPOPT failure) or the simulated positions are not finite.
    message : str
        IPOPT's return status and iteration count, and why the fit is not converged.
    covariance : ndarray or None
        Covariance of the free parameters (order of ``free`` = :attr:`param_names`):
        Gauss-Newton ``s² (JᵀJ)⁻¹`` (initial state marginalised out), plus the propagated
        static uncertainty when static standard errors were given (as ``stderr``).
    """

    params: LuGreParams
    stderr: Mapping[str, float]
    stderr_conditional: Mapping[str, float]
    free: tuple[str, ...]
    inertia: float
    time: FloatArray
    input: FloatArray
    position: FloatArray
    predicted: FloatArray
    residuals: FloatArray
    rmse: float
    r2: float
    n: int
    initial_guess: Mapping[str, float]
    iterations: int
    solve_time: float
    drift: float = 0.0
    offset: float = 0.0
    units: Mapping[str, str] = dataclasses.field(
        default_factory=lambda: {"time": "s", "input": "N·m", "position": "rad",
                                 "velocity": "rad/s", "force": "N·m"}
    )

    KIND = "dynamic-friction-fit"

    def interval(self, name: str, k: float = 3.0) -> tuple[float, float]:
        """``value ± k·stderr`` of a free parameter."""
        val = getattr(self.params, name)
        return (val - k * self.stderr[name], val + k * self.stderr[name])

    def to_dict(self) -> dict[str, Any]:
        """The fit JSON structure (``covariance`` rows/columns in the ``stderr`` key order)."""
        p = self.params
        out: dict[str, Any] = {
            "kind": self.KIND,
            "smcdesign": VERSION,
            "units": dict(self.units),
            "params": {
                "fc": p.fc, "fs": p.fs, "vs": p.vs, "sigma2": p.sigma2, "delta": p.delta,
                "sigma0": p.sigma0, "sigma1": p.sigma1,
            },
        }
        if p.asymmetric:
            out["params_negative"] = {
                "fc": p.fc_negative, "fs": p.fs_negative, "vs": p.vs_negative,
                "sigma2": p.sigma2_negative,
            }
        out["stderr"] = {k: float(v) for k, v in self.stderr.items()}
        out["fit"] = {
            "rmse": self.rmse, "r2": self.r2, "n": self.n, "free": list(self.free),
            "inertia": self.inertia, "iterations": self.iterations,
            "initial_guess": dict(self.initial_guess),
            "drift": self.drift, "offset": self.offset, "solve_time": self.solve_time,
        }
        out.update(self._status_dict())
        return out

    def save(self, path: str | Path) -> Path:
        """Write :meth:`to_dict` as JSON (atomic)."""
        return write_json(path, self.to_dict())

    def plot(self, path: str | Path | None = None) -> Any:
        """Measured and simulated position, input torque and residuals against time."""
        fig, (ax, axu, axr) = new_figure(3, sharex=True)
        un = self.units
        pos, inp = un.get("position", "rad"), un.get("input", un.get("force", "N·m"))
        ax.plot(self.time, self.position, ".", ms=2, label="measured")
        ax.plot(self.time, self.predicted, "-", lw=1, label="model")
        ax.set_ylabel(f"position [{pos}]")
        ax.legend()
        axu.step(self.time, self.input, where="post")
        axu.set_ylabel(f"input [{inp}]")
        axr.plot(self.time, self.residuals, ".", ms=2)
        axr.set_ylabel(f"residual [{pos}]")
        axr.set_xlabel(f"time [{un.get('time', 's')}]")
        ax.set_title(
            f"dynamic fit: σ0={self.params.sigma0:.4g}, σ1={self.params.sigma1:.4g}, "
            f"RMSE {self.rmse:.3g} {pos}"
        )
        for a in (ax, axu, axr):
            a.grid(True, alpha=0.3)
        return save_or_return(fig, path)



def _dynamic_units(data: MeasuredData) -> dict[str, str]:
    """Unit labels of a dynamic fit: the SI defaults, with the data's (a units row) put in;
    ``force`` (the static map's levels) follows the input's unit and ``velocity`` the
    position's per time unit when the file gives them."""
    units = data.unit_labels({"time": "s", "input": "N·m", "position": "rad"})
    return {**units, "velocity": f"{units['position']}/{units['time']}",
            "force": units["input"]}

