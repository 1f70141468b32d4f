"""Archive of every mutually non-dominated solution evaluated: pymoo's MultiObjectiveArchive, unbounded."""
from __future__ import annotations

import numpy as np
from pymoo.core.duplicate import HashDuplicateElimination
from pymoo.util.archive import MultiObjectiveArchive


def x_key(item) -> bytes:
    """An individual's X as bytes (pymoo's HashDuplicateElimination applies its key to the key again)."""
    return item if isinstance(item, bytes) else np.ascontiguousarray(item.X).tobytes()


class NonDominatedArchive(MultiObjectiveArchive):
    """The feasible non-dominated solutions added so far, one per distinct X (by the archive's
    `duplicate_elimination`); while none is feasible, the least infeasible. `add` returns the updated archive.

    pymoo's, but unbounded (pymoo's truncates beyond 200 members at random), picklable with its
    settings (an ndarray subclass pickles without its attributes, so a checkpoint could not add to it),
    and finding duplicates by hashing X (pymoo's default compares every pair: minutes for long bit strings)."""

    def __new__(cls, individuals=(), max_size=None, truncate_size=None, **kwargs):
        kwargs.setdefault("duplicate_elimination", HashDuplicateElimination(func=x_key))
        return super().__new__(cls, individuals=list(individuals), max_size=max_size, truncate_size=truncate_size,
                               **kwargs)

    def __reduce__(self):
        return _rebuild, (type(self), list(self), dict(self.__dict__))


def _rebuild(cls, individuals, settings):
    return cls(individuals, **settings)
