"""Planning an identification experiment: the excitation problem, its search, the check at 1 kHz, the files.

`excitation_problem` builds the problem of a robot (limits, collision model, the classical fit's structure) and
refuses a request no trajectory can meet before any work (`check_reachable`); `plan_excitation` runs a pymoo
algorithm on it (FourierSampling, FourierLimitRepair) for the trade-off, then a GA on log det alone from its final
population for the informative end (NSGA-II spreads its population over the front: on the UR5 with 5 s periods
its most informative member had log det 964 after 3,000 evaluations where a GA on log det reached 996, and 1015
after 9,000); of the feasible non-dominated members of both it checks from the most informative (largest log
det) down at CHECK_RATE_HZ against the limits themselves (no margin; torques by Robot.true_torque) and the
collision meshes, and chooses the first that passes. `write_plan` writes the trajectory (t, q, dq, ddq, no tau), the front, a figure and a summary.
"""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from pymoo.algorithms.soo.nonconvex.ga import GA
from pymoo.core.evaluator import Evaluator
from pymoo.core.population import Population
from pymoo.optimize import minimize
from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

from gfid_moo.atomic import atomic_path, json_text, write_text_atomic
from gfid_moo.data.files import write_table
from gfid_moo.greybox.structure import GreyBoxStructure
from gfid_moo.operators.repair import FourierLimitRepair
from gfid_moo.operators.sampling.fourier import FourierSampling
from gfid_moo.progress import on_terminal
from gfid_moo.problems.excitation import (
    CONSTRAINTS, OBJECTIVES, CriterionProblem, ExcitationError, ExcitationProblem, ExcitationSettings,
)
from gfid_moo.robots import load_robot
from gfid_moo.robots.collision import collision_model
from gfid_moo.robots.limits import JointLimits
from gfid_moo.robots.robot import Robot, RobotError

ALGORITHMS = ("nsga2", "agemoea2", "smsemoa")
DEFAULT_EVALS = 12000
DEFAULT_POP = 60
REFINE_SHARE = 0.75  # of the evaluations for the GA on the criterion (NSGA-II alone spreads over the trade-off)
CRITERIA = {"expected_error": "expected_error", "log_det": "neg_log_det"}  # what "most informative" means
CHECK_RATE_HZ = 1000.0
REACH_SAMPLES = 500  # random configurations that must hold one free, static pose
PROGRESS_S = 5.0
REST_TOL = 1e-9  # |dq|, |ddq| at the ends of a checked trajectory [rad/s, rad/s^2]


def _algorithm(name: str, pop_size: int):
    if name not in ALGORITHMS:
        raise ExcitationError(f"algorithm must be one of {ALGORITHMS}, got {name!r}")
    if name == "nsga2":
        from pymoo.algorithms.moo.nsga2 import NSGA2 as Algorithm
    elif name == "smsemoa":
        from pymoo.algorithms.moo.sms import SMSEMOA as Algorithm
    else:
        from pymoo.algorithms.moo.age2 import AGEMOEA2 as Algorithm
    return Algorithm(pop_size=pop_size, sampling=FourierSampling(), repair=FourierLimitRepair(),
                     eliminate_duplicates=True)


class EvaluationProgress:
    """One line on stderr at most every PROGRESS_S seconds while a search evaluates (silent when stderr is not a
    terminal, unless `enabled`): evaluations done, time, the best feasible trajectory so far by the criterion."""

    def __init__(self, label: str, total: int, enabled: bool | None = None, criterion: str = "expected_error"):
        self.label, self.total = label, int(total)
        self.enabled = on_terminal() if enabled is None else enabled
        self.column = OBJECTIVES.index(CRITERIA[criterion])
        self.count, self.best, self.start, self.last = 0, None, time.perf_counter(), time.perf_counter()

    def __call__(self, n: int, f: np.ndarray, g: np.ndarray) -> None:
        self.count += n
        feasible = (g <= 0).all(axis=1)
        if feasible.any():
            i = np.flatnonzero(feasible)[np.argmin(f[feasible, self.column])]
            if self.best is None or f[i, self.column] < self.best[self.column]:
                self.best = f[i].copy()
        now = time.perf_counter()
        if self.enabled and now - self.last >= PROGRESS_S:
            self.last = now
            print(self.line(), file=sys.stderr, flush=True)

    def line(self) -> str:
        best = "no feasible trajectory yet" if self.best is None else \
            (f"best so far: expected error {self.best[2]:.3g} %, log det {-self.best[1]:.1f}, peak torque "
             f"{100 * self.best[3]:.0f} %")
        return (f"{self.label}: {self.count}/{self.total} evaluations, {time.perf_counter() - self.start:.0f} s; "
                f"{best}")


def excitation_problem(spec: str, settings: ExcitationSettings, robot: Robot | None = None,
                       progress=None) -> tuple[ExcitationProblem, list[str]]:
    """(the ExcitationProblem of robot `spec` (an example robot's name or a URDF file), notes); `robot` (of that
    URDF, e.g. with drawn friction) replaces load_robot(spec). Errors (ExcitationError, RobotError) name the
    setting or the limit that is missing or cannot be met, before any search."""
    settings = settings.checked()
    robot = load_robot(spec) if robot is None else robot
    limits = JointLimits.of(robot, settings.ddq_max)
    notes = []
    try:
        collisions = collision_model(spec, robot.q_lower, robot.q_upper, settings.floor_z_m)
    except RobotError as err:  # e.g. a mesh format that cannot be read: plan without, and say so
        collisions = None
        notes.append(f"no collision check: {err}")
    if collisions is not None and not collisions.n_pairs:
        notes.append(f"no collision check: {spec} has no collision geometry to check")
    structure = GreyBoxStructure.on_rigid_body(spec, settings.friction)
    problem = ExcitationProblem(robot, structure, limits, collisions, settings, progress)
    check_reachable(problem)
    return problem, notes


def check_reachable(problem: ExcitationProblem, n: int = REACH_SAMPLES) -> None:
    """ExcitationError naming the limit unless one of n random configurations within the allowed range holds
    still within the allowed effort and clear of collisions (a trajectory starts there at rest)."""
    allowed, robot = problem.allowed, problem.robot
    q = np.random.default_rng(0).uniform(allowed.q_lower, allowed.q_upper, size=(n, problem.n_joints))
    zero = np.zeros_like(q)
    share = np.abs(robot.true_torque(q, zero, zero)) / allowed.effort
    _, collision = problem.static_excess(q)
    held, clear = (share <= 1).all(axis=1), collision <= 0
    if (held & clear).any():
        return
    margin = f"{100 * (1 - problem.settings.margin):g} % of" if problem.settings.margin else ""
    if not held.any():
        j = int(np.argmax(share.min(axis=0)))
        least = share[:, j].min() * allowed.effort[j]
        raise ExcitationError(
            f"no trajectory can meet the effort limits of {robot.name!r}: joint {robot.joint_names[j]} needs at "
            f"least {least:.4g} N m to hold still at every one of {n} configurations within its range, "
            f"{margin} its effort limit is {allowed.effort[j]:.4g} N m")
    if not clear.any():
        pairs = pd.Series(problem.collisions.closest_pairs(q, problem.settings.clearance_m)).value_counts()
        raise ExcitationError(
            f"no trajectory can meet the collision constraint of {robot.name!r}: every one of {n} configurations "
            f"within the ranges collides or comes closer than the clearance {problem.settings.clearance_m:g} m "
            f"(closest most often: {pairs.index[0]}, in {pairs.iloc[0]} of them)")
    raise ExcitationError(f"no trajectory can meet both the effort limits and the collision constraint of "
                          f"{robot.name!r}: none of {n} configurations within the ranges does")


def check_trajectory(problem: ExcitationProblem, x, rate_hz: float = CHECK_RATE_HZ) -> dict:
    """The trajectory of genes x over one period at rate_hz against the limits themselves (no margin), the
    collision meshes and the rest conditions: the largest share of each limit, the colliding samples, and
    `passes`."""
    path = problem.trajectory(x)
    n = int(round(path.period_s * rate_hz))
    _, q, dq, ddq = path.sample(n + 1, 1.0 / rate_hz)  # t = 0 .. T, both ends
    tau = problem.robot.true_torque(q, dq, ddq)
    limits = problem.limits
    span = limits.q_upper - limits.q_lower
    outside = np.maximum((q - limits.q_upper) / span, (limits.q_lower - q) / span).max()
    shares = {"velocity": float((np.abs(dq) / limits.dq_max).max()),
              "acceleration": float((np.abs(ddq) / limits.ddq_max).max()),
              "torque": float((np.abs(tau) / limits.effort).max())}
    colliding = 0 if problem.collisions is None else int(problem.collisions.collides(q).sum())
    rest = float(max(np.abs(dq[[0, -1]]).max(), np.abs(ddq[[0, -1]]).max()))
    passes = outside <= 0 and max(shares.values()) <= 1 and colliding == 0 and rest <= REST_TOL
    return {"rate_hz": rate_hz, "samples": n + 1, "position_outside_share": float(outside),
            **{f"peak_{k}_share": v for k, v in shares.items()}, "colliding_samples": colliding,
            "rest_at_ends": rest, "passes": bool(passes)}


@dataclass
class ExcitationPlan:
    """The result of plan_excitation: the front (objectives, constraints, check, genes), the chosen member and its
    trajectory (one period; the experiment repeats it n_periods times)."""

    problem: ExcitationProblem
    front: pd.DataFrame
    genes: np.ndarray
    chosen: int
    check: dict
    settings: dict
    seconds: float
    notes: list = field(default_factory=list)

    @property
    def x(self) -> np.ndarray:
        return self.genes[self.chosen]

    @property
    def path(self):
        return self.problem.trajectory(self.x)

    def samples(self, rate_hz: float = CHECK_RATE_HZ) -> pd.DataFrame:
        """t, q.., dq.., ddq.. of the whole experiment at rate_hz, t = 0 .. duration (both ends, at rest)."""
        duration = self.problem.settings.duration_s
        n = int(round(duration * rate_hz))
        t, q, dq, ddq = self.path.sample(n + 1, 1.0 / rate_hz)
        p = q.shape[1]
        columns = {"t": t}
        for prefix, values in (("q", q), ("dq", dq), ("ddq", ddq)):
            columns.update({f"{prefix}{j + 1}": values[:, j] for j in range(p)})
        return pd.DataFrame(columns)


def violation(problem: ExcitationProblem, x) -> str:
    """What the trajectory of genes x misses most, on the problem's grid: the constraint, the joint or pair and the
    value against the allowed limit."""
    q, dq, ddq = problem.motion(np.atleast_2d(x))
    tau = problem.robot.true_torque(q[0], dq[0], ddq[0])[None]
    g = np.concatenate([problem.limit_excess(q, dq, ddq, tau)[0], [-np.inf]])
    if problem.collisions is not None and problem.collisions.n_pairs:
        margins = problem.collisions.margins(q[0], problem.settings.clearance_m)
        g[-1] = -margins.min() / 0.02
    c = int(np.argmax(g))
    allowed, names = problem.allowed, problem.robot.joint_names
    if CONSTRAINTS[c] == "collision":
        k = int(np.argmin(margins))
        pair = problem.collisions.closest_pairs(q[0][k:k + 1], problem.settings.clearance_m)[0]
        return f"the hulls of {pair} miss their clearance by {-margins[k] * 1000:.3g} mm"
    value, limit, unit = {"position": (q, None, "rad"), "velocity": (dq, allowed.dq_max, "rad/s"),
                          "acceleration": (ddq, allowed.ddq_max, "rad/s^2"), "torque": (tau, allowed.effort, "N m")}[
        CONSTRAINTS[c]]
    if limit is None:
        outside = np.maximum(q[0] - allowed.q_upper, allowed.q_lower - q[0]).max(axis=0)
        j = int(np.argmax(outside))
        return (f"the position of {names[j]} leaves [{allowed.q_lower[j]:.4g}, {allowed.q_upper[j]:.4g}] rad by "
                f"{outside[j]:.3g} rad")
    j = int(np.argmax((np.abs(value[0]) / limit).max(axis=0)))
    return (f"the {CONSTRAINTS[c]} of {names[j]} reaches {np.abs(value[0][:, j]).max():.4g} {unit}, its limit less the "
            f"margin is {limit[j]:.4g} {unit}")


def _front(problem, X, F, G, column: int) -> np.ndarray:
    feasible = np.flatnonzero((G <= 0).all(axis=1))
    if not len(feasible):
        i = int(np.argmin(np.maximum(G, 0).sum(axis=1)))
        raise ExcitationError(f"no trajectory found meets every constraint: in the least violating one "
                              f"{violation(problem, X[i])}; give more --evals, or a smaller --margin or --clearance "
                              "if the limits allow")
    front = feasible[NonDominatedSorting().do(F[feasible], only_non_dominated_front=True)]
    return front[np.argsort(F[front, column], kind="stable")]  # most informative first


def plan_excitation(problem: ExcitationProblem, algorithm: str = "nsga2", n_evals: int = DEFAULT_EVALS,
                    pop_size: int = DEFAULT_POP, seed: int = 0, refine: float = REFINE_SHARE,
                    criterion: str = "expected_error", notes=()) -> ExcitationPlan:
    """Search the front with `algorithm` on (1 - refine) of the budget, then its most informative end with a GA on
    `criterion` alone (CRITERIA: the expected error, or log det) started from the front's final population (the
    rest of the budget, less one population to evaluate its members' objectives); check the non-dominated
    feasible members of both populations at CHECK_RATE_HZ from the best by the criterion down and choose the first
    that passes (ExcitationError if none does). The same seed gives the same plan."""
    check_budget(n_evals, pop_size)
    if not (0 <= refine < 1):
        raise ExcitationError(f"refine must be a share in [0, 1) of the evaluations, got {refine!r}")
    if criterion not in CRITERIA:
        raise ExcitationError(f"criterion must be one of {tuple(CRITERIA)}, got {criterion!r}")
    column = OBJECTIVES.index(CRITERIA[criterion])
    start = time.perf_counter()
    n_front = max(int(pop_size), int(round((1 - refine) * n_evals)))
    first = minimize(problem, _algorithm(algorithm, int(pop_size)), ("n_evals", n_front), seed=int(seed))
    X, F, G = first.pop.get("X", "F", "G")
    n_rest = int(n_evals) - first.algorithm.evaluator.n_eval - int(pop_size)
    if n_rest >= pop_size:
        ga = GA(pop_size=int(pop_size), sampling=X, repair=FourierLimitRepair(), eliminate_duplicates=True)
        second = minimize(CriterionProblem(problem, CRITERIA[criterion]), ga, ("n_evals", n_rest), seed=int(seed))
        ended = Evaluator().eval(problem, Population.new(X=second.pop.get("X")))
        X, F, G = (np.concatenate([a, b]) for a, b in zip((X, F, G), ended.get("X", "F", "G")))
    members = _front(problem, X, F, G, column)
    checks, chosen = [], None
    for rank, i in enumerate(members):
        check = check_trajectory(problem, X[i])
        checks.append(check)
        if check["passes"]:
            chosen = rank
            break
    if chosen is None:
        raise ExcitationError(f"none of the {len(members)} trajectories of the front passes the check at "
                              f"{CHECK_RATE_HZ:g} Hz (the first: {checks[0]}); give a larger --margin or --clearance")
    front = pd.DataFrame({"log10_cond": F[members, 0], "log_det": -F[members, 1],
                          "expected_error_percent": F[members, 2], "peak_torque_share": F[members, 3],
                          **{f"g_{name}": G[members, c] for c, name in enumerate(CONSTRAINTS)}})
    front["checked"] = [rank < len(checks) for rank in range(len(members))]
    front["passes"] = [checks[rank]["passes"] if rank < len(checks) else None for rank in range(len(members))]
    front["chosen"] = np.arange(len(members)) == chosen
    genes = X[members]
    front = pd.concat([front, pd.DataFrame(genes, columns=[f"x{i + 1}" for i in range(genes.shape[1])])], axis=1)
    settings = {"algorithm": algorithm, "evals": int(n_evals), "pop_size": int(pop_size), "seed": int(seed),
                "refine": float(refine), "criterion": criterion,
                **{k: v for k, v in vars(problem.settings).items()}}
    return ExcitationPlan(problem, front, genes, chosen, checks[chosen], settings, time.perf_counter() - start,
                          list(notes))


def _stem(path: Path) -> Path:
    name = path.name
    for suffix in (".csv.gz", ".csv", ".parquet", ".pq"):
        if name.lower().endswith(suffix):
            return path.with_name(name[: -len(suffix)])
    return path.with_suffix("")


def plan_files(out) -> dict[str, Path]:
    """Where write_plan writes, beside the trajectory file `out`."""
    out, stem = Path(out), _stem(Path(out))
    return {"trajectory": out, "front": stem.with_name(stem.name + "_front.csv"),
            "figure": stem.with_name(stem.name + "_front.png"), "summary": stem.with_name(stem.name + ".json")}


def summary(plan: ExcitationPlan) -> dict:
    problem, row = plan.problem, plan.front.iloc[plan.chosen]
    path = plan.path
    return {"robot": problem.robot.name, "joints": problem.robot.joint_names, "settings": plan.settings,
            "seconds": round(plan.seconds, 1), "n_periods": problem.settings.n_periods,
            "chosen": {"log10_cond": float(row["log10_cond"]), "log_det": float(row["log_det"]),
                       "expected_error_percent": float(row["expected_error_percent"]),
                       "peak_torque_share": float(row["peak_torque_share"]), "front_members": len(plan.front)},
            "check": plan.check,
            "limits": {name: getattr(problem.limits, name).tolist()
                       for name in ("q_lower", "q_upper", "dq_max", "ddq_max", "effort")},
            "collision": None if problem.collisions is None else
            {"pairs": problem.collisions.n_pairs, "source": problem.collisions.source},
            "trajectory": {"period_s": path.period_s, "offset": path.offset.tolist(),
                           "sin_coef": path.sin_coef.tolist(), "cos_coef": path.cos_coef.tolist(),
                           "form": "q_j(t) = offset_j + sum_l sin_coef[j][l-1] sin(2 pi l t / period_s) + "
                                   "cos_coef[j][l-1] cos(2 pi l t / period_s)"},
            "notes": plan.notes}


def write_plan(plan: ExcitationPlan, out) -> dict[str, Path]:
    """The trajectory at CHECK_RATE_HZ (out: .csv, .csv.gz or .parquet), the front (CSV), a figure of information
    against effort and a summary (JSON) beside it."""
    files = plan_files(out)
    write_table(plan.samples(), files["trajectory"])
    write_table(plan.front, files["front"])
    front_figure(plan, files["figure"])
    write_text_atomic(files["summary"], json_text(summary(plan), indent=1) + "\n")
    return files


def front_figure(plan: ExcitationPlan, path) -> None:
    from matplotlib.figure import Figure

    front, chosen = plan.front, plan.front.iloc[plan.chosen]
    fig = Figure(figsize=(6.4, 4.4))
    ax = fig.subplots()
    points = ax.scatter(100 * front["peak_torque_share"], front["log_det"], c=front["expected_error_percent"],
                        cmap="viridis_r", s=22)
    fig.colorbar(points, ax=ax, label="expected test error [%] (mean over joints)")
    ax.plot(100 * chosen["peak_torque_share"], chosen["log_det"], "r*", ms=14, mfc="none", label="chosen")
    ax.set_xlabel("peak torque [% of the effort limit]")
    ax.set_ylabel("log det of the information matrix")
    s = plan.problem.settings
    ax.set_title(f"{plan.problem.robot.name}: {s.duration_s:g} s, {s.n_harmonics} harmonics of {s.base_hz:g} Hz; "
                 f"front of {len(front)}", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")


def check_budget(n_evals: int, pop_size: int) -> None:
    for name, value, least in (("--pop-size", pop_size, 2), ("--evals", n_evals, pop_size)):
        if isinstance(value, bool) or int(value) != value or value < least:
            raise ExcitationError(f"{name} must be an integer >= {least}, got {value!r}")


def excite_from_arguments(args, ddq_max, friction=None) -> int:
    """`gfid-moo excite`: every request checked before the work, the plan written, a summary printed."""
    from gfid_moo.atomic import check_output_file
    from gfid_moo.data.files import check_data_suffix

    check_data_suffix(args.out)
    files = plan_files(args.out)
    for path in files.values():
        check_output_file(path)
    n_evals = DEFAULT_EVALS if args.evals is None else args.evals
    pop_size = DEFAULT_POP if args.pop_size is None else args.pop_size
    check_budget(n_evals, pop_size)
    given = {"n_harmonics": args.harmonics, "base_hz": args.base_hz, "margin": args.margin,
             "clearance_m": args.clearance, "ddq_max": ddq_max, "friction": friction}
    settings = ExcitationSettings(args.duration, **{k: v for k, v in given.items() if v is not None})
    progress = EvaluationProgress(f"excite {args.urdf}", n_evals, enabled=False if args.quiet else None,
                                  criterion=args.choose)
    problem, notes = excitation_problem(args.urdf, settings, progress=progress)
    for note in notes:
        print(note, file=sys.stderr)
    plan = plan_excitation(problem, args.algorithm, n_evals, pop_size, args.seed, criterion=args.choose, notes=notes)
    write_plan(plan, args.out)
    s, row, check = problem.settings, plan.front.iloc[plan.chosen], plan.check
    print(f"{args.out}: {problem.robot.name}, {s.duration_s:g} s ({s.n_periods} x {s.period_s:g} s, {s.n_harmonics} "
          f"harmonics of {s.base_hz:g} Hz) at {CHECK_RATE_HZ:g} Hz; {plan.seconds:.1f} s, {n_evals} evaluations")
    print(f"chosen: the best by {args.choose} of {len(plan.front)} on the front that passes the check: expected "
          f"error {row['expected_error_percent']:.3g} %, log det {row['log_det']:.2f}, log10 cond "
          f"{row['log10_cond']:.3f}, peak torque {100 * row['peak_torque_share']:.1f} % of the effort limit")
    print(f"check at {CHECK_RATE_HZ:g} Hz: peak velocity {100 * check['peak_velocity_share']:.1f} %, acceleration "
          f"{100 * check['peak_acceleration_share']:.1f} %, torque {100 * check['peak_torque_share']:.1f} % of the "
          f"limits; positions within the ranges; {check['colliding_samples']} colliding samples")
    print(f"written: {', '.join(str(p) for p in files.values())}")
    return 0
