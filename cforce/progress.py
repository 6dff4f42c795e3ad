"""Progress of long work on standard error, whether or not anyone watches a terminal.

:func:`progress_bar` is the one helper every long computation of both packages
reports through (atlas build, exact C-obstacle, sweeps, campaigns, Table I,
the laws' comparison, the reproduction's parts):

* on a terminal, a `tqdm <https://tqdm.github.io>`_ bar, as before;
* otherwise (standard error redirected to a file or a pipe), plain lines that a
  log can be read by while it grows: one per step when there are at most
  :data:`LINE_EVERY_STEP` steps (the parts of a run), else one per 10 % of the
  steps (trials, cells), each with the elapsed time and an estimate of what is
  left (the mean time per step so far, times the steps left);
* nothing when disabled (``progress=False``, a command's ``--quiet``).

Standard output is never written: a command's JSON stays alone there.
:meth:`Progress.note` prints a line (a part's time as it ends) without
breaking the bar.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Iterable, Iterator
from typing import IO, Any

from tqdm import tqdm

#: Up to this many steps, the plain lines report every step; beyond, every tenth.
LINE_EVERY_STEP = 10


def _seconds(s: float) -> str:
    """A duration for a log line: ``42 s``, ``3 min 05 s``."""
    if s < 60:
        return f"{s:.1f} s" if s < 10 else f"{s:.0f} s"
    minutes, rest = divmod(int(round(s)), 60)
    return f"{minutes} min {rest:02d} s"


class Progress:
    """Progress over ``total`` steps of ``unit`` (see the module docstring).

    Args:
        total: number of steps.
        desc: what is being done (the line's and the bar's label).
        unit: what a step is (``"trial"``, ``"part"``, ``"cell"``).
        enabled: ``False`` reports nothing.
        stream: where to write (default: standard error at the time of writing).
        bar: draw a tqdm bar (default: whether ``stream`` is a terminal).
    """

    def __init__(
        self, total: int, desc: str, unit: str = "step", enabled: bool = True,
        stream: IO[str] | None = None, bar: bool | None = None,
    ) -> None:  # fmt: skip
        self.total, self.desc, self.unit, self.enabled = int(total), desc, unit, enabled
        self._stream = stream
        self.count = 0
        self.start = time.perf_counter()
        self._reported = 0
        use_bar = self.stream.isatty() if bar is None else bar
        self._bar = None
        if enabled and use_bar:
            self._bar = tqdm(total=self.total, desc=desc, unit=unit, file=self.stream, leave=False)

    @property
    def stream(self) -> IO[str]:
        return sys.stderr if self._stream is None else self._stream

    @property
    def elapsed(self) -> float:
        """Seconds since the start."""
        return time.perf_counter() - self.start

    def remaining(self) -> float | None:
        """Estimated seconds left (mean time per step so far), ``None`` before the first step."""
        if self.count == 0:
            return None
        return self.elapsed / self.count * max(self.total - self.count, 0)

    def update(self, n: int = 1, what: str = "") -> None:
        """``n`` more steps done; ``what`` (the last one, its time) is printed with them:
        in the plain line, or on a line of its own above the bar."""
        self.count += n
        if not self.enabled:
            return
        if self._bar is not None:
            if what:
                self._bar.write(f"{self.desc}: {what}", file=self.stream)
            self._bar.update(n)
            return
        if self.total <= LINE_EVERY_STEP:
            due = self.count > self._reported
        else:
            due = self.count * 10 // max(self.total, 1) > self._reported * 10 // max(self.total, 1)
            due = due or self.count >= self.total > self._reported
        if due:
            self._reported = self.count
            self._line(what)

    def _line(self, what: str) -> None:
        pct = 100.0 * self.count / self.total if self.total else 100.0
        left = self.remaining()
        rest = "" if left is None or self.count >= self.total else f", about {_seconds(left)} left"
        done = f" ({what})" if what else ""
        self.write(
            f"{self.desc}: {self.count}/{self.total} {self.unit}s{done}, {pct:.0f} %, "
            f"{_seconds(self.elapsed)} elapsed{rest}"
        )

    def note(self, text: str) -> None:
        """Print ``text`` as a line of its own (above the bar, if one is drawn)."""
        if self.enabled:
            self.write(text)

    def write(self, text: str) -> None:
        if self._bar is not None:
            self._bar.write(text, file=self.stream)
        else:
            print(text, file=self.stream, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def progress_bar(total: int, desc: str, unit: str = "step", enabled: bool = True) -> Progress:
    """A :class:`Progress` on standard error: a bar on a terminal, plain lines elsewhere."""
    return Progress(total, desc, unit, enabled)


def track(items: Iterable, desc: str, unit: str = "step", enabled: bool = True,
          total: int | None = None) -> Iterator:  # fmt: skip
    """Iterate over ``items``, reporting each one done (``tqdm(items)`` in spirit)."""
    items = list(items) if total is None else items
    n = len(items) if total is None else total
    with Progress(n, desc, unit, enabled) as bar:
        for item in items:
            yield item
            bar.update()
