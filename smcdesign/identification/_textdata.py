"""Text data files (``.csv`` / ``.txt``) as loggers write them: delimiter, decimal, units row.

The layout is *sniffed* from the header and the first :data:`SNIFF_ROWS` data rows:

* **delimiter**: comma, semicolon, tab or runs of whitespace — the one that splits the
  header and every sampled row into the same number (the most) of fields, all numeric.
  Two delimiters that both do so but split differently are refused as ambiguous.
* **decimal separator**: a point, or a comma when the delimiter is not a comma
  (``1,5;2,5``). A file whose sampled cells use both is refused; a one-column file whose
  cells read ``1,5`` is refused as ambiguous (one column with decimal commas, or two
  columns under a one-name header?). After sniffing, a cell with the other separator is
  an error naming its row, line and column.
* **units row**: a row right below the header whose cells are all non-numeric (empty
  cells allowed, at least one not) is a row of units (``s,um,N``; brackets such as
  ``[s]`` or ``(s)`` are stripped). It is returned per column, not read as data.

When no layout fits (a bad cell, a ragged row ...), the file is read as comma-separated
(or with the separator its header shows) so that the error names the offending row,
line and column.
"""

from __future__ import annotations

import array
import csv
import re
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from smcdesign.errors import DataError

__all__ = ["read_text_table", "TextTable", "SNIFF_ROWS"]

FloatArray = NDArray[np.float64]

#: Data rows (after the header and a units row) the layout is sniffed from.
SNIFF_ROWS = 50

#: Candidate delimiters in order of preference (``None``: runs of whitespace).
_DELIMITERS: tuple[str | None, ...] = (",", ";", "\t", None)
_DELIM_NAME = {",": "comma", ";": "semicolon", "\t": "tab", None: "whitespace"}

_DECIMAL_COMMA = re.compile(r"^[+-]?(\d+,\d*|,\d+)([eE][+-]?\d+)?$")


@dataclass(frozen=True)
class TextTable:
    """Columns of a text data file and what was sniffed.

    Attributes
    ----------
    columns : dict of str to ndarray
        Header name to values (float64).
    first_line : int
        File line (from 1) of the first data row.
    units : dict of str to str
        Header name to the unit of its units row (only non-empty cells).
    delimiter : str
        ``","``, ``";"``, ``"\\t"`` or ``"whitespace"``.
    decimal : str
        ``"."`` or ``","``.
    """

    columns: dict[str, FloatArray]
    first_line: int
    units: dict[str, str]
    delimiter: str
    decimal: str


def _splitter(path: Path, delim: str | None) -> Callable[[str, int], list[str]]:
    if delim is None:
        return lambda line, _lineno: line.split()

    def split(line: str, lineno: int) -> list[str]:
        try:
            return next(csv.reader([line], delimiter=delim), [])
        except csv.Error as exc:  # e.g. a field longer than csv.field_size_limit()
            raise DataError(f"{path}: line {lineno} cannot be read as CSV ({exc})") from None

    return split


def _number_kind(cell: str, delim: str | None) -> str | None:
    """``"point"``, ``"comma"`` (decimal comma), ``"plain"`` (no separator) or None."""
    s = cell.strip()
    if not s:
        return None
    if delim != "," and _DECIMAL_COMMA.match(s):
        return "comma"
    try:
        float(s)
    except ValueError:
        return None
    return "point" if "." in s else "plain"


def _is_units_row(rec: list[str], ncols: int, delim: str | None) -> bool:
    cells = [c.strip() for c in rec]
    return (len(cells) == ncols and any(cells)
            and all(_number_kind(c, delim) is None for c in cells if c))


@dataclass(frozen=True)
class _Layout:
    delim: str | None
    ncols: int
    units_row: bool
    kinds: Counter[str]
    splits: tuple[tuple[str, ...], ...]
    first: dict[str, tuple[int, int, int]]  # kind -> (line, row, column) of its first cell


def _try_layout(path: Path, delim: str | None, header: str, hline: int,
                sample: list[tuple[int, str]]) -> _Layout | None:
    split = _splitter(path, delim)
    try:
        head = split(header, hline)
        rows = [split(line, n) for n, line in sample]
    except DataError:
        return None
    ncols = len(head)
    units = bool(rows) and _is_units_row(rows[0], ncols, delim)
    data = rows[1:] if units else rows
    kinds: Counter[str] = Counter()
    first: dict[str, tuple[int, int, int]] = {}
    lines = sample[1:] if units else sample
    for k, (rec, (lineno, _line)) in enumerate(zip(data, lines, strict=True)):
        if len(rec) != ncols:
            return None
        for j, cell in enumerate(rec):
            kind = _number_kind(cell, delim)
            if kind is None:
                return None
            kinds[kind] += 1
            first.setdefault(kind, (lineno, k + 1, j))
    splits = tuple(tuple(c.strip() for c in r) for r in [head, *rows])
    return _Layout(delim, ncols, units, kinds, splits, first)


def _sniff(path: Path, header: str, hline: int,
           sample: list[tuple[int, str]]) -> tuple[str | None, bool]:
    """``(delimiter, decimal_comma)`` of the file (see the module docstring)."""
    layouts = [lay for d in _DELIMITERS
               if (lay := _try_layout(path, d, header, hline, sample)) is not None]
    # decimal commas under a header that commas split into more names: a comma file
    n_comma = header.count(",") + 1
    layouts = [lay for lay in layouts if not (lay.kinds["comma"] and n_comma > lay.ncols)]
    if not layouts or not sample:  # the strict reader names the bad row: header's separator
        for d in (";", "\t"):
            if d in header and "," not in header:
                return d, False
        return ",", False
    best = max(lay.ncols for lay in layouts)
    top = [lay for lay in layouts if lay.ncols == best]
    distinct = {lay.splits: lay for lay in top}
    if len(distinct) > 1:
        names = " and ".join(_DELIM_NAME[lay.delim] for lay in distinct.values())
        raise DataError(
            f"{path}: the delimiter is ambiguous: {names} both split the header (line "
            f"{hline}) and the first rows into {best} numeric columns; use one delimiter"
        )
    lay = top[0]
    comma, point = lay.kinds["comma"], lay.kinds["point"]
    if comma and point:
        odd, usual = ("point", "commas") if point <= comma else ("comma", "points")
        lineno, row, j = lay.first["point" if point <= comma else "comma"]
        cell = lay.splits[lineno - hline - (1 if lay.units_row else 0)][j]
        raise DataError(
            f"{path}: column {lay.splits[0][j]!r}: row {row} (line {lineno}) is {cell[:40]!r}, "
            f"with a decimal {odd}, but the file's first rows use decimal {usual} "
            f"({point} cells with points, {comma} with commas); write one decimal separator"
        )
    if comma and lay.ncols == 1:
        raise DataError(
            f"{path}: ambiguous layout: one header name (line {hline}) over cells such as "
            f"{lay.splits[-1][0]!r} — one column with decimal commas, or two comma-separated "
            "columns? Use ';' between columns or a decimal point"
        )
    return lay.delim, bool(comma)


def _strip_unit(cell: str) -> str:
    s = cell.strip()
    if len(s) >= 2 and (s[0], s[-1]) in (("[", "]"), ("(", ")")):
        s = s[1:-1].strip()
    return s


def read_text_table(path: Path, blob: bytes) -> TextTable:
    """Read a text data file (UTF-8; ``#`` comment and blank lines before the header).

    Raises
    ------
    DataError
        Not UTF-8, no header, an empty or repeated column name, an ambiguous delimiter
        or decimal separator, a blank line inside the data, a row with a different number
        of fields, a cell that is not a number (or uses the other decimal separator),
        no data rows. The message names the file and the line (and row and column).
    """
    try:
        text = blob.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        bad_line = blob[: exc.start].count(b"\n") + 1
        raise DataError(
            f"{path}: line {bad_line} is not UTF-8 text ({exc.reason}); a data file must be a "
            "UTF-8 CSV file"
        ) from None
    lines = text.splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    start = 0
    while start < len(lines) and (not lines[start].strip() or lines[start].startswith("#")):
        start += 1
    if start >= len(lines):
        raise DataError(f"{path}: empty file (expected a header row)")
    hline = start + 1
    body = lines[start + 1:]
    sample = [(hline + 1 + k, ln) for k, ln in enumerate(body[:SNIFF_ROWS + 1]) if ln.strip()]
    delim, decimal_comma = _sniff(path, lines[start], hline, sample)
    split = _splitter(path, delim)
    header = [h.strip() for h in split(lines[start], hline)]
    if any(not h for h in header):
        raise DataError(f"{path}: line {hline} (header) has an empty column name")
    dup = sorted(h for h, n in Counter(header).items() if n > 1)  # linear in the columns
    if dup:
        shown = ", ".join(repr(d) for d in dup[:10]) + (" ..." if len(dup) > 10 else "")
        raise DataError(f"{path}: line {hline} (header) repeats column name(s) {shown}")
    ncols = len(header)
    units: dict[str, str] = {}
    if body and body[0].strip():
        rec = split(body[0], hline + 1)
        if _is_units_row(rec, ncols, delim):
            units = {h: u for h, c in zip(header, rec, strict=True) if (u := _strip_unit(c))}
            body = body[1:]
    first = hline + 1 + (1 if units else 0)
    values = array.array("d")
    nrows = 0
    other = "." if decimal_comma else ","
    for k, line in enumerate(body):
        lineno = first + k
        rec = split(line, lineno) if line.strip() else []
        if not rec:
            raise DataError(f"{path}: line {lineno} (row {k + 1}) is blank inside the data")
        if len(rec) != ncols:
            raise DataError(
                f"{path}: line {lineno} (row {k + 1}) has {len(rec)} fields but the header "
                f"has {ncols}: column lengths differ"
            )
        for name, cell in zip(header, rec, strict=True):
            s = cell.strip()
            if other in s and (decimal_comma or delim != ","):
                sep = "point" if decimal_comma else "comma"
                usual = "commas" if decimal_comma else "points"
                raise DataError(
                    f"{path}: column {name!r}: row {k + 1} (line {lineno}) is {s[:40]!r}, "
                    f"with a decimal {sep}, but the file's first rows use decimal {usual}"
                )
            try:
                values.append(float(s.replace(",", ".") if decimal_comma else s))
            except ValueError:
                what = "an empty cell" if not s else f"{s[:40]!r}, not a number"
                raise DataError(
                    f"{path}: column {name!r}: row {k + 1} (line {lineno}) is {what}"
                ) from None
        nrows += 1
    if not nrows:
        raise DataError(f"{path}: no data rows after the header")
    arr = np.frombuffer(values, dtype=float).reshape(nrows, ncols)
    return TextTable(
        columns={h: arr[:, j] for j, h in enumerate(header)},
        first_line=first,
        units=units,
        delimiter="whitespace" if delim is None else delim,
        decimal="," if decimal_comma else ".",
    )
