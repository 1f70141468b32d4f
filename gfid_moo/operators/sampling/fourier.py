"""Initial excitation trajectories about free configurations, using a random share of what the limits allow.

Uniform genes give oscillations whose speed is the sum of L velocity amplitudes: most would leave the
limits many times over, and on an arm standing on a floor about half of all configurations are below it.
Here each trajectory oscillates about a configuration drawn uniformly within the allowed range among those
whose convex hulls keep the clearance and whose gravity torques keep the allowed effort (ExcitationProblem.
free_configurations); each joint's velocity amplitudes are N(0, 1), scaled to a share U(FILL) of the
largest oscillation the allowed position range, speed and acceleration take (ExcitationProblem.joint_scales),
and the offset is moved as little as that oscillation needs to stay in range.
"""
from __future__ import annotations

import numpy as np
from pymoo.core.sampling import Sampling

from gfid_moo.data.rest_fourier import join_genes

FILL = (0.05, 1.0)


class FourierSampling(Sampling):
    """Random rest-to-rest Fourier trajectories within an ExcitationProblem's position, speed and acceleration
    limits about free configurations (module docstring); draws from pymoo's random_state only."""

    def _do(self, problem, n_samples, *args, random_state=None, **kwargs):
        p, n_h = problem.n_joints, problem.settings.n_harmonics
        centres = problem.free_configurations(n_samples, random_state)
        shape = (n_samples, p, n_h)
        a, b = random_state.standard_normal(shape), random_state.standard_normal(shape)
        x = join_genes(a, b, np.zeros((n_samples, p)))
        factor, low, high = problem.joint_scales(x)
        scale = random_state.uniform(*FILL, size=(n_samples, p)) * factor
        allowed = problem.allowed
        c = np.clip(centres, allowed.q_lower - scale * low, allowed.q_upper - scale * high)
        x = join_genes(a * scale[..., None], b * scale[..., None], c)
        return np.clip(x, problem.xl, problem.xu)
