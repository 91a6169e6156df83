"""Shared internals: validation, atomic I/O, TOML reading."""


__all__ = [
]
