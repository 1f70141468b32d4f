import numpy as np
import pytest

from gfid_moo.data.joint_data import JointData


def random_joint_data(n_samples: int, n_joints: int, seed: int = 0, dt_s: float = 0.005) -> JointData:
    """Uncorrelated random joint signals: a well-conditioned regressor for any structure."""
    rng = np.random.default_rng(seed)
    t = np.arange(n_samples) * dt_s
    q, dq, ddq = (rng.normal(size=(n_samples, n_joints)) for _ in range(3))
    return JointData(t, q, dq, 10 * ddq, np.zeros((n_samples, n_joints)), source="random")


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
