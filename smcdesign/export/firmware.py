"""Firmware-ready C of the paper's sliding mode controllers (``smcdesign codegen``).

:func:`generate_firmware` writes, for a :class:`~smcdesign.controllers.SlidingModeController`
(fixed or variable gain, causal or literal pairing, first-difference or Kalman estimation,
LuGre friction observer with the exact exponential update, boundary layer, clamp):

* ``<name>.h`` — fixed-width types (``<stdint.h>``), the real type ``<name>_real_t``
  (``double``; ``float`` when compiled with ``-DSMCDESIGN_FLOAT32``), the structs
  ``<name>_params_t`` (every tunable value, with units), ``<name>_state_t``,
  ``<name>_inputs_t`` and ``<name>_outputs_t``, the sample time, units, the design's
  parameter hash and the libm functions the code calls;
* ``<name>.c`` — ``<name>_default_params``, ``<name>_check_params``, ``<name>_init``,
  ``<name>_reset``, ``<name>_set_gains`` and ``<name>_step``. No ``malloc``, no global or
  static variables (the designed values are one ``static const`` struct), libm calls
  ``exp`` and ``fabs`` only (``expf``/``fabsf`` in the float build);
* ``<name>_main.c`` — a stdin/stdout harness (its commands are listed at its top);
* ``<name>.json`` — metadata: files, units, fields, design values, parameter hash;
* with a gain table: ``<name>_gains.h`` (:func:`~smcdesign.export.tables.gain_table_header`)
  and ``<name>_schedule.h`` with ``<name>_schedule(params, payload, amplitude, frequency)``,
  which fills λ, φ, η and K from the table by multilinear interpolation.

The set is written atomically (:func:`~smcdesign.export._common.atomic_write_set`).

**Positions.** The C never forms an absolute position in floating point. The measured slide
position is an integer count of ``params.resolution`` [m] (the encoder or interferometer
count), the reference is whole counts plus a small remainder ``r_frac`` [m]. Every step the
origin is re-based on the latest measurement: the first difference is the integer
difference of counts, the error is ``(r_counts − y_counts)·resolution + r_frac``, and the
Kalman prediction is kept relative to the previous measurement and shifted by the measured
increment (a rigid translation of the model, ``kf_shift``; the export checks that the
filter's model has that invariance). So a float32 build loses nothing at a 50 mm stroke (a
5e-2 m position at 1e-9 m resolution needs 26 bits, float has 24): every number it handles
is an increment, an error or a velocity.

In double the step equals :meth:`SlidingModeController.step` up to rounding (the same
operations in the same order, except that positions are relative), see the tests.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from smcdesign import __version__
from smcdesign._core.io import json_safe
from smcdesign.controllers.base import DiscreteController
from smcdesign.controllers.frontends import KalmanFrontEnd
from smcdesign.controllers.smc import SlidingModeController, SMCParams
from smcdesign.design.gaintable import GainTable
from smcdesign.errors import DataError, ModelError
from smcdesign.export._common import _ident, atomic_write_set
from smcdesign.export.firmware_c import (  # the C text of the generated files
    _LOGS,
    LIBM_FUNCTIONS,
    MAX_STRIBECK_EXPONENT,
    _fields,
    _harness_source,
    _header,
    _kalman_shift,
    _source,
    schedule_header,
)
from smcdesign.export.tables import gain_table_header

__all__ = [
    "FirmwareCode",
    "generate_firmware",
    "study_firmware",
    "firmware_sources",
    "schedule_header",
    "split_position",
    "harness_step_lines",
    "LIBM_FUNCTIONS",
    "MAX_STRIBECK_EXPONENT",
]

FloatArray = NDArray[np.float64]

class FirmwareCode:
    """Paths of a generated firmware controller (see :func:`generate_firmware`)."""

    def __init__(self, directory: Path, name: str, files: dict[str, Path], *, kalman: bool,
                 n_kalman: int, resolution_m: float, schedule: bool):
        self.directory = directory
        self.name = name
        self.paths = files
        self.kalman = kalman
        self.n_kalman = n_kalman
        self.resolution_m = resolution_m
        self.schedule = schedule

    @property
    def header(self) -> Path:
        return self.paths["header"]

    @property
    def source(self) -> Path:
        return self.paths["source"]

    @property
    def harness(self) -> Path | None:
        return self.paths.get("harness")

    @property
    def metadata(self) -> Path:
        return self.paths["metadata"]

    def sources(self) -> list[Path]:
        """C files to compile for the harness program."""
        return [self.source] + ([self.harness] if self.harness else [])

    def files(self) -> list[Path]:
        """Every file of the set."""
        return list(self.paths.values())

    def __repr__(self) -> str:
        return f"FirmwareCode({self.name!r} in {str(self.directory)!r})"


def _check_controller(controller: Any) -> SlidingModeController:
    if isinstance(controller, SMCParams):
        controller = SlidingModeController(controller)
    if not isinstance(controller, SlidingModeController):
        kind = type(controller).__name__
        what = "a DiscreteController" if isinstance(controller, DiscreteController) else kind
        raise ModelError(
            f"firmware export supports the sliding mode controllers (smc, vgsmc); got {what} "
            f"({getattr(controller, 'name', kind)}). smcdesign.export.generate_controller_c "
            "exports any controller step with CasADi"
        )
    return controller


def firmware_sources(
    controller: SlidingModeController | SMCParams,
    *,
    name: str | None = None,
    resolution_m: float,
    parameter_hash: str = "",
    study: str = "?",
    schedule: bool = False,
) -> tuple[dict[str, str], dict[str, Any]]:
    """The C texts (``{"<name>.h": ..., "<name>.c": ..., "<name>_main.c": ...}``) and the
    metadata of the firmware controller; see :func:`generate_firmware`."""
    ctrl = _check_controller(controller)
    nm = _ident(name or ctrl.name)
    res = float(resolution_m)
    if not (math.isfinite(res) and res > 0):
        raise ValueError(f"resolution_m must be > 0 [m per count], got {resolution_m!r}")
    fe = ctrl.front_end
    shift = _kalman_shift(fe) if isinstance(fe, KalmanFrontEnd) else None
    fields = _fields(ctrl.params, res, shift)
    kf = ctrl.params.kalman
    n_kf = kf.nx if (kf is not None and shift is not None) else 0
    kp, kv = (kf.drive_position, kf.drive_velocity) if kf is not None else (0, 0)
    texts = {
        f"{nm}.h": _header(nm, fields, ctrl=ctrl, n_kf=n_kf, kf_pos=kp, kf_vel=kv,
                           parameter_hash=parameter_hash, study=study, resolution_m=res),
        f"{nm}.c": _source(nm, fields, n_kf=n_kf, kf_pos=kp, kf_vel=kv, ctrl=ctrl),
        f"{nm}_main.c": _harness_source(nm, fields, schedule=schedule),
    }
    meta = {
        "package": "smcdesign",
        "version": __version__,
        "name": nm,
        "study": study,
        "parameter_sha256": parameter_hash,
        "sample_time_s": ctrl.params.T,
        "resolution_m_per_count": res,
        "precision": "double; float with -DSMCDESIGN_FLOAT32",
        "libm": [list(x) for x in LIBM_FUNCTIONS],
        "functions": [f"{nm}_{f}" for f in ("default_params", "check_params", "init", "reset",
                                             "set_gains", "step")]
        + ([f"{nm}_schedule"] if schedule else []),
        "params": {fd.name: {"unit": fd.unit, "value": fd.value, "doc": fd.doc}
                   for fd in fields},
        "inputs": {"y_counts": "counts", "r_counts": "counts", "r_frac": "m", "r_dot": "m/s",
                   "r_ddot": "m/s^2"},
        "outputs": {"v": "V", **{f: u for f, u, _ in _LOGS}},
        "estimator": "kalman" if n_kf else "first-difference",
        "kalman_states": list(kf.states) if n_kf and kf is not None else [],
        "design": ctrl.describe(),
    }
    return texts, meta


def _check_table(table: GainTable, parameter_hash: str, T: float) -> None:
    md = table.metadata
    h = md.get("parameter_sha256")
    if parameter_hash and h and h != parameter_hash:
        raise DataError(f"the gain table was computed for parameters {h[:12]}..., the design "
                        f"is {parameter_hash[:12]}...: recompute it (smcdesign gains) for "
                        "this study")
    ts = md.get("sample_time_s")
    if ts is not None and abs(float(ts) - T) > 1e-12 * T:
        raise DataError(f"the gain table is for T = {ts} s, the controller runs at {T} s")


def generate_firmware(
    controller: SlidingModeController | SMCParams,
    directory: str | os.PathLike[str],
    *,
    name: str | None = None,
    resolution_m: float,
    parameter_hash: str = "",
    study: str = "?",
    with_main: bool = True,
    gain_table: GainTable | None = None,
    metadata: dict[str, Any] | None = None,
) -> FirmwareCode:
    """Write the firmware C of a sliding mode controller into ``directory`` (as one set).

    Parameters
    ----------
    controller : SlidingModeController or SMCParams
        Fixed or variable gain, first-difference or Kalman estimation, LuGre friction (or
        none). Other friction models raise :class:`~smcdesign.errors.ModelError` (as does a
        non-integer Stribeck exponent, or another controller family).
    directory : path
        Output directory; created, or replaced as a whole (entries that are not part of the
        set are carried over).
    name : str, optional
        C identifier prefix of files, types and functions (default: the controller's name,
        e.g. ``vgsmc``).
    resolution_m : float
        Measured position per count [m] (the encoder/interferometer resolution); a tunable
        parameter of the C.
    parameter_hash, study : str
        Written into the header and the metadata.
    with_main : bool
        Also write the harness ``<name>_main.c``.
    gain_table : GainTable, optional
        Also write ``<name>_gains.h`` and ``<name>_schedule.h`` (gain scheduling).
    metadata : dict, optional
        Merged into ``<name>.json``.
    """
    ctrl = _check_controller(controller)
    sched = gain_table is not None
    texts, meta = firmware_sources(ctrl, name=name, resolution_m=resolution_m,
                                   parameter_hash=parameter_hash, study=study, schedule=sched)
    nm = meta["name"]
    files: dict[str, str] = {f"{nm}.h": texts[f"{nm}.h"], f"{nm}.c": texts[f"{nm}.c"]}
    roles = {"header": f"{nm}.h", "source": f"{nm}.c"}
    if with_main:
        files[f"{nm}_main.c"] = texts[f"{nm}_main.c"]
        roles["harness"] = f"{nm}_main.c"
    if gain_table is not None:
        _check_table(gain_table, parameter_hash, ctrl.params.T)
        files[f"{nm}_gains.h"] = gain_table_header(gain_table, prefix=f"{nm}_gains")
        files[f"{nm}_schedule.h"] = schedule_header(nm, f"{nm}_gains")
        roles["gains"] = f"{nm}_gains.h"
        roles["schedule"] = f"{nm}_schedule.h"
    roles["metadata"] = f"{nm}.json"
    meta["files"] = [*files, f"{nm}.json"]
    meta.update(metadata or {})
    files[f"{nm}.json"] = json.dumps(json_safe(meta), indent=2, default=str) + "\n"
    out = Path(directory)
    atomic_write_set(out, files)
    kf = ctrl.params.kalman
    return FirmwareCode(out, nm, {role: out / fn for role, fn in roles.items()},
                        kalman=kf is not None, n_kalman=kf.nx if kf is not None else 0,
                        resolution_m=float(resolution_m), schedule=sched)


def study_firmware(
    study: Any,
    directory: str | os.PathLike[str],
    *,
    name: str | None = None,
    with_main: bool = True,
    gain_table: GainTable | None = None,
    resolution_m: float | None = None,
) -> FirmwareCode:
    """Firmware C of the controller of a study's default design (``smcdesign codegen``).

    The design point is :func:`smcdesign.design.design_point` at the study's
    ``[analysis] payload_kg``; the resolution defaults to the study's instrument
    quantization; the header and metadata carry ``study.parameter_hash()``. A
    ``gain_table`` must have been computed for the same parameters and sample time.
    """
    from smcdesign.design import design_point

    res = study.instruments.quantization if resolution_m is None else resolution_m
    if not res > 0:
        raise ValueError("the study's instruments have no quantization (0): give the "
                         "position resolution [m per count] of the sensor")
    pt = design_point(study, payload_kg=study.analysis.payload_kg)
    return generate_firmware(
        pt.controller(), directory, name=name, resolution_m=float(res),
        parameter_hash=study.parameter_hash(), study=study.name, with_main=with_main,
        gain_table=gain_table, metadata={"design_point": pt.to_dict(),
                                         "source": study.source},
    )


# ------------------------------------------------------------------------------------------
# host-side helpers (feeding the harness)
# ------------------------------------------------------------------------------------------
def split_position(x: ArrayLike, resolution_m: float) -> tuple[NDArray[np.int64], FloatArray]:
    """Split positions [m] into whole counts and a remainder [m]: x = counts·res + frac."""
    xx = np.asarray(x, dtype=float)
    counts = np.rint(xx / resolution_m).astype(np.int64)
    return counts, xx - counts * resolution_m


def harness_step_lines(y_counts: ArrayLike, r: ArrayLike, r_dot: ArrayLike,
                       r_ddot: ArrayLike, resolution_m: float) -> list[str]:
    """The harness ``s`` commands of a run: measured counts and the reference [m, m/s,
    m/s²] (split into counts and remainder by :func:`split_position`)."""
    rc, rf = split_position(r, resolution_m)
    yc = np.asarray(y_counts, dtype=np.int64)
    rd = np.broadcast_to(np.asarray(r_dot, float), yc.shape)
    rdd = np.broadcast_to(np.asarray(r_ddot, float), yc.shape)
    return [f"s {a} {b} {c:.17g} {d:.17g} {e:.17g}"
            for a, b, c, d, e in zip(yc.tolist(), rc.tolist(), rf.tolist(), rd.tolist(),
                                     rdd.tolist(), strict=True)]
