"""NumPy ``.npz`` archives read safely: headers checked before data, nothing unpickled.

Each member's ``.npy`` header is read and checked (dtype, declared size, consistency with
the zip directory) before its data is decompressed; object arrays are refused. Sizes are
bounded by the caller's limit (every member's uncompressed size, and the total of the
arrays read). Used by :func:`smcdesign.identification.data.load_data`.
"""

from __future__ import annotations

import io
import lzma
import math
import struct
import tokenize
import zipfile
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from smcdesign.errors import DataError
from smcdesign.identification._common import size_text

__all__ = ["read_npz"]


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0].strip() if text else type(exc).__name__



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


def read_npz(path: Path, blob: bytes, wanted: list[str],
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

