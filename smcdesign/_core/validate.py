"""Shared scalar validation helpers (private).

Every public constructor and function of the package checks its scalar arguments the same
way: a real number (``numbers.Real``, numpy scalars included; ``bool``/``np.bool_`` rejected),
finite, and optionally ``> minimum`` or ``>= minimum``. The error messages name the field,
its unit and the offending value. Two unit styles exist: ``"x must be > 0 [s], got -1.0"``
(default) and, with ``unit_suffix=True``, ``"x must be > 0 s, got -1.0 s"`` (metrics and
references).
"""

from __future__ import annotations

import math
import numbers

import numpy as np

__all__ = ["fmt", "real", "positive", "nonnegative", "integer_choice"]


def fmt(value: object) -> str:
    """repr of a value for messages; numpy scalars print as plain Python numbers."""
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        return repr(float(value))
    return repr(value)


def real(name: str, value: object, unit: str | None = None, *, minimum: float | None = None,
         strict: bool = False, owner: str | None = None, what: str | None = None,
         unit_suffix: bool = False) -> float:
    """Return ``value`` as a float, raising ``ValueError`` unless it is a finite real number.

    ``minimum`` adds the bound ``value >= minimum`` (``>`` when ``strict``). ``owner`` prefixes
    the field name (``"Step.t0"``). ``what`` replaces the requirement in every message (e.g.
    ``"a finite sample period > 0"``) for callers whose wording is fixed.
    """
    label = f"{owner}.{name}" if owner else name
    bracket = f" [{unit}]" if unit and not unit_suffix else ""
    suffix = f" {unit}" if unit and unit_suffix else ""
    if not isinstance(value, numbers.Real) or isinstance(value, (bool, np.bool_)):
        need = what or ("a real number" + (f" in {unit}" if suffix else ""))
        raise ValueError(
            f"{label} must be {need}{bracket}, got {value!r} of type {type(value).__name__}"
        )
    out = float(value)
    if not math.isfinite(out):
        raise ValueError(f"{label} must be {what or 'finite'}{bracket}, got {out!r}{suffix}")
    if minimum is not None and (out <= minimum if strict else out < minimum):
        need = what or f"{'>' if strict else '>='} {minimum:g}{suffix}"
        raise ValueError(f"{label} must be {need}{bracket}, got {out!r}{suffix}")
    return out


def positive(name: str, value: object, unit: str | None = None, *,
             owner: str | None = None, unit_suffix: bool = False) -> float:
    """:func:`real` with ``value > 0``."""
    return real(name, value, unit, minimum=0.0, strict=True, owner=owner,
                unit_suffix=unit_suffix)


def nonnegative(name: str, value: object, unit: str | None = None) -> float:
    """:func:`real` with ``value >= 0``."""
    return real(name, value, unit, minimum=0.0)


def integer_choice(name: str, value: object, choices: tuple[int, ...]) -> int:
    """Validate an integer option (bools are rejected, numpy integers accepted)."""
    if (not isinstance(value, numbers.Integral) or isinstance(value, (bool, np.bool_))
            or int(value) not in choices):
        raise ValueError(f"{name} must be one of {choices}, got {value!r}")
    return int(value)
