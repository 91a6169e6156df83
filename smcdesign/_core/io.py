"""File output helpers: atomic writes (temp file beside the target, then rename) and
:func:`json_safe`, the one conversion of results to JSON-ready Python objects."""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = [
    "atomic_write_text",
    "atomic_write_bytes",
    "atomic_write_csv",
    "atomic_savefig",
    "json_safe",
]


def json_safe(obj: Any) -> Any:
    """``obj`` as plain JSON-ready Python: what ``json.dumps(..., allow_nan=False)`` accepts.

    * floats (Python or numpy) that are not finite → ``None`` (``null``);
    * numpy scalars → the Python ``bool`` / ``int`` / ``float``; numpy arrays → nested lists;
    * tuples and lists → lists; mappings → dicts with ``str`` keys;
    * everything else (str, int, bool, None, other objects) is returned unchanged, so
      ``json.dumps`` still rejects what has no JSON form.
    """
    if obj is None or isinstance(obj, (str, int)):  # bool is an int
        return obj
    if isinstance(obj, float):  # includes numpy.float64
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, Mapping):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    tolist = getattr(obj, "tolist", None)  # numpy arrays and scalars
    if callable(tolist) and hasattr(obj, "dtype"):
        return json_safe(tolist())
    return obj


def _current_umask() -> int:
    """The process umask (read from /proc where available, else set-and-restore)."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _remove_stale_temporaries(target: Path, min_age_s: float = 60.0) -> None:
    """Remove temporaries of ``target`` left by a writer that was killed (SIGKILL cannot be
    caught, so its ``.<name>.*.tmp`` stays behind) once a later write has succeeded; only
    files older than ``min_age_s`` seconds, so that a concurrent writer is not disturbed."""
    import time

    now = time.time()
    for stale in target.parent.glob(f".{target.name}.*.tmp"):
        try:
            if now - stale.stat().st_mtime > min_age_s:
                stale.unlink()
        except OSError:
            pass


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes, *,
                       durable: bool = True) -> Path:
    """Write ``data`` to ``path`` atomically (temp file in the same folder + ``os.replace``).

    A failure leaves any existing file untouched and no partial file behind. The file gets
    the permissions a plain ``open(path, "w")`` would give (0666 minus the umask: 0644 under
    the usual 022), not the 0600 of the temporary file. ``durable=False`` skips the fsync
    (for caches, where a write lost to a crash costs only a recomputation).
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        os.fchmod(fd, 0o666 & ~_current_umask())
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            if durable:
                os.fsync(fh.fileno())
        os.replace(tmp, target)
        _remove_stale_temporaries(target)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return target


def atomic_write_text(path: str | os.PathLike[str], text: str, *,
                      durable: bool = True) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically (:func:`atomic_write_bytes`)."""
    return atomic_write_bytes(path, text.encode("utf-8"), durable=durable)


def atomic_write_csv(
    path: str | os.PathLike[str], columns: Mapping[str, Any], *, digits: int = 17
) -> Path:
    """Write equal-length numeric columns as CSV with one header row, atomically.

    Values are printed with ``digits`` significant digits (17 round-trips a float64).
    """
    import numpy as np

    data = np.column_stack([np.asarray(v, dtype=float) for v in columns.values()])
    lines = [",".join(columns)]
    lines += [",".join(f"{x:.{digits}g}" for x in row) for row in data]
    return atomic_write_text(path, "\n".join(lines) + "\n")


def atomic_savefig(fig: Any, path: str | os.PathLike[str], **savefig_options: Any) -> Path:
    """Save a matplotlib figure atomically (format from the suffix of ``path``)."""
    import io

    target = Path(path)
    buf = io.BytesIO()
    fmt = target.suffix.lstrip(".") or "png"
    fig.savefig(buf, format=fmt, **savefig_options)
    return atomic_write_bytes(target, buf.getvalue())
