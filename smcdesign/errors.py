"""Typed exceptions of smcdesign.

The CLI (:func:`smcdesign.cli.main`) turns each into one line on stderr: exit status 2 for
bad input (every class here but :class:`SolverError`), 3 for a :class:`SolverError`.
"""

from __future__ import annotations

__all__ = [
    "SmcDesignError",
    "DataError",
    "ConfigError",
    "ModelError",
    "FitError",
    "SolverError",
    "NonFiniteStateError",
]


class SmcDesignError(Exception):
    """Base class of the toolbox's own errors."""


class DataError(SmcDesignError, ValueError):
    """Bad measured data: names the file, column and row where possible."""


class ConfigError(SmcDesignError, ValueError):
    """Bad study/testbed configuration: names the file, table and key."""


class ModelError(SmcDesignError, ValueError):
    """A model (plant, friction, controller) cannot be built or used as asked."""


class FitError(SmcDesignError, ValueError):
    """The data cannot determine what a fit was asked for (names the parameter and why)."""


class SolverError(SmcDesignError, RuntimeError):
    """A numerical solver (IPOPT, a conic solver, an integrator) failed: not bad input."""


class NonFiniteStateError(SmcDesignError, FloatingPointError):
    """A simulated state became NaN or infinite; the message names the step and time."""
