"""The package's one error family: every error a user's input, file or request causes derives from
GfidMooError, so that a caller (the command line) catches them all at once and a bug keeps its traceback."""
from __future__ import annotations


class GfidMooError(Exception):
    """Base of every user-facing error of gfid_moo."""


class UsageError(GfidMooError, ValueError):
    """A bad argument or setting, named in the message."""


class SearchError(GfidMooError, RuntimeError):
    """A search or a choice that has nothing to return (no feasible solution, no consistent model)."""
