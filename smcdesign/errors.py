"""Typed exceptions of smcdesign. The CLI turns each into one line on stderr and exit 2."""

from __future__ import annotations

__all__ = ["SmcDesignError", "DataError", "ConfigError"]


class SmcDesignError(Exception):
    """Base class of the toolbox's own errors."""


class DataError(SmcDesignError, ValueError):
    """Bad measured data: names the file, column and row where possible."""


class ConfigError(SmcDesignError, ValueError):
    """Bad study/testbed configuration: names the file, table and key."""
