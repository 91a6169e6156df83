"""C compilation of the engines' CasADi functions, with an on-disk cache of shared objects.

:func:`compile_function` turns a CasADi function (the closed loop's sample step, the open
loop's ZOH step) into C with CasADi's code generator, compiles it with the system's C
compiler (``cc -O2 -shared -fPIC``) and loads the shared object with ``casadi.external``.
The shared object is cached on disk, keyed by the SHA-256 of the generated source, the
compiler flags and CasADi's version, so the compiler runs once per graph and install:

* cache folder: ``$SMCDESIGN_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/smcdesign``, else
  ``~/.cache/smcdesign`` (a ``casadi-<version>`` folder inside);
* writes are atomic (compiled to a temporary file in the cache folder, then ``os.replace``),
  so parallel processes (Dask workers) never load a half-written object: the last writer of
  identical bytes wins;
* loaded objects are kept per process (:func:`cache_info`), so a graph is loaded once.

Switches: ``SMCDESIGN_JIT=0`` (or ``off``/``false``/``no``) turns compilation off
everywhere; ``SMCDESIGN_JIT=1`` forces it where an engine would otherwise decide (the
``jit=None`` default of :class:`~smcdesign.sim.ClosedLoop`); ``SMCDESIGN_CC`` names the
compiler (default ``cc``). When no compiler is found or compilation fails, the function is
returned unchanged (CasADi's virtual machine evaluates it: same numbers, slower) and a
:class:`CompileWarning` is issued once per process.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import warnings
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

__all__ = [
    "CompileWarning",
    "compile_function",
    "jit_setting",
    "cache_dir",
    "cache_info",
    "COMPILE_FLAGS",
    "evaluate",
    "compiler_error",
    "NO_COMPILER",
]

#: Flags of the C compiler (``-O2``: ``-O3`` and ``-O1`` measured within 3 % of it on the
#: paper's loop step, ``-O3 -march=native`` 15 % slower; never ``-ffast-math``, which would
#: change the arithmetic the accuracy tests certify).
COMPILE_FLAGS: tuple[str, ...] = ("-O2", "-shared", "-fPIC")

_FALSE = ("0", "off", "false", "no")
_TRUE = ("1", "on", "true", "yes")


class CompileWarning(RuntimeWarning):
    """C compilation is unavailable; CasADi's virtual machine is used instead."""


_CASADI = str(ca.CasadiMeta.version())
#: CasADi's version (part of every cache key: the generated code and runtime ABI).
CASADI_VERSION = _CASADI

#: Per-process: loaded shared objects by cache key, and whether the fallback was announced.
_LOADED: dict[str, ca.Function] = {}
_WARNED: list[bool] = []


def jit_setting() -> bool | None:
    """``SMCDESIGN_JIT`` as ``False`` (off), ``True`` (forced) or ``None`` (unset/auto)."""
    val = os.environ.get("SMCDESIGN_JIT", "").strip().lower()
    if val in _FALSE:
        return False
    if val in _TRUE:
        return True
    return None


def cache_dir() -> Path:
    """The folder of the cached shared objects (module docstring)."""
    root = os.environ.get("SMCDESIGN_CACHE_DIR")
    if root:
        base = Path(root)
    else:
        xdg = os.environ.get("XDG_CACHE_HOME")
        base = (Path(xdg) if xdg else Path.home() / ".cache") / "smcdesign"
    return base / f"casadi-{_CASADI}"


def cache_info() -> dict[str, int]:
    """``{"loaded": number of compiled functions loaded in this process}``."""
    return {"loaded": len(_LOADED)}


def _compiler() -> str | None:
    cc = os.environ.get("SMCDESIGN_CC", "cc")
    return shutil.which(cc)


def compiler() -> str | None:
    """Path of the C compiler (``$SMCDESIGN_CC``, default ``cc``) or ``None``."""
    return _compiler()


def fallback_warning(why: str) -> None:
    """Issue the once-per-process :class:`CompileWarning` that C is unavailable."""
    _fallback(None, why)  # type: ignore[arg-type]


#: The warning's reason when no compiler is found.
NO_COMPILER = "no C compiler 'cc' on PATH (SMCDESIGN_CC names another)"


def compiler_error(exc: BaseException) -> str:
    """The last line of a failed compile's stderr (or of the error), for the warning."""
    detail = getattr(exc, "stderr", "") or str(exc)
    return str(str(detail).strip().splitlines()[-1:])


def build_shared(cc: str, src: str, so: Path) -> None:
    """Compile the C source ``src`` into the shared object ``so`` with
    :data:`COMPILE_FLAGS`, atomically (temporary files in the same folder)."""
    _build(cc, src, so)


def _fallback(fn: ca.Function, why: str) -> ca.Function:
    if not _WARNED:
        _WARNED.append(True)
        warnings.warn(f"C compilation of the simulation is unavailable ({why}); using "
                      "CasADi's virtual machine (same results, several times slower). Set "
                      "SMCDESIGN_JIT=0 to silence this.", CompileWarning, stacklevel=3)
    return fn


def source(fn: ca.Function) -> str:
    """The C source CasADi generates for ``fn`` (no header, no main)."""
    cg = ca.CodeGenerator(f"{fn.name()}.c", {"with_header": False})
    cg.add(fn)
    return str(cg.dump())


def compile_function(fn: ca.Function, *, only_if_cached: bool = False) -> ca.Function:
    """``fn`` compiled to C and loaded as ``casadi.external`` (module docstring).

    Parameters
    ----------
    fn : casadi.Function
        The function (SX or MX; its name becomes the C symbol).
    only_if_cached : bool
        Return the compiled function only if its shared object is already in the cache;
        otherwise return ``fn`` itself without compiling (the ``auto`` policy of the
        engines for runs too short to repay the compiler).

    Returns
    -------
    casadi.Function
        The compiled function, with ``fn``'s inputs and outputs; ``fn`` itself when
        compilation is off (``SMCDESIGN_JIT=0``), not cached (``only_if_cached``) or
        unavailable (:class:`CompileWarning`, once per process).
    """
    if jit_setting() is False:
        return fn
    src = source(fn)
    cc = _compiler()
    # the object depends on the source, the flags and CasADi's runtime ABI, not on which C
    # compiler binary built it: an object cached by one is loaded without any
    tag = f"{' '.join(COMPILE_FLAGS)}|casadi {_CASADI}\n"
    key = hashlib.sha256((tag + src).encode("utf-8")).hexdigest()[:24]
    hit = _LOADED.get(key)
    if hit is not None:
        return hit
    folder = cache_dir()
    so = folder / f"{fn.name()}_{key}.so"
    if not so.exists():
        if only_if_cached:
            return fn
        if cc is None:
            return _fallback(fn, NO_COMPILER)
        try:
            _build(cc, src, so)
        except (OSError, subprocess.CalledProcessError) as exc:
            return _fallback(fn, f"{cc} failed: {compiler_error(exc)}")
    try:
        ext = ca.external(fn.name(), str(so))
    except RuntimeError as exc:  # a corrupt or foreign object: rebuild once
        so.unlink(missing_ok=True)
        if cc is None or only_if_cached:
            return fn if only_if_cached else _fallback(fn, f"cannot load {so}: {exc}")
        try:
            _build(cc, src, so)
            ext = ca.external(fn.name(), str(so))
        except (OSError, RuntimeError, subprocess.CalledProcessError) as exc2:
            return _fallback(fn, f"cannot build/load {so}: {exc2}")
    _LOADED[key] = ext
    return ext


def _build(cc: str, src: str, so: Path) -> None:
    """Compile ``src`` into ``so`` atomically (temporary files in the same folder)."""
    so.parent.mkdir(parents=True, exist_ok=True)
    fd_c, c_path = tempfile.mkstemp(prefix=f".{so.stem}.", suffix=".c", dir=so.parent)
    fd_o, o_path = tempfile.mkstemp(prefix=f".{so.stem}.", suffix=".so.tmp", dir=so.parent)
    os.close(fd_o)
    try:
        with os.fdopen(fd_c, "w", encoding="utf-8") as fh:
            fh.write(src)
        subprocess.run([cc, *COMPILE_FLAGS, "-o", o_path, c_path], check=True,
                       capture_output=True, text=True)
        os.chmod(o_path, 0o755)
        os.replace(o_path, so)
    finally:
        for p in (c_path, o_path):
            try:
                os.unlink(p)
            except FileNotFoundError:
                pass


def evaluate(fn: ca.Function, *args: Any) -> list[NDArray[np.float64]]:
    """Evaluate ``fn`` on numeric ``args`` into numpy arrays through CasADi's zero-copy
    ``Function.buffer`` (converting large DM results to numpy costs more than a compiled
    run of the paper's loop). Dense inputs and outputs; a sparse one falls back to a call.
    An input given as one column of a mapped input is repeated for every step, as CasADi's
    own call does.
    """
    ins = []
    for i, a in enumerate(args):
        arr = np.asarray(a, dtype=float)
        rows, cols = fn.size1_in(i), fn.size2_in(i)
        if arr.size == rows and cols > 1:  # one column for every map/mapaccum step
            arr = np.repeat(arr.reshape(rows, 1), cols, axis=1)
        if arr.size != rows * cols or not fn.sparsity_in(i).is_dense():
            return [np.array(r, dtype=float) for r in fn.call(list(args))]
        ins.append(np.ascontiguousarray(arr.reshape(rows, cols).T))  # column-major
    outs = []
    for i in range(fn.n_out()):
        if not fn.sparsity_out(i).is_dense():
            return [np.array(r, dtype=float) for r in fn.call(list(args))]
        outs.append(np.empty((fn.size2_out(i), fn.size1_out(i))))
    buffers: Any = fn.buffer()
    buf, run = buffers
    for i, a in enumerate(ins):
        buf.set_arg(i, memoryview(a))  # type: ignore[arg-type]
    for i, o in enumerate(outs):
        buf.set_res(i, memoryview(o))  # type: ignore[arg-type]
    run()
    return [o.T for o in outs]


def _reset_for_tests() -> dict[str, Any]:
    """Forget the loaded objects and the one-time warning (tests of the fallback)."""
    _LOADED.clear()
    _WARNED.clear()
    return {}
