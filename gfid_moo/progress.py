"""Progress on stderr for long work: silent when stderr is not a terminal, unless forced."""
from __future__ import annotations

import sys


class Progress:
    """A one-line progress display on stderr (silent when stderr is not a terminal, unless forced)."""

    def __init__(self, label: str, enabled: bool | None = None):
        self.label = label
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self._last = -1

    def __call__(self, fraction: float) -> None:
        percent = int(100 * fraction)
        if self.enabled and percent != self._last:
            self._last = percent
            end = "\n" if percent >= 100 else ""
            print(f"\r{self.label}: {percent:3d}%", end=end, file=sys.stderr, flush=True)
