"""smcdesign: control design for precision motion systems with friction."""

__version__ = "0.1.0"
__all__ = ["__version__"]
