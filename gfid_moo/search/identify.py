"""Run an algorithm on a GreyBoxFuzzyProblem and choose the model (section 5)."""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass

import numpy as np
import pandas as pd
from pymoo.core.algorithm import Algorithm
from pymoo.core.callback import Callback
from pymoo.core.decision_making import DecisionMaking
from pymoo.core.duplicate import DefaultDuplicateElimination
from pymoo.core.population import Population
from pymoo.optimize import minimize

from gfid_moo.algorithms.factory import make_algorithm
from gfid_moo.algorithms.multi_population_ga import MultiPopulationGA
from gfid_moo.coding.gray_problem import GrayCodedProblem
from gfid_moo.search.checkpoint import Checkpoint, CheckpointCallback, search_key
from gfid_moo.search.settings import SearchSettings, check_settings
from gfid_moo.data.budget import check_memory
from gfid_moo.data.joint_data import JointData
from gfid_moo.greybox.fuzzy_model import FuzzyGreyBoxModel, predict_models
from gfid_moo.greybox.mass_matrix import MassMatrixCheck, check_mass_matrix, has_inertia
from gfid_moo.operators.archive import NonDominatedArchive
from gfid_moo.problems.greybox_fuzzy import GreyBoxFuzzyProblem, joint_errors
from gfid_moo.problems.pipeline import BuiltProblem
from gfid_moo.problems.member_fit import MemberFit
from gfid_moo.errors import SearchError, UsageError
from gfid_moo.threads import thread_map


# bytes per individual, INDIVIDUAL_BYTES + 8 FLOATS_PER_VARIABLE n_var: pymoo's individuals, offspring, the
# evaluation's chunks, the archive and the front's refit (tracemalloc: 60-66 KB on the 51 variables of a
# tiny problem, real or Gray-coded)
INDIVIDUAL_BYTES, FLOATS_PER_VARIABLE = 96 * 1024, 16
NO_FINITE_ERROR = ("no solution with a finite error to choose from (are the data's torques finite and of a "
                   "sensible size?)")


class SimplestWithinTolerance(DecisionMaking):
    """pymoo decision making, `do(F)` -> index: the simplest solution (fewest MFs + rules, F[:, 1:]) whose error
    F[:, 0] is within rel_tol of the most precise one; ties go to the lower error (the paper: under the required
    precision, prefer structure). Rows with a non-finite error are never chosen; with none left, ValueError."""

    def __init__(self, rel_tol: float = SearchSettings.rel_tol, **kwargs):
        super().__init__(**kwargs)
        check_settings({"rel_tol": rel_tol}, {"rel_tol": "the tolerance"})
        self.rel_tol = rel_tol

    def do(self, F, *args, **kwargs) -> int:
        F = np.asarray(F, dtype=float)
        if F.ndim != 2 or not len(F):  # pymoo's do would return None for no point and read 1-D F as one point
            raise UsageError(NO_FINITE_ERROR)
        return super().do(F, *args, **kwargs)

    def _do(self, F, **kwargs) -> int:
        ok = np.isfinite(F).all(axis=1)
        if not ok.any():
            raise UsageError(NO_FINITE_ERROR)
        best = F[ok, 0].min()
        within = ok & (F[:, 0] <= best * (1 + self.rel_tol) + 1e-12)
        candidates = np.flatnonzero(within)
        order = np.lexsort((F[candidates, 0], F[candidates, 1:].sum(axis=1)))
        return int(candidates[order[0]])


def _objectives(pop) -> np.ndarray:
    return pop.get("F")


class Heartbeat(Callback):
    """A line on `stream` (default stderr) at most every `every_s` seconds: evaluations done of n_evals, time."""

    def __init__(self, label: str, n_evals: int, every_s: float = 10.0, stream=None):
        super().__init__()
        self.label, self.n_evals, self.every_s, self.stream = label, n_evals, every_s, stream
        self._start = self._last = time.perf_counter()

    def notify(self, algorithm):
        now = time.perf_counter()
        if now - self._last >= self.every_s:
            self._last = now
            print(f"[{time.strftime('%H:%M:%S')}] {self.label}: {algorithm.evaluator.n_eval}/{self.n_evals} "
                  f"evaluations, {now - self._start:.0f} s", file=self.stream or sys.stderr, flush=True)

    def stage(self, what: str):
        """A progress function (done, total) for the work after the search: a line at most every every_s
        seconds and one when it is done."""
        def progress(done: int, total: int) -> None:
            now = time.perf_counter()
            if now - self._last >= self.every_s or done == total:
                self._last = now
                print(f"[{time.strftime('%H:%M:%S')}] {self.label}: {what} {done}/{total}, {now - self._start:.0f} s",
                      file=self.stream or sys.stderr, flush=True)
        return progress


class ArchiveCallback(Callback):
    """Keeps every non-dominated feasible (X, F) evaluated so far, in objective order, and (n_eval, F of the
    front) per generation. Its own archive: pymoo adds to `algorithm.archive` only after the callbacks, and
    here one member per objective vector (decision vectors that differ where the model does not look count once)."""

    def __init__(self):
        super().__init__()
        one_per_objective_vector = DefaultDuplicateElimination(epsilon=0.0, func=_objectives)
        self.archive = NonDominatedArchive(duplicate_elimination=one_per_objective_vector)
        self.X, self.F, self.history = None, None, []

    def notify(self, algorithm):
        self.archive = self.archive.add(algorithm.pop if algorithm.off is None else algorithm.off)
        front = Population([ind for ind in self.archive if ind.feas])
        if len(front):
            X, F = front.get("X", "F")
            order = np.lexsort(F.T[::-1])
            self.X, self.F = X[order], F[order]
        self.history.append((algorithm.evaluator.n_eval, None if self.F is None else self.F.copy()))


PARTS = ("training", "validation", "test")


@dataclass(frozen=True, eq=False)
class Identification:
    """The front found, every member's errors on the data parts, and the chosen model."""

    problem: GreyBoxFuzzyProblem
    algorithm: str
    seed: int
    X: np.ndarray  # non-dominated decision vectors (of `problem`)
    F: np.ndarray
    chosen: int
    model: FuzzyGreyBoxModel
    history: list
    n_eval: int
    seconds: float
    errors: pd.DataFrame  # per member refitted on the training part: relative RMS [%] per joint on each part
    chosen_on: str  # "cross-validation", "validation" or "training objective"
    model_test_errors: list | None  # the returned model's (refitted on `final`) relative RMS [%] on the test
    mass_matrix: MassMatrixCheck | None = None  # of the returned model
    fallback: str | None = None  # why the returned model is not a front member, if it is not

    def pareto_table(self) -> pd.DataFrame:
        frame = pd.DataFrame(self.F, columns=["error", "mfs_ratio", "rules_ratio"])
        frame["chosen"] = np.arange(len(frame)) == self.chosen
        frame = pd.concat([frame, self.errors], axis=1)
        return frame.sort_values("error").reset_index(drop=True)

    def chosen_errors(self) -> dict[str, list[float]]:
        """{part: relative RMS [%] per joint} of the chosen structure refitted on the training part, and on
        the test part of the returned model."""
        row = self.errors.iloc[self.chosen]
        errors = {part: [float(row[c]) for c in self.errors.columns if c.startswith(f"{part}_")]
                  for part in PARTS if any(c.startswith(f"{part}_") for c in self.errors.columns)}
        if self.model_test_errors is not None:
            errors["test"] = self.model_test_errors
        return errors


def parallel_map(function, items, n_threads: int = 1, progress=None) -> list:
    """[function(item) for item in items] on n_threads threads (one BLAS thread each; same results);
    progress(done, total) after each item, if given."""
    items = list(items)
    return _collected(thread_map(function, items, n_threads if len(items) > 1 else 1), len(items), progress)


def _no_progress(what: str) -> None:
    return None


def _collected(results, total: int, progress) -> list:
    done = []
    for result in results:
        done.append(result)
        if progress is not None:
            progress(len(done), total)
    return done


def predictions(models, parts: dict[str, JointData | None], n_threads: int = 1) -> dict[str, list[np.ndarray]]:
    """{part: tau (K, p) of every model} for every part that has samples (fuzzy grey-box models of one
    layout share each chunk's workspace)."""
    shared = bool(models) and all(isinstance(m, FuzzyGreyBoxModel) and m.layout is models[0].layout for m in models)

    def predicted(data):
        if shared:
            return predict_models(models, data, map_models=lambda f, items: parallel_map(f, items, n_threads))
        return parallel_map(lambda m: m.predict(data), models, n_threads)
    return {part: predicted(data) for part, data in parts.items() if data is not None and data.n_samples > 0}


def member_errors(models, parts: dict[str, JointData | None], predicted=None) -> pd.DataFrame:
    """Relative RMS torque error [%] per joint of every model on every part that has samples
    (from `predicted`, as `predictions` returns, when given); NaN for a joint without a torque measurement."""
    predicted = predictions(models, parts) if predicted is None else predicted
    columns = {}
    for part, taus in predicted.items():
        errors = np.array([joint_errors(tau, parts[part]) for tau in taus])
        for j in range(errors.shape[1]):
            columns[f"{part}_rel_rms_tau{j + 1}_percent"] = errors[:, j]
    return pd.DataFrame(columns)


def identify(problem, search: SearchSettings | None = None, *, algorithm: Algorithm | None = None,
             verbose: bool = False, callback=None, refit: JointData | None = None,
             validation: JointData | None = None, test: JointData | None = None, final: JointData | None = None,
             checkpoint: Checkpoint | None = None, members: MemberFit | None = None,
             joint_range: tuple | None = None, positive_definite: bool = True) -> Identification:
    """Minimise the problem's objectives as `search` says (default: SearchSettings()) and choose the model
    among the front's members: the simplest within search.rel_tol of the best held-out error, whose mass
    matrix is positive definite at random states within joint_range (q_lower, q_upper; default: the
    problem's data; positive_definite=False: no check, e.g. for synthetic models that are not robots).

    `problem` is a built problem file (gfid_moo.problems.pipeline.BuiltProblem), whose data parts are used
    unless given, or a GreyBoxFuzzyProblem (or any pymoo problem) with the parts given one by one.
    `algorithm`, a pymoo Algorithm, replaces search.algorithm's (pop_size then as the algorithm sets it).

    With `members` that choose (blocked cross-validation), every member is fitted on the members' data and
    scored by its mean held-out error. Otherwise every member's consequents are refitted on `refit` (lsq
    mode; default: the fit set) and scored on `validation` (the best training objective without it), and
    the chosen one is returned refitted on `final` (e.g. training and validation parts together), by
    `members` where given (a consistent backbone), or as refitted on `refit`.

    With a `checkpoint`, the search saves its state there as it goes and, if the checkpoint holds a
    state of the same settings, continues from it (the result equals the uninterrupted run's); a
    state of other settings raises CheckpointError. The caller removes the checkpoint when done."""
    search = SearchSettings() if search is None else search
    if not isinstance(search, SearchSettings):
        raise UsageError(f"search must be a SearchSettings, got {type(search).__name__}")
    if isinstance(problem, BuiltProblem):
        given = dict(refit=refit, validation=validation, test=test, final=final, members=members,
                     joint_range=joint_range)
        parts = {**problem.parts(), **{name: part for name, part in given.items() if part is not None}}
        refit, validation, test, final, members, joint_range = (parts[name] for name in given)
        problem = problem.problem
    if algorithm is not None and not isinstance(algorithm, Algorithm):
        raise UsageError(f"algorithm must be a pymoo Algorithm, got {type(algorithm).__name__}")
    seed, n_evals, pop_size = search.seed, search.n_evals, getattr(algorithm, "pop_size", search.pop_size)
    name = search.algorithm if algorithm is None else type(algorithm).__name__.lower()
    decision = SimplestWithinTolerance(search.rel_tol)
    run_problem = problem
    if (name == "mpga" or isinstance(algorithm, MultiPopulationGA)) and problem.vtype is not bool:
        run_problem = GrayCodedProblem(problem, n_bits=problem.n_bits)
    check_memory(pop_size * (INDIVIDUAL_BYTES + 8 * FLOATS_PER_VARIABLE * run_problem.n_var),
                 f"pop_size = {pop_size} ({run_problem.n_var} variables)")
    archive, moea = ArchiveCallback(), None
    extra = [callback] if callback is not None else []
    if checkpoint is not None:
        checkpoint.settings.update(search_key(name, seed, n_evals, pop_size))
        problems = {"problem": problem, "run_problem": run_problem}
        saved = checkpoint.load(problems)
        if saved is not None:
            moea, archive = saved
        extra.insert(0, CheckpointCallback(checkpoint, archive, problems))
    start = time.perf_counter()
    if moea is None:
        moea = make_algorithm(name, run_problem, pop_size) if algorithm is None else algorithm
    else:  # set up already: minimize continues it (pymoo/optimize.py)
        moea.callback = _Chain([archive] + extra)
    result = minimize(run_problem, moea, ("n_evals", n_evals), seed=seed, verbose=verbose,
                      callback=_Chain([archive] + extra), copy_algorithm=False)
    X, F = archive.X, archive.F
    if X is None:
        raise SearchError(f"{name} found no feasible solution in {n_evals} evaluations")
    if run_problem is not problem:
        X = run_problem.decode(X)
    n_threads = getattr(problem, "n_threads", 1)
    beat = callback if isinstance(callback, Heartbeat) else Heartbeat(name, n_evals) if verbose else None
    stage = _no_progress if beat is None else beat.stage
    if members is not None and members.chooses:
        fitted = parallel_map(members.evaluate, X, n_threads, stage("front members cross-validated"))
        models = [model for _, model in fitted]
        held_out = np.array([errors for (errors, _), _ in fitted])
        pooled = 100 * np.array([joints for (_, joints), _ in fitted])
        parts = {"training": members.data, "test": test}
        predicted = predictions(models, parts, n_threads)
        errors = member_errors(models, parts, predicted)
        for j in range(pooled.shape[1]):  # the validation errors of cross-validation: every fold held out once
            errors.insert(j, f"validation_rel_rms_tau{j + 1}_percent", pooled[:, j])
        errors["cv_error_percent"], errors["cv_spread_percent"] = 100 * held_out.mean(axis=1), 100 * held_out.std(axis=1)
        score, chosen_on = 100 * held_out.mean(axis=1), "cross-validation"
    else:
        models = parallel_map(lambda x: problem.model(x, refit), X, n_threads, stage("front members refitted"))
        if any(model is None for model in models):  # a plain pymoo problem: no models to refit or check
            chosen = decision.do(F)
            return Identification(problem, name, seed, X, F, chosen, None, archive.history,
                                  result.algorithm.evaluator.n_eval, time.perf_counter() - start,
                                  pd.DataFrame(index=range(len(X))), "training objective", None)
        parts = {"training": refit if refit is not None else getattr(problem, "fit_set", None),
                 "validation": validation, "test": test}
        predicted = predictions(models, parts, n_threads)
        errors = member_errors(models, parts, predicted)
        score, chosen_on = F[:, 0].copy(), "training objective"
        if "validation" in predicted:
            score = np.array([problem.error(tau, validation.tau, validation.weight) for tau in predicted["validation"]])
            chosen_on = "validation"
    if joint_range is None:
        joint_range = (problem.fit_set.q.min(axis=0), problem.fit_set.q.max(axis=0))
    if not (positive_definite and has_inertia(problem.layout.structure)):
        joint_range = ()  # no inertia function: no mass matrix to check
    checks = parallel_map(lambda model: check_mass_matrix(model, *joint_range), models, 1,
                          stage("mass matrices checked"))
    errors["mass_matrix_min_eigenvalue"] = [c.min_eigenvalue for c in checks]
    errors["mass_matrix_positive_definite"] = [c.passed for c in checks]
    chosen, model, check, fallback = _choose(decision, score, F, models, checks, X, problem, members, final,
                                             joint_range)
    model_test = None
    if test is not None and test.n_samples:
        model_test = [float(e) for e in joint_errors(model.predict(test), test)]
    seconds = time.perf_counter() - start
    return Identification(problem, name, seed, X, F, chosen, model, archive.history,
                          result.algorithm.evaluator.n_eval, seconds, errors, chosen_on, model_test, check, fallback)


def _choose(decision, score, F, models, checks, X, problem, members, final, joint_range):
    """(index, returned model, its mass-matrix check, fallback note): the decision's choice among the members
    whose returned model has a positive definite mass matrix; the constants-only model if none has."""
    score = np.where([c.passed for c in checks], score, np.inf)
    refitted = members is not None and not members.chooses
    while np.isfinite(score).any():
        chosen = decision.do(np.column_stack([score, F[:, 1:]]))
        if members is not None and members.chooses:
            return chosen, models[chosen], checks[chosen], None
        model = members.model(X[chosen]) if refitted else (models[chosen] if final is None
                                                           else problem.model(X[chosen], final))
        check = check_mass_matrix(model, *joint_range)
        if check.passed:
            return chosen, model, check, None
        score[chosen] = np.inf
    model = problem.constant_model()
    check = check_mass_matrix(model, *joint_range)
    if not check.passed:
        raise SearchError(f"no model of the front, nor the constants-only model, has a positive definite mass "
                           f"matrix within the joint ranges (smallest eigenvalue {check.min_eigenvalue:.3g})")
    return int(np.argmin(F[:, 0])), model, check, "no front member has a positive definite mass matrix: " \
        "the constants-only model"


class _Chain(Callback):
    def __init__(self, callbacks):
        super().__init__()
        self.callbacks = callbacks

    def notify(self, algorithm):
        for callback in self.callbacks:
            callback.notify(algorithm)
