"""Column names and units of :func:`smcdesign.identification.data.load_data`.

* units: :data:`SI_UNITS` (unit label → SI unit and factor) and :func:`scaled_unit`, the
  label of values read in a unit and multiplied by a scale factor;
* column names: ``name``, ``name[k]`` (matrix column k, from 1), ``struct.field`` (MATLAB
  struct), parsed by :func:`parse_spec` and followed by :func:`struct_field` and
  :func:`matrix_column`; :func:`matrix_aliases` names a matrix's columns;
* :func:`resolve_scale`: scale factors given per role or per column name.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from smcdesign.errors import DataError

__all__ = ["SI_UNITS", "canonical_unit", "scaled_unit", "parse_spec", "Spec",
           "matrix_aliases", "struct_field", "matrix_column", "resolve_scale"]


# ---------------------------------------------------------------------------------------
# units
# ---------------------------------------------------------------------------------------
def _si_table() -> dict[str, tuple[str, float]]:
    base = {
        "s": ("s", 1.0), "ms": ("s", 1e-3), "us": ("s", 1e-6), "µs": ("s", 1e-6),
        "ns": ("s", 1e-9), "min": ("s", 60.0),
        "m": ("m", 1.0), "cm": ("m", 1e-2), "mm": ("m", 1e-3), "um": ("m", 1e-6),
        "µm": ("m", 1e-6), "nm": ("m", 1e-9),
        "rad": ("rad", 1.0), "mrad": ("rad", 1e-3), "urad": ("rad", 1e-6),
        "µrad": ("rad", 1e-6), "deg": ("rad", math.pi / 180), "°": ("rad", math.pi / 180),
        "N": ("N", 1.0), "mN": ("N", 1e-3), "kN": ("N", 1e3),
        "N·m": ("N·m", 1.0), "mN·m": ("N·m", 1e-3), "kN·m": ("N·m", 1e3),
        "V": ("V", 1.0), "mV": ("V", 1e-3), "A": ("A", 1.0), "mA": ("A", 1e-3),
        "rpm": ("rad/s", 2 * math.pi / 60),
    }
    out = dict(base)
    for num in ("m", "cm", "mm", "um", "µm", "nm", "rad", "mrad", "urad", "µrad", "deg", "°"):
        si, k = base[num]
        out[f"{num}/s"] = (f"{si}/s", k)
        out[f"{num}/ms"] = (f"{si}/s", k * 1e3)
        out[f"{num}/s^2"] = out[f"{num}/s²"] = (f"{si}/s²", k)
    return out


#: Unit label → (SI unit, factor to SI), for the units of a CSV units row. Spellings:
#: ``um`` / ``µm``, ``N·m`` / ``Nm`` / ``N*m`` / ``N.m``, ``deg`` / ``°``, ``rpm``.
SI_UNITS: Mapping[str, tuple[str, float]] = MappingProxyType(_si_table())


def canonical_unit(unit: str) -> str:
    u = unit.strip().replace("μ", "µ")  # Greek mu to micro sign
    return re.sub(r"(?<=N)(m|\*m|\.m| m)\b", "·m", u)


def scaled_unit(unit: str, factor: float) -> str:
    """The unit of values read in ``unit`` and multiplied by ``factor``.

    The SI unit when ``unit`` is known and ``factor`` is its conversion to SI (to 1e-9);
    ``unit`` itself for a factor of 1; else ``"<unit> × <factor>"`` (in the file's unit,
    scaled), so that a label never claims a unit the values are not in.
    """
    if factor == 1.0:
        return unit
    known = SI_UNITS.get(canonical_unit(unit))
    if known is not None and math.isclose(factor, known[1], rel_tol=1e-9):
        return known[0]
    return f"{unit} × {factor:g}"


# ---------------------------------------------------------------------------------------
# column names: plain, name[k], struct.field
# ---------------------------------------------------------------------------------------
_SPEC_RE = re.compile(r"^(?P<base>[^\[\]]+?)\s*(?:\[\s*(?P<idx>\d+)\s*\])?$")


@dataclass(frozen=True)
class Spec:
    """A column name parsed: ``path`` (the variable, then struct fields) and ``index``."""

    text: str
    path: tuple[str, ...]
    index: int | None  # 1-based column of a matrix


def parse_spec(p: Path, text: str) -> Spec:
    m = _SPEC_RE.match(text.strip())
    if m is None:
        raise DataError(
            f"{p}: column {text!r} is not a column name, NAME[k] (matrix column k, from 1) "
            "or STRUCT.FIELD"
        )
    idx = None if m["idx"] is None else int(m["idx"])
    if idx == 0:
        raise DataError(f"{p}: column {text!r}: matrix columns are counted from 1, as in "
                        "MATLAB's name(:,1)")
    path = tuple(s.strip() for s in m["base"].split("."))
    if any(not s for s in path):
        raise DataError(f"{p}: column {text!r} has an empty struct field name")
    return Spec(text, path, idx)


def matrix_aliases(p: Path, matrix_columns: Mapping[str, Sequence[str]] | None
                    ) -> dict[str, str]:
    """``{"t": "data[1]", ...}`` from ``{"data": ["t", ...]}``."""
    out: dict[str, str] = {}
    for var, names in (matrix_columns or {}).items():
        if isinstance(names, str) or not names:
            raise DataError(f"{p}: the columns of matrix {var!r} must be a list of names")
        for j, name in enumerate(names, start=1):
            name = str(name).strip()
            if not name:
                continue  # an unused column
            if name in out:
                raise DataError(f"{p}: column name {name!r} is given twice for matrices")
            out[name] = f"{var}[{j}]"
    return out


def struct_field(p: Path, spec: Spec, value: Any) -> Any:
    """Follow ``spec.path[1:]`` through (1×1) MATLAB structs (scipy record arrays)."""
    for depth, name in enumerate(spec.path[1:], start=1):
        here = ".".join(spec.path[:depth])
        arr = np.asarray(value)
        fields = arr.dtype.names
        if not fields:
            raise DataError(
                f"{p}: column {spec.text!r}: {here!r} is not a struct (shape {arr.shape}, "
                f"dtype {arr.dtype}), it has no field {name!r}"
            )
        if arr.size != 1:
            raise DataError(
                f"{p}: column {spec.text!r}: {here!r} is a {'×'.join(map(str, arr.shape))} "
                "struct array; only a single struct (1×1) is read"
            )
        if name not in fields:
            raise DataError(
                f"{p}: column {spec.text!r}: struct {here!r} has no field {name!r}; fields: "
                f"{', '.join(fields)}"
            )
        value = arr.reshape(-1)[0][name]
    return value


def matrix_column(p: Path, spec: Spec, value: Any) -> Any:
    """Column ``spec.index`` (from 1) of a 2-D value (a vector counts as one column)."""
    arr = np.asarray(value)
    var = spec.text[: spec.text.rindex("[")].strip()
    if arr.ndim == 1 or (arr.ndim == 2 and arr.shape[0] == 1):
        arr = arr.reshape(-1, 1)
    if arr.ndim != 2:
        raise DataError(f"{p}: column {spec.text!r}: {var!r} has shape {arr.shape}, not an "
                        "N×k matrix")
    k = spec.index or 1
    if k > arr.shape[1]:
        raise DataError(
            f"{p}: column {spec.text!r}: {var!r} is {arr.shape[0]}×{arr.shape[1]}, it has no "
            f"column {k} (columns 1 to {arr.shape[1]})"
        )
    return arr[:, k - 1]


def resolve_scale(p: Path, scale: Mapping[str, float] | None,
                   columns: Mapping[str, str]) -> dict[str, float]:
    """Role → factor from factors given per role or per column name (unambiguously)."""
    out: dict[str, float] = {}
    for key, factor in (scale or {}).items():
        by_col = [r for r, c in columns.items() if c == key]
        if key in columns and by_col and by_col != [key]:
            raise DataError(
                f"{p}: scale for {key!r} is ambiguous: it is the signal {key!r} and the "
                f"column of signal {by_col[0]!r}"
            )
        roles = [key] if key in columns else by_col
        if not roles:
            raise DataError(
                f"{p}: scale given for unknown signal(s) or column(s) {key!r}; signals are "
                f"{', '.join(columns)}, their columns "
                f"{', '.join(repr(c) for c in columns.values())}"
            )
        if not (isinstance(factor, (int, float)) and not isinstance(factor, bool)
                and math.isfinite(factor) and factor != 0):
            raise DataError(f"{p}: scale for {key!r} must be a finite non-zero number")
        for role in roles:
            if role in out and out[role] != float(factor):
                raise DataError(f"{p}: two different scales given for signal {role!r}")
            out[role] = float(factor)
    return out
