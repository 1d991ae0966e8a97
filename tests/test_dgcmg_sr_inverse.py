"""The singularity-robust inverse by what it delivers: with M = A_n A_n^T and its
eigenpairs (s_i, v_i), a command along v_i is delivered as s_i / (s_i + lambda) of itself,
lambda = sr_lambda0 exp(-sr_mu m), m = sqrt(det M) (a mutation of the weight's exponent was
caught only by comparing the FMU's scalar kernel with the numpy implementation)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from zpm_models.dgcmg import DGCMGArray

A = DGCMGArray()


@pytest.mark.parametrize("way", [0.5, 0.9, 0.96, 0.98])
def test_a_command_along_an_eigenvector_is_delivered_as_s_over_s_plus_lambda(way):
    e = np.array([0.0, 0.0, 1.0])
    d0, d1 = A.default_angles(), A.saturation_angles(e)
    delta = d0 + way * (d1 - d0)  # a straight path in angles towards saturation along z
    An = A.jacobian_B(delta, normalised=True)
    s, v = np.linalg.eigh(An @ An.T)
    m = math.sqrt(float(np.prod(s)))
    lam = A.sr_lambda0 * math.exp(-A.sr_mu * m)
    for k in range(3):
        cmd = 1e-3 * A.h_wheel * A.gimbal_rate_max * v[:, k]  # far below the gimbal limit
        out = A.steer(delta, cmd)
        assert not out.gimbal_rate_active
        assert out.singularity_measure == pytest.approx(m, rel=1e-12)
        np.testing.assert_allclose(out.h_dot_B, s[k] / (s[k] + lam) * cmd, rtol=1e-9,
                                   atol=1e-12 * np.linalg.norm(cmd))
    if way >= 0.96:  # near saturation the weight costs a visible part of the command
        assert lam / (s[0] + lam) > 1e-4
