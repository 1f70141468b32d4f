"""Consequents and constants of many grey-box models by one least-squares solve each (the torque is linear in
them for fixed premises): the design matrices, the ridge solve and the leave-one-sample-out (PRESS) error."""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from gfid_moo.data.joint_data import JointData
from gfid_moo.fuzzy import ActiveRules, TSKPopulation
from gfid_moo.greybox.fuzzy_model import CHUNK_SAMPLES, RIDGE_FLOOR, FuzzyGreyBoxLayout, Workspace
from gfid_moo.regression.consequent_kernels import fill_constant_columns, fill_fls_columns, press_residuals


class DesignMatrices(NamedTuple):
    """Per model the columns of one least-squares solve, packed to the front."""

    a_t: np.ndarray  # (N, C, K p) the design matrices transposed: each column contiguous
    owner: np.ndarray  # (N, C) the unknown of each column, -1 for padding
    index: np.ndarray  # (N, C) -1 the unknown's constant, r >= 0 consequent r = l (n + 1) + j, -2 padding
    n_built: np.ndarray  # (N,) columns in use
    n_columns: np.ndarray  # (N,) columns the model asks for (> n_built when over max_columns)
    use: np.ndarray  # (N, n_c) candidates whose FLS is fitted


class FittedModels(NamedTuple):
    constants: np.ndarray  # (N, n)
    consequents: np.ndarray  # (N n_c, M, n_inputs + 1)
    tau: np.ndarray  # (N, K, p) fitted torques
    tau_loo: np.ndarray  # (N, K, p) leave-one-sample-out predictions
    n_columns: np.ndarray  # (N,) fitted columns
    used: np.ndarray  # (N, n_c) candidates whose FLS is used


class LeastSquaresFit:
    """Consequents and constants of N models with fixed premises by one least-squares solve each.

    For a fixed premise tau is linear in all consequents and constants (Takagi-Sugeno 1985, ANFIS's LSQ step).
    An FLS replaces its constant (normalised strengths sum to one, so a separate constant would be
    collinear with the rule biases). Every column of unknown u is scaled by the norm of u's constant
    column, so the ridge penalises consequents alike: a rule with little support in the training
    data is shrunk towards zero instead of being blown up. Unused columns are pinned to zero.
    joint_weights (p,) multiply each joint's equations (None: all alike): weighted least squares.
    fixed (unknown indices, values): unknowns held at given constants, not fitted (e.g. a backbone fitted
    physically consistent beforehand); the others are fitted to what they leave of the torque.
    """

    def __init__(self, ridge: float = 1e-8, joint_weights: np.ndarray | None = None, fixed=None):
        self.ridge = ridge
        self.joint_weights = None if joint_weights is None else np.asarray(joint_weights, dtype=float)
        self.fixed = None if fixed is None else (np.asarray(fixed[0], dtype=int), np.asarray(fixed[1], dtype=float))

    def _fixed_torque(self, ws: Workspace) -> np.ndarray:
        """(K, p) the torque of the fixed unknowns (zeros without any)."""
        if self.fixed is None:
            return np.zeros_like(ws.tau)
        return np.einsum("kpu,u->kp", ws.w[:, :, self.fixed[0]], self.fixed[1])

    def _with_fixed(self, constants: np.ndarray) -> np.ndarray:
        if self.fixed is not None:
            constants[:, self.fixed[0]] = self.fixed[1]
        return constants

    def _weighted_norm2(self, ws: Workspace) -> np.ndarray:
        """(n,) squared norm of every unknown's constant column, weighted."""
        if self.joint_weights is None:  # the plain solve, bit for bit
            return np.einsum("kpu,kpu->u", ws.w, ws.w)
        return np.einsum("kpu,kpu,p->u", ws.w, ws.w, self.joint_weights**2)

    def _weighted_columns(self, layout, premise, fls_on, ws: Workspace, max_columns=None):
        """(design matrices, targets, 1 / row weights (0 for rows of weight 0)) of the workspace's rows, each
        joint's rows weighted."""
        weights = np.ones(ws.tau.shape[1]) if self.joint_weights is None else self.joint_weights
        row_weight = np.tile(weights, ws.n_samples)
        if ws.weight is not None:  # rows times sqrt(weight): weighted least squares
            row_weight = row_weight * np.sqrt(ws.weight).reshape(-1)
        design = self.columns(layout, premise, fls_on, ws, max_columns)
        if np.any(row_weight != 1.0):
            np.multiply(design.a_t, row_weight[None, None, :], out=design.a_t)
        unweight = np.divide(1.0, row_weight, out=np.zeros_like(row_weight), where=row_weight > 0)
        return design, ws.tau.reshape(-1) * row_weight, unweight

    def columns(self, layout: FuzzyGreyBoxLayout, premise: TSKPopulation, fls_on: np.ndarray, ws: Workspace,
                max_columns: int | None = None) -> "DesignMatrices":
        """The packed design matrices of N models (see `DesignMatrices`).

        Models with more than max_columns active columns are counted but built as constants-only
        models (they are infeasible; their count stays in n_columns).
        """
        structure = layout.structure
        n_ind, n_c = fls_on.shape
        k, p = ws.tau.shape
        active_rule = premise.rule_active.reshape(n_ind, n_c, -1)
        relevant = premise.input_relevant.reshape(n_ind, n_c, -1)
        use = fls_on & active_rule.any(axis=2)
        fls_width = active_rule.sum(axis=2) * (1 + relevant.sum(axis=2)) * use
        candidate_of = {u: c for c, u in enumerate(layout.candidates)}
        has_constant = np.isin(np.arange(structure.n_unknowns), structure.constant_indices)
        if self.fixed is not None:
            has_constant[self.fixed[0]] = False

        def widths(use):
            width = np.broadcast_to(has_constant.astype(int), (n_ind, structure.n_unknowns)).copy()
            for u, c in candidate_of.items():
                width[:, u] = np.where(use[:, c], fls_width[:, c], width[:, u])
            return width

        n_columns = widths(use).sum(axis=1)
        if max_columns is not None:
            use = use & (n_columns <= max_columns)[:, None]
            fls_width = fls_width * use
        width = widths(use)
        offset = np.cumsum(width, axis=1) - width
        n_built = width.sum(axis=1)
        a_t = np.zeros((n_ind, int(n_built.max()), k * p))
        owner = np.full((n_ind, a_t.shape[1]), -1)
        index = np.full((n_ind, a_t.shape[1]), -2)
        everyone = np.arange(n_ind)
        for u in range(structure.n_unknowns):
            c = candidate_of.get(u)
            constant = everyone if c is None else np.flatnonzero(~use[:, c])
            constant = constant if has_constant[u] else constant[:0]
            w_u = np.ascontiguousarray(ws.w[:, :, u])
            fill_constant_columns(a_t, constant, offset[constant, u], w_u.reshape(-1))
            owner[constant, offset[constant, u]], index[constant, offset[constant, u]] = u, -1
            if c is None:
                continue
            who = np.flatnonzero(use[:, c])
            if who.size == 0:
                continue
            rules = ActiveRules.of(premise, who * n_c + c)
            gradient = ws.v is not None and structure.unknowns[u].kind == "inertia"
            v_u = ws.v[:, :, u, :][:, :, layout.signals(c)] * layout.dx_dq(c) if gradient else np.zeros((1, 1, 1))
            fill_fls_columns(a_t, who, offset[who, u], np.ascontiguousarray(ws.x_of(c)), w_u, np.ascontiguousarray(v_u),
                             rules.centres, rules.inv_s2, rules.log_weight, rules.count, rules.relevant, gradient)
            local, target, position = rules.columns(offset[who, u])
            owner[who[local], target], index[who[local], target] = u, position
        return DesignMatrices(a_t, owner, index, n_built, n_columns, use)

    def solve(self, a_t: np.ndarray, b: np.ndarray, n_built: np.ndarray, scale: np.ndarray, block: int,
              n_buckets: int = 10) -> tuple[np.ndarray, np.ndarray]:
        """Batched min ||A_i c_i - b||^2 + ridge ||scale * c_i||^2 over the first n_built[i] columns.

        Returns the coefficients and the leave-one-sample-out residuals (PRESS) of each model: the
        residual of every block of `block` rows (one sample) when the fit is made without it.
        Models of similar width are solved together; a_t (N, C, R) holds the design matrices transposed.
        """
        n_ind, n_cols, rows = a_t.shape
        coef = np.zeros((n_ind, n_cols))
        loo = np.broadcast_to(b, (n_ind, rows)).copy()
        for bucket in np.array_split(np.argsort(n_built, kind="stable"), min(n_buckets, n_ind)):
            width = int(n_built[bucket].max(initial=0))
            if width == 0:
                continue
            valid = np.arange(width)[None, :] < n_built[bucket, None]
            a_s = a_t[bucket, :width]  # a copy, scaled in place
            bucket_scale = np.where(valid, scale[bucket, :width], 1.0)
            a_s /= bucket_scale[:, :, None]
            coef_scaled, loo[bucket] = self._solve_scaled(a_s, b, valid, block)
            coef[bucket, :width] = np.where(valid, coef_scaled / bucket_scale, 0.0)
        return coef, loo

    def _normal_solution(self, gram, rhs, active, scale=None):
        """(inverse of the regularised system, coefficients on unit-scaled columns) of the ridge normal
        equations (A'A / (s s') + ridge I) c' = A'b / s (scale None: A is unit-scaled); padding columns pinned
        to 0."""
        n_cols = gram.shape[1]
        system = gram if scale is None else gram / (scale[:, :, None] * scale[:, None, :])
        system[:, np.arange(n_cols), np.arange(n_cols)] += np.where(active, max(self.ridge, RIDGE_FLOOR), 1.0)
        inverse = np.linalg.inv(system)
        return inverse, (inverse @ (rhs if scale is None else rhs / scale)[:, :, None])[:, :, 0]

    @staticmethod
    def _press(a_s, b, inverse, coef_scaled, block):
        """Fitted values and leave-one-sample-out residuals of rows A (a_s (N, C, R) holds A' on unit-scaled
        columns), from the hat matrix's diagonal blocks H_kk = A_k (A'A + ridge)^-1 A_k'."""
        fitted = (coef_scaled[:, None, :] @ a_s)[:, 0, :]
        return fitted, press_residuals(inverse @ a_s, a_s, b - fitted, block)

    def _solve_scaled(self, a_s, b, active, block):
        """(coefficients, PRESS residuals) on unit-scaled columns a_s (N, C, R), holding A'."""
        inverse, coef_scaled = self._normal_solution(a_s @ a_s.transpose(0, 2, 1), a_s @ b, active)
        _, loo = self._press(a_s, b, inverse, coef_scaled, block)
        return coef_scaled, loo

    @staticmethod
    def _column_scale(design: "DesignMatrices", unknown_norm2: np.ndarray):
        """(active (N, C), scale (N, C)): every column of unknown u scaled by the norm of u's constant column."""
        active = np.arange(design.owner.shape[1])[None, :] < design.n_built[:, None]
        scale = np.where(design.owner >= 0, np.sqrt(unknown_norm2)[np.maximum(design.owner, 0)], 1.0)
        return active, np.where(active & (scale > 0), scale, 1.0)

    def fit(self, layout: FuzzyGreyBoxLayout, premise: TSKPopulation, fls_on: np.ndarray, ws: Workspace,
            max_columns: int | None = None, chunk_samples: int | None = None) -> "FittedModels":
        """Consequents and constants of N premises on the workspace's data (models over max_columns:
        constants only). With chunk_samples < K the design matrix is built chunk by chunk twice (normal
        equations, then fitted values and PRESS), so memory does not grow with K."""
        if self.fixed is not None:
            held = self._fixed_torque(ws)
            fitted = self._fit(layout, premise, fls_on, ws.minus(held), max_columns, chunk_samples)
            return fitted._replace(constants=self._with_fixed(fitted.constants), tau=fitted.tau + held,
                                   tau_loo=fitted.tau_loo + held)
        return self._fit(layout, premise, fls_on, ws, max_columns, chunk_samples)

    def _fit(self, layout, premise, fls_on, ws, max_columns, chunk_samples) -> "FittedModels":
        if chunk_samples is not None and chunk_samples < ws.n_samples:
            return self._fit_by_sample_chunks(layout, premise, fls_on, ws, max_columns, chunk_samples)
        n_ind, n_c = fls_on.shape
        design, b, unweight = self._weighted_columns(layout, premise, fls_on, ws, max_columns)
        _, scale = self._column_scale(design, self._weighted_norm2(ws))
        coef, loo = self.solve(design.a_t, b, design.n_built, scale, ws.tau.shape[1])
        tau = (np.einsum("ncr,nc->nr", design.a_t, coef) * unweight).reshape((n_ind,) + ws.tau.shape)
        constants, consequents = self._unpack(layout, design, coef)
        tau_loo = ((b - loo) * unweight).reshape(tau.shape)
        return FittedModels(constants, consequents, tau, tau_loo, design.n_columns, design.use)

    def _fit_by_sample_chunks(self, layout, premise, fls_on, ws, max_columns, chunk_samples):
        n_ind = fls_on.shape[0]
        parts = [slice(start, start + chunk_samples) for start in range(0, ws.n_samples, chunk_samples)]
        gram = rhs = design = None
        for rows in parts:
            design, b, _ = self._weighted_columns(layout, premise, fls_on, ws.rows(rows), max_columns)
            gram, rhs = _add_normal_equations(gram, rhs, design.a_t, b)
        active, scale = self._column_scale(design, self._weighted_norm2(ws))
        inverse, coef_scaled = self._normal_solution(gram, rhs, active, scale)
        tau, tau_loo = np.empty((n_ind,) + ws.tau.shape), np.empty((n_ind,) + ws.tau.shape)
        for rows in parts:
            chunk, b, unweight = self._weighted_columns(layout, premise, fls_on, ws.rows(rows), max_columns)
            np.divide(chunk.a_t, scale[:, :, None], out=chunk.a_t)  # built for this pass alone: scaled in place
            fitted, loo = self._press(chunk.a_t, b, inverse, coef_scaled, ws.tau.shape[1])
            tau[:, rows] = (fitted * unweight).reshape(n_ind, -1, ws.tau.shape[1])
            tau_loo[:, rows] = ((b - loo) * unweight).reshape(n_ind, -1, ws.tau.shape[1])
        constants, consequents = self._unpack(layout, design, np.where(active, coef_scaled / scale, 0.0))
        return FittedModels(constants, consequents, tau, tau_loo, design.n_columns, design.use)

    def fit_streamed(self, layout: FuzzyGreyBoxLayout, premise: TSKPopulation, fls_on: np.ndarray,
                     data: JointData, chunk_samples: int = CHUNK_SAMPLES) -> "FittedModels":
        """As `fit`, on all of `data` by normal equations accumulated chunk by chunk (memory O(chunk x
        columns + columns^2) per model, whatever the number of samples); no column limit, tau=None,
        tau_loo=None. For the few models chosen after a search, on a training part of any length."""
        gram = rhs = design = None
        unknown_norm2 = np.zeros(layout.structure.n_unknowns)
        for start in range(0, data.n_samples, chunk_samples):
            ws = Workspace.of(layout, data.subset(slice(start, start + chunk_samples)))
            ws = ws.minus(self._fixed_torque(ws))
            design, b, _ = self._weighted_columns(layout, premise, fls_on, ws)
            gram, rhs = _add_normal_equations(gram, rhs, design.a_t, b)
            unknown_norm2 += self._weighted_norm2(ws)
        active, scale = self._column_scale(design, unknown_norm2)
        _, coef_scaled = self._normal_solution(gram, rhs, active, scale)
        constants, consequents = self._unpack(layout, design, np.where(active, coef_scaled / scale, 0.0))
        return FittedModels(self._with_fixed(constants), consequents, None, None, design.n_columns, design.use)

    @staticmethod
    def _unpack(layout: FuzzyGreyBoxLayout, design: "DesignMatrices", coef: np.ndarray):
        """(constants (N, n), consequents (N n_c, M, n_inputs + 1)) from packed coefficients."""
        n_ind, n_c = design.use.shape
        constants = np.zeros((n_ind, layout.structure.n_unknowns))
        rows, cols = np.nonzero(design.index == -1)
        constants[rows, design.owner[rows, cols]] = coef[rows, cols]
        candidate = np.full(layout.structure.n_unknowns, -1)
        candidate[list(layout.candidates)] = np.arange(n_c)
        consequents = np.zeros((n_ind, n_c, layout.tsk.n_consequent_genes))
        rows, cols = np.nonzero(design.index >= 0)
        consequents[rows, candidate[design.owner[rows, cols]], design.index[rows, cols]] = coef[rows, cols]
        consequents /= np.maximum(layout.output_scale, 1e-300)[None, :, None]
        return constants, consequents.reshape(n_ind * n_c, layout.tsk.n_rules, layout.tsk.n_inputs + 1)


def _add_normal_equations(gram, rhs, a_t: np.ndarray, b: np.ndarray):
    """(gram + A'A, rhs + A'b) for design matrices A (a_t (N, C, R) holds A') and targets b (R,); None starts
    the sums."""
    a_tt = a_t @ a_t.transpose(0, 2, 1)
    return (a_tt if gram is None else gram + a_tt), (a_t @ b if rhs is None else rhs + a_t @ b)
