import json

import numpy as np
import pinocchio as pin
import pytest
from pymoo.algorithms.moo.nsga2 import NSGA2
from pymoo.optimize import minimize

from gfid_moo import GreyBoxFuzzyProblem
from gfid_moo.data.joint_data import DataError, JointData
from gfid_moo.fuzzy import TSKLayout, consequent_basis
from gfid_moo.greybox.fuzzy_model import FuzzyGreyBoxLayout, FuzzyGreyBoxModel
from gfid_moo.greybox.model_file import ModelFileError, load_model, model_to_dict, save_model
from gfid_moo.greybox.regressor import gradient_multipliers, multipliers
from gfid_moo.greybox.structure import GreyBoxStructure, load_structure
from gfid_moo.search.identify import SimplestWithinTolerance
from gfid_moo.problems.definition import ProblemDefinition, ProblemFileError

from conftest import random_joint_data


def make_layout(structure_name="scara_lagrangian", n_mfs=(2, 2, 1, 1)):
    structure = load_structure(structure_name, 4)
    candidates = tuple(i for i, u in enumerate(structure.unknowns) if u.kind != "viscous")
    tsk = TSKLayout(n_mfs, -np.ones(4), np.ones(4))
    return FuzzyGreyBoxLayout(structure, candidates, (0, 1, 2, 3), -np.ones(4), np.ones(4), tsk)


def uniform_data(n_samples, seed=0, tau=None):
    data = random_joint_data(n_samples, 4, seed)
    q = np.random.default_rng(seed).uniform(-1, 1, (n_samples, 4))
    return JointData(data.t_s, q, data.dq, data.ddq, np.zeros((n_samples, 4)) if tau is None else tau)


def generating_model(layout, problem, seed):
    rng = np.random.default_rng(seed)
    x = rng.uniform(problem.xl, problem.xu, (1, problem.n_var))
    decoded = problem.decode(x)
    consequents = rng.normal(size=(len(layout.candidates), layout.tsk.n_rules, layout.tsk.n_inputs + 1))
    model = FuzzyGreyBoxModel(layout, rng.normal(size=layout.structure.n_unknowns),
                              decoded.fls.with_consequents(consequents), decoded.fls_on[0])
    return x, model


@pytest.mark.parametrize("structure_name", ["scara_paper", "scara_lagrangian"])
def test_lsq_mode_recovers_the_fls_model_that_generated_the_data(structure_name):
    layout = make_layout(structure_name)
    data = uniform_data(80)
    probe = GreyBoxFuzzyProblem(layout, data, np.zeros(layout.structure.n_unknowns))
    x, truth = generating_model(layout, probe, seed=3)
    assert truth.fls_names, "the generating model should use at least one FLS"
    measured = JointData(data.t_s, data.q, data.dq, data.ddq, truth.predict(data))
    problem = GreyBoxFuzzyProblem(layout, measured, np.zeros(layout.structure.n_unknowns), max_columns=None,
                                  ridge=1e-14, error_estimate="fit")
    fitted = problem.model(x)
    fresh = uniform_data(200, seed=9)
    np.testing.assert_allclose(fitted.predict(fresh), truth.predict(fresh), atol=1e-6 * np.abs(truth.predict(fresh)).max())
    assert problem.evaluate(x, return_as_dictionary=True)["F"][0, 0] < 1e-5


def test_leave_one_out_errors_equal_refits_without_each_sample():
    layout = make_layout()
    rng = np.random.default_rng(6)
    data = uniform_data(30, tau=rng.normal(size=(30, 4)))
    constants = np.zeros(layout.structure.n_unknowns)
    settings = dict(ridge=1e-9, max_columns=None, joint_weights="none")  # weights would follow the data left
    problem = GreyBoxFuzzyProblem(layout, data, constants, **settings)
    x = rng.uniform(problem.xl, problem.xu, (1, problem.n_var))
    loo = problem.torques(problem.decode(x), problem.workspace)[0][0]
    for k in (0, 11, 29):
        rest = data.subset(np.delete(np.arange(30), k))
        refit = GreyBoxFuzzyProblem(layout, rest, constants, **settings).model(x)
        np.testing.assert_allclose(loo[k], refit.predict(data.subset([k]))[0], rtol=1e-6, atol=1e-8)


def _rms(a):
    return np.sqrt(np.mean(a**2, axis=0))


@pytest.mark.parametrize("mode, error_measure, weight", [
    ("residual", "relative_rms", lambda tau, tau_constants: 1 / _rms(tau - tau_constants)),
    ("error", "relative_rms", lambda tau, tau_constants: 1 / _rms(tau)),
    ("error", "paper", lambda tau, tau_constants: 1 / np.sqrt(np.abs(tau).max(axis=0))),
])
def test_joint_weighted_least_squares_equals_the_explicitly_weighted_solve(mode, error_measure, weight):
    layout = make_layout()
    rng = np.random.default_rng(8)
    data = uniform_data(50, tau=rng.normal(size=(50, 4)) * [100.0, 10.0, 1.0, 0.01])
    constants = rng.normal(size=layout.structure.n_unknowns)
    settings = dict(ridge=1e-14, max_columns=None, error_measure=error_measure, error_estimate="fit")
    problem = GreyBoxFuzzyProblem(layout, data, constants, joint_weights=mode, **settings)
    x = rng.uniform(problem.xl, problem.xu, (1, problem.n_var))
    model = problem.model(x)
    columns = problem.consequent_solver.columns(layout, problem.decode(x).fls, problem.decode(x).fls_on, problem.workspace).a_t[0].T
    tau_constants = multipliers(layout.structure, data.q, data.dq, data.ddq) @ constants
    row_weight = np.tile(weight(data.tau, tau_constants), data.n_samples)
    coef = np.linalg.lstsq(columns * row_weight[:, None], data.tau.reshape(-1) * row_weight, rcond=None)[0]
    expected = (columns @ coef).reshape(data.tau.shape)
    np.testing.assert_allclose(model.predict(data), expected, rtol=1e-7, atol=1e-9 * np.abs(expected).max())
    np.testing.assert_allclose(problem.model(x, data).predict(data), expected, rtol=1e-7,
                               atol=1e-9 * np.abs(expected).max())  # streamed normal equations
    plain = GreyBoxFuzzyProblem(layout, data, constants, joint_weights="none", **settings)
    smallest = [problem.model(x).predict(data), plain.model(x).predict(data)]
    relative = [np.sqrt(np.mean((t - data.tau)[:, 3] ** 2)) for t in smallest]
    assert relative[0] < relative[1]  # the joint of smallest torque is fitted closer when weighted


def test_christoffel_multipliers_reproduce_pinocchio_coriolis_torques_for_exact_h():
    rng = np.random.default_rng(0)
    model = pin.Model()
    parent = 0
    for j, joint in enumerate([pin.JointModelRZ(), pin.JointModelRY(), pin.JointModelRX()]):
        parent = model.addJoint(parent, joint, pin.SE3(np.eye(3), rng.normal(size=3) * 0.3), f"j{j}")
        model.appendBodyToJoint(parent, pin.Inertia(1 + rng.random(), rng.normal(size=3) * 0.1,
                                                    np.diag(rng.random(3)) * 0.1), pin.SE3.Identity())
    data = model.createData()
    structure = GreyBoxStructure.generic(3, "christoffel")
    q, dq = rng.normal(size=3), rng.normal(size=3)
    h = 1e-6
    crba = lambda q: pin.crba(model, data, q).copy()  # noqa: E731
    d_h = np.stack([(crba(q + h * e) - crba(q - h * e)) / (2 * h) for e in np.eye(3)], axis=-1)
    v = gradient_multipliers(structure, dq[None])[0]
    tau = sum(v[:, u, :] @ d_h[un.joints] for u, un in enumerate(structure.unknowns) if un.kind == "inertia")
    np.testing.assert_allclose(tau, pin.computeCoriolisMatrix(model, data, q, dq) @ dq, atol=1e-8)


def test_independent_structure_has_no_gradient_terms():
    structure = load_structure("scara_paper", 4)
    assert not gradient_multipliers(structure, np.ones((3, 4))).any()


def test_vectorised_evaluation_equals_a_loop_over_individuals():
    layout = make_layout()
    rng = np.random.default_rng(1)
    data = uniform_data(60, tau=rng.normal(size=(60, 4)))
    for consequents in ("lsq", "evolve"):
        problem = GreyBoxFuzzyProblem(layout, data, rng.normal(size=layout.structure.n_unknowns),
                                      consequents=consequents)
        X = rng.uniform(problem.xl, problem.xu, (30, problem.n_var))
        together = problem.evaluate(X, return_as_dictionary=True)
        for i in range(len(X)):
            alone = problem.evaluate(X[i:i + 1], return_as_dictionary=True)
            np.testing.assert_allclose(alone["F"], together["F"][i:i + 1], rtol=1e-9, atol=1e-12)


def test_objectives_are_error_and_structure_ratios_in_unit_range():
    layout = make_layout()
    data = uniform_data(60, tau=np.random.default_rng(2).normal(size=(60, 4)))
    problem = GreyBoxFuzzyProblem(layout, data, np.zeros(layout.structure.n_unknowns), encoding="binary", n_bits=8)
    X = np.random.default_rng(3).random((50, problem.n_var)) < 0.5
    F = problem.evaluate(X)[0]
    assert F.shape == (50, 3) and np.all(F[:, 1:] >= 0) and np.all(F[:, 1:] <= 1)
    np.testing.assert_allclose(problem.objval(F), F.sum(axis=1))


def test_constants_only_model_predicts_the_constant_regressor():
    layout = make_layout("scara_paper")
    data = uniform_data(40)
    constants = np.arange(1.0, layout.structure.n_unknowns + 1)
    problem = GreyBoxFuzzyProblem(layout, data, constants, consequents="evolve")
    expected = multipliers(layout.structure, data.q, data.dq, data.ddq) @ constants
    np.testing.assert_allclose(problem.constant_model().predict(data), expected)


def test_nsga2_runs_deterministically_for_a_seed():
    layout = make_layout()
    data = uniform_data(60, tau=np.random.default_rng(4).normal(size=(60, 4)))
    problem = GreyBoxFuzzyProblem(layout, data, np.zeros(layout.structure.n_unknowns))
    runs = [minimize(problem, NSGA2(pop_size=20), ("n_gen", 4), seed=s).F for s in (7, 7, 8)]
    np.testing.assert_array_equal(runs[0], runs[1])
    assert runs[0].shape != runs[2].shape or not np.array_equal(runs[0], runs[2])


def test_model_file_round_trip(tmp_path):
    layout = make_layout()
    data = uniform_data(50)
    probe = GreyBoxFuzzyProblem(layout, data, np.zeros(layout.structure.n_unknowns))
    _, model = generating_model(layout, probe, seed=5)
    path = save_model(model, tmp_path / "model.json", meta={"note": "test"})
    loaded = load_model(path)
    np.testing.assert_allclose(loaded.predict(data), model.predict(data), rtol=1e-12, atol=1e-12)
    assert model_to_dict(loaded)["functions"] == model_to_dict(model)["functions"]


@pytest.mark.parametrize("damage, message", [
    (lambda text: text[: len(text) // 2], "not valid JSON"),
    (lambda text: text.replace('"format"', '"formats"'), "missing key 'format'"),
    (lambda text: text.replace('"D11"', '"D21"'), "invalid model"),
])
def test_corrupt_model_files_are_rejected(tmp_path, damage, message):
    layout = make_layout()
    probe = GreyBoxFuzzyProblem(layout, uniform_data(20), np.zeros(layout.structure.n_unknowns))
    path = save_model(generating_model(layout, probe, 0)[1], tmp_path / "model.json")
    path.write_text(damage(path.read_text()))
    with pytest.raises(ModelFileError, match=message):
        load_model(path)


def test_model_rejects_data_with_another_joint_count():
    layout = make_layout()
    probe = GreyBoxFuzzyProblem(layout, uniform_data(20), np.zeros(layout.structure.n_unknowns))
    model = generating_model(layout, probe, 0)[1]
    with pytest.raises(DataError, match="3 joints, the model is for 4"):
        model.predict(random_joint_data(10, 3))


def test_problem_rejects_invalid_settings():
    layout = make_layout()
    data = uniform_data(20)
    with pytest.raises(ValueError, match="consequents must be one of"):
        GreyBoxFuzzyProblem(layout, data, np.zeros(layout.structure.n_unknowns), consequents="magic")
    with pytest.raises(ValueError, match="constants must have shape"):
        GreyBoxFuzzyProblem(layout, data, np.zeros(3))
    with pytest.raises(ValueError, match="joint_weights must be one of"):
        GreyBoxFuzzyProblem(layout, data, np.zeros(layout.structure.n_unknowns), joint_weights="heavy")


@pytest.mark.parametrize("text, message", [
    ("[data]\nrobot = 'scara'\nsampels = 10\n", "unknown key 'data.sampels'"),
    ("[data]\nrobot = 'scara'\nsamples = 'many'\n", "data.samples must be int"),
    ("[encoding]\ntype = 'ternary'\n", "encoding.type must be one of"),
    ("[identification]\njoint_weights = 'heavy'\n", "identification.joint_weights must be one of"),
    ("[fuzzy]\nspread = [0.5, 0.1]\n", "fuzzy.spread"),
    ("[data\n", "not valid TOML"),
])
def test_invalid_problem_files_name_the_problem(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ProblemFileError, match=message):
        ProblemDefinition.from_toml(path)


def test_chosen_solution_is_the_simplest_within_tolerance():
    F = np.array([[1.00, 0.5, 0.5], [1.03, 0.2, 0.1], [1.04, 0.3, 0.3], [2.0, 0.0, 0.0]])
    assert SimplestWithinTolerance(0.05).do(F) == 1
    assert SimplestWithinTolerance(0.0).do(F) == 0


@pytest.mark.parametrize("structure_name", ["scara_paper", "scara_lagrangian"])
def test_design_columns_are_the_consequent_basis_times_the_multipliers(structure_name):
    layout = make_layout(structure_name, n_mfs=(2, 3, 1, 2))
    data = uniform_data(30, seed=3)
    problem = GreyBoxFuzzyProblem(layout, data, np.zeros(layout.structure.n_unknowns))
    x = np.random.default_rng(4).uniform(problem.xl, problem.xu, (6, problem.n_var))
    decoded = problem.decode(x)
    design = problem.consequent_solver.columns(layout, decoded.fls, decoded.fls_on, problem.workspace)
    ws, n_c = problem.workspace, len(layout.candidates)
    basis = consequent_basis(decoded.fls, ws.x)
    for n in range(len(x)):
        for column in range(int(design.n_built[n])):
            u, r = design.owner[n, column], design.index[n, column]
            if r == -1:
                expected = ws.w[:, :, u]
            else:
                fls = n * n_c + layout.candidates.index(u)
                expected = basis.phi[fls, :, r, None] * ws.w[:, :, u]
                if ws.v is not None and layout.structure.unknowns[u].kind == "inertia":
                    v_u = ws.v[:, :, u, :][:, :, layout.signals(0)] * layout.dx_dq(0)
                    expected = expected + np.einsum("ki,kpi->kp", basis.dphi_dx[fls, :, r], v_u)
            np.testing.assert_allclose(design.a_t[n, column].reshape(expected.shape), expected, rtol=1e-10,
                                       atol=1e-12 * np.abs(expected).max(initial=1.0))
    assert np.all(design.a_t[np.arange(design.a_t.shape[1])[None, :] >= design.n_built[:, None]] == 0)
