from pathlib import Path

import numpy as np
import pytest

from gfid_moo.data.files import write_joint_data
from gfid_moo.data.joint_data import JointData


def random_joint_data(n_samples: int, n_joints: int, seed: int = 0, dt_s: float = 0.005) -> JointData:
    """Uncorrelated random joint signals: a well-conditioned regressor for any structure."""
    rng = np.random.default_rng(seed)
    t = np.arange(n_samples) * dt_s
    q, dq, ddq = (rng.normal(size=(n_samples, n_joints)) for _ in range(3))
    return JointData(t, q, dq, 10 * ddq, np.zeros((n_samples, n_joints)), source="random")


@pytest.fixture(autouse=True, scope="session")
def checkpoint_key_folder(tmp_path_factory):
    """The key that signs checkpoints in a temporary folder, never the user's cache."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("GFID_MOO_KEY_DIR", str(tmp_path_factory.mktemp("checkpoint_key")))
        yield


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def tiny_problem(folder: Path, n_test: int = 400) -> Path:
    """A tiny grey-box problem file with its training and test files in `folder`."""
    for name, n, seed in (("train", 120, 0), ("test", n_test, 1)):
        d = random_joint_data(n, 4, seed)
        tau = 2 * d.ddq + 0.5 * d.dq + (1 + 0.3 * np.cos(d.q[:, [1]])) * d.ddq[:, [0]]
        write_joint_data(JointData(d.t_s, d.q, d.dq, d.ddq, tau), folder / f"{name}.csv")
    path = folder / "tiny.toml"
    path.write_text('label = "tiny"\n[data]\nfile = "train.csv"\ntest_file = "test.csv"\n'
                    '[validation]\nguard = 2\n[structure]\nname = "scara_paper"\n'
                    '[reduction]\nenabled = false\n'
                    '[fuzzy]\ncandidates = ["D11", "D12", "D112"]\ninputs = ["q2", "q4"]\n'
                    '[identification]\nconsequents = "lsq"\n')
    return path
