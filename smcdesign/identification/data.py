"""Measured data for identification: loading (CSV, NPZ, MATLAB .mat), scaling and validation.

The user names the columns: a *role* (``"time"``, ``"velocity"``, ``"force"``, ``"input"``,
``"position"``, ...) is mapped to a column (CSV header entry, NPZ array name or MATLAB
variable name). Values are multiplied by an optional per-role scale factor so that
everything inside the toolbox is SI (e.g. ``scale={"velocity": 1e-6}`` for µm/s in the
file).

Every problem with the data raises :class:`smcdesign.errors.DataError` whose message names
the file, the column and the row. Rows are counted from 1 at the first data row; for CSV
files the line number of the file is given as well (the header is line 1).

Supported formats, chosen by suffix:

* ``.csv`` / ``.txt``: comma-separated with one header row (``#`` comment lines allowed
  before the header);
* ``.npz``: NumPy archive of 1-D arrays, read with ``allow_pickle=False`` (object arrays
  are refused, nothing is ever unpickled);
* ``.mat``: MATLAB file read by :func:`scipy.io.loadmat`; each variable (a vector) is a
  column.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from smcdesign._core.io import atomic_write_bytes, atomic_write_csv
from smcdesign.errors import DataError
from smcdesign.identification._common import missing_file

__all__ = [
    "MeasuredData",
    "load_data",
    "as_measured",
    "SUPPORTED_SUFFIXES",
]

FloatArray = NDArray[np.float64]

#: File suffixes understood by :func:`load_data`.
SUPPORTED_SUFFIXES = (".csv", ".txt", ".npz", ".mat")


def _readonly(a: ArrayLike) -> FloatArray:
    arr = np.array(a, dtype=float, copy=True)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class MeasuredData:
    """Named, equally long measured signals in SI units.

    Parameters
    ----------
    columns : mapping of str to array_like
        Role name (``"time"``, ``"velocity"``, ...) to 1-D signal, already in SI units
        (s, rad or m, rad/s or m/s, N·m or N). All signals must have the same length.
    source : str
        Where the data came from (file name or ``"<memory>"``), used in error messages.
    names : mapping of str to str, optional
        Role to the column name in the source (for messages); default: the role itself.
    first_line : int, optional
        For text files: the file line of the first data row, so that messages can give
        the line of a bad row as well.

    Notes
    -----
    The arrays are copied and made read-only, so neither the caller's arrays nor the
    stored ones can be changed afterwards.
    """

    columns: Mapping[str, FloatArray]
    source: str = "<memory>"
    names: Mapping[str, str] = field(default_factory=dict)
    first_line: int | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.columns, Mapping) or not self.columns:
            raise DataError(f"{self.source}: no columns given")
        cols = {str(k): _readonly(v) for k, v in self.columns.items()}
        names = {k: str(self.names.get(k, k)) for k in cols}
        lengths = {}
        for role, arr in cols.items():
            if arr.ndim != 1:
                raise DataError(
                    f"{self.source}: column {names[role]!r} ({role}) must be 1-D, got shape "
                    f"{arr.shape}"
                )
            lengths[role] = arr.size
        if len(set(lengths.values())) > 1:
            desc = ", ".join(f"{names[r]!r} has {n}" for r, n in lengths.items())
            raise DataError(f"{self.source}: columns have different lengths ({desc} rows)")
        object.__setattr__(self, "columns", MappingProxyType(cols))
        object.__setattr__(self, "names", MappingProxyType(names))

    # access -------------------------------------------------------------------------
    def __getitem__(self, role: str) -> FloatArray:
        try:
            return self.columns[role]
        except KeyError:
            raise DataError(
                f"{self.source}: no signal {role!r}; available: {', '.join(self.columns)}"
            ) from None

    def __contains__(self, role: object) -> bool:
        return role in self.columns

    def __len__(self) -> int:
        return int(next(iter(self.columns.values())).size)

    @property
    def roles(self) -> tuple[str, ...]:
        """The role names, in order."""
        return tuple(self.columns)

    def row(self, i: int) -> str:
        """Human-readable position of 0-based sample ``i`` (``"row 5 (line 6)"``)."""
        if self.first_line is not None:
            return f"row {i + 1} (line {self.first_line + i})"
        return f"row {i + 1}"

    def where(self, role: str) -> str:
        """``"file: column 'name'"`` prefix for messages about ``role``."""
        return f"{self.source}: column {self.names.get(role, role)!r}"

    def select(self, mask: ArrayLike) -> MeasuredData:
        """A new :class:`MeasuredData` with the rows where ``mask`` is true (or index array)."""
        idx = np.asarray(mask)
        return MeasuredData(
            {k: v[idx] for k, v in self.columns.items()},
            source=self.source,
            names=dict(self.names),
        )

    # validation ---------------------------------------------------------------------
    def require(self, roles: Iterable[str]) -> None:
        """Raise :class:`DataError` if a role is missing (listing the available ones)."""
        missing = [r for r in roles if r not in self.columns]
        if missing:
            raise DataError(
                f"{self.source}: missing signal(s) {', '.join(repr(m) for m in missing)}; "
                f"available: {', '.join(repr(k) for k in self.columns)}"
            )

    def check_finite(self, roles: Iterable[str] | None = None) -> None:
        """Raise :class:`DataError` at the first NaN/inf, naming column and row."""
        for role in self.roles if roles is None else roles:
            arr = self[role]
            bad = np.flatnonzero(~np.isfinite(arr))
            if bad.size:
                i = int(bad[0])
                more = f" ({bad.size} such rows)" if bad.size > 1 else ""
                raise DataError(
                    f"{self.where(role)}: {self.row(i)} is not finite ({arr[i]!r}){more}"
                )

    def check_time(self, role: str = "time", *, min_samples: int = 3) -> None:
        """Time stamps must be finite and strictly increasing (no duplicates)."""
        t = self[role]
        self.check_finite([role])
        if t.size < min_samples:
            raise DataError(
                f"{self.where(role)}: needs at least {min_samples} samples, got {t.size}"
            )
        dt = np.diff(t)
        bad = np.flatnonzero(dt <= 0)
        if bad.size:
            i = int(bad[0]) + 1
            kind = "duplicate time stamp" if dt[i - 1] == 0 else "time goes backwards"
            raise DataError(
                f"{self.where(role)}: {kind} at {self.row(i)}: t={t[i]!r} s after "
                f"t={t[i - 1]!r} s (time stamps must be strictly increasing)"
            )

    # writing (atomic) -----------------------------------------------------------------
    def to_csv(self, path: str | Path, *, header: Mapping[str, str] | None = None) -> Path:
        """Write a CSV file with one header row; ``header`` renames roles to column names."""
        cols = {str((header or {}).get(r, r)): self.columns[r] for r in self.roles}
        return atomic_write_csv(path, cols, digits=10)

    def to_npz(self, path: str | Path, *, header: Mapping[str, str] | None = None) -> Path:
        """Write a compressed NPZ archive of plain float arrays (atomic)."""
        buf = io.BytesIO()
        arrays = {str((header or {}).get(r, r)): np.asarray(v) for r, v in self.columns.items()}
        np.savez_compressed(buf, **arrays)  # type: ignore[arg-type]
        return atomic_write_bytes(path, buf.getvalue())

    def to_mat(self, path: str | Path, *, header: Mapping[str, str] | None = None) -> Path:
        """Write a MATLAB v5 .mat file, one column vector per signal (atomic)."""
        from scipy.io import savemat

        buf = io.BytesIO()
        arrays = {
            str((header or {}).get(r, r)): np.asarray(v)[:, None] for r, v in self.columns.items()
        }
        savemat(buf, arrays, do_compression=True)
        return atomic_write_bytes(path, buf.getvalue())


# ---------------------------------------------------------------------------------------
# loading
# ---------------------------------------------------------------------------------------
def _read_csv(path: Path) -> tuple[dict[str, FloatArray], int]:
    """Columns of a CSV file and the file line number of the first data row."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise DataError(f"{path}: not a UTF-8 text file ({exc.reason})") from None
    lines = text.splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    start = 0
    while start < len(lines) and (not lines[start].strip() or lines[start].startswith("#")):
        start += 1
    if start >= len(lines):
        raise DataError(f"{path}: empty file (expected a header row)")
    hline = start + 1
    header = [h.strip() for h in next(csv.reader([lines[start]]))]
    if any(not h for h in header):
        raise DataError(f"{path}: line {hline} (header) has an empty column name")
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise DataError(f"{path}: line {hline} (header) repeats column name(s) {', '.join(dup)}")
    first = hline + 1
    rows: list[list[float]] = []
    for k, line in enumerate(lines[start + 1 :]):
        lineno = first + k
        rec = next(csv.reader([line])) if line.strip() else []
        if not rec:
            raise DataError(f"{path}: line {lineno} (row {k + 1}) is blank inside the data")
        if len(rec) != len(header):
            raise DataError(
                f"{path}: line {lineno} (row {k + 1}) has {len(rec)} fields but the header "
                f"has {len(header)}: column lengths differ"
            )
        vals = []
        for name, cell in zip(header, rec, strict=True):
            s = cell.strip()
            try:
                vals.append(float(s))
            except ValueError:
                what = "an empty cell" if not s else f"{s!r}, not a number"
                raise DataError(
                    f"{path}: column {name!r}: row {k + 1} (line {lineno}) is {what}"
                ) from None
        rows.append(vals)
    if not rows:
        raise DataError(f"{path}: no data rows after the header")
    arr = np.asarray(rows, dtype=float)
    return {h: arr[:, j] for j, h in enumerate(header)}, first


def _vector(path: Path, name: str, value: Any) -> FloatArray:
    arr = np.asarray(value)
    if arr.dtype.kind not in "biuf":
        raise DataError(
            f"{path}: variable {name!r} is not numeric (dtype {arr.dtype}); only plain "
            "real vectors are read"
        )
    if arr.ndim == 2 and 1 in arr.shape:
        arr = arr.ravel()
    if arr.ndim != 1:
        raise DataError(f"{path}: variable {name!r} must be a vector, got shape {arr.shape}")
    return arr.astype(float)


def _read_npz(path: Path) -> dict[str, Any]:
    try:
        with np.load(path, allow_pickle=False) as npz:
            out: dict[str, Any] = {}
            for k in npz.files:
                try:
                    out[k] = npz[k]
                except ValueError as exc:  # object arrays need pickle: refused
                    raise DataError(
                        f"{path}: array {k!r} cannot be read without unpickling ({exc}); "
                        "save plain numeric arrays"
                    ) from None
            return out
    except DataError:
        raise
    except (OSError, ValueError, EOFError) as exc:
        raise DataError(f"{path}: not a readable NPZ archive ({exc})") from None


def _read_mat(path: Path) -> dict[str, Any]:
    from scipy.io import loadmat

    try:
        raw = loadmat(str(path))
    except (OSError, ValueError, TypeError, NotImplementedError) as exc:
        raise DataError(f"{path}: not a readable MATLAB .mat file ({exc})") from None
    return {k: v for k, v in raw.items() if not k.startswith("__")}


def load_data(
    path: str | Path,
    columns: Mapping[str, str],
    *,
    scale: Mapping[str, float] | None = None,
) -> MeasuredData:
    """Load named columns of a CSV / NPZ / MATLAB file into :class:`MeasuredData`.

    Parameters
    ----------
    path : str or Path
        Data file; the format follows the suffix (see :data:`SUPPORTED_SUFFIXES`).
    columns : mapping of str to str
        Role to column name in the file, e.g. ``{"velocity": "v", "force": "torque"}``.
    scale : mapping of str to float, optional
        Role to multiplicative factor to SI, e.g. ``{"velocity": 1e-6}`` for µm/s.

    Returns
    -------
    MeasuredData
        The selected columns (scaled), checked for equal lengths and finiteness.

    Raises
    ------
    DataError
        Unknown format, unreadable file, missing column (listing the available ones),
        non-numeric cell, ragged rows / vectors of different lengths, NaN or inf (with row).
    FileNotFoundError
        If ``path`` does not exist (``filename`` is the path, ``strerror``
        ``no such data file``).
    """
    p = Path(path)
    if not p.exists():
        raise missing_file(p, "data")
    if p.is_dir():
        raise DataError(f"{p}: is a directory, not a data file")
    if not columns:
        raise DataError(f"{p}: no columns requested")
    scale = dict(scale or {})
    unknown = sorted(set(scale) - set(columns))
    if unknown:
        raise DataError(
            f"{p}: scale given for unknown signal(s) {', '.join(unknown)}; signals are "
            f"{', '.join(columns)}"
        )
    for role, factor in scale.items():
        if not (isinstance(factor, (int, float)) and math.isfinite(factor) and factor != 0):
            raise DataError(f"{p}: scale for {role!r} must be a finite non-zero number")
    suffix = p.suffix.lower()
    first_line: int | None = None
    raw: dict[str, Any]
    if suffix in (".csv", ".txt"):
        raw, first_line = _read_csv(p)
    elif suffix == ".npz":
        raw = _read_npz(p)
    elif suffix == ".mat":
        raw = _read_mat(p)
    else:
        raise DataError(
            f"{p}: unsupported file type {p.suffix!r}; use one of "
            f"{', '.join(SUPPORTED_SUFFIXES)}"
        )
    missing = [(r, c) for r, c in columns.items() if c not in raw]
    if missing:
        what = ", ".join(f"{c!r} ({r})" for r, c in missing)
        avail = ", ".join(repr(k) for k in raw) or "none"
        raise DataError(f"{p}: missing column(s) {what}; available columns: {avail}")
    selected = {r: _vector(p, c, raw[c]) * float(scale.get(r, 1.0)) for r, c in columns.items()}
    if any(v.size == 0 for v in selected.values()):
        raise DataError(f"{p}: no data rows")
    data = MeasuredData(selected, source=str(p), names=dict(columns), first_line=first_line)
    data.check_finite()
    return data


def as_measured(
    data: MeasuredData | Mapping[str, ArrayLike], roles: Iterable[str]
) -> MeasuredData:
    """Accept :class:`MeasuredData` or a mapping of role to array; check roles and finiteness."""
    if isinstance(data, MeasuredData):
        md = data
    elif isinstance(data, Mapping):
        md = MeasuredData({str(k): np.asarray(v, dtype=float) for k, v in data.items()})
    else:
        raise TypeError(
            f"data must be MeasuredData or a mapping of signal name to array, got "
            f"{type(data).__name__}"
        )
    roles = list(roles)
    md.require(roles)
    md.check_finite(roles)
    return md
