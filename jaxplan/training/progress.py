"""The progress bar a run prints on stderr between its compiled chunks."""

from __future__ import annotations

import sys
import threading
import time


class Progress:
    """A one-line progress bar on stderr (a line per update when stderr is not a terminal)."""

    def __init__(self, total: int, seeds: int = 1, every_s: float = 10.0):
        self.total, self.seeds, self.every_s = total, seeds, every_s
        self.tty = sys.stderr.isatty()
        self._first = threading.Event()
        self._lock = threading.Lock()

    def wait_for_first_chunk(self, done: int = 0) -> None:
        """Until the first update, a bar every `every_s` seconds saying the first chunk (its compile included) is
        still running, so a run is seen alive long before its first chunk ends; `done` (steps already trained,
        a resumed run's) may be set later through `self.done`."""
        started = time.perf_counter()
        self.done = done

        def beat() -> None:
            while not self._first.wait(self.every_s):
                with self._lock:
                    if self._first.is_set():
                        return
                    done = self.done
                    self._write(f"[{'.' * 24}] {100 * done / self.total:5.1f}% {done}/{self.total} | compiling and "
                                f"running the first chunk, {time.perf_counter() - started:.0f} s so far")

        threading.Thread(target=beat, daemon=True, name="progress").start()

    def _write(self, text: str) -> None:
        sys.stderr.write(("\r" + text) if self.tty else (text + "\n"))
        sys.stderr.flush()

    def update(self, steps: int, row: dict) -> None:
        """`steps` of each seed; `row["steps_per_s"]` is the last chunk's rate over all seeds, which excludes
        the first chunk's compile."""
        fraction = steps / self.total
        rate = row["steps_per_s"]
        eta = (self.total - steps) * self.seeds / max(rate, 1e-9)
        bar = "#" * int(24 * fraction) + "." * (24 - int(24 * fraction))
        # Before the first update (the replay still filling) the metrics hold no loss and no Q: say so instead.
        learning = row["loss"] is not None
        loss = f"loss {row['loss']:.4f} | Q {row['mean_q']:.2f}" if learning else "filling replay, no update yet"
        if row.get("teacher_agreement") is not None:
            loss += f" | teacher {row['teacher_agreement']:.2f}"
        episodes = ("no episode ended yet" if row["episode_return"] is None else
                    f"return {row['episode_return']:.2f} | success {row['success_rate']:.2f}")
        text = (f"[{bar}] {100 * fraction:5.1f}% {steps}/{self.total} | {rate:6.0f} env steps/s | "
                f"eps {row['epsilon']:.3f} | {loss} | {episodes} | ETA {eta / 60:.1f} min")
        with self._lock:
            self._first.set()
            self._write(text)

    def stop(self) -> None:
        """No more heartbeats (the loop ended before its first update, or after it)."""
        self._first.set()

    def close(self) -> None:
        self._first.set()
        if self.tty:
            sys.stderr.write("\n")
