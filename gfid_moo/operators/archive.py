"""Archive of every mutually non-dominated solution evaluated: pymoo's MultiObjectiveArchive, unbounded."""
from __future__ import annotations

from pymoo.util.archive import MultiObjectiveArchive


class NonDominatedArchive(MultiObjectiveArchive):
    """The feasible non-dominated solutions added so far, one per distinct X (by the archive's
    `duplicate_elimination`); while none is feasible, the least infeasible. `add` returns the updated archive.

    pymoo's, but unbounded (pymoo's truncates beyond 200 members at random) and picklable with its
    settings (an ndarray subclass pickles without its attributes, so a checkpoint could not add to it)."""

    def __new__(cls, individuals=(), max_size=None, truncate_size=None, **kwargs):
        return super().__new__(cls, individuals=list(individuals), max_size=max_size, truncate_size=truncate_size,
                               **kwargs)

    def __reduce__(self):
        return _rebuild, (type(self), list(self), dict(self.__dict__))


def _rebuild(cls, individuals, settings):
    return cls(individuals, **settings)
