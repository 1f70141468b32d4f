"""Planning the experiment: rest-to-rest Fourier trajectories within the URDF's limits, free of
collisions, as a pymoo problem; `gfid-moo excite`; `simulate --path`."""
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from pymoo.algorithms.moo.nsga2 import NSGA2
from pymoo.optimize import minimize

from gfid_moo.cli import main
from gfid_moo.data.excitation import FourierPath
from gfid_moo.data.files import read_joint_data
from gfid_moo.data.path_file import SampledPath, path_from_data
from gfid_moo.data.rest_fourier import FourierGrid, fourier_path, rest_projection
from gfid_moo.problems.excitation import ExcitationError, ExcitationSettings
from gfid_moo.robots import load_robot
from gfid_moo.robots.collision import collision_model
from gfid_moo.robots.limits import JointLimits
from gfid_moo.robots.regressor import rigid_body_parameters, rigid_body_regressor
from gfid_moo.robots.urdf import example_robot_path
from gfid_moo.search.excite import (
    EvaluationProgress, check_trajectory, excitation_problem, plan_excitation, plan_files,
)

# a small plan: 4 s of two 2 s periods, 3 harmonics (up to 1.5 Hz)
SMALL = dict(duration_s=4.0, n_harmonics=3, base_hz=0.5)
SMALL_ARGS = ["--duration", "4", "--harmonics", "3", "--base-hz", "0.5", "--evals", "160", "--pop-size", "20",
              "--quiet"]


def one_line_error(capsys, argv) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err
    return err


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    """`gfid-moo excite` for both arms with a small budget: {robot: trajectory file}."""
    folder = tmp_path_factory.mktemp("excite")
    files = {}
    for robot in ("ur5", "panda"):
        out = folder / f"{robot}.csv"
        assert main(["excite", "--urdf", robot, *SMALL_ARGS, "--seed", "3", "--out", str(out)]) == 0
        files[robot] = out
    return files


def test_the_rest_projection_puts_speed_and_acceleration_to_zero_at_every_whole_period(rng):
    a, b = rest_projection(rng.normal(size=(4, 3, 6)), rng.normal(size=(4, 3, 6)))
    grid = FourierGrid(0.2, 6, np.array([0.0, 5.0, 10.0, 15.0]))
    q, dq, ddq = grid.synthesise(a, b, rng.normal(size=(4, 3)))
    assert np.abs(dq).max() < 1e-12 and np.abs(ddq).max() < 1e-12
    assert np.allclose(q[:, 0], q[:, 1]) and np.allclose(q[:, 0], q[:, 3])


def test_the_fourier_path_of_genes_is_the_grid_synthesis(rng):
    a, b = rest_projection(rng.normal(size=(1, 2, 4)), rng.normal(size=(1, 2, 4)))
    c = rng.normal(size=(1, 2))
    grid = FourierGrid.one_period(0.25, 4, 64)
    path = fourier_path(a[0], b[0], c[0], 0.25)
    for mine, theirs in zip(grid.synthesise(a, b, c), path.evaluate(grid.t_s)):
        assert np.allclose(mine[0], theirs, atol=1e-12)


@pytest.mark.parametrize("robot", ["ur5", "panda"])
def test_the_planned_trajectory_starts_and_ends_at_rest(planned, robot):
    data = read_joint_data(planned[robot], require_torque=False)
    assert data.t_s[0] == 0 and data.t_s[-1] == pytest.approx(4.0)
    for values in (data.dq, data.ddq):
        assert np.abs(values[[0, -1]]).max() < 1e-9
    assert np.allclose(data.q[0], data.q[-1], atol=1e-12)


@pytest.mark.parametrize("robot", ["ur5", "panda"])
def test_the_planned_trajectory_meets_every_limit_and_collides_nowhere_at_1_khz(planned, robot):
    data = read_joint_data(planned[robot], require_torque=False)
    assert np.allclose(np.diff(data.t_s), 1e-3)
    arm = load_robot(robot)
    limits = JointLimits.of(arm)
    model = arm.model
    assert (data.q >= arm.q_lower).all() and (data.q <= arm.q_upper).all()
    idx_q = [model.joints[j].idx_q for j in range(1, model.njoints)]
    assert (data.q >= np.asarray(model.lowerPositionLimit)[idx_q]).all()
    assert (data.q <= np.asarray(model.upperPositionLimit)[idx_q]).all()
    assert (np.abs(data.dq) <= np.asarray(model.velocityLimit)).all()
    assert (np.abs(data.ddq) <= limits.ddq_max).all()
    tau = arm.true_torque(data.q, data.dq, data.ddq)
    assert (np.abs(tau) <= np.asarray(model.effortLimit)).all()
    collisions = collision_model(robot, arm.q_lower, arm.q_upper)
    assert collisions.n_pairs > 0
    assert not collisions.collides(data.q).any()


def test_the_plan_writes_its_front_figure_and_summary_beside_the_trajectory(planned):
    files = plan_files(planned["ur5"])
    front = pd.read_csv(files["front"])
    assert front["chosen"].sum() == 1
    chosen = front[front["chosen"]].iloc[0]
    passing = front["passes"].fillna(False).astype(bool)
    assert chosen["expected_error_percent"] == front.loc[passing, "expected_error_percent"].min()
    assert (front["expected_error_percent"] >= chosen["expected_error_percent"]).all()
    assert (front[[c for c in front.columns if c.startswith("g_")]] <= 0).all().all()
    assert files["figure"].stat().st_size > 0
    summary = json.loads(files["summary"].read_text())
    assert summary["check"]["passes"] and summary["check"]["colliding_samples"] == 0


def test_the_same_seed_gives_the_same_trajectory_and_another_seed_another():
    problem, _ = excitation_problem("ur5", ExcitationSettings(**SMALL))
    runs = [plan_excitation(problem, n_evals=100, pop_size=20, seed=seed) for seed in (5, 5, 6)]
    assert np.array_equal(runs[0].x, runs[1].x)
    assert not np.array_equal(runs[0].x, runs[2].x)


def test_the_problem_runs_under_plain_nsga2_and_its_torques_are_rnea():
    problem, _ = excitation_problem("panda", ExcitationSettings(**SMALL))
    result = minimize(problem, NSGA2(pop_size=12), ("n_evals", 36), seed=1)
    assert result.pop.get("F").shape == (12, 4) and result.pop.get("G").shape == (12, 5)
    q, dq, ddq = (v[0] for v in problem.motion(result.pop.get("X")[:1]))
    tau = rigid_body_regressor(problem.robot, q, dq, ddq) @ rigid_body_parameters(problem.robot)
    assert np.allclose(tau + problem.robot.viscous * dq, problem.robot.true_torque(q, dq, ddq), atol=1e-9)


def test_the_check_refuses_a_trajectory_over_the_limits():
    problem, _ = excitation_problem("ur5", ExcitationSettings(**SMALL))
    plan = plan_excitation(problem, n_evals=100, pop_size=20, seed=1)
    doubled = plan.x.copy().reshape(problem.n_joints, -1)
    doubled[:, :-1] *= 3  # three times the speed of a trajectory at 95 % of the speed limit
    assert not check_trajectory(problem, doubled.reshape(-1))["passes"]


@pytest.mark.parametrize("robot, match", [("scara", "no position limits"),
                                          ("double_pendulum", "no position limits")])
def test_a_robot_without_limits_is_refused_in_one_line(capsys, tmp_path, robot, match):
    err = one_line_error(capsys, ["excite", "--urdf", robot, *SMALL_ARGS, "--out", str(tmp_path / "p.csv")])
    assert match in err
    assert not list(tmp_path.iterdir())


def test_a_duration_shorter_than_one_period_of_the_highest_harmonic_is_refused(capsys, tmp_path):
    err = one_line_error(capsys, ["excite", "--urdf", "ur5", "--duration", "0.3", "--harmonics", "5", "--base-hz",
                                  "0.5", "--out", str(tmp_path / "p.csv")])
    assert "shorter than one period of the highest harmonic" in err and "0.4 s" in err


def test_a_duration_of_a_fraction_of_a_period_is_refused(capsys, tmp_path):
    err = one_line_error(capsys, ["excite", "--urdf", "ur5", "--duration", "3", "--base-hz", "0.5", "--harmonics",
                                  "2", "--out", str(tmp_path / "p.csv")])
    assert "1.5 periods" in err


def test_effort_limits_no_trajectory_meets_are_refused_naming_the_joint(capsys, tmp_path):
    lines = example_robot_path("ur5").read_text().splitlines()
    lift = next(i for i, line in enumerate(lines) if 'name="shoulder_lift_joint"' in line)
    limit = next(i for i in range(lift, len(lines)) if "<limit effort=" in lines[i])
    lines[limit] = lines[limit].replace('effort="150.0"', 'effort="0.5"')
    path = tmp_path / "weak_ur5.urdf"  # its meshes: package://example-robot-data/...
    path.write_text("\n".join(lines))
    err = one_line_error(capsys, ["excite", "--urdf", str(path), *SMALL_ARGS, "--out", str(tmp_path / "p.csv")])
    assert "no trajectory found meets every constraint" in err
    assert "torque of shoulder_lift_joint reaches" in err and "0.475 N m" in err
    assert not (tmp_path / "p.csv").exists()


def test_a_clearance_no_configuration_keeps_is_refused_before_the_search(capsys, tmp_path):
    err = one_line_error(capsys, ["excite", "--urdf", "ur5", *SMALL_ARGS, "--clearance", "0.6",
                                  "--out", str(tmp_path / "p.csv")])
    assert "no trajectory can meet the collision constraint" in err and "closest most often" in err


def test_a_margin_that_leaves_no_range_is_refused(capsys, tmp_path):
    err = one_line_error(capsys, ["excite", "--urdf", "panda", *SMALL_ARGS, "--margin", "0.5",
                                  "--out", str(tmp_path / "p.csv")])
    assert "margin" in err


def test_progress_lines_name_the_evaluations_and_the_best_so_far(capsys):
    progress = EvaluationProgress("excite ur5", 100, enabled=True)
    progress.last -= 60
    progress(10, np.array([[1.0, -900.0, 0.25, 0.5]]), np.array([[-1.0] * 5]))
    line = capsys.readouterr().err
    assert "10/100 evaluations" in line and "expected error 0.25 %" in line and "peak torque 50 %" in line


def test_simulate_tracks_a_given_path_file(planned, tmp_path):
    out = tmp_path / "tracked.csv"
    assert main(["simulate", "--robot", "ur5", "--path", str(planned["ur5"]), "--no-noise", "--out", str(out)]) == 0
    data = read_joint_data(out)
    path = read_joint_data(planned["ur5"], require_torque=False)
    assert data.n_samples == 801 and data.t_s[-1] == pytest.approx(4.0)
    desired = path.q[::5]
    assert np.abs(data.q - desired).max() < 5e-3  # the PID's tracking error, noise-free
    assert np.abs(data.q - desired).max() > 0


def test_a_sampled_path_interpolates_q_dq_ddq_and_rests_outside_its_samples(rng):
    a, b = rest_projection(rng.normal(size=(2, 5)), rng.normal(size=(2, 5)))
    smooth = fourier_path(a, b, np.zeros(2), 0.5)
    t, q, dq, ddq = smooth.sample(2001, 1e-3)
    path = SampledPath(t, q, dq, ddq)
    between = np.linspace(0, 2, 777)
    for mine, theirs in zip(path.evaluate(between), smooth.evaluate(between)):
        assert np.abs(mine - theirs).max() < 1e-5 * max(1.0, np.abs(theirs).max())
    before, speed, _ = path.evaluate(np.array([-1.0, 3.0]))
    assert np.allclose(before[0], q[0]) and np.allclose(before[1], q[-1]) and not speed.any()


def _path_file(path: Path, data_shift: float = 0.0, scale: float = 1.0):
    robot = load_robot("ur5")
    a, b = rest_projection(np.full((6, 3), 0.2) * [[1, -2, 1]], np.zeros((6, 3)))
    fourier = FourierPath(2.0, np.zeros(6), a * scale, b * scale)
    t, q, dq, ddq = fourier.sample(2001, 1e-3)
    t = t + data_shift
    frame = pd.DataFrame({"t": t, **{f"q{j + 1}": q[:, j] for j in range(6)},
                          **{f"dq{j + 1}": dq[:, j] for j in range(6)}, **{f"ddq{j + 1}": ddq[:, j] for j in range(6)}})
    frame.to_csv(path, index=False)
    return robot, path


def test_simulate_refuses_a_path_that_starts_moving(capsys, tmp_path):
    _, path = _path_file(tmp_path / "moving.csv")
    frame = pd.read_csv(path).iloc[500:]
    frame.to_csv(path, index=False)
    err = one_line_error(capsys, ["simulate", "--robot", "ur5", "--path", str(path), "--out", str(tmp_path / "s.csv")])
    assert "moving.csv" in err and "does not start at rest" in err


def test_simulate_refuses_a_path_that_leaves_the_robots_ranges(capsys, tmp_path):
    _, path = _path_file(tmp_path / "far.csv", scale=60.0)
    err = one_line_error(capsys, ["simulate", "--robot", "ur5", "--path", str(path), "--out", str(tmp_path / "s.csv")])
    assert "far.csv" in err and "leaves the" in err and "range of robot 'ur5'" in err


def test_a_path_of_another_joint_count_is_refused(tmp_path):
    robot, path = _path_file(tmp_path / "six.csv")
    with pytest.raises(ValueError, match="6 joints, robot 'panda' has 7"):
        path_from_data(read_joint_data(path, require_torque=False), load_robot("panda"))


def test_a_sampled_path_repeats_end_to_end_and_cuts(rng):
    a, b = rest_projection(rng.normal(size=(2, 3)), rng.normal(size=(2, 3)))
    smooth = fourier_path(a, b, np.zeros(2), 0.5)
    t, q, dq, ddq = smooth.sample(2001, 1e-3)
    path = SampledPath(t, q, dq, ddq)
    for duration in (1.0, 5.0):
        longer = path.repeated(duration)
        assert longer.duration_s == pytest.approx(duration)
        grid = np.linspace(0, duration, 333)
        for mine, theirs in zip(longer.evaluate(grid), smooth.evaluate(grid)):
            assert np.abs(mine - theirs).max() < 1e-5 * max(1.0, np.abs(theirs).max())


def test_plans_of_whole_periods_share_the_period():
    plans = [plan_excitation(excitation_problem("ur5", ExcitationSettings(**{**SMALL, "duration_s": d}))[0],
                             n_evals=100, pop_size=20, seed=2) for d in (2.0, 4.0)]
    assert np.array_equal(plans[0].x, plans[1].x)
