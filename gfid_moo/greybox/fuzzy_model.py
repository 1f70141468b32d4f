"""Grey-box models whose unknown functions are constants or first-order TSK FLSs of q (sections 3, 5).

D_u(q) = c_u + s_u FLS_u(x), x = 2 (q - q_lower) / (q_upper - q_lower) - 1 the normalised joint
positions; tau = sum_u D_u W_u + grad_q D_u . V_u (eq. 1, with V from the Christoffel symbols
when the structure derives its velocity terms from H).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from gfid_moo.data.joint_data import DataError, JointData
from gfid_moo.fuzzy import TSKLayout, TSKPopulation, consequent_basis, evaluate
from gfid_moo.greybox.regressor import gradient_multipliers, multipliers
from gfid_moo.greybox.structure import GreyBoxStructure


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

    def __post_init__(self):
        n_candidates = len(self.candidates)
        scale = np.ones(n_candidates) if self.output_scale is None else np.asarray(self.output_scale, float)
        if scale.shape != (n_candidates,):
            raise ValueError(f"output_scale must have shape ({n_candidates},), got {scale.shape}")
        object.__setattr__(self, "output_scale", scale)
        if self.tsk.n_inputs != len(self.input_joints):
            raise ValueError(f"the TSK layout has {self.tsk.n_inputs} inputs, input_joints {len(self.input_joints)}")
        for u in self.candidates:
            if self.structure.unknowns[u].kind == "friction":
                raise ValueError(f"{self.structure.names[u]}: friction is a constant (eq. 2), not an FLS")

    @property
    def candidate_names(self) -> list[str]:
        return [self.structure.names[u] for u in self.candidates]

    def normalise(self, q: np.ndarray) -> np.ndarray:
        lo = self.q_lower[list(self.input_joints)]
        hi = self.q_upper[list(self.input_joints)]
        return 2.0 * (q[:, list(self.input_joints)] - lo) / (hi - lo) - 1.0

    @property
    def dx_dq(self) -> np.ndarray:
        """(n_inputs,) chain-rule factor of the normalisation."""
        joints = list(self.input_joints)
        return 2.0 / (self.q_upper[joints] - self.q_lower[joints])


@dataclass(frozen=True, eq=False)
class Workspace:
    """Everything a dataset contributes to the model evaluation (the Pinocchio `Data` idea)."""

    x: np.ndarray  # (K, n_inputs) normalised FLS inputs
    w: np.ndarray  # (K, p, n) multipliers W of eq. (1)
    v: np.ndarray | None  # (K, p, n, p) gradient multipliers, None without christoffel terms
    tau: np.ndarray  # (K, p) measured torque
    n_samples: int

    @classmethod
    def of(cls, layout: FuzzyGreyBoxLayout, data: JointData) -> "Workspace":
        structure = layout.structure
        if data.n_joints != structure.n_joints:
            raise DataError(f"{data.source}: {data.n_joints} joints, the model is for {structure.n_joints}")
        v = None
        if structure.velocity_terms == "christoffel":
            v = gradient_multipliers(structure, data.dq)
        return cls(layout.normalise(data.q), multipliers(structure, data.dq, data.ddq), v, data.tau, data.n_samples)


def _gradient_term(layout: FuzzyGreyBoxLayout, ws: Workspace, u: int, d_dx: np.ndarray) -> np.ndarray:
    """sum_m dD/dq_m V[:, :, u, m] for d_dx (..., K, [cols,] n_inputs) -> (..., K, [cols,] p)."""
    v_u = ws.v[:, :, u, :][:, :, list(layout.input_joints)] * layout.dx_dq  # (K, p, n_inputs)
    if d_dx.ndim == 3:
        return np.einsum("nki,kpi->nkp", d_dx, v_u)
    return np.einsum("nkci,kpi->nkcp", d_dx, v_u)


def predict_population(layout: FuzzyGreyBoxLayout, constants: np.ndarray, fls: TSKPopulation,
                       fls_on: np.ndarray, ws: Workspace) -> np.ndarray:
    """tau (N, K, p) of N models: constants (N, n), fls holds N x n_candidates FLSs (candidate-major
    per individual), fls_on (N, n_candidates) says which candidates use their FLS."""
    n_ind = constants.shape[0]
    tau = np.einsum("nu,kpu->nkp", constants, ws.w)
    need_gradient = ws.v is not None
    out = evaluate(fls, ws.x, gradient=need_gradient)
    n_c = len(layout.candidates)
    f = out.f.reshape(n_ind, n_c, -1)
    on = fls_on & ~out.is_constant.reshape(n_ind, n_c)
    for c, u in enumerate(layout.candidates):
        gain = layout.output_scale[c] * on[:, c, None]
        tau += (gain * f[:, c])[:, :, None] * ws.w[None, :, :, u]
        if need_gradient and layout.structure.unknowns[u].kind == "inertia":
            df = out.df_dx.reshape((n_ind, n_c) + out.df_dx.shape[1:])[:, c]
            tau += _gradient_term(layout, ws, u, gain[:, :, None] * df)
    return tau


class LeastSquaresFit:
    """Consequents and constants of N models with fixed premises by one least-squares solve each.

    For a fixed premise tau is linear in all consequents and constants (Takagi-Sugeno; NOTES.md).
    An FLS replaces its constant (normalised strengths sum to one, so a separate constant would be
    collinear with the rule biases). Every column of unknown u is scaled by the norm of u's constant
    column, so the ridge penalises consequents alike: a rule with little support in the training
    data is shrunk towards zero instead of being blown up. Unused columns are pinned to zero.
    """

    def __init__(self, ridge: float = 1e-8):
        self.ridge = ridge

    def columns(self, layout: FuzzyGreyBoxLayout, premise: TSKPopulation, fls_on: np.ndarray, ws: Workspace):
        """Design matrices A (N, K p, C) of N models, their column map and the active count per model.

        column_map: -1 a constant's column, -2 unused, r >= 0 consequent column r of an FLS.
        """
        structure = layout.structure
        n_ind, n_c = fls_on.shape
        k, p = ws.tau.shape
        active_rule = premise.rule_active.reshape(n_ind, n_c, -1)
        use = fls_on & active_rule.any(axis=2)
        candidate_of = {u: c for c, u in enumerate(layout.candidates)}
        n_rule_cols = layout.tsk.n_consequent_genes
        blocks, maps = [], []
        for u in range(structure.n_unknowns):
            constant = np.broadcast_to(ws.w[None, :, :, u, None], (n_ind, k, p, 1))
            c = candidate_of.get(u)
            if c is None:
                blocks.append(constant)
                maps.append(np.full((n_ind, 1), -1))
                continue
            who = np.flatnonzero(use[:, c])
            sub = premise[who * n_c + c]
            with_bias = np.concatenate([np.ones((len(who), 1), bool), sub.input_relevant], axis=1)
            col_active = (sub.rule_active[:, :, None] & with_bias[:, None, :]).reshape(len(who), n_rule_cols)
            width = int(col_active.sum(axis=1).max(initial=0))
            order = np.argsort(~col_active, axis=1, kind="stable")[:, :width]
            valid = np.take_along_axis(col_active, order, axis=1)
            column_map = np.full((n_ind, 1 + width), -2)
            column_map[:, 0] = np.where(use[:, c], -2, -1)
            constant = constant * ~use[:, c, None, None, None]
            if width == 0:
                blocks.append(constant)
                maps.append(column_map)
                continue
            gradient = ws.v is not None and structure.unknowns[u].kind == "inertia"
            basis = consequent_basis(sub, ws.x, gradient=gradient)
            phi = np.take_along_axis(basis.phi, order[:, None, :], axis=2) * valid[:, None, :]
            cols = phi[:, :, None, :] * ws.w[None, :, :, u, None]  # (n_used, K, p, width)
            if gradient:
                dphi = np.take_along_axis(basis.dphi_dx, order[:, None, :, None], axis=2) * valid[:, None, :, None]
                cols = cols + _gradient_term(layout, ws, u, dphi).transpose(0, 1, 3, 2)
            fls_cols = np.zeros((n_ind, k, p, width))
            fls_cols[who] = cols
            column_map[who, 1:] = np.where(valid, order, -2)
            blocks.append(np.concatenate([constant, fls_cols], axis=3))
            maps.append(column_map)
        a = np.concatenate(blocks, axis=3).reshape(n_ind, k * p, -1)
        column_map = np.concatenate(maps, axis=1)
        owner = np.concatenate([np.full(m.shape[1], u) for u, m in enumerate(maps)])
        n_active = (column_map != -2).sum(axis=1)
        return a, column_map, owner, n_active, use

    def solve(self, a: np.ndarray, b: np.ndarray, active: np.ndarray, scale: np.ndarray, block: int,
              n_buckets: int = 4) -> tuple[np.ndarray, np.ndarray]:
        """Batched min ||A_i c_i - b||^2 + ridge ||scale * c_i||^2 with unused columns (active False) at 0.

        Returns the coefficients and the leave-one-sample-out residuals (PRESS) of each model: the
        residual of every block of `block` rows (one sample) when the fit is made without it.
        Active columns are packed to the front and models of similar width solved together.
        """
        n_ind, rows, n_cols = a.shape
        coef = np.zeros((n_ind, n_cols))
        loo = np.broadcast_to(b, (n_ind, rows)).copy()
        active = active & (scale > 0)
        n_active = active.sum(axis=1)
        by_width = np.argsort(n_active, kind="stable")
        for bucket in np.array_split(by_width, min(n_buckets, n_ind)):
            width = int(n_active[bucket].max(initial=0))
            if width == 0:
                continue
            order = np.argsort(~active[bucket], axis=1, kind="stable")[:, :width]
            valid = np.take_along_axis(active[bucket], order, axis=1)
            packed = np.take_along_axis(a[bucket], order[:, None, :], axis=2) * valid[:, None, :]
            packed_scale = np.where(valid, np.take_along_axis(scale[bucket], order, axis=1), 1.0)
            solved, loo[bucket] = self._solve_packed(packed, b, valid, packed_scale, block)
            coef[bucket[:, None], order] = np.where(valid, solved, 0.0)
        return coef, loo

    def _solve_packed(self, a, b, active, scale, block):
        n_ind, rows, n_cols = a.shape
        pin = np.where(active, np.sqrt(self.ridge), 1.0)
        augmented = np.concatenate([a / scale[:, None, :], pin[:, None, :] * np.eye(n_cols)[None]], axis=1)
        rhs = np.concatenate([np.broadcast_to(b, (n_ind, rows)), np.zeros((n_ind, n_cols))], axis=1)
        q, r = np.linalg.qr(augmented)
        coef = np.linalg.solve(r, np.einsum("nrc,nr->nc", q, rhs)[:, :, None])[:, :, 0]
        coef = np.where(active, coef / scale, 0.0)
        residual = (b - np.einsum("nrc,nc->nr", a, coef)).reshape(n_ind, -1, block)
        q_top = (q[:, :rows] * active[:, None, :]).reshape(n_ind, -1, block, n_cols)
        hat = np.einsum("nkic,nkjc->nkij", q_top, q_top)  # H = Q_top Q_top', blocks on the diagonal
        loo = np.linalg.solve(np.eye(block) - hat, residual[..., None])[..., 0]
        return coef, loo.reshape(n_ind, rows)

    def fit(self, layout: FuzzyGreyBoxLayout, premise: TSKPopulation, fls_on: np.ndarray, ws: Workspace):
        """A `FittedModels` of N premises on the workspace's data."""
        n_ind, n_c = fls_on.shape
        a, column_map, owner, n_active, use = self.columns(layout, premise, fls_on, ws)
        active = column_map != -2
        unknown_norm = np.sqrt(np.einsum("kpu,kpu->u", ws.w, ws.w))
        b = ws.tau.reshape(-1)
        coef, loo = self.solve(a, b, active, np.broadcast_to(unknown_norm[owner], active.shape), ws.tau.shape[1])
        tau = np.einsum("nrc,nc->nr", a * active[:, None, :], coef).reshape((n_ind,) + ws.tau.shape)
        tau_loo = (b - loo).reshape((n_ind,) + ws.tau.shape)
        constants = np.zeros((n_ind, layout.structure.n_unknowns))
        is_constant_col = column_map == -1
        np.add.at(constants, (np.nonzero(is_constant_col)[0], owner[np.nonzero(is_constant_col)[1]]),
                  coef[is_constant_col])
        n_rule_cols = layout.tsk.n_consequent_genes
        consequents = np.zeros((n_ind, n_c, n_rule_cols))
        candidate_of = {u: c for c, u in enumerate(layout.candidates)}
        rule_col = column_map >= 0
        rows, cols = np.nonzero(rule_col)
        cand = np.array([candidate_of[u] for u in owner[cols]], dtype=int)
        consequents[rows, cand, column_map[rows, cols]] = coef[rows, cols]
        consequents /= np.maximum(layout.output_scale, 1e-300)[None, :, None]
        shape = (n_ind * n_c, layout.tsk.n_rules, layout.tsk.n_inputs + 1)
        return FittedModels(constants, consequents.reshape(shape), tau, tau_loo, n_active, use)


class FittedModels(NamedTuple):
    constants: np.ndarray  # (N, n)
    consequents: np.ndarray  # (N n_c, M, n_inputs + 1)
    tau: np.ndarray  # (N, K, p) fitted torques
    tau_loo: np.ndarray  # (N, K, p) leave-one-sample-out predictions
    n_columns: np.ndarray  # (N,) fitted columns
    used: np.ndarray  # (N, n_c) candidates whose FLS is used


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
            raise ValueError(f"constants must have shape ({self.layout.structure.n_unknowns},)")
        if len(self.fls) != n_c or self.fls_on.shape != (n_c,) or self.fls.consequents is None:
            raise ValueError(f"a model needs {n_c} FLSs with consequents and fls_on of shape ({n_c},)")
        object.__setattr__(self, "fls_on", self.fls_on & ~self.fls.is_constant)

    def predict(self, data: JointData) -> np.ndarray:
        """tau (K, p) [N m | N]."""
        ws = Workspace.of(self.layout, data)
        return predict_population(self.layout, self.constants[None], self.fls, self.fls_on[None], ws)[0]

    def function_values(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """D_u(q) (K,) of every unknown."""
        x = self.layout.normalise(np.atleast_2d(q))
        f = evaluate(self.fls, x, gradient=False).f
        values = {name: np.full(len(x), c) for name, c in zip(self.layout.structure.names, self.constants)}
        for c, (u, name) in enumerate(zip(self.layout.candidates, self.layout.candidate_names)):
            if self.fls_on[c]:
                values[name] = values[name] + self.layout.output_scale[c] * f[c]
        return values

    @property
    def fls_names(self) -> list[str]:
        return [n for n, on in zip(self.layout.candidate_names, self.fls_on) if on]
