"""Gain table: recommended gains and simulated statistics over the study grid.

:func:`gain_table` runs :func:`smcdesign.design.point.design_point` and
:func:`smcdesign.design.point.simulate_design` at every (payload, amplitude, frequency) of
the study grid; :data:`GAIN_COLUMNS` names the columns and their units.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smcdesign import __version__
from smcdesign.design.point import design_point, simulate_design
from smcdesign.design.study import StudyConfig
from smcdesign.sim.references import Sine

__all__ = [
    "DesignWarning",
    "GAIN_COLUMNS",
    "GainRow",
    "GainTable",
    "gain_table",
]

FloatArray = NDArray[np.float64]

#: Columns of the gain table: name -> unit.
GAIN_COLUMNS: dict[str, str] = {
    "payload_kg": "kg",
    "amplitude_m": "m",
    "frequency_hz": "Hz",
    "lambda_per_s": "1/s",
    "phi_rad_per_s": "rad/s",
    "eta_V": "V",
    "K_fixed_V": "V",
    "K_mean_V": "V",
    "K_peak_V": "V",
    "rms_error_nm": "nm",
    "max_error_nm": "nm",
    "gain_margin_db": "dB",
    "phase_margin_deg": "deg",
    "flexure_hz": "Hz",
}


@dataclass(frozen=True)
class GainRow:
    """One operating condition of the gain table (units in :data:`GAIN_COLUMNS`)."""

    payload_kg: float
    amplitude_m: float
    frequency_hz: float
    lambda_per_s: float
    phi_rad_per_s: float
    eta_V: float
    K_fixed_V: float
    K_mean_V: float
    K_peak_V: float
    rms_error_nm: float
    max_error_nm: float
    gain_margin_db: float
    phase_margin_deg: float
    flexure_hz: float

    def to_dict(self) -> dict[str, float]:
        """Plain dict."""
        return {k: float(getattr(self, k)) for k in GAIN_COLUMNS}


@dataclass(frozen=True)
class GainTable:
    """Gain table over (payload, amplitude, frequency), rows in C order of the axes."""

    rows: tuple[GainRow, ...]
    payload_kg: tuple[float, ...]
    amplitude_m: tuple[float, ...]
    frequency_hz: tuple[float, ...]
    metadata: dict[str, Any]

    @property
    def warnings(self) -> tuple[str, ...]:
        """One line per row whose simulated rms tracking error exceeds its target
        (``[grid] error_target_fraction`` of the row's amplitude): a design point that does
        not do its job, e.g. one that sticks."""
        frac = float(self.metadata.get("error_target_fraction", 0.02))
        out = []
        for k, r in enumerate(self.rows):
            target_nm = frac * r.amplitude_m * 1e9
            if not r.rms_error_nm <= target_nm:  # NaN counts as a miss
                out.append(
                    f"row {k} (payload {r.payload_kg:g} kg, amplitude {r.amplitude_m:g} m, "
                    f"{r.frequency_hz:g} Hz): simulated rms error {r.rms_error_nm:.4g} nm "
                    f"exceeds the target {target_nm:.4g} nm ({100 * frac:g} % of the "
                    "amplitude); check this design point before using it"
                )
        return tuple(out)

    def column(self, name: str) -> FloatArray:
        """One column as an array (row order)."""
        if name not in GAIN_COLUMNS:
            raise KeyError(f"no column {name!r}; columns are {list(GAIN_COLUMNS)}")
        return np.array([getattr(r, name) for r in self.rows], float)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict: metadata, units, axes and rows."""
        return {
            "metadata": self.metadata,
            "units": dict(GAIN_COLUMNS),
            "axes": {"payload_kg": list(self.payload_kg),
                     "amplitude_m": list(self.amplitude_m),
                     "frequency_hz": list(self.frequency_hz)},
            "rows": [r.to_dict() for r in self.rows],
            "warnings": list(self.warnings),
        }


def gain_table(study: StudyConfig, *, progress: Any = None) -> GainTable:
    """Recommended gains and simulated statistics over the study grid.

    For each (payload, amplitude, frequency): :func:`design_point` with the sine reference
    of that row, then :func:`simulate_design` for ``grid.t_final`` seconds (statistics from
    ``grid.t_start``). ``progress``: ``True`` for a bar on stderr (when it is a terminal),
    or a callable ``(i, n)`` (:func:`smcdesign._core.progress.track`).
    """
    from smcdesign._core.progress import track

    g = study.grid
    combos = list(itertools.product(g.payload_kg, g.amplitude_m, g.frequency_hz))
    rows = []
    for pl, amp, fq in track(combos, progress, desc="gain table"):
        ref = Sine(amp, fq, mode=g.mode)  # type: ignore[arg-type]
        pt = design_point(study, payload_kg=pl, references=[ref], t_final=g.t_final)
        stats = simulate_design(pt, ref, study, t_final=g.t_final, t_start=g.t_start)
        dl = pt.phi.loops["K_high"]
        m = dl.margins
        rows.append(GainRow(
            payload_kg=pl, amplitude_m=amp, frequency_hz=fq, lambda_per_s=pt.lam.lam,
            phi_rad_per_s=pt.phi.phi, eta_V=pt.eta.eta, K_fixed_V=pt.K_fixed,
            gain_margin_db=math.nan if m is None else m.gain_margin_db,
            phase_margin_deg=math.nan if m is None else m.phase_margin_deg,
            flexure_hz=pt.lam.omega_flex / (2 * math.pi), **stats,
        ))
    meta = {
        "package": "smcdesign",
        "version": __version__,
        "study": study.name,
        "source": study.source,
        "parameter_sha256": study.parameter_hash(),
        "sample_time_s": study.T,
        "gain_law": study.controller.gain,
        "pairing": study.controller.pairing,
        "kalman": study.controller.kalman,
        "t_final_s": g.t_final,
        "t_start_s": g.t_start,
        "reference_mode": g.mode,
        "error_target_fraction": g.error_target_fraction,
        "plant": study.mech.to_dict(),
        "friction_true": study.friction_true.to_dict(),
        "friction_nominal": study.friction_nominal.to_dict(),
        "uncertainty": study.uncertainty.to_dict(),
        "instruments": dataclasses.asdict(study.instruments),
    }
    table = GainTable(rows=tuple(rows), payload_kg=g.payload_kg, amplitude_m=g.amplitude_m,
                      frequency_hz=g.frequency_hz, metadata=meta)
    for line in table.warnings:
        warnings.warn(f"gain table: {line}", DesignWarning, stacklevel=2)
    return table


class DesignWarning(UserWarning):
    """A design point of the gain table does not meet its target (see
    :attr:`GainTable.warnings`)."""
