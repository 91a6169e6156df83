"""Study configuration: parsing and validation of the study TOML file.

The study configuration (:func:`load_study`, bundled default ``smcdesign/data/default.toml``)
collects the plant, true and nominal friction, instruments, design rules (documented in
:mod:`smcdesign.design.rules`), uncertainty box and the gain-table grid;
:func:`smcdesign.design.point.design_point` applies the rules at one operating condition
and :func:`smcdesign.design.gaintable.gain_table` over the grid (with short ClosedLoop
simulations). :func:`parameter_hash` fingerprints the plant and friction parameters.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, cast

import numpy as np

from smcdesign.design.bounds import _FRICTION_FIELDS, UncertaintySet, _range
from smcdesign.errors import ConfigError
from smcdesign.friction.lugre import LuGreParams
from smcdesign.plants.ballscrew import BallScrewParams
from smcdesign.sim.closedloop import Instruments
from smcdesign.sim.references import Reference, Sine

__all__ = [
    "study_from_config",
    "DesignRules",
    "ControllerConfig",
    "AnalysisConfig",
    "GridConfig",
    "StudyConfig",
    "load_study",
    "DEFAULT_STUDY",
    "parameter_hash",
]

#: Path of the bundled default configuration (the one schema; the paper's rig).
DEFAULT_STUDY = Path(__file__).parent.parent / "data" / "default.toml"


@dataclass(frozen=True)
class DesignRules:
    """Design rules (see module docstring). Units: η_min [V], reach_time [s], φ [rad/s]."""

    k_flex: float = 5.0
    lambda_T_max: float = 0.05
    lam: float | None = None
    eta_min: float = 0.01
    reach_time: float = 0.005
    phi_candidates: tuple[float, ...] = tuple(float(x) for x in np.geomspace(0.02, 2.0, 11))
    gm_min_db: float = 3.0
    pm_min_deg: float = 30.0


@dataclass(frozen=True)
class ControllerConfig:
    """Controller structure: gain law, pairing, estimator, saturation."""

    gain: Literal["fixed", "variable"] = "variable"
    pairing: Literal["causal", "literal"] = "causal"
    kalman: bool = True
    kalman_process_noise: float = 1e-3
    kalman_measurement_noise: float = 1e-9
    kalman_disturbance_noise: float | None = None
    u_max: float = 10.0
    K_max: float | None = None


@dataclass(frozen=True)
class AnalysisConfig:
    """Operating condition and grids of ``smcdesign analyze``."""

    payload_kg: float = 0.0
    reference: Reference = field(default_factory=lambda: Sine(1e-6, 2.0))
    t_final: float = 0.5
    lambda_grid: tuple[float, ...] = (50.0, 100.0, 158.0, 250.0, 400.0)
    phi_grid: tuple[float, ...] = (0.02, 0.05, 0.1, 0.2, 0.5, 1.0)
    certificate_grid: int = 2


@dataclass(frozen=True)
class GridConfig:
    """Operating conditions of the gain table and the simulation length."""

    payload_kg: tuple[float, ...] = (0.0, 5.0)
    amplitude_m: tuple[float, ...] = (1e-6, 5e-6)
    frequency_hz: tuple[float, ...] = (1.0, 2.0)
    mode: str = "sine"
    t_final: float = 0.4
    t_start: float = 0.1
    #: A row whose simulated rms error exceeds this fraction of its amplitude gets a warning.
    error_target_fraction: float = 0.02


@dataclass(frozen=True)
class StudyConfig:
    """A complete study: plant, friction, instruments, design rules, uncertainty, grids."""

    name: str
    source: str
    mech: BallScrewParams
    friction_true: LuGreParams
    friction_nominal: LuGreParams
    instruments: Instruments
    T: float
    controller: ControllerConfig
    design: DesignRules
    uncertainty: UncertaintySet
    analysis: AnalysisConfig
    grid: GridConfig
    plant_true: Any = None
    plant_nominal: Any = None
    hash: str | None = None

    def parameter_hash(self) -> str:
        """sha256 of the rig and nominal tables of the configuration (see
        :meth:`smcdesign.config.Config.parameter_hash`)."""
        if self.hash is not None:
            return self.hash
        return parameter_hash(self.mech, self.friction_true, self.friction_nominal)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of the parsed configuration."""
        return {
            "name": self.name,
            "source": self.source,
            "sample_time_s": self.T,
            "plant": self.mech.to_dict(),
            "friction_true": self.friction_true.to_dict(),
            "friction_nominal": self.friction_nominal.to_dict(),
            "instruments": dataclasses.asdict(self.instruments),
            "controller": dataclasses.asdict(self.controller),
            "design": {k: (list(v) if isinstance(v, tuple) else v)
                       for k, v in dataclasses.asdict(self.design).items()},
            "uncertainty": self.uncertainty.to_dict(),
            "analysis": {
                "payload_kg": self.analysis.payload_kg,
                "reference": self.analysis.reference.to_dict(),
                "t_final": self.analysis.t_final,
                "lambda_grid": list(self.analysis.lambda_grid),
                "phi_grid": list(self.analysis.phi_grid),
                "certificate_grid": self.analysis.certificate_grid,
            },
            "grid": {k: (list(v) if isinstance(v, tuple) else v)
                     for k, v in dataclasses.asdict(self.grid).items()},
        }


def parameter_hash(mech: BallScrewParams, true: LuGreParams, nominal: LuGreParams) -> str:
    """sha256 (hex) of the canonical JSON of the plant, true and nominal friction parameters."""
    blob = json.dumps(
        {"plant": mech.to_dict(), "friction_true": true.to_dict(),
         "friction_nominal": nominal.to_dict()},
        sort_keys=True, separators=(",", ":"),
    )
    return hashlib.sha256(blob.encode("utf-8")).hexdigest()


def load_study(path: str | Path | None = None) -> StudyConfig:
    """The design study of a configuration file (default: the bundled one).

    Reads the one schema (:mod:`smcdesign.config`; a former ``study.toml`` or
    ``testbed.toml`` is translated): the rig's plant is the "true" plant of the gain table's
    simulations, ``[nominal]`` the plant the design uses, ``[controller]`` the controller
    structure (``vgsmc`` or ``smc``), and ``[design]``, ``[uncertainty]``, ``[analysis]``,
    ``[grid]`` as documented in this module.

    Raises
    ------
    ConfigError
        For unreadable TOML, unknown tables or keys, and invalid values; the message names
        the file, the table and the key.
    """
    from smcdesign.config import load_config

    return study_from_config(load_config(path))


def study_from_config(config: Any) -> StudyConfig:
    """The :class:`StudyConfig` of a :class:`~smcdesign.config.Config`."""
    src = config.source
    T = config.sample_time
    instruments = config.instruments
    c = config.controller
    if c["kind"] not in ("vgsmc", "smc"):
        raise ConfigError(f"{src}: [controller] kind: analyze, gains and codegen design a "
                          f"sliding mode controller ('vgsmc' or 'smc'), got {c['kind']!r}")
    dn = c.get("kalman_disturbance_noise", 0.0)
    controller = ControllerConfig(
        gain="variable" if c["kind"] == "vgsmc" else "fixed",
        pairing=cast(Literal["causal", "literal"], c.get("pairing", "causal")),
        kalman=bool(c.get("kalman", True)),
        kalman_process_noise=float(c.get("kalman_process_noise", 1e-3)),
        kalman_measurement_noise=float(c.get("kalman_measurement_noise", 1e-9)),
        kalman_disturbance_noise=None if dn in (None, 0, 0.0) else float(dn),
        u_max=instruments.u_max,
        K_max=c.get("K_max"),
    )

    dt = config.table("design")
    lam_raw = dt.get("lambda", "auto")
    if lam_raw == "auto":
        lam_over = None
    else:
        lam_over = dt.number("lambda", None, "1/s", positive=True)
    d0 = DesignRules()
    rules = DesignRules(
        k_flex=dt.number("k_flex", d0.k_flex, "-", positive=True),
        lambda_T_max=dt.number("lambda_T_max", d0.lambda_T_max, "-", positive=True),
        lam=lam_over,
        eta_min=dt.number("eta_min", d0.eta_min, "V", nonneg=True),
        reach_time=dt.number("reach_time", d0.reach_time, "s", positive=True),
        phi_candidates=dt.numbers("phi_candidates", d0.phi_candidates, "rad/s", positive=True),
        gm_min_db=dt.number("gm_min_db", d0.gm_min_db, "dB"),
        pm_min_deg=dt.number("pm_min_deg", d0.pm_min_deg, "deg"),
    )
    dt.finish()

    ut = config.table("uncertainty")
    ranges: dict[str, tuple[float, float]] = {}
    for k in ut.data:
        if k == "inertia_factor":
            continue
        if k not in _FRICTION_FIELDS:
            continue  # reported by finish()
        try:
            ranges[k] = _range(k, ut.get(k), "friction units")
        except ValueError as exc:
            raise ConfigError(f"{ut.where(k)}: {exc}") from None
    try:
        unc = UncertaintySet(
            inertia_factor=_range("inertia_factor", ut.get("inertia_factor", [1.0, 1.0]),
                                  "-"),
            friction=ranges,
        )
    except ValueError as exc:
        raise ConfigError(f"{ut.where('inertia_factor')}: {exc}") from None
    ut.finish()

    at = config.table("analysis")
    a0 = AnalysisConfig()
    ref_raw = at.get("reference", None)
    if ref_raw is None:
        ref = a0.reference
    else:
        from smcdesign.sim.references import reference_from_dict

        try:
            ref = reference_from_dict(ref_raw)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"{at.where('reference')}: {exc}") from None
    analysis = AnalysisConfig(
        payload_kg=at.number("payload_kg", a0.payload_kg, "kg", nonneg=True),
        reference=ref,
        t_final=at.number("t_final", a0.t_final, "s", positive=True),
        lambda_grid=at.numbers("lambda_grid", a0.lambda_grid, "1/s", positive=True),
        phi_grid=at.numbers("phi_grid", a0.phi_grid, "rad/s", positive=True),
        certificate_grid=at.integer("certificate_grid", a0.certificate_grid, minimum=2),
    )
    at.finish()

    gt = config.table("grid")
    g0 = GridConfig()
    grid = GridConfig(
        payload_kg=gt.numbers("payload_kg", g0.payload_kg, "kg", nonneg=True),
        amplitude_m=gt.numbers("amplitude_m", g0.amplitude_m, "m", positive=True),
        frequency_hz=gt.numbers("frequency_hz", g0.frequency_hz, "Hz", positive=True),
        mode=gt.choice("mode", g0.mode, ("sine", "one_minus_cos")),
        t_final=gt.number("t_final", g0.t_final, "s", positive=True),
        t_start=gt.number("t_start", g0.t_start, "s", nonneg=True),
        error_target_fraction=gt.number("error_target_fraction", g0.error_target_fraction,
                                        "-", positive=True),
    )
    gt.finish()
    if grid.t_start >= grid.t_final:
        raise ConfigError(f"{gt.where('t_start')}: must be < t_final = {grid.t_final!r} s, "
                          f"got {grid.t_start!r}")
    for key in ("payload_kg", "amplitude_m", "frequency_hz"):
        vals = getattr(grid, key)
        if any(b <= a for a, b in zip(vals, vals[1:], strict=False)):
            raise ConfigError(f"{gt.where(key)}: must be strictly increasing, got {list(vals)}")
    return StudyConfig(
        name=config.name, source=src, mech=config.nominal_plant.mech,
        friction_true=config.plant.friction.params,
        friction_nominal=config.nominal_plant.friction.params,
        instruments=instruments, T=T, controller=controller, design=rules, uncertainty=unc,
        analysis=analysis, grid=grid, plant_true=config.plant,
        plant_nominal=config.nominal_plant, hash=config.parameter_hash(),
    )
