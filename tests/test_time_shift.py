"""Time-shift invariance: a maneuver that starts at t0 = T is the same maneuver as one that
starts at 0 (the paper's t0), shifted by T. The orbit's argument of latitude is given at t0
(MissionData.aero.arg_latitude0), the Eq. 33 disturbance is a profile of (t - t0) / (tf - t0)
and the orbit frame turns at the orbit rate from t0, so every environment torque and rate of
Eq. 2-8 at t0 + T + s with t0 = T equals the one at s with t0 = 0. Every shipped scenario
starts at t0 = 0, where a lost t0 would not show.
"""

from __future__ import annotations

import numpy as np
import pytest

from zpm_models.environment import EnvironmentModel, environment_rate_kernel
from zpm_models.frames import dcm_OI
from zpm_models.mission import paper_mission
from zpm_models.mrp import dcm
from zpm_models.vec3 import rows

RNG = np.random.default_rng(11)


@pytest.mark.parametrize("shift", [1234.5, -987.0])
def test_environment_torques_depend_on_the_time_since_t0_only(shift):
    m0 = paper_mission()
    mT = m0.replace(t0=m0.t0 + shift, tf=m0.tf + shift)
    v_d = np.array([4.0, -2.0, 3.0])
    env0 = EnvironmentModel.from_mission(m0, v_d_B=v_d)
    envT = EnvironmentModel.from_mission(mT, v_d_B=v_d)
    for s in (0.0, 777.7, 3000.0, 5999.0):
        sigma = RNG.uniform(-0.4, 0.4, 3)
        omega = RNG.normal(0.0, 1e-3, 3)
        t0, tT = m0.t0 + s, mT.t0 + s
        np.testing.assert_allclose(envT.relative_wind_O(tT), env0.relative_wind_O(t0),
                                   rtol=1e-12, atol=1e-9)
        for name in ("gg", "aero", "dist"):
            np.testing.assert_allclose(envT.parts_B(sigma, tT)[name],
                                       env0.parts_B(sigma, t0)[name], rtol=1e-10,
                                       atol=1e-12, err_msg=name)
        np.testing.assert_allclose(envT.total_B(sigma, tT), env0.total_B(sigma, t0),
                                   rtol=1e-10, atol=1e-12)
        C = rows(dcm(sigma))
        np.testing.assert_allclose(environment_rate_kernel(C, tuple(omega), tT, envT.params),
                                   environment_rate_kernel(C, tuple(omega), t0, env0.params),
                                   rtol=1e-9, atol=1e-14)
        # the orbit frame: its inertial attitude at t0 is the same whatever t0 is
        np.testing.assert_allclose(dcm_OI(tT, mT.orbit_rate, mT.t0) @ dcm(sigma).T,
                                   dcm_OI(t0, m0.orbit_rate, m0.t0) @ dcm(sigma).T,
                                   rtol=0, atol=1e-12)
    # the aerodynamic torque does turn with the argument of latitude: the check can fail
    a = env0.parts_B(np.zeros(3), m0.t0)["aero"]
    b = env0.parts_B(np.zeros(3), m0.t0 + 1200.0)["aero"]
    assert np.linalg.norm(a - b) > 1e-3 * np.linalg.norm(a)
