"""SIGTERM and SIGINT (a cluster's preemption, Ctrl-C) as a clean stop of the fast trainer.

A signal never cuts an update or a checkpoint save in half: while the trainer is between two safe
points the signal is only remembered, and `raise_if_requested` turns it into `TrainingInterrupted`
at the next one, where every piece of state (policy, optimizer, RNG, log) belongs to the same step
and a checkpoint of that step can be written. Around work that changes no training state (loading
the data, an env evaluation) the signal raises at once, so the stop comes within seconds. A second
signal while the first is being handled ends the process the default way: the checkpoints are
published atomically, so `last` still names a complete one.
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class TrainingInterrupted(Exception):
    """Training stopped on a signal; `exit_code` is the shell's `128 + signal number` (130, 143)."""

    def __init__(self, signum: int, message: str = "") -> None:
        self.signum = signum
        self.signal_name = signal.Signals(signum).name
        super().__init__(message or f"interrupted by {self.signal_name}")

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


class StopOnSignal:
    """Context manager installing the SIGINT/SIGTERM handlers (main thread only; a no-op elsewhere).

    Signals raise at once by default; inside `deferred()` they wait for `raise_if_requested()` or the
    end of the block.
    """

    def __init__(self) -> None:
        self.signum: int | None = None
        self._deferred = 0
        self._previous: dict[int, object] = {}

    def __enter__(self) -> StopOnSignal:
        if threading.current_thread() is threading.main_thread():
            self._previous = {s: signal.signal(s, self._handle) for s in STOP_SIGNALS}
        return self

    def __exit__(self, *exc) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)
        self._previous = {}

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.signum is not None:  # the second signal: stop now, the default way
            signal.signal(signum, signal.SIG_DFL)
            os.kill(os.getpid(), signum)
            return
        self.signum = signum
        if not self._deferred:
            raise TrainingInterrupted(signum)

    @property
    def requested(self) -> bool:
        return self.signum is not None

    def raise_if_requested(self) -> None:
        if self.signum is not None:
            raise TrainingInterrupted(self.signum)

    @contextmanager
    def deferred(self) -> Iterator[None]:
        """A block a signal does not interrupt (it is raised at the next `raise_if_requested`)."""
        self._deferred += 1
        try:
            yield
        finally:
            self._deferred -= 1

    @contextmanager
    def immediate(self) -> Iterator[None]:
        """Inside `deferred()`, a block a signal interrupts at once (it changes no training state)."""
        self.raise_if_requested()
        saved, self._deferred = self._deferred, 0
        try:
            yield
        finally:
            self._deferred = saved
