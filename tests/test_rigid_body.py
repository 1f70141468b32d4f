"""The rigid-body backbone structure: base parameters of the robot's regressor plus friction terms."""
import numpy as np
import pytest

from gfid_moo.data.files import write_joint_data
from gfid_moo.data.joint_data import JointData
from gfid_moo.data.simulation import random_test_path
from gfid_moo.greybox.model_file import constant_model, load_model, save_model
from gfid_moo.greybox.structure import GreyBoxStructure, StructureError, load_structure
from gfid_moo.regression.least_squares import fit_constants, relative_rms_error
from gfid_moo.problems.definition import ProblemDefinition, ProblemFileError
from gfid_moo.problems.pipeline import build_problem, problem_structure
from gfid_moo.robots import load_robot


@pytest.mark.parametrize("robot_name", ["vertical_arm", "scara"])
def test_backbone_constants_reproduce_the_true_torque(robot_name):
    robot = load_robot(robot_name)
    data = random_test_path(robot, n_samples=3000, seed=3)
    structure = load_structure("rigid_body", robot.n_joints, robot_name)
    model = fit_constants(structure, data)
    assert relative_rms_error(model.predict(data), data.tau).max() < 1e-8


def test_offsets_collinear_with_the_gravity_of_a_prismatic_joint_are_left_out():
    structure = load_structure("rigid_body", 4, "scara")
    assert "D3" not in structure.names  # the SCARA's vertical axis: gravity on joint 3 is a constant
    assert {"D1", "D2", "D4", "fc3", "f3"} <= set(structure.names)


def test_backbone_keeps_only_its_offsets_as_fls_candidates():
    structure = load_structure("rigid_body", 2, "vertical_arm")
    assert structure.fls_candidates == ["D1", "D2"]


def test_friction_terms_are_chosen_per_structure():
    viscous_only = load_structure("rigid_body", 2, "vertical_arm", ("viscous",))
    assert not any(n.startswith("fc") or n in ("D1", "D2") for n in viscous_only.names)
    with_coulomb = load_structure("generic", 2, friction=("viscous", "coulomb"))
    assert with_coulomb.names[-2:] == ["fc1", "fc2"]
    with pytest.raises(StructureError, match="not among"):
        load_structure("generic", 2, friction=("stiction",))


def test_coulomb_friction_is_identified():
    rng = np.random.default_rng(0)
    k = 500
    q, dq, ddq = (rng.normal(size=(k, 1)) for _ in range(3))
    tau = 2.0 * ddq + 0.5 * dq + 0.8 * np.sign(dq) + 0.1
    structure = GreyBoxStructure.from_names(1, ["D11", "D1", "f1", "fc1"])
    model = fit_constants(structure, JointData(np.arange(k) * 0.005, q, dq, ddq, tau))
    assert np.allclose(model.x_, [2.0, 0.1, 0.5, 0.8])


def test_base_parameter_names_need_a_backbone():
    with pytest.raises(StructureError, match="rigid-body backbone"):
        GreyBoxStructure.from_names(2, ["B1", "f1"])


def test_rigid_body_without_a_robot_is_refused():
    with pytest.raises(StructureError, match="needs the robot"):
        load_structure("rigid_body", 2)
    with pytest.raises(StructureError, match="has 2 joints"):
        load_structure("rigid_body", 4, "vertical_arm")


def test_problem_file_on_a_data_file_names_the_missing_robot(tmp_path):
    data = random_test_path(load_robot("vertical_arm"), n_samples=300, seed=0)
    write_joint_data(data, tmp_path / "train.csv")
    path = tmp_path / "arm.toml"
    path.write_text('[data]\nfile = "train.csv"\n[structure]\nname = "rigid_body"\n[reduction]\nenabled = false\n')
    with pytest.raises(ProblemFileError, match=r"arm.toml: \[structure\].*needs the robot"):
        build_problem(ProblemDefinition.from_toml(path))


def test_backbone_model_file_round_trip(tmp_path):
    robot = load_robot("vertical_arm")
    data = random_test_path(robot, n_samples=400, seed=1)
    structure = load_structure("rigid_body", 2, "vertical_arm")
    fitted = fit_constants(structure, data)
    model = constant_model(structure, fitted.x_, data.q.min(axis=0), data.q.max(axis=0))
    save_model(model, tmp_path / "model.json")
    loaded = load_model(tmp_path / "model.json")
    assert loaded.layout.structure.rigid_body == structure.rigid_body
    assert np.allclose(loaded.predict(data), fitted.predict(data))


def test_inertia_residuals_are_zero_in_the_constant_model():
    robot = load_robot("vertical_arm")
    data = random_test_path(robot, n_samples=2000, seed=2)
    plain = fit_constants(load_structure("rigid_body", 2, "vertical_arm"), data)
    with_residuals = load_structure("rigid_body", 2, "vertical_arm", residuals="inertia")
    assert with_residuals.fls_only == ("D11", "D12", "D22")
    assert with_residuals.velocity_terms == "christoffel"
    model = fit_constants(with_residuals, data)
    assert np.all(model.x_[[with_residuals.index(n) for n in with_residuals.fls_only]] == 0)
    assert np.allclose(model.predict(data), plain.predict(data), atol=1e-9 * np.abs(data.tau).max())


def test_an_fls_only_unknown_without_its_fls_fits_no_column(tmp_path):
    from gfid_moo.problems.pipeline import load_problem

    robot = load_robot("vertical_arm")
    write_joint_data(random_test_path(robot, n_samples=1500, seed=0), tmp_path / "train.csv")
    path = tmp_path / "arm.toml"
    path.write_text('[data]\nfile = "train.csv"\n[structure]\nname = "rigid_body"\nrobot = "vertical_arm"\n'
                    'residuals = "inertia"\n[reduction]\nenabled = false\n[fuzzy]\nmfs_per_input = 2\n')
    built = load_problem(path)
    problem = built.problem
    off = problem.decode(problem.xl[None])
    fitted = problem.consequent_solver.fit(problem.layout, off.fls, np.zeros_like(off.fls_on), problem.workspace)
    structure = built.constants.structure
    base = [u for u in structure.constant_indices if structure.unknowns[u].kind == "rigid_body"]
    # the consistent backbone holds the base parameters: the search fits only the other constants
    assert fitted.n_columns[0] == len(structure.constant_indices) - len(base)
    np.testing.assert_array_equal(fitted.constants[0, base], built.backbone.x_[base])


def test_residuals_need_the_backbone():
    with pytest.raises(StructureError, match="'rigid_body' only"):
        load_structure("generic", 2, residuals="inertia")


def test_backbone_with_residuals_round_trips_through_a_model_file(tmp_path):
    structure = load_structure("rigid_body", 2, "vertical_arm", residuals="inertia")
    model = constant_model(structure, np.arange(structure.n_unknowns, dtype=float), [-1.0, -1.0], [1.0, 1.0])
    save_model(model, tmp_path / "model.json")
    assert load_model(tmp_path / "model.json").layout.structure == structure


@pytest.mark.parametrize("weights", ["none", "residual"])
def test_baseline_command_reports_training_and_test_errors(tmp_path, capsys, weights):
    import json

    from gfid_moo.cli import main

    robot = load_robot("vertical_arm")
    write_joint_data(random_test_path(robot, n_samples=2000, seed=0), tmp_path / "train.csv")
    write_joint_data(random_test_path(robot, n_samples=500, seed=1), tmp_path / "test.csv")
    assert main(["baseline", str(tmp_path / "train.csv"), "--urdf", "vertical_arm", "--test",
                 str(tmp_path / "test.csv"), "--out", str(tmp_path / "out"), "--weights", weights, "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["weights"] == weights
    assert max(summary["models"]["classical"]["test_rel_rms_percent"]) < 1e-6  # noise-free, the same robot: exact
    assert max(summary["test_rel_rms_percent"]) < 0.01  # the consistent fit of model.json, regularised
    assert min(summary["models"]["urdf"]["test_rel_rms_percent"]) > 1  # no friction in a URDF
    assert (tmp_path / "out" / "model.json").exists() and (tmp_path / "out" / "baseline.json").exists()


def test_the_backbone_never_falls_back_to_the_default_robot(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text('[structure]\nname = "rigid_body"\n[reduction]\nenabled = false\n')
    definition = ProblemDefinition.from_toml(path)
    assert definition.robot == "scara" and definition.structure_robot is None
    with pytest.raises(ProblemFileError, match="needs the robot"):
        problem_structure(definition, 4)
    path.write_text('[data]\nrobot = "vertical_arm"\n[structure]\nname = "rigid_body"\n')
    assert ProblemDefinition.from_toml(path).structure_robot == "vertical_arm"
