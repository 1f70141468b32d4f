"""Grey-box models whose unknown functions are constants or first-order TSK FLSs of q (sections 3, 5).

D_u(q) = c_u + s_u FLS_u(x), x = 2 (q - q_lower) / (q_upper - q_lower) - 1 the normalised joint
positions; tau = sum_u D_u W_u + grad_q D_u . V_u (eq. 1, with V from the Christoffel symbols
when the structure derives its velocity terms from H). Beyond the paper, an offset D_i may also be
an FLS of joint velocities (friction: Coulomb, Stribeck), each candidate of its own inputs.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gfid_moo.data.joint_data import DataError, JointData
from gfid_moo.fuzzy import TSKLayout, TSKPopulation, evaluate, evaluate_active
from gfid_moo.greybox.regressor import gradient_multipliers, multipliers
from gfid_moo.greybox.structure import CONSTANT_KINDS, GreyBoxStructure
from gfid_moo.errors import UsageError

CHUNK_SAMPLES = 4096
VELOCITY_KNEE = 0.05  # of the largest |dq|: below it the velocity scale is linear, above logarithmic
RIDGE_FLOOR = 1e-14  # relative to a unit-scaled column's squared norm: keeps the normal equations solvable


@dataclass(frozen=True, eq=False)
class FuzzyGreyBoxLayout:
    """Which unknowns may become FLSs, of which inputs, and how the inputs are normalised."""

    structure: GreyBoxStructure
    candidates: tuple[int, ...]
    input_joints: tuple[int, ...]
    q_lower: np.ndarray
    q_upper: np.ndarray
    tsk: TSKLayout
    output_scale: np.ndarray = field(default=None)
    # per candidate, its inputs as indices into [q, dq] (j < p: q_j, j >= p: dq_{j-p}); None: input_joints
    candidate_inputs: tuple[tuple[int, ...], ...] | None = None
    dq_lower: np.ndarray | None = None
    dq_upper: np.ndarray | None = None

    def __post_init__(self):
        n_candidates = len(self.candidates)
        scale = np.ones(n_candidates) if self.output_scale is None else np.asarray(self.output_scale, float)
        if scale.shape != (n_candidates,):
            raise UsageError(f"output_scale must have shape ({n_candidates},), got {scale.shape}")
        object.__setattr__(self, "output_scale", scale)
        if self.tsk.n_inputs != len(self.input_joints):
            raise UsageError(f"the TSK layout has {self.tsk.n_inputs} inputs, input_joints {len(self.input_joints)}")
        for u in self.candidates:
            if self.structure.unknowns[u].kind in CONSTANT_KINDS:
                raise UsageError(f"{self.structure.names[u]}: friction and base parameters are constants "
                                 "(eq. 2), not FLSs")
        if self.candidate_inputs is None:
            return
        p = self.structure.n_joints
        if len(self.candidate_inputs) != n_candidates or any(len(i) != self.tsk.n_inputs for i in self.candidate_inputs):
            raise UsageError(f"candidate_inputs must give {self.tsk.n_inputs} inputs for each of {n_candidates} "
                             "candidates")
        uses_dq = any(j >= p for inputs in self.candidate_inputs for j in inputs)
        if uses_dq and (self.dq_lower is None or self.dq_upper is None):
            raise UsageError("velocity inputs need dq_lower and dq_upper")
        not_offsets = [n for c, n in enumerate(self.candidate_names)
                       if any(j >= p for j in self.candidate_inputs[c])
                       and self.structure.unknowns[self.candidates[c]].kind != "offset"]
        if not_offsets:
            raise UsageError(f"{not_offsets}: only offsets D_i may depend on joint velocities (H(q) may not)")

    @property
    def candidate_names(self) -> list[str]:
        return [self.structure.names[u] for u in self.candidates]

    def signals(self, c: int) -> list[int]:
        """Candidate c's inputs as indices into [q, dq]."""
        return list(self.input_joints if self.candidate_inputs is None else self.candidate_inputs[c])

    def input_names(self, c: int) -> list[str]:
        p = self.structure.n_joints
        return [f"q{j + 1}" if j < p else f"dq{j - p + 1}" for j in self.signals(c)]

    def _bounds(self):
        if self.dq_lower is None:
            return self.q_lower, self.q_upper
        return np.concatenate([self.q_lower, self.dq_lower]), np.concatenate([self.q_upper, self.dq_upper])

    def normalise(self, q: np.ndarray, dq: np.ndarray | None = None) -> np.ndarray:
        """x (K, n_inputs) of every candidate, or (n_candidates, K, n_inputs) with candidate_inputs."""
        lower, upper = self._bounds()
        signal = q if dq is None else np.concatenate([q, dq], axis=1)

        def scaled(joints):
            joints = np.asarray(joints)
            x = 2.0 * (signal[:, joints] - lower[joints]) / (upper[joints] - lower[joints]) - 1.0
            velocity = joints >= self.structure.n_joints
            if not velocity.any():
                return x
            # velocities: asinh scale about 0, fine where friction changes fastest; beyond the data's speeds
            # continued with its slope at the edge, so that an FLS keeps the viscous slope it carries there
            top = np.maximum(np.abs(lower[joints]), np.abs(upper[joints]))
            knee = VELOCITY_KNEE * top
            speed = signal[:, joints]
            norm = np.arcsinh(1.0 / VELOCITY_KNEE)
            slope = 1.0 / (knee * np.sqrt(1.0 + (top / knee) ** 2) * norm)
            beyond = np.sign(speed) * (1.0 + (np.abs(speed) - top) * slope)
            x_v = np.where(np.abs(speed) > top, beyond, np.arcsinh(speed / knee) / norm)
            return np.where(velocity, x_v, x)

        if self.candidate_inputs is None:
            return scaled(list(self.input_joints))
        return np.stack([scaled(self.signals(c)) for c in range(len(self.candidates))])

    def dx_dq(self, c: int = 0) -> np.ndarray:
        """(n_inputs,) chain-rule factor of candidate c's normalisation (position inputs only)."""
        joints = self.signals(c)
        return 2.0 / (self.q_upper[joints] - self.q_lower[joints])


@dataclass(frozen=True, eq=False)
class Workspace:
    """Everything a dataset contributes to the model evaluation (the Pinocchio `Data` idea)."""

    x: np.ndarray  # (K, n_inputs) normalised FLS inputs, or (n_candidates, K, n_inputs) per candidate
    w: np.ndarray  # (K, p, n) multipliers W of eq. (1)
    v: np.ndarray | None  # (K, p, n, p) gradient multipliers, None without christoffel terms
    tau: np.ndarray  # (K, p) measured torque
    n_samples: int
    weight: np.ndarray | None = None  # (K, p) each equation's weight (JointData.weight), None: all 1

    def rows(self, rows: slice) -> "Workspace":
        """The samples `rows` of this workspace."""
        pick = lambda a: None if a is None else a[rows]  # noqa: E731
        tau = self.tau[rows]
        x = self.x[rows] if self.x.ndim == 2 else self.x[:, rows]
        return Workspace(x, self.w[rows], pick(self.v), tau, len(tau), pick(self.weight))

    def x_of(self, c: int) -> np.ndarray:
        """(K, n_inputs) inputs of candidate c."""
        return self.x if self.x.ndim == 2 else self.x[c]

    def minus(self, tau: np.ndarray) -> "Workspace":
        """This workspace with `tau` (K, p) taken off the measured torque."""
        return Workspace(self.x, self.w, self.v, self.tau - tau, self.n_samples, self.weight)

    @classmethod
    def of(cls, layout: FuzzyGreyBoxLayout, data: JointData) -> "Workspace":
        structure = layout.structure
        if data.n_joints != structure.n_joints:
            raise DataError(f"{data.source}: {data.n_joints} joints, the model is for {structure.n_joints}")
        v = None
        if structure.velocity_terms == "christoffel":
            v = gradient_multipliers(structure, data.dq)
        return cls(layout.normalise(data.q, data.dq), multipliers(structure, data.q, data.dq, data.ddq), v, data.tau,
                   data.n_samples, data.weight)


def _gradient_term(layout: FuzzyGreyBoxLayout, ws: Workspace, u: int, c: int, d_dx: np.ndarray) -> np.ndarray:
    """sum_m dD/dq_m V[:, :, u, m] for d_dx (..., K, [cols,] n_inputs) -> (..., K, [cols,] p)."""
    v_u = ws.v[:, :, u, :][:, :, layout.signals(c)] * layout.dx_dq(c)  # (K, p, n_inputs)
    if d_dx.ndim == 3:
        return np.einsum("nki,kpi->nkp", d_dx, v_u)
    return np.einsum("nkci,kpi->nkcp", d_dx, v_u)


def predict_population(layout: FuzzyGreyBoxLayout, constants: np.ndarray, fls: TSKPopulation,
                       fls_on: np.ndarray, ws: Workspace) -> np.ndarray:
    """tau (N, K, p) of N models: constants (N, n), fls holds N x n_candidates FLSs (candidate-major
    per individual), fls_on (N, n_candidates) says which candidates use their FLS."""
    n_ind, n_c = fls_on.shape
    tau = np.einsum("nu,kpu->nkp", constants, ws.w)
    on = fls_on & ~fls.is_constant.reshape(n_ind, n_c)
    used = np.flatnonzero(on.reshape(-1))  # only FLSs in use are evaluated
    if used.size == 0:
        return tau
    need_gradient = ws.v is not None
    shared = evaluate_active(fls, used, ws.x, need_gradient) if ws.x.ndim == 2 else None
    for c, u in enumerate(layout.candidates):
        who = np.flatnonzero(on[:, c])
        if who.size == 0:
            continue
        if shared is not None:
            (f, df), row = shared, np.searchsorted(used, who * n_c + c)
        else:
            (f, df), row = evaluate_active(fls, who * n_c + c, ws.x_of(c), need_gradient), np.arange(len(who))
        gain = layout.output_scale[c]
        tau[who] += (gain * f[row])[:, :, None] * ws.w[None, :, :, u]
        if need_gradient and layout.structure.unknowns[u].kind == "inertia":
            tau[who] += _gradient_term(layout, ws, u, c, gain * df[row])
    return tau


def floats_per_individual(layout: FuzzyGreyBoxLayout, n_samples: int, max_columns: int) -> int:
    """Largest work arrays one individual needs on n_samples (the design matrix and the hat matrix's spread,
    its FLSs' outputs and gradients, torques), in floats."""
    tsk, p = layout.tsk, layout.structure.n_joints
    outputs = n_samples * len(layout.candidates) * (1 + tsk.n_inputs)
    design = 2 * n_samples * p * max(max_columns, layout.structure.n_unknowns)
    return int(design + outputs + n_samples * p * (p + 1))


def predict_models(models, data: JointData, chunk_samples: int = CHUNK_SAMPLES, map_models=map) -> list[np.ndarray]:
    """tau (K, p) of every model (FuzzyGreyBoxModels of one layout) on data, chunk by chunk, each chunk's
    workspace built once for all of them; map_models(function, models) maps over the models (e.g. on threads)."""
    layout = models[0].layout
    if any(model.layout is not layout for model in models):
        raise UsageError("predict_models needs models of one layout")
    taus = [np.empty_like(data.q) for _ in models]
    for start in range(0, data.n_samples, chunk_samples):
        rows = slice(start, start + chunk_samples)
        ws = Workspace.of(layout, data.subset(rows))
        for tau, part in zip(taus, map_models(lambda model: model.predict_on(ws), models)):
            tau[rows] = part
    return taus


@dataclass(frozen=True, eq=False)
class FuzzyGreyBoxModel:
    """One identified model: constants (n,), the candidates' FLSs (with consequents) and which are used."""

    layout: FuzzyGreyBoxLayout
    constants: np.ndarray
    fls: TSKPopulation
    fls_on: np.ndarray

    def __post_init__(self):
        n_c = len(self.layout.candidates)
        if self.constants.shape != (self.layout.structure.n_unknowns,):
            raise UsageError(f"constants must have shape ({self.layout.structure.n_unknowns},)")
        if len(self.fls) != n_c or self.fls_on.shape != (n_c,) or self.fls.consequents is None:
            raise UsageError(f"a model needs {n_c} FLSs with consequents and fls_on of shape ({n_c},)")
        object.__setattr__(self, "fls_on", self.fls_on & ~self.fls.is_constant)

    def predict(self, data: JointData, chunk_samples: int = CHUNK_SAMPLES) -> np.ndarray:
        """tau (K, p) [N m | N], chunk by chunk (memory independent of K)."""
        return predict_models([self], data, chunk_samples)[0]

    def predict_on(self, ws: Workspace) -> np.ndarray:
        """tau (K, p) on a workspace of this model's layout."""
        return predict_population(self.layout, self.constants[None], self.fls, self.fls_on[None], ws)[0]

    def function_values(self, q: np.ndarray, dq: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """D_u(q[, dq]) (K,) of every unknown (dq needed where an FLS has velocity inputs)."""
        q = np.atleast_2d(q)
        x = self.layout.normalise(q, None if dq is None else np.atleast_2d(dq))
        values = {name: np.full(len(q), c) for name, c in zip(self.layout.structure.names, self.constants)}
        for c, (u, name) in enumerate(zip(self.layout.candidates, self.layout.candidate_names)):
            if self.fls_on[c]:
                f = evaluate(self.fls[[c]], x if x.ndim == 2 else x[c], gradient=False).f[0]
                values[name] = values[name] + self.layout.output_scale[c] * f
        return values

    @property
    def fls_names(self) -> list[str]:
        return [n for n, on in zip(self.layout.candidate_names, self.fls_on) if on]
