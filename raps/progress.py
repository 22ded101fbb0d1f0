"""Training progress output: a tqdm bar on a terminal, one plain line every few percent otherwise.

In a non-interactive log (CI, `nohup`, a Ray worker) a redrawing bar writes a carriage-return frame per
refresh and turns a run's log into megabytes; a line per `every_percent` of the run stays readable.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO


class LineProgress:
    """The subset of tqdm's interface the trainers use (`update`, `set_postfix`, `close`), printing
    `desc: step/total (pct%) rate postfix` each time the run crosses another `every_percent`."""

    def __init__(
        self,
        total: int,
        initial: int = 0,
        desc: str = "",
        every_percent: float = 5.0,
        stream: TextIO | None = None,
    ):
        if total < 1:
            raise ValueError(f"total must be a positive number of steps, got {total!r}")
        if not 0 < every_percent <= 100:
            raise ValueError(f"every_percent must be in (0, 100], got {every_percent!r}")
        self.total, self.n, self.desc = int(total), int(initial), desc
        self.stream = stream if stream is not None else sys.stdout
        self._every = every_percent / 100.0 * self.total
        self._next = (int(self.n // self._every) + 1) * self._every
        self._postfix = ""
        self._t0, self._n0 = time.perf_counter(), self.n
        self.lines = 0
        self._printed_at: int | None = None

    def update(self, n: int = 1) -> None:
        self.n += int(n)
        if self.n >= self._next or self.n >= self.total:
            self._print()
            while self._next <= self.n:
                self._next += self._every

    def set_postfix(self, **values) -> None:
        self._postfix = " ".join(f"{k}={v}" for k, v in values.items())

    def close(self) -> None:
        if self._printed_at != self.n:
            self._print()

    def _print(self) -> None:
        elapsed = time.perf_counter() - self._t0
        rate = (self.n - self._n0) / elapsed if elapsed > 0 else 0.0
        pct = 100.0 * self.n / self.total
        line = f"{self.desc}: {self.n}/{self.total} steps ({pct:.0f}%) {rate:.1f} steps/s {self._postfix}"
        print(line.rstrip(), file=self.stream, flush=True)
        self.lines += 1
        self._printed_at = self.n


def progress_bar(total: int, initial: int, desc: str):
    """tqdm (on stderr, as tqdm draws) when stderr is a terminal, else `LineProgress` on stdout."""
    if sys.stderr.isatty():
        from tqdm.auto import tqdm

        return tqdm(total=total, initial=initial, unit="step", desc=desc, mininterval=1.0)
    return LineProgress(total, initial, desc)
