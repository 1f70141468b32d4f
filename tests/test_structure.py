import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from gfid_moo.data.joint_data import JointData
from gfid_moo.greybox.regressor import regressor_blocks, torques
from gfid_moo.greybox.structure import GreyBoxStructure, StructureError, load_structure

from conftest import random_joint_data


def test_generic_structure_counts_the_symmetry_reduced_functions():
    for p in (1, 2, 4, 7):
        structure = GreyBoxStructure.generic(p)
        assert structure.n_unknowns == p * (p + 1) // 2 + p * p * (p + 1) // 2 + 2 * p


def test_paper_scara_structure_lists_table_1():
    structure = load_structure("scara_paper", 4)
    assert structure.names == ["D11", "D12", "D14", "D22", "D24", "D33", "D44", "D112", "D114", "D214",
                               "D3", "f1", "f2", "f3", "f4"]


def test_names_round_trip_through_the_parser():
    for p in (3, 11):
        structure = GreyBoxStructure.generic(p)
        assert GreyBoxStructure.from_names(p, structure.names).unknowns == structure.unknowns


@pytest.mark.parametrize("name, message", [
    ("D21", "symmetry"), ("D221", "same dq product"), ("D5", "outside"), ("X1", "cannot parse"), ("D1234", "joint indices"),
])
def test_bad_unknown_names_are_rejected(name, message):
    with pytest.raises(StructureError, match=message):
        GreyBoxStructure.from_names(4, [name])


def test_duplicate_unknowns_are_rejected():
    with pytest.raises(StructureError, match="more than once"):
        GreyBoxStructure.from_names(2, ["D11", "D11"])


def test_structure_for_other_joint_count_is_rejected():
    with pytest.raises(StructureError, match="for 4 joints"):
        load_structure("scara_paper", 3)


def test_invalid_structure_file_is_rejected(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("n_joints = [")
    with pytest.raises(StructureError, match="bad.toml"):
        GreyBoxStructure.from_toml(bad)
    bad.write_text("n_joints = 2\n")
    with pytest.raises(StructureError, match="unknowns"):
        GreyBoxStructure.from_toml(bad)


@settings(max_examples=25, deadline=None)
@given(p=st.integers(1, 4), seed=st.integers(0, 10_000))
def test_regressor_reproduces_torques_synthesised_from_known_constants(p, seed):
    rng = np.random.default_rng(seed)
    data = random_joint_data(40, p, seed)
    structure = GreyBoxStructure.generic(p)
    x = dict(zip(structure.names, rng.normal(size=structure.n_unknowns)))
    expected = np.zeros((40, p))
    for i in range(p):
        for k in range(p):
            expected[:, i] += x[f"D{min(i, k) + 1}{max(i, k) + 1}"] * data.ddq[:, k]
            for j in range(k + 1):
                expected[:, i] += x[f"D{i + 1}{j + 1}{k + 1}"] * data.dq[:, j] * data.dq[:, k]
        expected[:, i] += x[f"D{i + 1}"] + x[f"f{i + 1}"] * data.dq[:, i]
    got = torques(structure, data, [x[n] for n in structure.names])
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)


def test_regressor_rejects_data_of_another_joint_count():
    with pytest.raises(ValueError, match="4 joints"):
        regressor_blocks(load_structure("scara_paper", 4), random_joint_data(10, 3))


def test_joint_data_rejects_nan_naming_the_row():
    t = np.arange(5.0)
    q = np.zeros((5, 2))
    bad = q.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="dq .*row 3"):
        JointData(t, q, bad, q, q)
