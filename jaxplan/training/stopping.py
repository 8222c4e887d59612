"""Stopping a run on request: SIGTERM (what a cluster scheduler sends before it kills) and SIGINT (Ctrl-C).

The first signal asks the training loop to stop after the chunk it is running; the loop then writes a
checkpoint and raises `Stopped`, which the command line turns into one line and exit code 128 + the signal
(143 for SIGTERM, 130 for SIGINT). A second Ctrl-C stops at once (KeyboardInterrupt), keeping the last
checkpoint. Handlers are installed only in the main thread (elsewhere Python allows none) and put back after.
"""

from __future__ import annotations

import signal
import sys
import threading

SIGNALS = (signal.SIGTERM, signal.SIGINT)


class Stopped(Exception):
    """The run stopped on a signal after writing a checkpoint; `code` is the exit code (128 + the signal)."""

    def __init__(self, message: str, signum: int):
        super().__init__(message)
        self.code = 128 + signum


class StopRequests:
    """A context in which SIGTERM and SIGINT set `signum` instead of ending the process."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self._previous: dict = {}

    def _handle(self, signum: int, _frame) -> None:
        if self.signum is not None and signum == signal.SIGINT:
            raise KeyboardInterrupt  # asked twice: now, without the chunk
        self.signum = signum
        sys.stderr.write(f"\n{signal.Signals(signum).name}: stopping after the current chunk and writing a "
                         "checkpoint" + (" (Ctrl-C again stops now, without it)\n" if signum == signal.SIGINT
                                         else "\n"))

    def __enter__(self) -> StopRequests:
        if threading.current_thread() is threading.main_thread():
            self._previous = {s: signal.signal(s, self._handle) for s in SIGNALS}
        return self

    def __exit__(self, *_exc) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)
