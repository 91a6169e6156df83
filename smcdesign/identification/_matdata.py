"""MATLAB ``.mat`` files (v4 / v5 / v7) read with :func:`scipy.io.loadmat`, hardened.

A v5/v7 file is walked as scipy will read it before scipy reads it (:func:`_scan_mat_v5`):
a requested variable whose array class or data-element type is invalid is refused (such
bytes crash scipy's compiled reader instead of raising), also inside a requested struct
(its fields are checked recursively). The total decompressed size of the compressed
variables is bounded (inflated in 1 MiB pieces, only the requested variables kept), and so
is the size each requested numeric variable declares. v7.3 (HDF5) files are refused with a
message saying how to save them. Used by :func:`smcdesign.identification.data.load_data`.
"""

from __future__ import annotations

import io
import math
import struct
import zlib
from collections import Counter
from pathlib import Path
from typing import Any

from smcdesign.errors import DataError
from smcdesign.identification._common import size_text

__all__ = ["read_mat", "MAT_STRUCT"]

#: ``scipy.io.whosmat``'s class name of a struct.
MAT_STRUCT = "struct"

#: Deepest struct nesting that is read (``a.b.c`` ... 16 levels).
_MAX_DEPTH = 16


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0].strip() if text else type(exc).__name__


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
#: Other array classes scipy reads (cell, struct, object, char, sparse, function, opaque).
_MX_OTHER = frozenset({1, 2, 3, 4, 5, 16, 17})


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


def _mat_struct_ok(buf: bytes, order: str, pos: int, end: int, depth: int) -> bool:
    """Whether the fields of the struct whose field-name elements start at ``pos`` (its
    body ends at ``end``) are readable: numeric fields with numeric data elements, nested
    structs likewise (at most :data:`_MAX_DEPTH` deep); other classes as scipy reads them."""
    if depth > _MAX_DEPTH:
        return False
    try:
        pos = _mat_element(buf, order, pos)[3]  # field name length
        pos = _mat_element(buf, order, pos)[3]  # field names
        end = min(end, len(buf))
        while pos + 8 <= end:
            mdtype, nbytes = struct.unpack_from(order + "II", buf, pos)
            if mdtype != 14:
                return False
            start, stop = pos + 8, pos + 8 + nbytes
            if nbytes:
                _name, mclass, is_complex, data_pos = _mat_header(buf, start, order)
                if mclass in _MX_NUMERIC and not _mat_data_ok(buf, order, data_pos, is_complex):
                    return False
                if mclass == 2 and not _mat_struct_ok(buf, order, data_pos, stop, depth + 1):
                    return False
                if mclass not in _MX_NUMERIC and mclass not in _MX_OTHER:
                    return False
            pos = stop + (-nbytes % 8)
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
        ok = True
        if name in wanted and mclass in _MX_NUMERIC:
            ok = _mat_data_ok(buf, order, data_pos, is_complex)
        elif name in wanted and mclass == 2:
            end = start + struct.unpack_from(order + "I", buf, start - 4)[0]
            ok = _mat_struct_ok(buf, order, data_pos, end, 1)
        out.append((name, mclass, ok))
        pos += 8 + nbytes
    return out


def read_mat(path: Path, blob: bytes, wanted: list[str], limit: int,
             structs: frozenset[str] = frozenset()) -> tuple[list[str], dict[str, Any]]:
    """Names of the variables in a MATLAB file and the ``wanted`` ones that exist.

    Numeric variables are returned as scipy reads them (2-D arrays); a variable in
    ``structs`` (requested by a dotted name) may be a struct, returned as scipy's record
    array (``struct_as_record``), whose fields the caller selects. Its size is bounded by
    the file's (or the decompressed content's) limit.
    """
    from scipy.io import loadmat, whosmat

    if not blob:
        raise DataError(f"{path}: empty file (0 bytes), not a MATLAB .mat file")
    if _HDF5_MAGIC in (blob[:8], blob[512:520]):
        raise DataError(
            f"{path}: is a MATLAB v7.3 (HDF5) file, which is not supported (h5py is not a "
            "dependency); save it with save(..., '-v7') or export a CSV"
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
        is_struct = cls == MAT_STRUCT and name in structs
        if cls not in _MAT_ITEMSIZE and not is_struct:
            hint = (f"; name one of its fields as {name}.FIELD" if cls == MAT_STRUCT
                    else "; only plain real vectors and matrices are read")
            raise DataError(
                f"{path}: column {name!r} is a MATLAB {cls} (shape {shape}), not a numeric "
                f"vector{hint}"
            )
        if name in v5_class:
            mclass, data_ok = v5_class[name]
            if (mclass != 2) if is_struct else (mclass not in _MX_NUMERIC):
                # e.g. a logical flag on no known class
                raise DataError(
                    f"{path}: column {name!r} is corrupted (invalid MATLAB array class "
                    f"{mclass})"
                )
            if not data_ok:
                raise DataError(
                    f"{path}: column {name!r} is corrupted (its data element has an invalid "
                    "MATLAB data type)"
                )
        if is_struct:  # bounded by the file size or the decompressed total
            load.append(name)
            continue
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


