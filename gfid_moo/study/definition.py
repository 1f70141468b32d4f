"""Comparison studies (TOML files in studies/): which problems, algorithms, seeds and budget.

    label = "paper_study"
    problems = ["../problems/scara.toml", "pymoo:zdt1"]  # paths relative to this file, or pymoo:NAME
    algorithms = ["mpga", "nsga2", "agemoea2"]
    seeds = 11                # a count (seeds 0..10) or a list of seeds
    n_evals = 6000            # the evaluation budget of every run, or one per problem (the same for
                              # every algorithm): n_evals = { scara = 1000, zdt1 = 4000 }
    pop_size = 100
    rel_tol = 0.05            # optional: choose the simplest model within 5% of the best training error
    [quick]                   # optional overrides for --quick (label defaults to label + "_quick")
    seeds = 3
"""
from __future__ import annotations

import hashlib
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from gfid_moo.algorithms.factory import ALGORITHMS
from gfid_moo.algorithms.multi_population_ga import DEFAULT_SUBPOPULATIONS
from gfid_moo.toml_file import check_type, read_toml
from gfid_moo.errors import GfidMooError
from gfid_moo.search.settings import SearchSettings, check_settings
from gfid_moo.study.kept import RESULTS_VERSION

PYMOO_PREFIX = "pymoo:"
KEYS = {"label": str, "problems": list, "algorithms": list, "seeds": (int, list), "n_evals": (int, dict),
        "pop_size": int, "rel_tol": float}
QUICK_KEYS = set(KEYS) - {"problems"}


class StudyFileError(GfidMooError, ValueError):
    """A study file that cannot be run, naming the file and the key."""


@dataclass(frozen=True)
class ProblemRef:
    """One problem of a study: a gfid_moo problem file, or a pymoo test problem (`pymoo:zdt1`)."""

    key: str  # names the run files: the problem file's stem or the pymoo name
    source: str  # absolute path of the problem file, or "pymoo:NAME"

    @property
    def is_pymoo(self) -> bool:
        return self.source.startswith(PYMOO_PREFIX)

    def digest(self) -> str:
        """Changes when the problem changes: the file's bytes, or the pymoo name."""
        content = self.source.encode() if self.is_pymoo else Path(self.source).read_bytes()
        return hashlib.sha256(content).hexdigest()[:16]


@dataclass(frozen=True)
class RunSpec:
    """One run of a study: a problem and its search's settings."""

    problem: ProblemRef
    search: SearchSettings

    @property
    def name(self) -> str:
        return f"{self.problem.key}__{self.search.algorithm}__seed{self.search.seed}"

    def settings(self) -> dict:
        """What a run file must agree on to count as this run."""
        return {"problem": self.problem.key, "problem_digest": self.problem.digest(), **asdict(self.search),
                "results_version": RESULTS_VERSION}


@dataclass(frozen=True)
class StudyDefinition:
    label: str
    problems: tuple[ProblemRef, ...]
    algorithms: tuple[str, ...]
    seeds: tuple[int, ...]
    n_evals: int | dict  # one budget, or {problem key: budget}
    pop_size: int
    rel_tol: float = SearchSettings.rel_tol
    source: str = field(default="<code>", compare=False)

    @classmethod
    def from_toml(cls, path, quick: bool = False) -> "StudyDefinition":
        path = Path(path)
        return cls.from_dict(read_toml(path, StudyFileError, "study"), source=path, quick=quick)

    @classmethod
    def from_dict(cls, spec: dict, source="<dict>", quick: bool = False) -> "StudyDefinition":
        src = str(source)
        overrides = spec.get("quick", {})
        if not isinstance(overrides, dict):
            raise StudyFileError(f"{src}: [quick] must be a table")
        _check_keys(spec, set(KEYS) | {"quick"}, src, "")
        _check_keys(overrides, QUICK_KEYS, src, "quick.")
        for key in ("problems", "algorithms", "seeds", "n_evals", "pop_size"):
            if key not in spec:
                raise StudyFileError(f"{src}: missing key {key!r}")
        values = {k: v for k, v in spec.items() if k != "quick"}
        values.setdefault("label", Path(src).stem)
        values.setdefault("rel_tol", SearchSettings.rel_tol)
        where = dict.fromkeys(values, "")
        if quick:
            values["label"] = overrides.get("label", values["label"] + "_quick")
            values.update(overrides)
            where.update(dict.fromkeys(overrides, "quick."))
        for key, value in values.items():
            check_type(value, KEYS[key], f"{src}: {where[key]}{key}", StudyFileError)
            if key in ("problems", "algorithms") and not all(isinstance(v, str) for v in value):
                raise StudyFileError(f"{src}: {where[key]}{key} must be a list of strings, got {value!r}")
        base = Path(src).parent if src not in ("<dict>", "<code>") else Path.cwd()
        problems = tuple(_problem(p, base, f"{src}: {where['problems']}problems") for p in values["problems"])
        seeds = values["seeds"]
        if isinstance(seeds, int):
            if seeds < 1:
                raise StudyFileError(f"{src}: {where['seeds']}seeds must be >= 1, got {seeds}")
            seeds = list(range(seeds))
        study = cls(label=values["label"], problems=problems, algorithms=tuple(values["algorithms"]),
                    seeds=tuple(seeds), n_evals=values["n_evals"], pop_size=values["pop_size"],
                    rel_tol=float(values["rel_tol"]), source=src)
        study.validate(where)
        return study

    def validate(self, where: dict | None = None) -> None:
        src, where = self.source, where or {}
        at = lambda key: f"{src}: {where.get(key, '')}{key}"  # noqa: E731
        if not self.label or any(c in self.label for c in "/\\"):
            raise StudyFileError(f"{at('label')} must be a non-empty name without slashes, got {self.label!r}")
        if not self.problems:
            raise StudyFileError(f"{at('problems')} is empty")
        keys = [p.key for p in self.problems]
        if len(set(keys)) != len(keys):
            raise StudyFileError(f"{at('problems')}: two problems share a name: {keys}")
        if not self.algorithms:
            raise StudyFileError(f"{at('algorithms')} is empty")
        for name in self.algorithms:
            if name not in ALGORITHMS:
                raise StudyFileError(f"{at('algorithms')}: unknown algorithm {name!r} (known: {', '.join(ALGORITHMS)})")
        if len(set(self.algorithms)) != len(self.algorithms):
            raise StudyFileError(f"{at('algorithms')} lists an algorithm twice: {list(self.algorithms)}")
        if not self.seeds or any(not isinstance(s, int) or isinstance(s, bool) or s < 0 for s in self.seeds):
            raise StudyFileError(f"{at('seeds')} must be a count >= 1 or a list of integers >= 0, got {list(self.seeds)}")
        if len(set(self.seeds)) != len(self.seeds):
            raise StudyFileError(f"{at('seeds')} lists a seed twice: {list(self.seeds)}")
        check_settings({"pop_size": self.pop_size, "rel_tol": self.rel_tol},
                       {"pop_size": at("pop_size"), "rel_tol": at("rel_tol")}, StudyFileError)
        if "mpga" in self.algorithms and self.pop_size % DEFAULT_SUBPOPULATIONS:
            raise StudyFileError(f"{at('pop_size')} must be a multiple of {DEFAULT_SUBPOPULATIONS} for mpga "
                                 f"({DEFAULT_SUBPOPULATIONS} subpopulations), got {self.pop_size}")
        if isinstance(self.n_evals, dict):
            keys = [p.key for p in self.problems]
            if sorted(self.n_evals) != sorted(keys):
                raise StudyFileError(f"{at('n_evals')} must give a budget for each problem {keys}, "
                                     f"got {sorted(self.n_evals)}")
        for problem in self.problems:
            budget = self.budget(problem.key)
            if not isinstance(budget, int) or isinstance(budget, bool) or budget < self.pop_size:
                raise StudyFileError(f"{at('n_evals')} must be an integer >= pop_size ({self.pop_size}), "
                                     f"got {budget!r} for {problem.key}")

    def runs(self) -> list[RunSpec]:
        """Every (problem, algorithm, seed), problem-major."""
        return [RunSpec(p, SearchSettings(a, s, self.budget(p.key), self.pop_size, self.rel_tol))
                for p in self.problems for a in self.algorithms for s in self.seeds]

    def budget(self, problem_key: str) -> int:
        """The evaluation budget of every run on this problem."""
        return self.n_evals[problem_key] if isinstance(self.n_evals, dict) else self.n_evals

    def with_settings(self, **changes) -> "StudyDefinition":
        study = replace(self, **changes)
        study.validate()
        return study


def load_study(path, quick: bool = False) -> StudyDefinition:
    return StudyDefinition.from_toml(path, quick=quick)


def _check_keys(spec: dict, allowed: set, src: str, prefix: str) -> None:
    for key in spec:
        if key not in allowed:
            raise StudyFileError(f"{src}: unknown key {prefix}{key!r} (known: {', '.join(sorted(allowed))})")


def _problem(entry: str, base: Path, where: str) -> ProblemRef:
    if entry.startswith(PYMOO_PREFIX):
        name = entry[len(PYMOO_PREFIX):]
        from pymoo.problems import get_problem

        try:
            get_problem(name)
        except Exception as err:  # pymoo raises a bare Exception for unknown names
            raise StudyFileError(f"{where}: unknown pymoo problem {name!r}: {err}") from err
        return ProblemRef(name, entry)
    path = Path(entry)
    path = path if path.is_absolute() else base / path
    if not path.is_file():
        raise StudyFileError(f"{where}: problem file {entry!r} not found (looked for {path})")
    return ProblemRef(path.stem, str(path.resolve()))
