"""How a search runs and chooses its model: the one schema of `identify`, `gfid-moo identify`'s options, the
study files and the study scripts. Each setting's name, default, bounds and help are written here once."""
from __future__ import annotations

import math
from numbers import Integral, Real
from dataclasses import dataclass, field, fields

from gfid_moo.algorithms.factory import ALGORITHMS
from gfid_moo.errors import UsageError


def option(default, flag: str, doc: str, minimum=None, below=None, choices=None):
    """A field of SearchSettings: its command-line flag, help and bounds (minimum <= value < below)."""
    return field(default=default, metadata={"flag": flag, "doc": doc, "minimum": minimum, "below": below,
                                            "choices": choices})


@dataclass(frozen=True)
class SearchSettings:
    """One search: algorithm, seed and budget, and the choice's tolerance; invalid values raise UsageError."""

    algorithm: str = option("nsga2", "--algorithm", " | ".join(ALGORITHMS), choices=ALGORITHMS)
    seed: int = option(0, "--seed", "random seed of the search", minimum=0)
    n_evals: int = option(10_000, "--evals", "budget of objective evaluations", minimum=1)
    pop_size: int = option(100, "--pop-size", "population size (mpga: a multiple of its subpopulations)", minimum=2)
    rel_tol: float = option(0.05, "--tolerance", "choose the simplest model within this relative error of the best",
                            minimum=0.0, below=1.0)

    def __post_init__(self):
        check_settings({f.name: getattr(self, f.name) for f in fields(self)})

    @classmethod
    def add_arguments(cls, parser) -> None:
        """The command-line options of every setting, with the schema's defaults and help."""
        for f in fields(cls):
            kind = {"int": int, "float": float}.get(str(f.type), str)
            parser.add_argument(f.metadata["flag"], dest=f.name, type=kind, default=f.default, help=f.metadata["doc"])

    @classmethod
    def from_arguments(cls, args) -> "SearchSettings":
        """The settings of parsed options; a bad value is named by its flag."""
        values = {f.name: getattr(args, f.name) for f in fields(cls)}
        check_settings(values, {f.name: f.metadata["flag"] for f in fields(cls)})
        return cls(**values)


def check_settings(values: dict, names: dict | None = None, error=UsageError) -> None:
    """Raises `error` naming the first of `values` ({setting: value}) outside the schema, by names[setting]."""
    schema = {f.name: f for f in fields(SearchSettings)}
    for name, value in values.items():
        problem = _violation(schema[name], value)
        if problem:
            raise error(f"{(names or {}).get(name, name)} {problem}")


def _violation(f, value) -> str | None:
    meta = f.metadata
    if meta["choices"] is not None:
        return None if value in meta["choices"] else f"must be one of {meta['choices']}, got {value!r}"
    if str(f.type) == "int":
        if not isinstance(value, Integral) or isinstance(value, bool):
            return f"must be an integer >= {meta['minimum']}, got {value!r}"
        return None if value >= meta["minimum"] else f"must be >= {meta['minimum']}, got {value!r}"
    number = isinstance(value, Real) and not isinstance(value, bool)
    if number and math.isfinite(value) and meta["minimum"] <= value < meta["below"]:
        return None
    return f"must be a finite number in [{meta['minimum']}, {meta['below']}), got {value!r}"
