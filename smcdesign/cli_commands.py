"""Registry of CLI sub-commands: each feature module contributes a ``register`` function."""

from __future__ import annotations

import argparse
import importlib

__all__ = ["register_all", "COMMAND_MODULES"]

#: Modules that define ``register(subparsers)``; missing ones are an install error.
COMMAND_MODULES = (
    "smcdesign.identification.cli",
    "smcdesign.commands",
    "smcdesign.analysis_cli",
)


def register_all(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Import each command module and let it add its sub-commands."""
    for name in COMMAND_MODULES:
        module = importlib.import_module(name)
        module.register(sub)
