"""Physically consistent backbones: real bodies, regularised toward the URDF, what the data determine."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.optimize import minimize

from gfid_moo.data.joint_data import DataError, JointData
from gfid_moo.data.simulation import random_test_path
from gfid_moo.greybox.mass_matrix import check_mass_matrix
from gfid_moo.greybox.model_file import constant_model
from gfid_moo.greybox.regressor import torques
from gfid_moo.greybox.structure import load_structure
from gfid_moo.regression.backbone import (
    Folds, blocked_folds, fit_backbone, mark_unmeasured, physical_prior, urdf_torque,
)
from gfid_moo.regression.consistent import ConsistentPrior, _Objective, solve_consistent
from gfid_moo.regression.least_squares import relative_rms_error
from gfid_moo.robots import load_robot
from gfid_moo.robots.inertia import is_consistent, nearest_consistent, parameters_of, pseudo_inertia


def body(rng) -> np.ndarray:
    """A real body: mass, centre of mass and a rotational inertia about it that meets the triangle inequality."""
    rotation = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    moments = rng.uniform(0.01, 0.1, 3)
    inertia = rotation @ np.diag([moments[1] + moments[2], moments[0] + moments[2], moments[0] + moments[1]]) @ rotation.T
    return parameters_of(rng.uniform(0.5, 3.0), rng.normal(scale=0.1, size=3), inertia)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_a_real_body_has_a_positive_definite_pseudo_inertia_and_keeps_it_when_projected(seed):
    theta = body(np.random.default_rng(seed))
    assert is_consistent(theta)
    np.testing.assert_array_equal(nearest_consistent(theta, 1e-6, 1e-9), theta)


def test_an_inconsistent_body_is_projected_keeping_its_mass_and_centre_of_mass():
    theta = body(np.random.default_rng(1))
    theta[4] = -0.05  # I_xx < 0: no density has it
    assert not is_consistent(theta)
    fixed = nearest_consistent(theta, 1e-3, 1e-4)
    assert is_consistent(fixed)
    np.testing.assert_allclose(fixed[:4], theta[:4])
    assert np.linalg.eigvalsh(pseudo_inertia(fixed)[:3, :3]).min() >= 1e-4 * (1 - 1e-9)


def small_problem(seed: int, n_bodies: int = 2, m: int = 3):
    """A random convex instance: normal equations of random data and a prior of real bodies."""
    rng = np.random.default_rng(seed)
    n = 10 * n_bodies + m
    a = rng.normal(size=(200, n)) * rng.uniform(0.1, 10.0, n)
    gram, rhs = a.T @ a / 200, a.T @ rng.normal(size=200) / 200
    prior = ConsistentPrior(np.array([body(rng) for _ in range(n_bodies)]), np.zeros(m), np.ones(m),
                            np.array([True] + [False] * (m - 1)), tuple(f"u{i}" for i in range(n)))
    return prior, gram, rhs


@pytest.mark.parametrize("seed", range(4))
def test_the_newton_solution_is_the_minimum_a_general_optimiser_finds(seed):
    prior, gram, rhs = small_problem(seed)
    gamma = 1e-2
    solution = solve_consistent(prior, gram, rhs, gamma)
    objective = _Objective(prior, gram, rhs, gamma, 1e-6)
    assert solution.converged
    assert all(is_consistent(b) for b in solution.theta[:20].reshape(2, 10))
    other = minimize(lambda th: objective(th, derivatives=False)[0], prior.start, method="Nelder-Mead",
                     options={"maxiter": 20_000, "xatol": 1e-10, "fatol": 1e-14})
    assert solution.objective <= other.fun + 1e-9
    _, grad, _ = objective(solution.theta)
    assert np.abs(grad).max() < 1e-6  # stationary: the minimum of a convex function


def test_a_strong_prior_returns_the_prior():
    prior, gram, rhs = small_problem(7)
    strong = solve_consistent(prior, gram, rhs, 1e9)
    np.testing.assert_allclose(strong.theta[:20], prior.theta[:20], rtol=1e-6, atol=1e-9)


def test_the_backbone_fit_recovers_a_robot_from_exciting_data():
    robot = load_robot("vertical_arm")
    data = random_test_path(robot, n_samples=3000, seed=3)
    structure = load_structure("rigid_body", 2, "vertical_arm")
    fit = fit_backbone(structure, data, folds=blocked_folds(data, 4, guard=5))
    test = random_test_path(robot, n_samples=1000, seed=4)
    assert relative_rms_error(torques(structure, test, fit.x_), test.tau).max() < 1e-3
    assert all(is_consistent(b) for b in fit.theta_[:20].reshape(2, 10))
    assert fit.report()["undetermined"] == []  # exciting data determine every base parameter


def test_data_that_cannot_separate_the_unknowns_are_fitted_not_refused_and_say_what_they_miss():
    robot = load_robot("vertical_arm")
    data = random_test_path(robot, n_samples=2000, seed=3)
    one_way = JointData(data.t_s, data.q, np.abs(data.dq) + 0.1, data.ddq, data.tau, source="one way")
    structure = load_structure("rigid_body", 2, "vertical_arm")
    fit = fit_backbone(structure, one_way, folds=blocked_folds(one_way, 4, guard=5))  # Coulomb = offset here
    names = {name for entry in fit.report()["undetermined"] for name in entry["combination"]}
    assert {"fc1", "D1"} <= names or {"fc2", "D2"} <= names
    check = check_mass_matrix(constant_model(structure, fit.x_, robot.q_lower, robot.q_upper), robot.q_lower,
                              robot.q_upper)
    assert check.passed


def test_the_prior_of_an_inconsistent_urdf_body_is_the_nearest_real_body():
    prior = physical_prior(load_structure("rigid_body", 7, "panda"))
    assert prior.projected  # example-robot-data's Panda has bodies no density can have
    assert all(is_consistent(b) for b in prior.consistent.inertial)


def test_folds_are_files_where_there_are_three_or_more_and_stretches_otherwise():
    data = random_test_path(load_robot("vertical_arm"), n_samples=600, seed=0)
    folds = blocked_folds(data, 5, guard=10)
    assert folds.n_held == 5 and folds.n_groups == 6  # the guards: a group never held out
    assert np.all(np.diff(folds.labels[folds.labels < 5]) >= 0)  # contiguous stretches in order
    assert np.sum(folds.labels == 5) == 4 * 2 * 10
    files = JointData(data.t_s, data.q, data.dq, data.ddq, data.tau, experiment=np.repeat([0, 1, 2], 200))
    by_file = blocked_folds(files, 5, guard=10)
    assert by_file == Folds(by_file.labels, 3) and set(by_file.labels) == {0, 1, 2}
    with pytest.raises(DataError, match="at least 2 folds"):
        blocked_folds(data, 1)


def test_a_joint_whose_torque_is_far_below_the_urdf_model_holds_no_measurement():
    robot = load_robot("ur5")
    data = random_test_path(robot, n_samples=400, seed=0)
    structure = load_structure("rigid_body", 6, "ur5")
    tau = data.tau.copy()
    tau[:, 5] = 1e-4 * np.sin(data.t_s)  # a dead sensor's drift
    tau[:, 2] = 0.0
    marked = mark_unmeasured(structure, JointData(data.t_s, data.q, data.dq, data.ddq, tau, source="log"))
    assert marked.measured.tolist() == [True, True, False, True, True, False]
    assert marked.meta["unmeasured_torques"] == ["tau3", "tau6"]
    assert any("tau6: no torque measurement" in n for n in marked.meta["notes"])
    assert mark_unmeasured(structure, data) is data  # every sensor alive
    assert urdf_torque(structure, data).std(axis=0).min() > 0


def test_a_joint_without_a_measurement_does_not_move_the_fit():
    robot = load_robot("vertical_arm")
    data = random_test_path(robot, n_samples=1500, seed=1).with_measured([True, False])
    structure = load_structure("rigid_body", 2, "vertical_arm")
    folds = blocked_folds(data, 4, guard=5)
    first = fit_backbone(structure, data, folds=folds)
    tau = data.tau.copy()
    tau[:, 1] = 1e3
    other = fit_backbone(structure, JointData(data.t_s, data.q, data.dq, data.ddq, tau, torque_measured=[True, False]),
                         folds=folds)
    np.testing.assert_allclose(other.x_, first.x_, rtol=1e-6, atol=1e-9)


def test_generalised_eigh_survives_a_rounding_indefinite_prior():
    from gfid_moo.regression.consistent import _generalised_eigh

    a = np.array([[2.0, 0.5], [0.5, 1.0]])
    b = np.array([[1.0, 0.0], [0.0, -1e-17]])
    ratios, vectors = _generalised_eigh(a, b)
    assert np.all(np.isfinite(ratios)) and np.allclose(a @ vectors, (b + np.diag([0.0, 1e-12 + 1e-17])) @ vectors * ratios)
