"""Offsets D_i as FLSs of joint velocities (friction), each candidate with its own inputs."""
import numpy as np
import pytest

from gfid_moo.data.files import write_joint_data
from gfid_moo.data.joint_data import JointData
from gfid_moo.fuzzy import TSKLayout, TSKPopulation
from gfid_moo.greybox.fuzzy_model import FuzzyGreyBoxLayout, FuzzyGreyBoxModel, Workspace
from gfid_moo.regression.consequents import LeastSquaresFit
from gfid_moo.greybox.model_file import load_model, save_model
from gfid_moo.greybox.structure import GreyBoxStructure
from gfid_moo.problems.definition import ProblemDefinition, ProblemFileError
from gfid_moo.problems.pipeline import build_problem


def friction_data(k=2000, seed=0):
    """One joint with Coulomb and a smooth Stribeck-like friction curve, a function of dq alone."""
    rng = np.random.default_rng(seed)
    q, dq, ddq = rng.uniform(-1, 1, (k, 1)), rng.uniform(-2, 2, (k, 1)), rng.normal(size=(k, 1))
    tau = 1.5 * ddq + 0.3 * dq + np.sign(dq) * (0.5 + 0.8 * np.exp(-(dq / 1.0) ** 2))
    return JointData(np.arange(k) * 0.005, q, dq, ddq, tau)


def velocity_layout(data, n_mfs=7):
    structure = GreyBoxStructure.from_names(1, ["D11", "D1", "f1", "fc1"])
    tsk = TSKLayout((n_mfs,), -np.ones(1), np.ones(1))
    return FuzzyGreyBoxLayout(structure, (1,), (0,), data.q.min(axis=0), data.q.max(axis=0), tsk, np.ones(1),
                              candidate_inputs=((1,),), dq_lower=data.dq.min(axis=0), dq_upper=data.dq.max(axis=0))


def grid_premise(tsk, n_mfs):
    shape = (1, 1, tsk.kmax)
    centres = np.zeros(shape)
    centres[0, 0, :n_mfs] = np.linspace(-1, 1, n_mfs)
    spreads = np.full(shape, 1.0 / (n_mfs - 1))
    mf_on = np.zeros(shape, bool)
    mf_on[0, 0, :n_mfs] = True
    return TSKPopulation(tsk, centres, spreads, mf_on, np.ones((1, tsk.n_rules)),
                         np.zeros((1, tsk.n_rules, tsk.n_inputs + 1)))


def test_an_offset_fls_of_the_velocity_learns_a_friction_curve():
    data = friction_data()
    layout = velocity_layout(data)
    ws = Workspace.of(layout, data)
    fit = LeastSquaresFit(ridge=1e-10)
    premise = grid_premise(layout.tsk, 7)
    with_fls = fit.fit(layout, premise, np.ones((1, 1), bool), ws)
    constants = fit.fit(layout, premise, np.zeros((1, 1), bool), ws)
    error = lambda t: np.sqrt(np.mean((t[0] - data.tau) ** 2))  # noqa: E731
    assert error(with_fls.tau) < 0.3 * error(constants.tau)


def test_velocity_inputs_continue_beyond_the_data_with_the_scales_slope_at_its_edge():
    data = friction_data()
    layout = velocity_layout(data)
    top = max(abs(layout.dq_lower[0]), abs(layout.dq_upper[0]))
    h = 1e-6 * top
    speeds = np.array([[-top - 1.0], [-top - h], [-top], [0.0], [top - h], [top], [top + h], [top + 1.0]])
    x = layout.normalise(np.zeros((len(speeds), 1)), speeds)[0, :, 0]
    assert x.shape == (8,) and x[3] == 0.0
    np.testing.assert_allclose([x[2], x[5]], [-1.0, 1.0])
    inside, outside = (x[5] - x[4]) / h, (x[6] - x[5]) / h
    np.testing.assert_allclose(outside, inside, rtol=1e-4)  # the slope is continuous at the edge
    np.testing.assert_allclose([x[0], x[7]], [-1.0 - outside, 1.0 + outside], rtol=1e-6)  # and linear beyond


def test_velocity_inputs_are_refused_for_inertia_functions():
    data = friction_data()
    structure = GreyBoxStructure.from_names(1, ["D11", "D1", "f1"])
    tsk = TSKLayout((3,), -np.ones(1), np.ones(1))
    with pytest.raises(ValueError, match="only offsets"):
        FuzzyGreyBoxLayout(structure, (0,), (0,), data.q.min(axis=0), data.q.max(axis=0), tsk, np.ones(1),
                           candidate_inputs=((1,),), dq_lower=data.dq.min(axis=0), dq_upper=data.dq.max(axis=0))


def test_velocity_fls_model_round_trips_through_a_model_file(tmp_path):
    data = friction_data(500)
    layout = velocity_layout(data, 5)
    ws = Workspace.of(layout, data)
    fitted = LeastSquaresFit().fit(layout, grid_premise(layout.tsk, 5), np.ones((1, 1), bool), ws)
    fls = grid_premise(layout.tsk, 5).with_consequents(fitted.consequents)
    model = FuzzyGreyBoxModel(layout, fitted.constants[0], fls, fitted.used[0])
    save_model(model, tmp_path / "model.json")
    assert np.allclose(load_model(tmp_path / "model.json").predict(data), model.predict(data))


def two_joint_problem(tmp_path, inputs: str, candidates: str = '"all"'):
    rng = np.random.default_rng(1)
    k = 600
    q, dq, ddq = (rng.normal(size=(k, 2)) for _ in range(3))
    tau = ddq + 0.5 * np.tanh(dq / 0.1)
    write_joint_data(JointData(np.arange(k) * 0.005, q, dq, ddq, tau), tmp_path / "train.csv")
    (tmp_path / "structure.toml").write_text('n_joints = 2\nunknowns = ["D11", "D22", "D1", "D2", "f1", "f2"]\n')
    path = tmp_path / "p.toml"
    path.write_text(f'[data]\nfile = "train.csv"\n[validation]\nguard = 2\n[structure]\nname = "structure.toml"\n'
                    f'[reduction]\nenabled = false\n[fuzzy]\ninputs = {inputs}\ncandidates = {candidates}\n')
    return ProblemDefinition.from_toml(path)


def test_own_inputs_give_each_offset_its_joints_position_and_velocity(tmp_path):
    definition = two_joint_problem(tmp_path, '"own"', '["D1", "D2"]')
    layout = build_problem(definition).problem.layout
    assert layout.candidate_inputs == ((0, 2), (1, 3))
    assert [layout.input_names(c) for c in range(2)] == [["q1", "dq1"], ["q2", "dq2"]]


def test_own_inputs_refuse_candidates_that_are_not_offsets(tmp_path):
    with pytest.raises(ProblemFileError, match="not offsets"):
        build_problem(two_joint_problem(tmp_path, '"own"'))


def test_named_velocity_inputs_refuse_inertia_candidates(tmp_path):
    with pytest.raises(ProblemFileError, match="only offsets"):
        build_problem(two_joint_problem(tmp_path, '["q1", "dq1"]'))


def test_velocity_scale_is_odd_monotone_and_fine_near_zero_speed():
    data = friction_data()
    layout = velocity_layout(data)
    top = np.abs(np.concatenate([layout.dq_lower, layout.dq_upper])).max()
    dq = np.linspace(-top, top, 201)[:, None]
    x = layout.normalise(np.zeros_like(dq), dq)[0, :, 0]
    assert np.all(np.diff(x) > 0) and abs(x[100]) < 1e-12 and np.allclose(x[::-1], -x)
    assert x[-1] == 1.0 and x[0] == -1.0
    assert x[np.searchsorted(dq[:, 0], 0.1 * top)] > 0.4  # a tenth of the top speed takes > 40 % of the scale
