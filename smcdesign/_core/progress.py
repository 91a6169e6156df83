"""Progress bars for long runs: tqdm on stderr, off when stderr is not a terminal or when the
caller says ``quiet``.

Library functions that loop over work items take a ``progress`` argument: ``None`` or
``False`` (silent, the default for library calls), ``True`` (a bar when stderr is a TTY), or
a callable ``(i, n)`` called after each item (tests, GUIs). :func:`track` wraps an iterable
accordingly.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterable, Iterator
from typing import Any, TypeVar

__all__ = ["track", "Stages", "Busy", "Progress"]

T = TypeVar("T")

#: What a ``progress`` argument may be.
Progress = bool | Callable[[int, int], Any] | None


def track(items: Iterable[T], progress: Progress, *, total: int | None = None,
          desc: str = "") -> Iterator[T]:
    """Iterate over ``items``, reporting progress as ``progress`` says (module docstring).

    Examples
    --------
    >>> seen = []
    >>> list(track([10, 20], lambda i, n: seen.append((i, n)), total=2))
    [10, 20]
    >>> seen
    [(1, 2), (2, 2)]
    """
    if total is None:
        try:
            total = len(items)  # type: ignore[arg-type]
        except TypeError:
            total = None
    if callable(progress):
        n = total if total is not None else 0
        for i, item in enumerate(items, start=1):
            yield item
            progress(i, n)
        return
    if progress and sys.stderr.isatty():
        from tqdm import tqdm

        yield from tqdm(items, total=total, desc=desc, file=sys.stderr, leave=False,
                        dynamic_ncols=True)
        return
    yield from items


class Stages:
    """A progress report over ``total`` named stages of one computation (module docstring).

    Examples
    --------
    >>> seen = []
    >>> st = Stages(lambda i, n: seen.append((i, n)), total=2, desc="study")
    >>> st.step("fit"); st.step("runs"); st.close()
    >>> seen
    [(1, 2), (2, 2)]
    """

    def __init__(self, progress: Progress, *, total: int, desc: str = ""):
        self._cb = progress if callable(progress) else None
        self._i, self._n = 0, total
        self._bar: Any = None
        if self._cb is None and progress and sys.stderr.isatty():
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=desc, file=sys.stderr, leave=False,
                             dynamic_ncols=True)

    def step(self, name: str = "") -> None:
        """One stage done (``name``: what comes next, shown beside the bar)."""
        self._i += 1
        if self._cb is not None:
            self._cb(self._i, self._n)
        elif self._bar is not None:
            self._bar.set_postfix_str(name, refresh=False)
            self._bar.update(1)

    def close(self) -> None:
        """Remove the bar."""
        if self._bar is not None:
            self._bar.close()


class Busy:
    """A progress indicator for one long call whose steps are not visible (a solver): the
    elapsed time on stderr, refreshed twice a second, when stderr is a terminal and
    ``enabled``; nothing otherwise. Use as a context manager.

    Examples
    --------
    >>> with Busy("fit", enabled=False):
    ...     pass
    """

    def __init__(self, desc: str, *, enabled: bool = True):
        self.desc = desc
        self.enabled = bool(enabled) and sys.stderr.isatty()
        self._stop: Any = None
        self._thread: Any = None

    def __enter__(self) -> Busy:
        if self.enabled:
            import threading

            from tqdm import tqdm

            bar = tqdm(total=None, desc=self.desc, file=sys.stderr, leave=False,
                       bar_format="{desc}: {elapsed}", dynamic_ncols=True)
            self._stop = threading.Event()

            def tick() -> None:
                while not self._stop.wait(0.5):
                    bar.refresh()
                bar.close()

            self._thread = threading.Thread(target=tick, daemon=True)
            self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        if self._stop is not None:
            self._stop.set()
            self._thread.join(timeout=2.0)
