"""Measured data for identification: loading (CSV, NPZ, MATLAB .mat), scaling and validation.

The user names the columns: a *role* (``"time"``, ``"velocity"``, ``"force"``, ``"input"``,
``"position"``, ...) is mapped to a column (CSV header entry, NPZ array name or MATLAB
variable name). Values are multiplied by an optional scale factor, given per role or per
column name (``scale={"velocity": 1e-6}`` or ``scale={"v_um_s": 1e-6}`` for µm/s in the
file), so that everything inside the toolbox is SI.

Column names (see :func:`load_data`):

* ``name`` — a CSV header entry, NPZ array or MATLAB variable (a vector);
* ``name[k]`` — column ``k`` (counted from 1, as MATLAB's ``name(:,k)``) of an N×k matrix
  (MATLAB variable or 2-D NPZ array); or name the matrix's columns with
  ``matrix_columns={"name": ["t", "x", "F"]}`` and use ``"t"``, ``"x"``, ``"F"``;
* ``meas.pos`` — field ``pos`` of the MATLAB struct ``meas`` (nested: ``a.b.c``; with an
  index: ``meas.data[2]``).

An exact CSV header entry or NPZ array name always wins over this syntax.

Every problem with the data raises :class:`smcdesign.errors.DataError` whose message names
the file, the column and the row. Rows are counted from 1 at the first data row; for CSV
files the line number of the file is given as well (the header is line 1).

Supported formats, chosen by suffix:

* ``.csv`` / ``.txt``: UTF-8 text with one header row (``#`` comment lines allowed before
  it); delimiter (comma, semicolon, tab, whitespace) and decimal separator (point, or
  comma with another delimiter) are sniffed, and a row of units right below the header
  (``s,um,N``) is read into :attr:`MeasuredData.units` (see
  :mod:`smcdesign.identification._textdata`);
* ``.npz``: NumPy archive of 1-D (or 2-D, by column) arrays (``numpy.savez``); each
  member's ``.npy`` header is read and checked before its data is decompressed, object
  arrays are refused and nothing is ever unpickled;
* ``.mat``: MATLAB v4 / v5 / v7 file read by :func:`scipy.io.loadmat` (v7.3, i.e. HDF5,
  is refused with a message); vectors, matrix columns and struct fields.

Hostile or broken files are refused with a :class:`~smcdesign.errors.DataError` naming the
file (and the column or row where that applies), never with another exception:

* only regular files are read: a FIFO, device, socket or directory (also behind a symlink)
  is refused *before* it is opened, so nothing blocks or reads endlessly;
* sizes are bounded by ``max_bytes`` (default :data:`MAX_DATA_BYTES`, 1 GiB): the file
  itself; for NPZ every member's uncompressed size in the zip directory and the size its
  ``.npy`` header declares (shape × item size), both checked before decompressing; for
  MAT the size each requested numeric variable declares and the total decompressed size
  of all the file's compressed variables (counted while inflating in 1 MiB pieces; only
  the requested variables are kept);
* a MATLAB v5/v7 file is walked as scipy will read it before scipy reads it, and a
  requested variable (or field of a requested struct) whose array class or data-element
  type is invalid is refused (such bytes crash scipy's compiled reader instead of
  raising);
* truncated, corrupted (zip CRC, zlib) or mislabelled files (a ``.npy`` named ``.npz``, a
  v7.3 ``.mat``) name the file and what is wrong.

Values: integer and boolean columns are converted to float64 explicitly (exact up to
2**53); a complex column whose imaginary part is exactly 0 everywhere is read as its real
part, any other complex column is refused naming the column and the first complex row.
"""

from __future__ import annotations

import io
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from smcdesign._core.io import atomic_write_bytes, atomic_write_csv
from smcdesign._core.validate import fmt
from smcdesign.errors import DataError
from smcdesign.identification._columns import (
    SI_UNITS,
    canonical_unit,
    matrix_aliases,
    matrix_column,
    parse_spec,
    resolve_scale,
    scaled_unit,
    struct_field,
)
from smcdesign.identification._common import check_regular_file, read_regular_file, warn
from smcdesign.identification._matdata import read_mat
from smcdesign.identification._npzdata import read_npz
from smcdesign.identification._textdata import read_text_table

__all__ = [
    "MeasuredData",
    "load_data",
    "as_measured",
    "SUPPORTED_SUFFIXES",
    "MAX_DATA_BYTES",
    "SI_UNITS",
]

FloatArray = NDArray[np.float64]

#: File suffixes understood by :func:`load_data`.
SUPPORTED_SUFFIXES = (".csv", ".txt", ".npz", ".mat")

#: Default ``max_bytes`` of :func:`load_data`: the largest data file, NPZ member or
#: decompressed MATLAB content that is read (1 GiB).
MAX_DATA_BYTES = 1 << 30


def _real_values(arr: np.ndarray, where: str, row: Callable[[int], str]) -> np.ndarray:
    """``arr`` without complex values: the real part if every imaginary part is exactly 0."""
    if arr.dtype.kind != "c":
        return arr
    flat = arr.reshape(-1)
    bad = np.flatnonzero(flat.imag != 0)  # NaN imaginary parts count as non-zero
    if bad.size:
        i = int(bad[0])
        raise DataError(
            f"{where} is complex ({row(i)} is {complex(flat[i])!r}); only real signals are "
            "read"
        )
    return arr.real


def _readonly(a: object, where: str, row: Callable[[int], str]) -> FloatArray:
    try:
        arr = np.asarray(a)
    except (TypeError, ValueError) as exc:  # e.g. ragged nested lists
        raise DataError(f"{where} is not an array of numbers ({exc})") from None
    arr = _real_values(arr, where, row)
    if arr.dtype.kind not in "biuf":
        try:
            arr = arr.astype(float)
        except (TypeError, ValueError):
            raise DataError(
                f"{where} is not numeric (dtype {arr.dtype}); only real numbers are read"
            ) from None
    out = np.array(arr, dtype=float, copy=True)
    out.setflags(write=False)
    return out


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
    units : mapping of str to str, optional
        Role to the unit of its values as stored (from a CSV units row, converted when a
        scale factor applies; see :func:`load_data`). Roles without a known unit are
        absent; read them with :meth:`unit` or :meth:`unit_labels`.

    Notes
    -----
    The arrays are copied to float64 and made read-only, so neither the caller's arrays
    nor the stored ones can be changed afterwards. Integer and boolean values are
    converted; a complex signal is accepted only if its imaginary part is exactly 0 (its
    real part is kept), otherwise :class:`DataError` names the column and row.
    """

    columns: Mapping[str, FloatArray]
    source: str = "<memory>"
    names: Mapping[str, str] = field(default_factory=dict)
    first_line: int | None = None
    units: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.columns, Mapping) or not self.columns:
            raise DataError(f"{self.source}: no columns given")
        names = {str(k): str(self.names.get(k, k)) for k in self.columns}
        cols = {
            str(k): _readonly(v, f"{self.source}: column {names[str(k)]!r}", self.row)
            for k, v in self.columns.items()
        }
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
        units = {str(k): str(u) for k, u in dict(self.units).items() if str(u)}
        extra = sorted(set(units) - set(cols))
        if extra:
            raise DataError(f"{self.source}: units given for unknown signal(s) {extra}")
        object.__setattr__(self, "columns", MappingProxyType(cols))
        object.__setattr__(self, "names", MappingProxyType(names))
        object.__setattr__(self, "units", MappingProxyType(units))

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

    def unit(self, role: str, default: str | None = None) -> str | None:
        """The unit of ``role``'s values (from the file), else ``default``."""
        return self.units.get(role, default)

    def unit_labels(self, defaults: Mapping[str, str]) -> dict[str, str]:
        """``defaults`` (role → unit label) with the units the data know put in.

        The accessor for fit results: ``units=data.unit_labels({"velocity": "rad/s",
        "force": "N·m"})`` labels the JSON and the plot axes with the file's units when
        it has a units row, and with the SI defaults otherwise.
        """
        out = {str(k): str(v) for k, v in defaults.items()}
        out.update(self.units)
        return out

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
            units=dict(self.units),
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
                    f"{self.where(role)}: {self.row(i)} is not finite ({fmt(arr[i])}){more}"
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
                f"{self.where(role)}: {kind} at {self.row(i)}: t={fmt(t[i])} s after "
                f"t={fmt(t[i - 1])} s (time stamps must be strictly increasing)"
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


def _vector(path: Path, name: str, value: Any) -> FloatArray:
    """A column as float64: complex only if its imaginary part is exactly 0; ints exact."""
    where = f"{path}: column {name!r}"
    arr = np.asarray(value)
    arr = _real_values(arr, where, lambda i: f"row {i + 1}")
    if arr.dtype.kind not in "biuf":
        raise DataError(
            f"{where} is not numeric (dtype {arr.dtype}); only plain real vectors are read"
        )
    if arr.ndim == 2 and 1 in arr.shape:
        arr = arr.ravel()
    if arr.ndim != 1:
        shape = "×".join(map(str, arr.shape))
        hint = (f"; name one column as {name}[1] … {name}[{arr.shape[1]}] (from 1)"
                if arr.ndim == 2 else "")
        raise DataError(f"{where} must be a vector, got a {shape} array{hint}")
    return arr.astype(np.float64)


# ---------------------------------------------------------------------------------------
# loading
# ---------------------------------------------------------------------------------------
def load_data(
    path: str | Path,
    columns: Mapping[str, str],
    *,
    scale: Mapping[str, float] | None = None,
    max_bytes: int | None = None,
    matrix_columns: Mapping[str, Sequence[str]] | None = None,
) -> MeasuredData:
    """Load named columns of a CSV / NPZ / MATLAB file into :class:`MeasuredData`.

    Parameters
    ----------
    path : str or Path
        Data file; the format follows the suffix (see :data:`SUPPORTED_SUFFIXES`). It must
        be a regular file (or a symlink to one).
    columns : mapping of str to str
        Role to column name in the file, e.g. ``{"velocity": "v", "force": "torque"}``;
        also ``"data[2]"`` (column 2, from 1, of matrix ``data``) and ``"meas.pos"``
        (field of MATLAB struct ``meas``), see the module docstring.
    scale : mapping of str to float, optional
        Multiplicative factor to SI per role or per column name (as given in
        ``columns``), e.g. ``{"velocity": 1e-6}`` or ``{"v_um_s": 1e-6}`` for µm/s. A key
        that is a role and also another role's column is refused as ambiguous.
    max_bytes : int, optional
        Size limit (default :data:`MAX_DATA_BYTES`, 1 GiB) on the file, on each NPZ member
        and the total of the arrays read from it, and on the decompressed content of a
        MATLAB file; checked before anything of that size is read or decompressed.
    matrix_columns : mapping of str to list of str, optional
        Names for the columns of matrix variables: ``{"data": ["t", "x", "F"]}`` makes
        ``"t"`` mean ``"data[1]"`` (empty names skip a column).

    Returns
    -------
    MeasuredData
        The selected columns (scaled), checked for equal lengths and finiteness, with the
        units of a CSV units row in :attr:`MeasuredData.units`: the file's unit, or with a
        scale factor the SI unit when the factor is that unit's conversion to SI (``ms``
        and 1e-3 → ``s``; see :data:`SI_UNITS`), else ``"<unit> × <factor>"``. A column in
        a known non-SI unit without a scale factor gets an
        :class:`~smcdesign.identification.IdentificationWarning` naming the factor.
        Integer and boolean columns are converted to float64 (exactly up to 2**53 in
        magnitude); a complex column is read as its real part only if every imaginary
        part is exactly 0.

    Raises
    ------
    DataError
        Unknown format; a special file (FIFO, device, socket, directory), refused before
        it is opened; a file or member over ``max_bytes``; an unreadable, truncated,
        corrupted or mislabelled file; an ambiguous delimiter or decimal separator;
        missing column (listing the available ones), struct field or matrix column;
        non-numeric or complex column or cell; ragged rows / vectors of different
        lengths; NaN or inf (with row); an unknown or ambiguous scale key. The message
        names the file.
    FileNotFoundError
        If ``path`` does not exist (``filename`` is the path, ``strerror``
        ``no such data file``).
    """
    p = Path(path)
    if max_bytes is None:
        max_bytes = MAX_DATA_BYTES
    elif (not isinstance(max_bytes, int) or isinstance(max_bytes, bool)
          or max_bytes <= 0):
        raise ValueError(f"max_bytes must be a positive integer, got {max_bytes!r}")
    if not columns:
        raise DataError(f"{p}: no columns requested")
    factors = resolve_scale(p, scale, columns)
    aliases = matrix_aliases(p, matrix_columns)
    suffix = p.suffix.lower()
    if suffix not in SUPPORTED_SUFFIXES:
        check_regular_file(p, "data", max_bytes)  # a missing or special file first
        raise DataError(
            f"{p}: unsupported file type {p.suffix!r}; use one of "
            f"{', '.join(SUPPORTED_SUFFIXES)}"
        )
    blob = read_regular_file(p, "data", max_bytes)
    targets = {r: aliases.get(c, c) for r, c in columns.items()}
    specs = {t: parse_spec(p, t) for t in dict.fromkeys(targets.values())}
    first_line: int | None = None
    file_units: dict[str, str] = {}
    raw: dict[str, Any]
    if suffix in (".csv", ".txt"):
        table = read_text_table(p, blob)
        raw, first_line, file_units = table.columns, table.first_line, table.units
        available = list(raw)
    else:
        wanted = list(dict.fromkeys(
            n for t, s in specs.items() for n in (t, ".".join(s.path), s.path[0])))
        if suffix == ".npz":
            available, raw = read_npz(p, blob, wanted, max_bytes)
        else:
            structs = frozenset(s.path[0] for s in specs.values() if len(s.path) > 1)
            available, raw = read_mat(p, blob, wanted, max_bytes, structs)
    del blob
    values: dict[str, Any] = {}
    missing: list[str] = []
    for target, spec in specs.items():
        if target in raw:  # an exact name wins over the NAME[k] / STRUCT.FIELD syntax
            values[target] = raw[target]
            continue
        flat = ".".join(spec.path)
        if flat in raw:
            value = raw[flat]
        elif suffix == ".mat" and spec.path[0] in raw:
            value = struct_field(p, spec, raw[spec.path[0]])
        else:
            missing.append(target)
            continue
        values[target] = value if spec.index is None else matrix_column(p, spec, value)
    if missing:
        what = ", ".join(f"{c!r} ({r})" for r, c in columns.items() if targets[r] in missing)
        avail = ", ".join(repr(k) for k in available) or "none"
        raise DataError(f"{p}: missing column(s) {what}; available columns: {avail}")
    with np.errstate(invalid="ignore", over="ignore"):  # NaN / overflow: check_finite says
        selected = {r: _vector(p, columns[r], values[targets[r]]) * factors.get(r, 1.0)
                    for r in columns}
    if any(v.size == 0 for v in selected.values()):
        raise DataError(f"{p}: no data rows")
    units: dict[str, str] = {}
    for role, col in columns.items():
        unit = file_units.get(targets[role])
        if unit is None:
            continue
        units[role] = scaled_unit(unit, factors.get(role, 1.0))
        known = SI_UNITS.get(canonical_unit(unit))
        if role not in factors and known is not None and known[1] != 1.0:
            warn(f"{p}: column {col!r} is in {unit} (units row) and is used as it is; "
                 f"the fit assumes SI ({known[0]}): scale it with {col}={known[1]:.6g}")
    data = MeasuredData(selected, source=str(p), names=dict(columns), first_line=first_line,
                        units=units)
    data.check_finite()
    return data


def as_measured(
    data: MeasuredData | Mapping[str, ArrayLike], roles: Iterable[str]
) -> MeasuredData:
    """Accept :class:`MeasuredData` or a mapping of role to array; check roles and finiteness."""
    if isinstance(data, MeasuredData):
        md = data
    elif isinstance(data, Mapping):
        # MeasuredData converts (and refuses ragged, complex or non-numeric values)
        md = MeasuredData({str(k): cast(FloatArray, v) for k, v in data.items()})
    else:
        raise TypeError(
            f"data must be MeasuredData or a mapping of signal name to array, got "
            f"{type(data).__name__}"
        )
    roles = list(roles)
    md.require(roles)
    md.check_finite(roles)
    return md
