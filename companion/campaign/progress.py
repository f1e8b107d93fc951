"""A plain-text progress bar with an ETA, written to the stream the caller gives (the CLI's
stderr): redrawn in place on a terminal (at most 5 times a second), one line every 10 %
otherwise (a log file, a CI job)."""

from __future__ import annotations

import time

BAR_WIDTH = 28
REDRAW_S = 0.2
STEP_FRACTION = 0.1


def _clock(seconds: float) -> str:
    seconds = int(round(seconds))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


class Progress:
    """Progress of ``total`` runs to fly now (the resumed ones are not counted)."""

    def __init__(self, name: str, total: int, stream, tty: bool | None = None):
        self.name = name
        self.total = total
        self.stream = stream
        self.tty = self.stream.isatty() if tty is None else tty
        self.start = time.monotonic()
        self.done = 0
        self.failed = 0
        self._drawn_at = 0.0
        self._next_step = STEP_FRACTION

    def line(self) -> str:
        fraction = self.done / self.total if self.total else 1.0
        filled = int(BAR_WIDTH * fraction)
        elapsed = time.monotonic() - self.start
        rate = self.done / elapsed if elapsed > 0 else 0.0
        eta = _clock((self.total - self.done) / rate) if rate > 0 else "?"
        bar = "#" * filled + "-" * (BAR_WIDTH - filled)
        return (f"campaign {self.name} [{bar}] {self.done}/{self.total} "
                f"({100 * fraction:.0f} %) {rate:.2f} runs/s, elapsed {_clock(elapsed)}, "
                f"ETA {eta}, failed {self.failed}")

    def update(self, failed: bool) -> None:
        self.done += 1
        self.failed += int(bool(failed))
        now = time.monotonic()
        if self.tty:
            if now - self._drawn_at >= REDRAW_S or self.done == self.total:
                self._drawn_at = now
                self._write("\r" + self.line())
        elif self.total and self.done / self.total >= self._next_step - 1e-12:
            while self.done / self.total >= self._next_step - 1e-12:
                self._next_step += STEP_FRACTION
            self._write(self.line() + "\n")

    def close(self) -> None:
        if self.tty and self.done:
            self._write("\n")

    def _write(self, text: str) -> None:
        self.stream.write(text)
        self.stream.flush()
