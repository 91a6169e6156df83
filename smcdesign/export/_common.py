"""Helpers shared by the C code of the controller step and the gain-table C header."""

from __future__ import annotations

import re

__all__ = ["_ident"]


def _ident(text: str) -> str:
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", text):
        raise ValueError(f"not a valid C identifier: {text!r}")
    return text
