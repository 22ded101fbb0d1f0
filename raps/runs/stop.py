"""Stopping a run on SIGTERM (a SLURM job's end, a preempted node, `docker stop`, a sweep driver that is
itself stopped) without losing what it trained.

While `raps.train.train` runs, SIGTERM only records the request (`on_sigterm`): the run finishes the env
step or update it is in, goes on to its next boundary (the end of the current episode in every env, and
of the PPO rollout: the points an exact resume can start from), writes its metrics row if one is due and
a checkpoint there, and raises `Terminated`, a SystemExit with status 143 (128 + SIGTERM, what a
shell reports for a process SIGTERM killed). `raps train --resume` then continues from that checkpoint,
so the resumed run's metrics equal an uninterrupted run's. A second SIGTERM changes nothing; SIGKILL
still kills at once (resume then starts from the last scheduled checkpoint).
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Iterator
from pathlib import Path

#: Exit status of a run stopped by SIGTERM (128 + 15).
EXIT_CODE = 128 + signal.SIGTERM

_requested = threading.Event()


class Terminated(SystemExit):
    """A run stopped by SIGTERM after checkpointing env step `step` (exit status `EXIT_CODE`)."""

    def __init__(self, run: Path, step: int):
        super().__init__(EXIT_CODE)
        self.run, self.step = Path(run), step

    def __str__(self) -> str:
        return (
            f"stopped by SIGTERM at env step {self.step}, checkpointed in "
            f"{self.run / 'checkpoints' / f'step_{self.step}'}; continue with --resume"
        )


def requested() -> bool:
    """Whether SIGTERM arrived while a run was under `on_sigterm` (or `request` was called)."""
    return _requested.is_set()


def request() -> None:
    """Ask the running run to stop at its next boundary, as SIGTERM does."""
    _requested.set()


def _handler(signum, frame) -> None:
    if not _requested.is_set():
        # os.write, not print: the main thread may be inside a write to the same stream.
        os.write(2, b"SIGTERM: stopping at the end of the current episode, after a checkpoint\n")
    _requested.set()


@contextlib.contextmanager
def on_sigterm() -> Iterator[None]:
    """SIGTERM requests a stop (`requested`) inside this block instead of killing the process; the
    previous handler is back afterwards. Outside the main thread (where Python cannot set signal
    handlers) the block runs with SIGTERM's handling unchanged."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _requested.clear()
    previous = signal.signal(signal.SIGTERM, _handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
