"""Progress of a long job on stderr: a tqdm bar on a terminal, plain lines elsewhere (a CI log sees them).

A job names its stages (:meth:`Progress.stage`: one line each, wherever the output goes) and, where it has a
count (variants, files, starts), advances it (:meth:`Progress.advance`): on a terminal a tqdm bar with its
rate and ETA; otherwise a line at most every ``every_s`` seconds and one at the end. The library takes a
Progress (or None: silent), so a notebook can pass its own or nothing; only the CLI decides where it goes.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

#: Plain lines of a counted stage at most this often [s of wall-clock time].
EVERY_S = 5.0


class Progress:
    def __init__(self, name: str, *, stream: TextIO | None = None, terminal: bool | None = None,
                 every_s: float = EVERY_S):
        self.name = name
        self.stream = stream if stream is not None else sys.stderr
        self.terminal = self.stream.isatty() if terminal is None else terminal
        self.every_s = every_s
        self._t0 = time.monotonic()
        self._bar = None
        self._count: tuple[str, int, int] | None = None
        self._last_line = self._count_t0 = 0.0

    def _line(self, text: str) -> None:
        print(f"{self.name}: [{time.monotonic() - self._t0:6.1f} s] {text}", file=self.stream, flush=True)

    def stage(self, text: str) -> None:
        """A stage begins (one line, on a terminal too)."""
        self._close_count()
        self._line(text)

    def start_count(self, text: str, total: int, unit: str = "") -> None:
        """A counted stage of ``total`` items begins."""
        self._close_count()
        self._count = (text, 0, total)
        self._count_t0 = time.monotonic()
        if self.terminal:
            from tqdm import tqdm

            self._bar = tqdm(total=total, unit=f" {unit}" if unit else "it", desc=f"{self.name}: {text}",
                             file=self.stream)
        else:
            self._line(f"{text}: 0 of {total}")
            self._last_line = time.monotonic()

    def advance(self, n: int = 1, note: str = "") -> None:
        if self._count is None:
            return
        text, done, total = self._count
        done += n
        self._count = (text, done, total)
        if self._bar is not None:
            self._bar.update(n)
            if note:
                self._bar.set_postfix_str(note, refresh=False)
            return
        now = time.monotonic()
        if done >= total or now - self._last_line >= self.every_s:
            self._last_line = now
            elapsed = now - self._count_t0
            self._line(f"{text}: {done} of {total}" + (f" ({note})" if note else "")
                       + (f", about {elapsed / done * (total - done):.0f} s left" if 0 < done < total else ""))

    def _close_count(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        self._count = None

    def close(self, text: str | None = None) -> None:
        self._close_count()
        if text:
            self._line(text)
