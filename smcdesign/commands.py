"""Sub-commands ``reproduce``, ``simulate``, ``analyze``, ``gains``, ``codegen``."""

from __future__ import annotations

import argparse

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the study commands."""
    del sub
