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

* ``.csv`` / ``.txt``: UTF-8, comma-separated with one header row (``#`` comment lines
  allowed before the header);
* ``.npz``: NumPy archive of 1-D arrays (``numpy.savez``); each member's ``.npy`` header
  is read and checked before its data is decompressed, object arrays are refused and
  nothing is ever unpickled;
* ``.mat``: MATLAB v4 / v5 / v7 file read by :func:`scipy.io.loadmat` (v7.3, i.e. HDF5,
  is not supported); each variable (a vector) is a column.

Hostile or broken files are refused with a :class:`~smcdesign.errors.DataError` naming the
file (and the column or row where that applies), never with another exception:

* only regular files are read: a FIFO, device, socket or directory (also behind a symlink)
  is refused *before* it is opened, so nothing blocks or reads endlessly;
* sizes are bounded by ``max_bytes`` (default :data:`MAX_DATA_BYTES`, 1 GiB): the file
  itself; for NPZ every member's uncompressed size in the zip directory and the size its
  ``.npy`` header declares (shape × item size), both checked before decompressing; for
  MAT the size each requested variable declares and the total decompressed size of all
  the file's compressed variables (counted while inflating in 1 MiB pieces; only the
  requested variables are kept);
* a MATLAB v5/v7 file is walked as scipy will read it before scipy reads it, and a
  requested variable whose array class or data-element type is invalid is refused
  (such bytes crash scipy's compiled reader instead of raising);
* truncated, corrupted (zip CRC, zlib) or mislabelled files (a ``.npy`` named ``.npz``, a
  v7.3 ``.mat``) name the file and what is wrong.

Values: integer and boolean columns are converted to float64 explicitly (exact up to
2**53); a complex column whose imaginary part is exactly 0 everywhere is read as its real
part, any other complex column is refused naming the column and the first complex row.
"""

from __future__ import annotations

import array
import csv
import io
import lzma
import math
import struct
import tokenize
import zipfile
import zlib
from collections import Counter
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from smcdesign._core.io import atomic_write_bytes, atomic_write_csv
from smcdesign._core.validate import fmt
from smcdesign.errors import DataError
from smcdesign.identification._common import (
    check_regular_file,
    read_regular_file,
    size_text,
)

__all__ = [
    "MeasuredData",
    "load_data",
    "as_measured",
    "SUPPORTED_SUFFIXES",
    "MAX_DATA_BYTES",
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


# ---------------------------------------------------------------------------------------
# loading
# ---------------------------------------------------------------------------------------
def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0].strip() if text else type(exc).__name__


# CSV ----------------------------------------------------------------------------------
def _parse_csv_line(path: Path, line: str, lineno: int) -> list[str]:
    try:
        return next(csv.reader([line]), [])
    except csv.Error as exc:  # e.g. a field longer than csv.field_size_limit()
        raise DataError(f"{path}: line {lineno} cannot be read as CSV ({exc})") from None


def _read_csv(path: Path, blob: bytes) -> tuple[dict[str, FloatArray], int]:
    """Columns of a CSV file and the file line number of the first data row."""
    try:
        text = blob.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        bad_line = blob[: exc.start].count(b"\n") + 1
        raise DataError(
            f"{path}: line {bad_line} is not UTF-8 text ({exc.reason}); a data file must be a "
            "UTF-8 CSV file"
        ) from None
    lines = text.splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    start = 0
    while start < len(lines) and (not lines[start].strip() or lines[start].startswith("#")):
        start += 1
    if start >= len(lines):
        raise DataError(f"{path}: empty file (expected a header row)")
    hline = start + 1
    header = [h.strip() for h in _parse_csv_line(path, lines[start], hline)]
    if any(not h for h in header):
        raise DataError(f"{path}: line {hline} (header) has an empty column name")
    dup = sorted(h for h, n in Counter(header).items() if n > 1)  # linear in the columns
    if dup:
        shown = ", ".join(repr(d) for d in dup[:10]) + (" ..." if len(dup) > 10 else "")
        raise DataError(f"{path}: line {hline} (header) repeats column name(s) {shown}")
    first = hline + 1
    ncols = len(header)
    values = array.array("d")
    nrows = 0
    for k, line in enumerate(lines[start + 1 :]):
        lineno = first + k
        rec = _parse_csv_line(path, line, lineno) if line.strip() else []
        if not rec:
            raise DataError(f"{path}: line {lineno} (row {k + 1}) is blank inside the data")
        if len(rec) != ncols:
            raise DataError(
                f"{path}: line {lineno} (row {k + 1}) has {len(rec)} fields but the header "
                f"has {ncols}: column lengths differ"
            )
        for name, cell in zip(header, rec, strict=True):
            s = cell.strip()
            try:
                values.append(float(s))
            except ValueError:
                what = "an empty cell" if not s else f"{s[:40]!r}, not a number"
                raise DataError(
                    f"{path}: column {name!r}: row {k + 1} (line {lineno}) is {what}"
                ) from None
        nrows += 1
    if not nrows:
        raise DataError(f"{path}: no data rows after the header")
    arr = np.frombuffer(values, dtype=float).reshape(nrows, ncols)
    return {h: arr[:, j] for j, h in enumerate(header)}, first


# NPZ ----------------------------------------------------------------------------------
_NPY_MAGIC = b"\x93NUMPY"

#: What the zip / zlib / lzma / bz2 decoders and numpy's header parser raise on bad input.
_ZIP_ERRORS: tuple[type[BaseException], ...] = (
    zipfile.BadZipFile, zipfile.LargeZipFile, zlib.error, lzma.LZMAError, EOFError, OSError,
    ValueError, TypeError, KeyError, struct.error, OverflowError, NotImplementedError,
    SyntaxError, tokenize.TokenError,  # numpy parses the .npy header as a Python literal
    RecursionError, MemoryError,
    RuntimeError,  # an encrypted member ("password required")
)


def _npy_header(path: Path, key: str, fp: Any) -> tuple[tuple[int, ...], bool, np.dtype[Any]]:
    fmt_ = np.lib.format
    try:
        version = fmt_.read_magic(fp)
    except ValueError:
        raise DataError(f"{path}: member {key!r} is not a NumPy .npy array") from None
    if version == (1, 0):
        shape, fortran, dtype = fmt_.read_array_header_1_0(fp)
    elif version == (2, 0):
        shape, fortran, dtype = fmt_.read_array_header_2_0(fp)
    else:
        raise DataError(
            f"{path}: array {key!r} has .npy format version {version[0]}.{version[1]}, which "
            "is not read (save plain numeric arrays with numpy.savez)"
        )
    return tuple(shape), bool(fortran), dtype


def _read_npy_member(path: Path, zf: zipfile.ZipFile, key: str, info: zipfile.ZipInfo,
                     left: int, limit: int) -> np.ndarray:
    """One member, its header checked (dtype, declared size) before the data is read.

    ``left`` is what remains of ``limit`` after the arrays already read from the archive.
    """
    try:
        with zf.open(info) as fp:
            shape, fortran, dtype = _npy_header(path, key, fp)
            if dtype.hasobject:
                raise DataError(
                    f"{path}: array {key!r} holds Python objects, which cannot be read "
                    "without unpickling (refused); save plain numeric arrays"
                )
            if dtype.kind not in "biufc":
                raise DataError(
                    f"{path}: column {key!r} is not numeric (dtype {dtype}); only plain "
                    "real vectors are read"
                )
            if any(n < 0 for n in shape):
                raise DataError(f"{path}: array {key!r} has an invalid shape {shape}")
            nbytes = math.prod(shape) * dtype.itemsize
            if nbytes > left:
                also = "" if left == limit else " for the arrays read together"
                raise DataError(
                    f"{path}: array {key!r} declares shape {shape} of {dtype}, "
                    f"{size_text(nbytes)}, more than the limit of {size_text(limit)}{also}"
                )
            header_len = fp.tell()
            if header_len + nbytes != info.file_size:
                raise DataError(
                    f"{path}: array {key!r} is corrupted: its header declares "
                    f"{size_text(header_len + nbytes)} but the archive holds "
                    f"{size_text(info.file_size)}"
                )
            data = fp.read(nbytes)  # also checks the CRC (the whole member is read)
            if len(data) != nbytes:
                raise DataError(f"{path}: array {key!r} is truncated")
    except DataError:
        raise
    except _ZIP_ERRORS as exc:
        raise DataError(f"{path}: array {key!r} is corrupted ({_first_line(exc)})") from None
    arr = np.frombuffer(data, dtype=dtype)
    return arr.reshape(shape[::-1]).T if fortran else arr.reshape(shape)


def _read_npz(path: Path, blob: bytes, wanted: list[str],
              limit: int) -> tuple[list[str], dict[str, Any]]:
    """Names of the arrays in an NPZ archive and the ``wanted`` ones that exist."""
    if blob.startswith(_NPY_MAGIC):
        raise DataError(
            f"{path}: is a single NumPy .npy array, not an NPZ archive; save the columns "
            "with numpy.savez(file, name=array, ...)"
        )
    try:
        zf = zipfile.ZipFile(io.BytesIO(blob))
    except _ZIP_ERRORS as exc:
        what = "empty file" if not blob else "truncated, corrupted or not a zip file"
        raise DataError(
            f"{path}: not a readable NPZ archive ({what}: {_first_line(exc)})"
        ) from None
    with zf:
        members: dict[str, zipfile.ZipInfo] = {}
        for info in zf.infolist():
            if info.is_dir():
                continue
            name = info.filename
            key = name[:-4] if name.endswith(".npy") else name
            if key in members:
                raise DataError(f"{path}: the archive holds array {key!r} twice")
            if info.file_size > limit:
                raise DataError(
                    f"{path}: array {key!r} is {size_text(info.file_size)} uncompressed, "
                    f"more than the limit of {size_text(limit)}"
                )
            members[key] = info
        out: dict[str, Any] = {}
        left = limit
        for key in wanted:
            if key in members and key not in out:
                out[key] = _read_npy_member(path, zf, key, members[key], left, limit)
                left -= out[key].nbytes
    return list(members), out


# MAT ----------------------------------------------------------------------------------
#: Item size of the MATLAB classes that are read (``scipy.io.whosmat`` names).
_MAT_ITEMSIZE = {
    "double": 8, "single": 4, "int8": 1, "uint8": 1, "int16": 2, "uint16": 2, "int32": 4,
    "uint32": 4, "int64": 8, "uint64": 8, "logical": 1,
}

_HDF5_MAGIC = b"\x89HDF\r\n\x1a\n"


def _mat_errors() -> tuple[type[BaseException], ...]:
    """What scipy's MATLAB reader raises on a truncated, corrupted or garbage file."""
    from scipy.io.matlab import MatReadError

    return (
        MatReadError, OSError, EOFError, ValueError, TypeError, KeyError, IndexError,
        AttributeError, NotImplementedError, zlib.error, struct.error, OverflowError,
        MemoryError, RecursionError, BufferError,
        NameError,  # UnboundLocalError of scipy's reader on an unknown array class
    )


#: MAT v5 data types (miINT8 ... miUTF32) scipy reads as numbers; others (0, 8, 10, 11,
#: miMATRIX, miCOMPRESSED, > 18) in the place of a variable's data crash scipy's reader.
_MI_NUMERIC = frozenset({1, 2, 3, 4, 5, 6, 7, 9, 12, 13, 16, 17, 18})
_MX_NUMERIC = range(6, 16)  # mxDOUBLE_CLASS ... mxUINT64_CLASS


class _Short(Exception):
    """A MAT v5 element runs past the end of the bytes at hand."""


def _mat_element(buf: bytes, order: str, pos: int) -> tuple[int, int, int, int]:
    """``(mdtype, data_start, data_end, next_pos)`` of the data element at ``pos``."""
    if pos + 8 > len(buf):
        raise _Short
    first, second = struct.unpack_from(order + "II", buf, pos)
    if first >> 16:  # small data element: type and size in one word, data in the next
        return first & 0xFFFF, pos + 4, pos + 4 + (first >> 16), pos + 8
    start, stop = pos + 8, pos + 8 + second
    if stop > len(buf):
        raise _Short
    return first, start, stop, stop + (-second % 8)


def _mat_header(buf: bytes, start: int, order: str) -> tuple[str, int, bool, int]:
    """``(name, class, complex, position of the data)`` of the miMATRIX body at ``start``.

    Reads as scipy's ``VarReader5.read_header`` does: 16 bytes of array flags, dimensions
    (not for opaque objects), name.
    """
    if start + 16 > len(buf):
        raise _Short
    (flags,) = struct.unpack_from(order + "I", buf, start + 8)
    mclass, is_complex, pos = flags & 0xFF, bool(flags >> 11 & 1), start + 16
    if mclass != 17:  # mxOPAQUE_CLASS has no dimensions
        pos = _mat_element(buf, order, pos)[3]
    _md, a, b, pos = _mat_element(buf, order, pos)
    name = buf[a:b].decode("latin1") or "__function_workspace__"
    return name, mclass, is_complex, pos


def _mat_data_ok(buf: bytes, order: str, pos: int, is_complex: bool) -> bool:
    """Whether the real (and imaginary) data elements of a numeric variable are numeric."""
    try:
        for _part in range(2 if is_complex else 1):
            mdtype, _a, _b, pos = _mat_element(buf, order, pos)
            if mdtype not in _MI_NUMERIC:
                return False
    except _Short:
        return True  # scipy's reader runs out of bytes and raises: no crash
    return True


def _inflate_variable(path: Path, index: int, data: bytes, order: str, wanted: set[str],
                      total: int, limit: int) -> tuple[bytes, int]:
    """The decompressed bytes of one miCOMPRESSED element (only the header of an unwanted
    variable is kept) and the running total of decompressed bytes, which is bounded by
    ``limit``: inflated in 1 MiB pieces, so a zip bomb is stopped at the limit."""
    dec = zlib.decompressobj()
    pieces: list[bytes] = []
    keep, decided = True, False
    buf: bytes | memoryview = memoryview(data)
    try:
        while buf and not dec.eof:
            piece = dec.decompress(buf, 1 << 20)
            total += len(piece)
            if total > limit:
                raise DataError(
                    f"{path}: the compressed variables inflate to more than the limit of "
                    f"{size_text(limit)}"
                )
            if keep:
                pieces.append(piece)
            if not decided:
                head = b"".join(pieces)
                try:
                    name = _mat_header(head, 8, order)[0]
                except _Short:
                    pass
                else:
                    decided, keep, pieces = True, name in wanted, [head]
            tail = dec.unconsumed_tail
            if not piece and len(tail) == len(buf):
                break
            buf = tail
    except zlib.error as exc:
        raise DataError(
            f"{path}: variable {index} of the MATLAB file is corrupted (its compressed data: "
            f"{_first_line(exc)})"
        ) from None
    return b"".join(pieces), total


def _scan_mat_v5(path: Path, blob: bytes, wanted: set[str],
                 limit: int) -> list[tuple[str, int, bool]] | None:
    """Walk a MAT v5/v7 file as scipy's reader will, before scipy reads it.

    Returns ``(name, class, data_ok)`` per variable up to the first one scipy cannot read
    either (``None`` if the file is not v5): ``data_ok`` is false for a wanted numeric
    variable whose data element has a type that would crash scipy's compiled reader.
    Refuses (:class:`DataError`) compressed data that is corrupt or that inflates beyond
    ``limit`` in total.
    """
    if len(blob) < 128 or 0 in blob[:4]:
        return None
    version = blob[125] if blob[126:127] == b"I" else blob[124]
    if version != 1:
        return None
    order = "<" if blob[126:128] == b"IM" else ">"
    out: list[tuple[str, int, bool]] = []
    total, pos = 0, 128
    while pos + 8 <= len(blob):
        mdtype, nbytes = struct.unpack_from(order + "II", blob, pos)
        if mdtype == 14:  # miMATRIX, read from the file stream
            buf, start = blob, pos + 8
        elif mdtype == 15:  # miCOMPRESSED, read from its own decompressed stream
            buf, total = _inflate_variable(path, len(out) + 1, blob[pos + 8 : pos + 8 + nbytes],
                                           order, wanted, total, limit)
            start = 8
            if len(buf) < 8 or struct.unpack_from(order + "I", buf, 0)[0] != 14:
                break
        else:
            break  # scipy raises "Expecting miMATRIX type here"
        try:
            name, mclass, is_complex, data_pos = _mat_header(buf, start, order)
        except _Short:
            break
        ok = not (name in wanted and mclass in _MX_NUMERIC) or \
            _mat_data_ok(buf, order, data_pos, is_complex)
        out.append((name, mclass, ok))
        pos += 8 + nbytes
    return out


def _read_mat(path: Path, blob: bytes, wanted: list[str],
              limit: int) -> tuple[list[str], dict[str, Any]]:
    """Names of the variables in a MATLAB file and the ``wanted`` ones that exist."""
    from scipy.io import loadmat, whosmat

    if not blob:
        raise DataError(f"{path}: empty file (0 bytes), not a MATLAB .mat file")
    if _HDF5_MAGIC in (blob[:8], blob[512:520]):
        raise DataError(
            f"{path}: is a MATLAB v7.3 (HDF5) file, which is not supported; save it with "
            "save(..., '-v7')"
        )
    errors = _mat_errors()
    scan = _scan_mat_v5(path, blob, set(wanted), limit)
    try:
        listing = whosmat(io.BytesIO(blob))
    except errors as exc:
        raise DataError(
            f"{path}: not a readable MATLAB .mat file ({_first_line(exc)})"
        ) from None
    if scan is not None and [n for n, _c, _ok in scan] != [str(v[0]) for v in listing]:
        raise DataError(
            f"{path}: not a readable MATLAB .mat file (its variables cannot be located "
            "consistently; the file is corrupted)"
        )
    declared: dict[str, tuple[tuple[int, ...], str]] = {}
    count: Counter[str] = Counter()
    for name, shape, cls in listing:
        count[str(name)] += 1
        if not str(name).startswith("__"):
            declared[str(name)] = (tuple(int(n) for n in shape), str(cls))
    v5_class = {n: (c, ok) for n, c, ok in scan or []}
    load: list[str] = []
    left = limit
    for name in wanted:
        if name not in declared or name in load:
            continue
        if count[name] > 1:
            raise DataError(f"{path}: the MATLAB file holds variable {name!r} twice")
        shape, cls = declared[name]
        if cls not in _MAT_ITEMSIZE:
            raise DataError(
                f"{path}: column {name!r} is a MATLAB {cls} (shape {shape}), not a numeric "
                "vector; only plain real vectors are read"
            )
        if name in v5_class:
            mclass, data_ok = v5_class[name]
            if mclass not in _MX_NUMERIC:  # e.g. a logical flag on no known class
                raise DataError(
                    f"{path}: column {name!r} is corrupted (invalid MATLAB array class "
                    f"{mclass})"
                )
            if not data_ok:
                raise DataError(
                    f"{path}: column {name!r} is corrupted (its data element has an invalid "
                    "MATLAB data type)"
                )
        nbytes = math.prod(shape) * _MAT_ITEMSIZE[cls]
        if nbytes > left:
            also = "" if left == limit else " for the columns read together"
            raise DataError(
                f"{path}: column {name!r} declares shape {shape} of {cls}, "
                f"{size_text(nbytes)}, more than the limit of {size_text(limit)}{also}"
            )
        left -= nbytes
        load.append(name)
    raw: dict[str, Any] = {}
    if load:
        try:
            raw = loadmat(io.BytesIO(blob), variable_names=load)
        except errors as exc:
            raise DataError(
                f"{path}: not a readable MATLAB .mat file ({_first_line(exc)})"
            ) from None
    return list(declared), {k: v for k, v in raw.items() if k in load}


# any format ---------------------------------------------------------------------------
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
        raise DataError(f"{where} must be a vector, got shape {arr.shape}")
    return arr.astype(np.float64)


def load_data(
    path: str | Path,
    columns: Mapping[str, str],
    *,
    scale: Mapping[str, float] | None = None,
    max_bytes: int | None = None,
) -> MeasuredData:
    """Load named columns of a CSV / NPZ / MATLAB file into :class:`MeasuredData`.

    Parameters
    ----------
    path : str or Path
        Data file; the format follows the suffix (see :data:`SUPPORTED_SUFFIXES`). It must
        be a regular file (or a symlink to one).
    columns : mapping of str to str
        Role to column name in the file, e.g. ``{"velocity": "v", "force": "torque"}``.
    scale : mapping of str to float, optional
        Role to multiplicative factor to SI, e.g. ``{"velocity": 1e-6}`` for µm/s.
    max_bytes : int, optional
        Size limit (default :data:`MAX_DATA_BYTES`, 1 GiB) on the file, on each NPZ member
        and the total of the arrays read from it, and on the decompressed content of a
        MATLAB file; checked before anything of that size is read or decompressed.

    Returns
    -------
    MeasuredData
        The selected columns (scaled), checked for equal lengths and finiteness.
        Integer and boolean columns are converted to float64 (exactly up to 2**53 in
        magnitude); a complex column is read as its real part only if every imaginary
        part is exactly 0.

    Raises
    ------
    DataError
        Unknown format; a special file (FIFO, device, socket, directory), refused before
        it is opened; a file or member over ``max_bytes``; an unreadable, truncated,
        corrupted or mislabelled file; missing column (listing the available ones);
        non-numeric or complex column or cell; ragged rows / vectors of different
        lengths; NaN or inf (with row). The message names the file.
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
    if suffix not in SUPPORTED_SUFFIXES:
        check_regular_file(p, "data", max_bytes)  # a missing or special file first
        raise DataError(
            f"{p}: unsupported file type {p.suffix!r}; use one of "
            f"{', '.join(SUPPORTED_SUFFIXES)}"
        )
    blob = read_regular_file(p, "data", max_bytes)
    wanted = list(dict.fromkeys(columns.values()))
    first_line: int | None = None
    raw: dict[str, Any]
    if suffix in (".csv", ".txt"):
        raw, first_line = _read_csv(p, blob)
        available = list(raw)
    elif suffix == ".npz":
        available, raw = _read_npz(p, blob, wanted, max_bytes)
    else:
        available, raw = _read_mat(p, blob, wanted, max_bytes)
    del blob
    missing = [(r, c) for r, c in columns.items() if c not in raw]
    if missing:
        what = ", ".join(f"{c!r} ({r})" for r, c in missing)
        avail = ", ".join(repr(k) for k in available) or "none"
        raise DataError(f"{p}: missing column(s) {what}; available columns: {avail}")
    with np.errstate(invalid="ignore", over="ignore"):  # NaN / overflow: check_finite says
        selected = {r: _vector(p, c, raw[c]) * float(scale.get(r, 1.0))
                    for r, c in columns.items()}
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
