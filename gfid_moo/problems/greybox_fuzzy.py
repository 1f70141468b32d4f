"""The identification of section 5 as a vectorised pymoo Problem."""
from __future__ import annotations

import os
from typing import NamedTuple

import numpy as np
from pymoo.core.problem import Problem

from gfid_moo.coding.gray import GrayCodec
from gfid_moo.data.joint_data import JointData
from gfid_moo.fuzzy import TSKPopulation, decode, decode_premise
from gfid_moo.regression.least_squares import joint_weights, relative_rms_error
from gfid_moo.greybox.fuzzy_model import (
    FuzzyGreyBoxLayout, FuzzyGreyBoxModel, Workspace, floats_per_individual, predict_population,
)
from gfid_moo.regression.consequents import LeastSquaresFit
from gfid_moo.errors import UsageError
from gfid_moo.threads import thread_map

CONSEQUENT_MODES = ("lsq", "evolve")
ENCODINGS = ("binary", "real")
MUTATIONS = ("expressed", "bitflip")
ERROR_MEASURES = ("relative_rms", "paper")
OBJECTIVES = ("error", "mfs", "rules")
ERROR_ESTIMATES = ("loo", "fit")
JOINT_WEIGHTS = ("residual", "error", "none")
MEMORY_BUDGET_FLOATS = 2**24  # 128 MiB of float64 work arrays per evaluated chunk of the population


def paper_error(tau: np.ndarray, measured: np.ndarray) -> np.ndarray:
    """eq. (11) summed over joints: sum_j 500 ||e_j||^2 / (K max_k |tau_j(k)|), (N,)."""
    k = measured.shape[0]
    e2 = np.sum((tau - measured) ** 2, axis=-2)
    return np.sum(500.0 * e2 / (k * np.abs(measured).max(axis=0)), axis=-1)


def relative_rms_percent(tau: np.ndarray, measured: np.ndarray) -> np.ndarray:
    """100 rms(e_j) / rms(tau_j) per joint, (..., p)."""
    return 100.0 * relative_rms_error(tau, measured)


def joint_errors(tau: np.ndarray, data: JointData) -> np.ndarray:
    """(..., p) relative RMS error [%] of predicted tau against the data's, NaN where a joint's torque is not
    measured (JointData.torque_measured)."""
    with np.errstate(divide="ignore", invalid="ignore"):  # a dead sensor's column may be all 0
        return np.where(data.measured, relative_rms_percent(tau, data.tau), np.nan)


class Decoded(NamedTuple):
    fls: TSKPopulation  # N x n_candidates FLSs, candidate-major per individual
    fls_on: np.ndarray  # (N, n_candidates) bool


class Torques(NamedTuple):
    """What a population predicts on a workspace; the fitted parts are None when consequents are evolved."""

    tau: np.ndarray  # (N, K, p): leave-one-sample-out in lsq mode with error_estimate = "loo"
    used: np.ndarray  # (N, n_candidates) bool: FLSs in use
    n_columns: np.ndarray | None = None  # (N,) columns fitted (lsq)
    constants: np.ndarray | None = None  # (N, n) fitted constants (lsq)
    consequents: np.ndarray | None = None  # (N n_candidates, M, n_inputs + 1) fitted consequents (lsq)


class GreyBoxFuzzyProblem(Problem):
    """Objectives: the error (sum_j Err_j, eq. 11, or the relative RMS in percent summed over
    joints), NofMFs / maxNofMFs and NofRules / maxNofRules of eq. (10); `objval` is eq. (10).

    consequents = "evolve": the paper, consequents are genes, the other unknowns keep their
    least-squares constants; "lsq": the GA searches premise and structure only, and every
    individual's consequents and constants come from one least-squares solve (the torque is linear
    in them). encoding = "binary": Gray-coded bits (n_bits per gene); "real": the genes themselves.
    `mutation` names the bit flips of Gray-coded searches (`gfid_moo.algorithms.factory`).
    With fls_switch, each candidate has one more gene in [-1, 1] (> 0: use the FLS); without it
    an FLS is only dropped when it has no active rule (the paper).
    In lsq mode the premise could buy a low training error by over-fitting the fit set, so the
    error is by default measured on leave-one-sample-out predictions (error_estimate = "loo",
    PRESS: every sample predicted by the fit made without it; "fit" is the plain training error),
    and one constraint keeps the number of fitted columns at most max_columns (None: no limit).
    joint_weights weighs each joint's equations in that solve: "residual" by 1 / the RMS residual of the
    joint under the least-squares constants on the fit set (the weighted least squares of robot
    identification), "error" as the error measure weighs the joint (its torque scale), "none" alike.
    The population is evaluated in chunks whose work arrays stay under MEMORY_BUDGET_FLOATS, so
    memory does not grow with population size times samples (a fit set too long for even one
    individual is also processed in chunks of samples, `chunk_samples`); n_threads chunks at a time (default:
    up to 2, the cores; the results do not depend on it).
    """

    def __init__(self, layout: FuzzyGreyBoxLayout, fit_set: JointData, constants, *,
                 consequents: str = "lsq", encoding: str = "real", n_bits: int = 12, mutation: str = "expressed",
                 fls_switch: bool = True, error_measure: str = "relative_rms",
                 max_columns: int | None = None, ridge: float = 1e-6, error_estimate: str = "loo",
                 joint_weights: str = "none", label: str = "greybox_fuzzy", n_threads: int | None = None,
                 fixed=None):
        _choice("consequents", consequents, CONSEQUENT_MODES)
        _choice("encoding", encoding, ENCODINGS)
        _choice("mutation", mutation, MUTATIONS)
        _choice("error_measure", error_measure, ERROR_MEASURES)
        _choice("error_estimate", error_estimate, ERROR_ESTIMATES)
        _choice("joint_weights", joint_weights, JOINT_WEIGHTS)
        if max_columns is not None and max_columns < 1:
            raise UsageError(f"max_columns must be >= 1 or None, got {max_columns}")
        if not (np.isfinite(ridge) and ridge >= 0):
            raise UsageError(f"ridge must be finite and >= 0, got {ridge}")
        constants = np.asarray(constants, dtype=float)
        if constants.shape != (layout.structure.n_unknowns,):
            raise UsageError(f"constants must have shape ({layout.structure.n_unknowns},), got {constants.shape}")
        self.layout, self.fit_set, self.constants = layout, fit_set, constants
        self.consequents, self.encoding, self.fls_switch, self.n_bits = consequents, encoding, fls_switch, n_bits
        self.mutation = mutation
        self.error_measure, self.error_estimate, self.label = error_measure, error_estimate, label
        self.workspace = Workspace.of(layout, fit_set)
        self.measured = fit_set.measured
        self.joint_weights = joint_weights
        self.fixed = None if fixed is None else np.asarray(fixed, dtype=int)
        held = None if self.fixed is None else (self.fixed, constants[self.fixed])
        self.consequent_solver = LeastSquaresFit(ridge, self._joint_weights(joint_weights), held)
        self.max_columns = max_columns or fit_set.n_samples * fit_set.n_joints
        self.n_threads = min(2, os.cpu_count() or 1) if n_threads is None else int(n_threads)
        if self.n_threads < 1:
            raise UsageError(f"n_threads must be >= 1, got {n_threads}")
        per_individual = floats_per_individual(layout, fit_set.n_samples, self.max_columns)
        self.chunk_size = max(1, MEMORY_BUDGET_FLOATS // per_individual)
        self.chunk_samples = None  # one individual on all fit samples fits the budget
        if per_individual > MEMORY_BUDGET_FLOATS:
            self.chunk_samples = max(1, MEMORY_BUDGET_FLOATS // floats_per_individual(layout, 1, self.max_columns))
        tsk = layout.tsk
        self.genes_per_fls = tsk.n_premise_genes if consequents == "lsq" else tsk.n_genes
        lower, upper = tsk.gene_bounds(premise_only=consequents == "lsq")
        if fls_switch:
            lower, upper = np.concatenate([[-1.0], lower]), np.concatenate([[1.0], upper])
        n_c = len(layout.candidates)
        self.gene_lower, self.gene_upper = np.tile(lower, n_c), np.tile(upper, n_c)
        n_constr = 1 if consequents == "lsq" else 0
        if encoding == "binary":
            self.codec = GrayCodec(self.gene_lower, self.gene_upper, n_bits)
            super().__init__(n_var=self.codec.n_var, n_obj=3, n_ieq_constr=n_constr, xl=0, xu=1, vtype=bool)
        else:
            self.codec = None
            super().__init__(n_var=len(self.gene_lower), n_obj=3, n_ieq_constr=n_constr,
                             xl=self.gene_lower, xu=self.gene_upper, vtype=float)

    def _joint_weights(self, mode: str) -> np.ndarray | None:
        """Each joint's weight in the least squares (None: all 1); 0 for a joint without a torque measurement."""
        ws = self.workspace
        if mode == "none":
            return None if self.measured.all() else self.measured.astype(float)
        if mode == "error":
            weights = joint_weights(ws.tau, "max" if self.error_measure == "paper" else "rms")
        else:
            weights = joint_weights(ws.tau - np.einsum("kpu,u->kp", ws.w, self.constants))
        return weights * self.measured

    @property
    def n_genes(self) -> int:
        return len(self.gene_lower)

    def genes(self, X) -> np.ndarray:
        """Real genes (N, n_genes) of decision vectors X."""
        X = np.atleast_2d(X)
        if X.shape[1] != self.n_var:
            raise UsageError(f"X must have {self.n_var} columns for problem {self.label!r}, got {X.shape[1]}")
        return self.codec.decode(X) if self.codec is not None else np.clip(X.astype(float), self.xl, self.xu)

    def decode(self, X) -> Decoded:
        return self.decode_genes(self.genes(X))

    def decode_genes(self, g: np.ndarray) -> Decoded:
        """The FLSs and switches of real genes (N, n_genes)."""
        n_ind, n_c = len(g), len(self.layout.candidates)
        per_fls = g.reshape(n_ind * n_c, -1)
        switch = per_fls[:, 0] > 0 if self.fls_switch else np.ones(n_ind * n_c, bool)
        tsk_genes = per_fls[:, 1:] if self.fls_switch else per_fls
        pop = decode_premise(self.layout.tsk, tsk_genes) if self.consequents == "lsq" else decode(self.layout.tsk, tsk_genes)
        return Decoded(pop, switch.reshape(n_ind, n_c))

    def _structure(self, decoded: Decoded, used: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n_ind, n_c = used.shape
        counts = decoded.fls.structure_counts()
        mfs = (counts.n_mfs.reshape(n_ind, n_c) * used).sum(axis=1)
        rules = (counts.n_rules.reshape(n_ind, n_c) * used).sum(axis=1)
        tsk = self.layout.tsk
        return mfs / (n_c * tsk.max_n_mfs), rules / (n_c * tsk.max_n_rules)  # eq. (10) ratios

    def torques(self, decoded: Decoded, ws: Workspace) -> Torques:
        n_ind = decoded.fls_on.shape[0]
        if self.consequents == "evolve":
            tau = predict_population(self.layout, np.broadcast_to(self.constants, (n_ind, len(self.constants))),
                                     decoded.fls, decoded.fls_on, ws)
            used = decoded.fls_on & ~decoded.fls.is_constant.reshape(decoded.fls_on.shape)
            return Torques(tau, used)
        fitted = self.consequent_solver.fit(self.layout, decoded.fls, decoded.fls_on, ws, self.max_columns,
                                            self.chunk_samples)
        tau = fitted.tau_loo if self.error_estimate == "loo" else fitted.tau
        return Torques(tau, fitted.used, fitted.n_columns, fitted.constants, fitted.consequents)

    def error(self, tau: np.ndarray, measured: np.ndarray, weight: np.ndarray | None = None) -> np.ndarray:
        """The error objective over the joints whose torque is measured, each equation weighted by `weight`
        (K, p) (robust weights; None: all alike)."""
        joints = slice(None) if self.measured.all() else self.measured
        tau, measured = tau[..., joints], measured[:, joints]
        if weight is not None:  # weighted means: the scale sqrt(K) times sqrt(w) on both, the ratio unchanged
            root = np.sqrt(weight[:, joints] * len(weight) / np.maximum(weight[:, joints].sum(axis=0), 1e-300))
            tau, measured = tau * root, measured * root
        if self.error_measure == "paper":
            return paper_error(tau, measured)
        return relative_rms_percent(tau, measured).sum(axis=-1)

    def _evaluate(self, X, out, *args, **kwargs):
        chunks = [X[start:start + self.chunk_size] for start in range(0, len(X), self.chunk_size)]
        parts = list(thread_map(self._evaluate_chunk, chunks, self.n_threads if len(chunks) > 1 else 1))
        out["F"] = np.concatenate([F for F, _ in parts])
        if self.n_ieq_constr:
            out["G"] = np.concatenate([G for _, G in parts])

    def _evaluate_chunk(self, X) -> tuple[np.ndarray, np.ndarray | None]:
        decoded = self.decode(X)
        predicted = self.torques(decoded, self.workspace)
        mfs, rules = self._structure(decoded, predicted.used)
        F = np.column_stack([self.error(predicted.tau, self.workspace.tau, self.workspace.weight), mfs, rules])
        if predicted.n_columns is None:
            return F, None
        return F, ((predicted.n_columns - self.max_columns) / self.max_columns)[:, None]

    @staticmethod
    def objval(F) -> np.ndarray:
        """eq. (10): sum_j Err_j + NofMFs / maxNofMFs + NofRules / maxNofRules."""
        return np.asarray(F).sum(axis=-1)

    def model(self, x, data: JointData | None = None) -> FuzzyGreyBoxModel:
        """The identified model of one decision vector. In lsq mode its consequents and constants are
        solved on `data` (streamed normal equations, any length) or, without it, on the fit set."""
        decoded = self.decode(np.atleast_2d(x)[:1])
        if self.consequents == "lsq" and data is not None:
            fitted = self.consequent_solver.fit_streamed(self.layout, decoded.fls, decoded.fls_on, data)
            fls = decoded.fls.with_consequents(fitted.consequents)
            return FuzzyGreyBoxModel(self.layout, fitted.constants[0], fls, fitted.used[0])
        predicted = self.torques(decoded, self.workspace)
        fls = decoded.fls
        constants = self.constants.copy()
        if predicted.constants is not None:
            constants, fls = predicted.constants[0], fls.with_consequents(predicted.consequents)
        return FuzzyGreyBoxModel(self.layout, constants, fls, predicted.used[0])

    def constant_model(self) -> FuzzyGreyBoxModel:
        """The constants-only model (every FLS off) this problem starts from."""
        n_c = len(self.layout.candidates)
        tsk = self.layout.tsk
        fls = TSKPopulation(tsk, np.zeros((n_c, tsk.n_inputs, tsk.kmax)), np.ones((n_c, tsk.n_inputs, tsk.kmax)),
                            np.zeros((n_c, tsk.n_inputs, tsk.kmax), bool), np.zeros((n_c, tsk.n_rules)),
                            np.zeros((n_c, tsk.n_rules, tsk.n_inputs + 1)))
        return FuzzyGreyBoxModel(self.layout, self.constants.copy(), fls, np.zeros(n_c, bool))


def _choice(name: str, value, allowed) -> None:
    if value not in allowed:
        raise UsageError(f"{name} must be one of {allowed}, got {value!r}")
