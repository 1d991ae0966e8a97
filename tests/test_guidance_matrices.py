"""B1..B4 of Eq. 19-20 (``adjustment_matrices``) against finite differences of Eq. 18.

Along the shipped nominal, ``delta_H_O`` is integrated through Eq. 15 closed with Eq. 18,
``delta_sigma(t) = -k_a C(t)^T R delta_H_O(t)`` is formed directly from that solution, and
its first and second time derivatives by central differences are compared with
``-k_a (B1 dH + B2 ds)`` and ``-k_a (B3 dH + B4 ds + B2 ds_dot)``: each B enters, so a wrong
B1..B4 (the paper's printed B4 among them) is seen.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from zpm_models.frames import omega_OI_O
from zpm_models.guidance import Strategy, adjustment_matrices, coupling_matrix
from zpm_models.mission import paper_mission
from zpm_models.mrp import skew

M = paper_mission()
N = M.orbit_rate
K_A = 2e-6  # larger than the paper's so that ds changes visibly within the window
# The nominal's C, dC/dt and d2C/dt2 are each Hermite-interpolated between knots (exact at
# them), so they agree with each other's derivatives to ~1e-4 relative: measured 2e-5 ..
# 7e-5 at these times, the printed B4 1e-2 off (Eq. 20 misprint, docs/conventions.md).
WINDOWS = (1500.0, 4000.0)  # 60 s from dH = [4500, -1000, 2000] Nms
OFFSETS = (31.7, 47.7)
TOL = 3e-4


@pytest.fixture(scope="module", params=[(s, w) for s in (Strategy.LTAC, Strategy.RTAC)
                                        for w in WINDOWS], ids=str)
def along_nominal(request, nominal):
    strategy, start = request.param
    R = coupling_matrix(strategy, M.gains.k_r1, M.gains.k_r2)
    W = skew(omega_OI_O(N))

    def rhs(t, dH):  # Eq. 15 closed with Eq. 18
        C = nominal.sample(t).C
        return -W @ dH + C @ (-K_A * C.T @ R @ dH)

    sol = solve_ivp(rhs, (start, start + 60.0), [4500.0, -1000.0, 2000.0], method="DOP853",
                    rtol=1e-13, atol=1e-10, dense_output=True)

    def ds(t):
        return -K_A * nominal.sample(t).C.T @ R @ sol.sol(t)

    return R, sol, ds, start


@pytest.mark.parametrize("offset", OFFSETS)
def test_B1_to_B4_give_the_derivatives_of_delta_sigma(along_nominal, nominal, offset):
    R, sol, ds, start = along_nominal
    t = start + offset
    s = nominal.sample(t)
    B1, B2, B3, B4 = adjustment_matrices(s.C, s.C_dot, s.C_ddot, R, N)
    dH = sol.sol(t)
    d0 = ds(t)
    d1 = -K_A * (B1 @ dH + B2 @ d0)
    d2 = -K_A * (B3 @ dH + B4 @ d0 + B2 @ d1)
    h = 0.25  # inside one knot interval (4 s)
    fd1 = (ds(t + h) - ds(t - h)) / (2 * h)
    fd2 = (ds(t + h) - 2 * d0 + ds(t - h)) / h**2
    np.testing.assert_allclose(d1, fd1, rtol=0, atol=TOL * np.linalg.norm(fd1))
    np.testing.assert_allclose(d2, fd2, rtol=0, atol=TOL * np.linalg.norm(fd2))
    # the terms that carry B4 and B1 are far above those tolerances, so neither is idle
    assert np.linalg.norm(K_A * B4 @ d0) > 10 * TOL * np.linalg.norm(fd2)
    assert np.linalg.norm(K_A * B1 @ dH) > 10 * TOL * np.linalg.norm(fd1)
