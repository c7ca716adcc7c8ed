"""Feedback during every long phase: a bar on a terminal, a line every few seconds in a pipe.

``tqdm`` draws a bar only where it can redraw a line; in a pipe or a CI log its carriage
returns pile up on one line, so rotorlab showed nothing there (a 10,000-run batch flew 46 s
in silence). :class:`Progress` is the one progress object of rotorlab's long phases
(batches, comparisons, campaigns, tunings, the benchmark): on a terminal it is a tqdm bar;
elsewhere it prints a line to stderr every :data:`LINE_EVERY_S` seconds — also while no run
finishes (one long run, a compilation, a cluster with no worker) — so a log shows that the
work goes on, how far it is and for how long it has run.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from typing import Any, TextIO

LINE_EVERY_S = 10.0
"""Seconds between progress lines when stderr is not a terminal (default of
``$ROTORLAB_PROGRESS_EVERY_S``)."""


def line_every_s() -> float:
    """``$ROTORLAB_PROGRESS_EVERY_S`` [s] (default :data:`LINE_EVERY_S`); anything but a
    positive number is refused naming the variable."""
    text = os.environ.get("ROTORLAB_PROGRESS_EVERY_S")
    if text is None:
        return LINE_EVERY_S
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not value > 0 or value == float("inf"):
        raise ValueError(
            f"ROTORLAB_PROGRESS_EVERY_S: must be a number of seconds > 0, got {text!r}"
        )
    return value


def _clock(seconds: float) -> str:
    s = int(seconds)
    return f"{s // 60} min {s % 60:02d} s" if s >= 60 else f"{seconds:.0f} s"


class Progress:
    """Progress of ``total`` units of work (``unit``: "run", "trial", ...).

    ``update(n)`` counts finished work, ``set_postfix_str`` adds a note (e.g. failures),
    ``write(msg)`` prints a line above the bar, ``close()`` ends it (also as a context
    manager). ``stream`` defaults to stderr; ``tty`` forces the mode (tests).
    """

    def __init__(
        self,
        total: int,
        *,
        unit: str,
        desc: str,
        initial: int = 0,
        stream: TextIO | None = None,
        tty: bool | None = None,
        every_s: float | None = None,
    ) -> None:
        self.total, self.unit, self.desc = int(total), unit, desc
        self.n = int(initial)
        self.postfix = ""
        self.stream = stream if stream is not None else sys.stderr
        self.every_s = line_every_s() if every_s is None else float(every_s)
        self.t0 = time.monotonic()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        is_tty = bool(getattr(self.stream, "isatty", lambda: False)()) if tty is None else tty
        self._bar: Any = None
        if is_tty:
            from tqdm import tqdm

            self._bar = tqdm(
                total=total,
                initial=initial,
                unit=unit,
                desc=desc,
                leave=False,
                dynamic_ncols=True,
                file=self.stream,
            )
        self._thread = threading.Thread(target=self._tick, name="rotorlab-progress", daemon=True)
        self._thread.start()

    # ---- what the work calls
    def update(self, n: int = 1) -> None:
        with self._lock:
            self.n += int(n)
            if self._bar is not None:
                self._bar.update(n)

    def set_postfix_str(self, text: str) -> None:
        with self._lock:
            self.postfix = text
            if self._bar is not None:
                self._bar.set_postfix_str(text)

    def set_description(self, desc: str) -> None:
        with self._lock:
            self.desc = desc
            if self._bar is not None:
                self._bar.set_description(desc)

    def write(self, msg: str, file: Any = None) -> None:
        with self._lock:
            if self._bar is not None:
                self._bar.write(msg, file=self.stream)
            else:
                print(msg, file=self.stream, flush=True)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        with self._lock:
            if self._bar is not None:
                self._bar.close()
                self._bar = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # ---- the ticker
    def line(self) -> str:
        """The progress line a pipe shows, e.g. ``beuchat-step: 4,000/10,000 runs (40 %),
        18 s, about 27 s left``."""
        elapsed = time.monotonic() - self.t0
        done = f"{self.n:,}/{self.total:,} {self.unit}s"
        if self.total > 0:
            done += f" ({100.0 * self.n / self.total:.0f} %)"
        text = f"{self.desc}: {done}, {_clock(elapsed)}"
        if 0 < self.n < self.total:
            text += f", about {_clock(elapsed * (self.total - self.n) / self.n)} left"
        return text + (f" ({self.postfix})" if self.postfix else "")

    def _tick(self) -> None:
        # a terminal: redraw once a second (the elapsed time moves while no unit finishes);
        # a pipe: one line every every_s seconds
        period = 1.0 if self._bar is not None else self.every_s
        while not self._stop.wait(period):
            with self._lock:
                if self._bar is not None:
                    self._bar.refresh()
                else:
                    print(self.line(), file=self.stream, flush=True)


__all__ = ["LINE_EVERY_S", "Progress", "line_every_s"]
