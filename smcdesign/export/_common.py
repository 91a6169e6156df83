"""Helpers shared by the C exports: C identifiers, C literals and the atomic write of a set
of files (:func:`atomic_write_set`)."""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import math
import os
import re
import shutil
import tempfile
from collections.abc import Mapping
from pathlib import Path

__all__ = ["_ident", "c_double", "atomic_write_set"]


def _ident(text: str) -> str:
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", text):
        raise ValueError(f"not a valid C identifier: {text!r}")
    return text


def c_double(x: float) -> str:
    """A C literal of ``x`` with 17 significant digits (exact double round trip)."""
    if math.isnan(x):
        return "NAN"
    if math.isinf(x):
        return "INFINITY" if x > 0 else "(-INFINITY)"
    s = repr(float(x))
    if "e" not in s and "." not in s:
        s += ".0"
    return s


def _umask() -> int:
    from smcdesign._core.io import _current_umask

    return _current_umask()


def _write_member(path: Path, data: bytes) -> None:
    """Write one file of a set (inside the temporary directory), durably."""
    with open(path, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.chmod(path, 0o666 & ~_umask())


def _fsync_dir(path: Path) -> None:
    with contextlib.suppress(OSError):  # not every platform can open a directory
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Swap the directories ``a`` and ``b`` in one atomic step (Linux ``renameat2`` with
    ``RENAME_EXCHANGE``); ``False`` where the system cannot."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                   ctypes.c_uint]
    fn.restype = ctypes.c_int
    rc = fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE)
    return bool(rc == 0)


def _swap_into_place(new: Path, target: Path) -> None:
    """Put the directory ``new`` at ``target``; an existing ``target`` is replaced."""
    if not target.exists():
        os.rename(new, target)
        return
    if _exchange(new, target):  # new now holds the old set
        shutil.rmtree(new, ignore_errors=True)
        return
    # fallback: two renames, rolled back if the second fails
    old = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".old", dir=target.parent))
    os.rmdir(old)
    os.rename(target, old)
    try:
        os.rename(new, target)
    except BaseException:
        os.rename(old, target)
        raise
    shutil.rmtree(old, ignore_errors=True)


def atomic_write_set(directory: str | os.PathLike[str],
                     files: Mapping[str, str | bytes]) -> list[Path]:
    """Write ``files`` (name → text or bytes) into ``directory`` as one set.

    The set is written into a temporary directory beside ``directory`` and then renamed into
    place (on Linux one atomic exchange of the two directories; elsewhere two renames, the
    first undone if the second fails). A failure therefore leaves either the previous
    contents of ``directory`` or the new set, never a mix, and no temporary directory.
    Other files of an existing ``directory`` are carried over unchanged (copied into the new
    directory before the swap). Since the directory is replaced as a whole, one that holds
    subdirectories, or the current working directory, is refused (``ValueError``).

    Returns the paths of the written files, in the order of ``files``.
    """
    target = Path(directory).absolute()
    if target.exists() and not target.is_dir():
        raise ValueError(f"output must be a directory, got the file {str(target)!r}")
    for name in files:
        if Path(name).name != name or name in ("", ".", ".."):
            raise ValueError(f"file names of a set must be plain names, got {name!r}")
    if target.is_dir():
        cwd = Path.cwd().absolute()
        if cwd == target or target in cwd.parents:
            raise ValueError(f"{target} is (or contains) the working directory; the file set "
                             "replaces its directory as a whole: choose a directory of its own")
        subdirs = sorted(e.name for e in target.iterdir() if e.is_dir() and not e.is_symlink())
        if subdirs:
            raise ValueError(f"{target} holds subdirectories ({', '.join(subdirs[:3])}); the "
                             "file set replaces its directory as a whole: choose a directory "
                             "of its own")
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".new", dir=target.parent))
    try:
        os.chmod(tmp, 0o777 & ~_umask())
        if target.is_dir():
            for entry in target.iterdir():
                if entry.name in files:
                    continue
                dest = tmp / entry.name
                if entry.is_symlink():
                    os.symlink(os.readlink(entry), dest)
                else:
                    shutil.copy2(entry, dest)
        for name, data in files.items():
            _write_member(tmp / name, data.encode("utf-8") if isinstance(data, str) else data)
        _fsync_dir(tmp)
        _swap_into_place(tmp, target)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    _fsync_dir(target.parent)
    return [target / name for name in files]
