"""Planning the experiment: excitation trajectories as a vectorised pymoo Problem.

Genes: a rest-to-rest finite Fourier series per joint (gfid_moo.data.rest_fourier), repeated over the duration.
Objectives (all minimised), on a grid of one period (the information of the whole experiment is the number of
periods times that of one), for the classical fit (the `rigid_body` structure: the URDF's base parameters and
the friction columns), whose information matrix over the samples the experiment logs at log_dt_s is
M = sum_k W_k' S^-1 W_k (S the torque noise variance of `simulate`):
- log10 of the condition number of the column-scaled regressor;
- minus log det M: D-optimality;
- the expected test error: the mean over joints of the relative RMS error [%] that the noise leaves in the fit's
  torques along a reference motion (a random Fourier path of the robot, as `simulate --test-path` draws them),
  100 sqrt(<Q_j, M^-1>) with Q_j the joint's regressor moments over its mean square torque there: I-optimality
  for the relative error, which D-optimality leaves to the joints with the largest torques (a wrist's friction
  and armature are 2 of the Panda's 63 unknowns, but the error of its smallest-torque joint);
- the peak torque as a share of the URDF's effort limits.
Constraints (G <= 0, each the largest excess over the grid, as a share of its limit): position, velocity,
acceleration and torque (rigid body + friction, Robot.true_torque's model) within the limits less `margin`,
and the convex hulls of every checked pair (self and floor) at least clearance_m apart (CollisionModel.margins).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from pymoo.core.problem import Problem

from gfid_moo.data.rest_fourier import FourierGrid, fourier_path, genes_per_joint, rest_projection, split_genes
from gfid_moo.data.simulation import NoiseModel
from gfid_moo.errors import GfidMooError
from gfid_moo.greybox.rigid_body import joint_multiplier
from gfid_moo.greybox.structure import FRICTION_TERMS, GreyBoxStructure
from gfid_moo.robots.collision import CollisionModel
from gfid_moo.robots.limits import JointLimits
from gfid_moo.robots.regressor import rigid_body_parameters, rigid_body_regressor
from gfid_moo.robots.robot import Robot
from gfid_moo.threads import one_blas_thread

OBJECTIVES = ("log10_cond", "neg_log_det", "expected_error", "peak_torque_share")
REFERENCE_S, REFERENCE_SAMPLES, REFERENCE_STREAM = 50.0, 1000, 7  # the reference motion of the expected error
CONSTRAINTS = ("position", "velocity", "acceleration", "torque", "collision")
MAX_PERIOD_S = 10.0  # the default base frequency: the fewest whole periods of at most this length
DEFAULT_HARMONICS = 10  # up to 1 Hz on a 10 s period
DEFAULT_MARGIN = 0.05
DEFAULT_CLEARANCE_M = 0.02
POINTS_PER_CYCLE = 16  # grid points per period of the highest harmonic
LOG_DT_S = 0.005  # the logging period of `simulate`: how many samples the experiment gives
FREE_TRIES = 4  # random configurations drawn per free one wanted
CHUNK = 8  # individuals per regressor batch
COLLISION_SCALE_M = 0.02  # the collision constraint is the clearance missed, in these units
EIGEN_FLOOR = 1e-15  # of the largest eigenvalue, for rank-deficient information matrices


class ExcitationError(GfidMooError, ValueError):
    """A planning request that cannot be met, with a message naming the setting."""


@dataclass(frozen=True)
class ExcitationSettings:
    """What to plan: duration_s [s] (a whole number of periods of base_hz; None: the fewest periods of at most
    MAX_PERIOD_S), n_harmonics per joint, margin (share of every limit kept free), clearance_m [m] between
    convex hulls, ddq_max (None: gfid_moo.robots.limits.DEFAULT_DDQ_MAX), the friction columns of the
    regressor, floor_z_m (None: no floor), points_per_cycle of the grid and the logging period log_dt_s."""

    duration_s: float
    n_harmonics: int = DEFAULT_HARMONICS
    base_hz: float | None = None
    margin: float = DEFAULT_MARGIN
    clearance_m: float = DEFAULT_CLEARANCE_M
    ddq_max: float | tuple | None = None
    friction: tuple[str, ...] = FRICTION_TERMS
    floor_z_m: float | None = 0.0
    points_per_cycle: int = POINTS_PER_CYCLE
    log_dt_s: float = LOG_DT_S

    def checked(self) -> "ExcitationSettings":
        """These settings with base_hz resolved; ExcitationError naming the first bad one."""
        d = self.duration_s
        if not (isinstance(d, (int, float)) and np.isfinite(d) and d > 0):
            raise ExcitationError(f"duration must be a number of seconds > 0, got {d!r}")
        if isinstance(self.n_harmonics, bool) or int(self.n_harmonics) != self.n_harmonics or self.n_harmonics < 1:
            raise ExcitationError(f"harmonics must be an integer >= 1, got {self.n_harmonics!r}")
        base = self.base_hz
        if base is None:
            base = int(np.ceil(d / MAX_PERIOD_S - 1e-9)) / d
        if not (np.isfinite(base) and base > 0):
            raise ExcitationError(f"base frequency must be > 0 Hz, got {base!r}")
        top = self.n_harmonics * base
        if d < 1.0 / top * (1 - 1e-9):
            raise ExcitationError(f"duration {d:g} s is shorter than one period of the highest harmonic "
                                  f"({self.n_harmonics} x {base:g} Hz = {top:g} Hz: {1 / top:g} s)")
        periods = d * base
        if abs(periods - round(periods)) > 1e-6 * max(periods, 1.0) or round(periods) < 1:
            raise ExcitationError(f"duration {d:g} s is {periods:g} periods of the base frequency {base:g} Hz: a "
                                  "trajectory ends at rest only after a whole number of periods")
        if not (0 <= self.margin < 0.5):
            raise ExcitationError(f"margin must be in [0, 0.5) (a share of every limit), got {self.margin!r}: "
                                  "a position margin of half the range leaves no range")
        if not (np.isfinite(self.clearance_m) and self.clearance_m >= 0):
            raise ExcitationError(f"clearance must be >= 0 m, got {self.clearance_m!r}")
        unknown = [t for t in self.friction if t not in FRICTION_TERMS]
        if unknown:
            raise ExcitationError(f"friction terms {unknown} are not among {FRICTION_TERMS}")
        if int(self.points_per_cycle) < 4:
            raise ExcitationError(f"points_per_cycle must be >= 4, got {self.points_per_cycle!r}")
        if not (np.isfinite(self.log_dt_s) and 0 < self.log_dt_s <= d):
            raise ExcitationError(f"log_dt_s must be in (0, duration], got {self.log_dt_s!r}")
        return replace(self, base_hz=float(base), friction=tuple(self.friction))

    @property
    def period_s(self) -> float:
        return 1.0 / self.base_hz

    @property
    def n_periods(self) -> int:
        return int(round(self.duration_s * self.base_hz))

    @property
    def n_grid(self) -> int:
        return int(self.points_per_cycle) * int(self.n_harmonics)


def information(w: np.ndarray, row_weights: np.ndarray, scale: float,
                moments: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(log10 cond of the column-scaled regressor, log det of its information matrix, the expected error [%]), each
    (N,), of regressors w (N, K, p, n): M = scale sum_k W_k' diag(row_weights^2) W_k; the expected error is
    100 mean_j sqrt(<moments_j, M^-1>) for moments (p, n, n) (NaN without)."""
    n_ind, k, p, n = w.shape
    stacked = w.reshape(n_ind, k * p, n)
    grams = [np.matmul(stacked.transpose(0, 2, 1), stacked)]
    if np.ptp(row_weights) == 0:  # every joint's noise alike: M is the Gram matrix times a number
        factor = scale * float(row_weights[0]) ** 2
    else:
        weighted = stacked * np.tile(row_weights, k)[None, :, None]
        grams.append(scale * np.matmul(weighted.transpose(0, 2, 1), weighted))
        factor = 1.0
    out = []
    for matrix in grams:
        norms = np.sqrt(np.maximum(np.einsum("nii->ni", matrix), 1e-300))
        eig, vectors = np.linalg.eigh(matrix / norms[:, :, None] / norms[:, None, :])
        out.append((np.maximum(eig, EIGEN_FLOOR * eig[:, -1:]), vectors, norms))
    (eig_u, _, _), (eig_w, vectors, norms_w) = out[0], out[-1]
    log10_cond = 0.5 * np.log10(eig_u[:, -1] / eig_u[:, 0])
    log_det = np.sum(np.log(eig_w), axis=1) + 2 * np.sum(np.log(norms_w), axis=1) + n * np.log(factor)
    error = np.full(n_ind, np.nan)
    if moments is not None:
        scaled = vectors / norms_w[:, :, None] / np.sqrt(eig_w[:, None, :] * factor)  # M^-1 = scaled scaled'
        inverse = np.matmul(scaled, scaled.transpose(0, 2, 1))
        error = 100 * np.mean(np.sqrt(np.maximum(np.einsum("jab,nab->nj", moments, inverse), 0)), axis=1)
    return log10_cond, log_det, error


def prediction_moments(robot: Robot, structure: GreyBoxStructure) -> np.ndarray:
    """Q (p, n, n): per joint j, the mean of W_j W_j' over a reference motion (a random Fourier path of `robot`
    of REFERENCE_S, its own seed stream) over the mean square of the joint's torque there, so that
    <Q_j, Cov> is the relative mean square error of joint j's torque for constants of covariance Cov."""
    from gfid_moo.data.excitation import excitation_path

    rng = np.random.default_rng(np.random.SeedSequence([0, REFERENCE_STREAM]))
    path = excitation_path(robot, REFERENCE_S, rng)
    _, q, dq, ddq = path.sample(REFERENCE_SAMPLES, REFERENCE_S / REFERENCE_SAMPLES)
    w = structure_regressor(structure, rigid_body_regressor(robot, q, dq, ddq), dq)
    mean_square = np.mean(robot.true_torque(q, dq, ddq) ** 2, axis=0)
    return np.einsum("kja,kjb->jab", w, w) / len(q) / mean_square[:, None, None]


def structure_regressor(structure: GreyBoxStructure, y_full: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """W (K, p, n) of a rigid_body structure from the robot's full regressor y_full (K, p, m) and dq (K, p)."""
    k, p = dq.shape
    w = np.zeros((k, p, structure.n_unknowns))
    base = [u for u, unknown in enumerate(structure.unknowns) if unknown.kind == "rigid_body"]
    columns = [structure.rigid_body.columns[structure.unknowns[u].joints[0]] for u in base]
    w[:, :, base] = y_full[:, :, columns]
    for u, unknown in enumerate(structure.unknowns):
        if unknown.kind != "rigid_body":
            j = unknown.joints[0]
            w[:, j, u] = joint_multiplier(unknown.kind, dq[:, j])
    return w


class ExcitationProblem(Problem):
    """Rest-to-rest Fourier trajectories of `robot` within `limits` (gfid_moo.robots.limits.JointLimits) and free
    of collisions in `collisions` (None: not checked), informative for `structure` (a rigid_body structure of the
    same robot). Objectives OBJECTIVES, constraints CONSTRAINTS (module docstring); `settings` checked."""

    def __init__(self, robot: Robot, structure: GreyBoxStructure, limits: JointLimits,
                 collisions: CollisionModel | None, settings: ExcitationSettings, progress=None):
        if structure.rigid_body is None or structure.n_joints != robot.n_joints:
            raise ExcitationError(f"structure {structure.label!r} is not a rigid_body structure of {robot.name!r}")
        self.robot, self.structure, self.limits, self.collisions = robot, structure, limits, collisions
        self.settings = settings
        self.allowed = limits.shrunk(settings.margin)
        self.grid = FourierGrid.one_period(settings.base_hz, settings.n_harmonics, settings.n_grid)
        self.parameters = rigid_body_parameters(robot)
        torque_std = NoiseModel().stds(robot.prismatic)[2]
        self.row_weights = 1.0 / torque_std
        self.scale = settings.duration_s / (settings.n_grid * settings.log_dt_s)
        self.moments = prediction_moments(robot, structure)
        self.progress = progress
        p, n_h = robot.n_joints, settings.n_harmonics
        amplitude = np.repeat(limits.dq_max[:, None], 2 * n_h, axis=1)
        lower = np.concatenate([-amplitude, self.allowed.q_lower[:, None]], axis=1).reshape(-1)
        upper = np.concatenate([amplitude, self.allowed.q_upper[:, None]], axis=1).reshape(-1)
        super().__init__(n_var=p * genes_per_joint(n_h), n_obj=len(OBJECTIVES), n_ieq_constr=len(CONSTRAINTS),
                         xl=lower, xu=upper)

    @property
    def n_joints(self) -> int:
        return self.robot.n_joints

    def coefficients(self, x) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """a, b (N, p, L) projected onto rest and c (N, p) of genes x (N, n_var)."""
        a, b, c = split_genes(np.atleast_2d(x), self.n_joints, self.settings.n_harmonics)
        a, b = rest_projection(a, b)
        return a, b, c

    def trajectory(self, x):
        """The FourierPath of genes x (n_var,): one period, at rest at t = 0."""
        a, b, c = self.coefficients(x)
        return fourier_path(a[0], b[0], c[0], self.settings.base_hz)

    def motion(self, x) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, dq, ddq (N, K, p) on the grid of one period."""
        return self.grid.synthesise(*self.coefficients(x))

    def _evaluate(self, x, out, *args, **kwargs):
        n_ind = len(x)
        f = np.empty((n_ind, len(OBJECTIVES)))
        g = np.empty((n_ind, len(CONSTRAINTS)))
        with one_blas_thread():
            for start in range(0, n_ind, CHUNK):
                rows = slice(start, min(start + CHUNK, n_ind))
                f[rows], g[rows] = self._evaluate_chunk(x[rows])
                if self.progress is not None:
                    self.progress(rows.stop - rows.start, f[rows], g[rows])
        out["F"], out["G"] = f, g

    def _evaluate_chunk(self, x) -> tuple[np.ndarray, np.ndarray]:
        q, dq, ddq = self.motion(x)
        n_ind, k, p = q.shape
        flat = [v.reshape(n_ind * k, p) for v in (q, dq, ddq)]
        y_full = rigid_body_regressor(self.robot, *flat)
        tau = (y_full @ self.parameters + self.robot.viscous * flat[1]).reshape(n_ind, k, p)
        if self.robot.has_nonlinear_friction:
            tau = tau + self.robot.nonlinear_friction(dq)
        w = structure_regressor(self.structure, y_full, flat[1]).reshape(n_ind, k, p, -1)
        log10_cond, log_det, error = information(w, self.row_weights, self.scale, self.moments)
        peak = np.max(np.abs(tau) / self.limits.effort, axis=(1, 2))
        g = self.limit_excess(q, dq, ddq, tau)
        collision = np.full(n_ind, -1.0)
        if self.collisions is not None and self.collisions.n_pairs:
            margin = self.collisions.margins(flat[0], self.settings.clearance_m).reshape(n_ind, k).min(axis=1)
            collision = -margin / COLLISION_SCALE_M
        return np.column_stack([log10_cond, -log_det, error, peak]), np.column_stack([g, collision])

    def limit_excess(self, q, dq, ddq, tau, limits: JointLimits | None = None) -> np.ndarray:
        """(N, 4) the largest excess of position, velocity, acceleration and torque over `limits` (default: the
        limits less the margin), each as a share of its limit (position: of the range), for motions (N, K, p)."""
        a = self.allowed if limits is None else limits
        span = self.limits.q_upper - self.limits.q_lower
        position = np.maximum((q - a.q_upper) / span, (a.q_lower - q) / span).max(axis=(1, 2))
        velocity = (np.abs(dq) / a.dq_max).max(axis=(1, 2)) - 1
        acceleration = (np.abs(ddq) / a.ddq_max).max(axis=(1, 2)) - 1
        torque = (np.abs(tau) / a.effort).max(axis=(1, 2)) - 1
        return np.column_stack([position, velocity, acceleration, torque])

    def static_excess(self, q) -> tuple[np.ndarray, np.ndarray]:
        """(K,) the torque excess at rest (gravity, as for limit_excess) and (K,) the collision constraint at
        configurations q (K, p)."""
        zero = np.zeros_like(q)
        tau = self.robot.true_torque(q, zero, zero)
        torque = (np.abs(tau) / self.allowed.effort).max(axis=1) - 1
        collision = np.full(len(q), -1.0)
        if self.collisions is not None and self.collisions.n_pairs:
            collision = -self.collisions.margins(q, self.settings.clearance_m) / COLLISION_SCALE_M
        return torque, collision

    def free_configurations(self, n: int, rng: np.random.Generator, tries: int = FREE_TRIES) -> np.ndarray:
        """(n, p) configurations uniform in the allowed range among those at rest within the allowed effort and
        clear of collisions (drawn with replacement from the free ones of tries x n draws; the least violating
        ones if none is free)."""
        allowed = self.allowed
        q = rng.uniform(allowed.q_lower, allowed.q_upper, size=(tries * n, self.n_joints))
        torque, collision = self.static_excess(q)
        excess = np.maximum(torque, 0) + np.maximum(collision, 0)
        free = np.flatnonzero(excess <= 0)
        if len(free) == 0:
            free = np.argsort(excess)[:n]
        return q[rng.choice(free, size=n, replace=len(free) < n)]

    def joint_scales(self, x) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per individual and joint (N, p): the largest factor on the oscillation q - c that keeps its position
        range, velocity and acceleration within the allowed limits on the grid, and the oscillation's least and
        largest value (unscaled)."""
        a, b, _ = self.coefficients(x)
        zero = np.zeros(a.shape[:2])
        q, dq, ddq = self.grid.synthesise(a, b, zero)
        allowed = self.allowed
        width = allowed.q_upper - allowed.q_lower
        tiny = 1e-300
        factor = np.minimum.reduce([width / np.maximum(np.ptp(q, axis=1), tiny),
                                    allowed.dq_max / np.maximum(np.abs(dq).max(axis=1), tiny),
                                    allowed.ddq_max / np.maximum(np.abs(ddq).max(axis=1), tiny)])
        return factor, q.min(axis=1), q.max(axis=1)


class CriterionProblem(Problem):
    """An ExcitationProblem seen by a single-objective algorithm: one of its OBJECTIVES alone, the same constraints,
    genes, bounds and the attributes FourierSampling and FourierLimitRepair use."""

    def __init__(self, problem: ExcitationProblem, objective: str = "expected_error"):
        if objective not in OBJECTIVES:
            raise ExcitationError(f"objective must be one of {OBJECTIVES}, got {objective!r}")
        self.problem, self.column = problem, OBJECTIVES.index(objective)
        super().__init__(n_var=problem.n_var, n_obj=1, n_ieq_constr=problem.n_ieq_constr, xl=problem.xl,
                         xu=problem.xu)

    n_joints = property(lambda self: self.problem.n_joints)
    settings = property(lambda self: self.problem.settings)
    allowed = property(lambda self: self.problem.allowed)

    def joint_scales(self, x):
        return self.problem.joint_scales(x)

    def free_configurations(self, n, rng):
        return self.problem.free_configurations(n, rng)

    def _evaluate(self, x, out, *args, **kwargs):
        inner = {}
        self.problem._evaluate(x, inner)
        out["F"], out["G"] = inner["F"][:, self.column:self.column + 1], inner["G"]
