"""The closed loop's compiled step does numpy's arithmetic to the bit (what keeps the simulated data's bits)."""
import numpy as np
import pytest

from gfid_moo.data.midpoint_kernels import (DQ_MID, NET, Q_MID, TAU_MID, advance, midpoint_stage, net_torque,
                                            workspace)


@pytest.mark.parametrize("p", [1, 2, 4, 6, 7])
def test_one_step_equals_numpys_operations(p):
    rng = np.random.default_rng(p)
    h = 1e-3
    viscous = rng.uniform(0.0, 5.0, p)
    for _ in range(200):
        k_net = rng.standard_normal((p, 3 * p)) * rng.uniform(0.1, 1e4, (p, 3 * p))
        c_all = rng.standard_normal((3, p)) * 100
        state = rng.standard_normal(3 * p)
        ddq1, ddq2 = rng.standard_normal(p) * 50, rng.standard_normal(p) * 50
        work, states = workspace(h, viscous), np.zeros((3, 3 * p))

        net_torque(c_all, 2, k_net, state, work)
        midpoint_stage(state, ddq1, work, states, 1)
        expected_state = state.copy()
        advance(state, ddq2, work)

        net = c_all[2] - np.dot(k_net, expected_state)
        half = np.full(p, 0.5 * h)
        q, dq = expected_state[:p], expected_state[p:2 * p]
        dq_mid = dq + half * ddq1
        assert np.array_equal(work[NET], net)
        assert np.array_equal(states[1], expected_state)
        assert np.array_equal(work[Q_MID], q + half * dq)
        assert np.array_equal(work[DQ_MID], dq_mid)
        assert np.array_equal(work[TAU_MID], net - viscous * half * ddq1)
        after = np.concatenate([q + np.full(p, h) * dq_mid, dq + np.full(p, h) * ddq2, expected_state[2 * p:] + q])
        assert np.array_equal(state, after)
