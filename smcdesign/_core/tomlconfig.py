"""Reading TOML configuration files: every error names the file, the table and the key.

:func:`read_toml` parses a file (bounded size, clear errors); :class:`Table` reads one table
with typed accessors (numbers reject booleans and strings, booleans reject strings) and
:meth:`Table.finish` refuses keys nobody asked for.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from smcdesign._core.validate import real
from smcdesign.errors import ConfigError

__all__ = ["read_toml", "Table", "MAX_CONFIG_BYTES"]

#: Largest configuration file read [bytes] (a config is a few kB; this refuses /dev/zero).
MAX_CONFIG_BYTES = 4 * 1024 * 1024


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file; :class:`ConfigError` naming the file for every failure."""
    try:
        import tomllib
    except ModuleNotFoundError:  # pragma: no cover - Python 3.10
        import tomli as tomllib  # type: ignore[no-redef]
    p = Path(path)
    if not p.exists():
        raise ConfigError(f"config file not found: {p}")
    if not p.is_file():
        raise ConfigError(f"{p}: not a regular file")
    try:
        with p.open("rb") as fh:
            data = fh.read(MAX_CONFIG_BYTES + 1)
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read ({exc.strerror or exc})") from None
    if len(data) > MAX_CONFIG_BYTES:
        raise ConfigError(f"{p}: larger than {MAX_CONFIG_BYTES} bytes; not a config file")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{p}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: invalid TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(f"{p}: invalid TOML: nested too deeply") from None


class Table:
    """One TOML table: typed access, and an error for every key nobody read.

    Parameters
    ----------
    src : str
        File name for messages.
    name : str
        Dotted table name for messages (``"rig.instruments"``).
    data : mapping
        The parsed table (anything else raises :class:`ConfigError`).
    """

    def __init__(self, src: str, name: str, data: Any):
        if not isinstance(data, Mapping):
            raise ConfigError(f"{src}: [{name}] must be a table, got {type(data).__name__}")
        self.src, self.name, self.data = src, name, dict(data)
        self.used: set[str] = set()

    def where(self, key: str | None = None) -> str:
        """``"file: [table] key"`` for messages."""
        return f"{self.src}: [{self.name}]" + (f" {key}" if key else "")

    def has(self, key: str) -> bool:
        """Whether ``key`` is present."""
        return key in self.data

    def get(self, key: str, default: Any = None) -> Any:
        """Raw value (marks the key as read)."""
        self.used.add(key)
        return self.data.get(key, default)

    def number(self, key: str, default: float | None, unit: str, *, positive: bool = False,
               nonneg: bool = False) -> float:
        """A finite real number (not a bool, not a string)."""
        val = self.get(key, default)
        if val is None:
            raise ConfigError(f"{self.where(key)}: missing (a number [{unit}])")
        try:
            minimum = 0.0 if (positive or nonneg) else None
            return real(key, val, unit, minimum=minimum, strict=positive)
        except ValueError as exc:
            raise ConfigError(f"{self.where(key)}: {exc}") from None

    def optional_number(self, key: str, unit: str, *, positive: bool = False,
                        nonneg: bool = False) -> float | None:
        """A number, or ``None`` when the key is absent."""
        if key not in self.data:
            self.used.add(key)
            return None
        return self.number(key, None, unit, positive=positive, nonneg=nonneg)

    def numbers(self, key: str, default: Sequence[float], unit: str, *,
                positive: bool = False, nonneg: bool = False) -> tuple[float, ...]:
        """A non-empty list of numbers."""
        val = self.get(key, list(default))
        if not isinstance(val, list) or not val:
            raise ConfigError(f"{self.where(key)}: must be a non-empty list of numbers "
                              f"[{unit}], got {val!r}")
        minimum = 0.0 if (positive or nonneg) else None
        try:
            return tuple(real(f"{key}[{i}]", v, unit, minimum=minimum, strict=positive)
                         for i, v in enumerate(val))
        except ValueError as exc:
            raise ConfigError(f"{self.where(key)}: {exc}") from None

    def integer(self, key: str, default: int | None, *, minimum: int | None = None,
                maximum: int | None = None) -> int:
        """An integer (not a bool, not a float)."""
        val = self.get(key, default)
        if isinstance(val, bool) or not isinstance(val, int):
            raise ConfigError(f"{self.where(key)}: must be an integer, got {val!r}")
        if minimum is not None and val < minimum or maximum is not None and val > maximum:
            raise ConfigError(
                f"{self.where(key)}: must be in [{minimum}, {maximum}], got {val!r}"
            )
        return int(val)

    def choice(self, key: str, default: str, options: Sequence[str]) -> str:
        """One of ``options`` (strings)."""
        val = self.get(key, default)
        if not isinstance(val, str) or val not in options:
            raise ConfigError(f"{self.where(key)}: must be one of {list(options)}, got {val!r}")
        return val

    def boolean(self, key: str, default: bool) -> bool:
        """``true`` or ``false`` (a string "false" is refused, not read as true)."""
        val = self.get(key, default)
        if not isinstance(val, bool):
            raise ConfigError(f"{self.where(key)}: must be true or false, got {val!r}")
        return val

    def name_string(self, key: str, default: str) -> str:
        """A non-empty identifier-like name (letters, digits, ``_ - .``), no spaces."""
        val = self.get(key, default)
        if not isinstance(val, str) or not val or any(
            not (c.isalnum() or c in "_-.") for c in val
        ):
            raise ConfigError(
                f"{self.where(key)}: must be a non-empty name of letters, digits, '_', '-' or "
                f"'.', got {val!r}"
            )
        return val

    def sub(self, key: str, *, required: bool = False) -> Table:
        """A sub-table (empty when absent and not required)."""
        if key not in self.data:
            if required:
                raise ConfigError(f"{self.src}: missing table [{self.name}.{key}]")
            self.used.add(key)
            return Table(self.src, f"{self.name}.{key}" if self.name else key, {})
        self.used.add(key)
        return Table(self.src, f"{self.name}.{key}" if self.name else key, self.data[key])

    def finish(self) -> None:
        """Raise :class:`ConfigError` naming every key that was not read."""
        extra = sorted(set(self.data) - self.used)
        if extra:
            label = f"[{self.name}] " if self.name else "top level: "
            raise ConfigError(f"{self.src}: {label}unknown key(s): {', '.join(extra)}")

