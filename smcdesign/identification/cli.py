"""``smcdesign identify static|dynamic|drive`` (placeholder until the identification lands)."""

from __future__ import annotations

import argparse

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``identify`` command group."""
    p = sub.add_parser("identify", help="fit friction / drive parameters to measured data")
    p.add_subparsers(dest="what", metavar="WHAT")
