"""The front's members after the search: cross-validated, then fitted on all labelled data (beyond the paper).

For a member's premise (its FLS structure) every constant and consequent is linear in the torque, so its
normal equations are accumulated once per fold and joint (gfid_moo.regression.consistent.FoldGrams)
and every leave-one-fold-out fit is a solve. On a rigid-body backbone fitted physically consistent, the
member's fit is consistent too: every body's inertial parameters, the armatures, the friction and the
member's FLS consequents in one fit regularised toward the URDF (the backbone's strength gamma).
Otherwise it is the problem's ridge least squares.
"""
from __future__ import annotations

import numpy as np

from gfid_moo.data.joint_data import JointData
from gfid_moo.greybox.fuzzy_model import FuzzyGreyBoxModel, Workspace
from gfid_moo.regression.consequents import DesignMatrices, LeastSquaresFit
from gfid_moo.regression.backbone import (
    CHUNK_SAMPLES, BackboneFit, Folds, structure_constants,
)
from gfid_moo.regression.consistent import (
    ConsistentPrior, FoldGrams, held_out_errors, solve_consistent,
)
from gfid_moo.problems.greybox_fuzzy import GreyBoxFuzzyProblem
from gfid_moo.errors import UsageError

RIDGE_FLOOR = 1e-14


class _Member:
    """One member's columns (owner and consequent index per column, as DesignMatrices) and fold Grams."""

    def __init__(self, decoded, owner, index, use, grams: FoldGrams):
        self.decoded, self.owner, self.index, self.use, self.grams = decoded, owner, index, use, grams


class MemberFit:
    """Cross-validation and final fits of the members of a problem's front on `data` (e.g. the training and
    validation parts) split into `folds`; consistent on `backbone` when given."""

    def __init__(self, problem: GreyBoxFuzzyProblem, data: JointData, folds: Folds,
                 backbone: BackboneFit | None = None, cross_validate: bool = True):
        if problem.consequents != "lsq":
            raise UsageError("members are refitted in lsq mode only (evolved consequents are the genes)")
        self.problem, self.data, self.folds, self.backbone = problem, data, folds, backbone
        self.chooses = cross_validate  # the model is chosen on the held-out error (else on the validation part)
        weights = problem.consequent_solver.joint_weights
        self.weights = (backbone.weights_ if backbone is not None
                        else problem.measured.astype(float) if weights is None else weights)
        self.measured = problem.measured
        self.n_physical = 0 if backbone is None else backbone.prior.n_physical
        fixed = None if backbone is None else problem.fixed
        held = None if fixed is None else (fixed, np.zeros(len(fixed)))
        self._columns = LeastSquaresFit(problem.consequent_solver.ridge, None, held)

    def _member(self, x) -> _Member:
        problem, layout = self.problem, self.problem.layout
        decoded = problem.decode(np.atleast_2d(x)[:1])
        info = {}

        def design_of(chunk: JointData) -> np.ndarray:
            ws = Workspace.of(layout, chunk)
            design = self._columns.columns(layout, decoded.fls, decoded.fls_on, ws)
            width = int(design.n_built[0])
            info.update(owner=design.owner[:, :width], index=design.index[:, :width], use=design.use)
            a = design.a_t[0, :width].T.reshape(chunk.n_samples, chunk.n_joints, width)
            if self.backbone is None:
                return a
            return np.concatenate([layout.structure.rigid_body.physical_multipliers(chunk.q, chunk.dq, chunk.ddq), a],
                                  axis=2)

        def chunks():
            for start in range(0, self.data.n_samples, CHUNK_SAMPLES):
                rows = slice(start, start + CHUNK_SAMPLES)
                chunk = self.data.subset(rows)
                yield design_of(chunk), chunk.tau, self.folds.labels[rows], chunk.weight

        grams = FoldGrams.accumulate(chunks(), self.folds.n_groups)
        return _Member(decoded, info["owner"], info["index"], info["use"], grams)

    def _prior(self, member: _Member) -> ConsistentPrior:
        """The backbone's prior for the physical unknowns and the member's constants, ridge-only consequents."""
        base = self.backbone.prior
        prior = base.consistent
        n_arm = base.n_physical - prior.inertial.size
        slot = {u: n_arm + i for i, u in enumerate(base.other)}
        take = [slot[u] for u, i in zip(member.owner[0], member.index[0]) if i == -1]
        constant = member.index[0] == -1
        other = np.zeros(len(constant) + n_arm)
        scale = np.full(len(constant) + n_arm, np.inf)
        positive = np.zeros(len(constant) + n_arm, bool)
        rows = np.concatenate([np.arange(n_arm), n_arm + np.flatnonzero(constant)])
        source = np.concatenate([np.arange(n_arm), np.array(take, dtype=int)])
        other[rows], scale[rows], positive[rows] = prior.other[source], prior.scale[source], prior.positive[source]
        names = prior.names[:base.n_physical] + tuple(f"column {c}" for c in range(len(constant)))
        return ConsistentPrior(prior.inertial, other, scale, positive, names)

    def _solver(self, member: _Member):
        """folds -> coefficients of the member's columns fitted on those folds."""
        grams, weights = member.grams, self.weights
        if self.backbone is not None:
            prior, gamma = self._prior(member), self.backbone.gamma_
            starts = {}

            def fit(folds):
                system = grams.system(weights, folds)
                solution = solve_consistent(prior, system.gram, system.rhs, gamma, self.problem.consequent_solver.ridge,
                                            starts.get("last"))
                starts["last"] = solution.theta
                return solution.theta
            return fit

        ridge = max(self.problem.consequent_solver.ridge, RIDGE_FLOOR)

        def fit(folds):
            system = grams.system(weights, folds)
            scale = np.sqrt(np.maximum(np.diag(system.gram), 1e-300))
            matrix = system.gram / np.outer(scale, scale) + ridge * np.eye(len(scale))
            return np.linalg.solve(matrix, system.rhs / scale) / scale
        return fit

    def cross_validate(self, x) -> np.ndarray:
        """(F,) held-out errors of the member (gfid_moo.regression.consistent.CrossValidation)."""
        return self.evaluate(x)[0][0]

    def evaluate(self, x) -> tuple[tuple | None, FuzzyGreyBoxModel]:
        """((held-out errors (F,), per joint (p,)) or None unless the fit chooses, the member fitted on all of
        the data)."""
        member = self._member(x)
        solver = self._solver(member)
        errors = held_out_errors(member.grams, solver, self.measured, np.arange(self.folds.n_held),
                                 per_joint=True) if self.chooses else None
        return errors, self._model(member, solver)

    def model(self, x) -> FuzzyGreyBoxModel:
        """The member fitted on all of the data (the guards included)."""
        member = self._member(x)
        return self._model(member, self._solver(member))

    def _model(self, member: _Member, solver) -> FuzzyGreyBoxModel:
        coef = solver(np.arange(self.folds.n_groups))
        layout = self.problem.layout
        design = DesignMatrices(None, member.owner, member.index, np.array([member.owner.shape[1]]),
                                np.array([member.owner.shape[1]]), member.use)
        constants, consequents = LeastSquaresFit._unpack(layout, design, coef[None, self.n_physical:])
        constants = constants[0]
        if self.backbone is not None:
            backbone = self.backbone
            physical = np.concatenate([coef[:backbone.prior.n_physical], np.zeros(len(backbone.prior.other))])
            base = structure_constants(layout.structure, backbone.prior, physical)
            rigid = [u for u, unknown in enumerate(layout.structure.unknowns) if unknown.kind == "rigid_body"]
            constants[rigid] = base[rigid]
        fls = member.decoded.fls.with_consequents(consequents)
        return FuzzyGreyBoxModel(layout, constants, fls, member.use[0])

    def physical_parameters(self, x) -> dict | None:
        """{name: value} of the member's consistent fit (bodies' inertial parameters, armatures)."""
        if self.backbone is None:
            return None
        member = self._member(x)
        coef = self._solver(member)(np.arange(self.folds.n_groups))
        names = self.backbone.prior.consistent.names[:self.n_physical]
        return {name: float(v) for name, v in zip(names, coef[:self.n_physical])}
