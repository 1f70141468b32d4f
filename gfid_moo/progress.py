"""Progress on stderr for long work: silent when stderr is not a terminal, unless forced."""
from __future__ import annotations

import os
import sys

FORCE_PROGRESS = "GFID_MOO_PROGRESS"  # "1": show progress off a terminal too (the main job reads it from a pipe)


def on_terminal(stream=None) -> bool:
    """Whether progress goes to `stream` (stderr): it is a terminal, or FORCE_PROGRESS is "1"."""
    stream = sys.stderr if stream is None else stream
    return os.environ.get(FORCE_PROGRESS) == "1" or (hasattr(stream, "isatty") and stream.isatty())


class Progress:
    """A one-line progress display on stderr (silent when stderr is not a terminal, unless forced)."""

    def __init__(self, label: str, enabled: bool | None = None):
        self.label = label
        self.enabled = on_terminal() if enabled is None else enabled
        self._last = -1

    def __call__(self, fraction: float) -> None:
        percent = int(100 * fraction)
        if self.enabled and percent != self._last:
            self._last = percent
            end = "\n" if percent >= 100 else ""
            print(f"\r{self.label}: {percent:3d}%", end=end, file=sys.stderr, flush=True)
