"""ZpmEnvironment through the FMI API equals zpm_models.environment."""

from __future__ import annotations

import numpy as np
import pytest

from zpm_models.environment import EnvironmentModel
from zpm_models.frames import omega_OI_B
from zpm_models.mission import paper_mission
from zpm_models.mrp import T_matrix, short_set

M = paper_mission()
VD = np.array([1.5, -0.7, 2.0])
PARTS = {"gg": "tau_gg_B", "aero": "tau_aero_B", "dist": "tau_dist_B", "total": "tau_env_B"}


def _samples(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    sig = np.array([short_set(rng.normal(0, 0.6, 3)) for _ in range(n)])
    w = rng.normal(0, 2e-3, (n, 3))
    t = np.sort(rng.uniform(0.0, 6000.0, n))
    return sig, w, t


@pytest.mark.parametrize("rotating", [True, False])
def test_torques_equal_zpm_models_at_sampled_attitudes_and_times(make_slave, rotating):
    env = EnvironmentModel.from_mission(M, v_d_B=VD, rotating_atmosphere=rotating)
    e = make_slave("zpm_environment").init(v_d_B=VD, rotating_atmosphere=rotating)
    sig, w, times = _samples(40, 3 + rotating)
    for s, wi, t in zip(sig, w, times, strict=True):
        if t > e.t:
            e.step(t - e.t)  # variable communication steps to the sample time
        e.set("sigma_BO", s)
        e.set("omega_BI_B", wi)
        ref = env.parts_B(s, e.t)
        for k, name in PARTS.items():
            np.testing.assert_allclose(e.get(name), ref[k], rtol=1e-12, atol=1e-13,
                                       err_msg=f"{name} at t={e.t}")
        np.testing.assert_allclose(e.get("tau_modelled_B"), env.modelled_B(s, e.t),
                                   rtol=1e-12, atol=1e-13)


def test_rate_is_the_derivative_along_the_motion(make_slave):
    """tau_env_dot_B = d/dt tau_env_B(sigma(t), t) with sigma_dot = T (omega - omega_o)."""
    env = EnvironmentModel.from_mission(M, v_d_B=VD)
    e = make_slave("zpm_environment").init(v_d_B=VD)
    sig, w, times = _samples(15, 7)
    d = 0.01
    for s, wi, t in zip(sig, w, times, strict=True):
        e.step(t - e.t)
        e.set("sigma_BO", s)
        e.set("omega_BI_B", wi)

        def sigma_at(dt, s=s, wi=wi):
            sd = T_matrix(s) @ (wi - omega_OI_B(s, M.orbit_rate))
            s2 = s + dt * sd  # second order: one midpoint correction
            return s + dt * T_matrix(0.5 * (s + s2)) @ (
                wi - omega_OI_B(0.5 * (s + s2), M.orbit_rate))

        fd = (env.total_B(sigma_at(d), e.t + d) - env.total_B(sigma_at(-d), e.t - d)) / (2 * d)
        np.testing.assert_allclose(e.get("tau_env_dot_B"), fd, rtol=2e-5,
                                   atol=1e-7 * np.abs(fd).max())


def test_parameters_override_the_mission(make_slave):
    """The 1.1 J of Section 4.3 and a different density reach the model."""
    J = 1.1 * np.array(M.inertia_B)
    env = EnvironmentModel.from_mission(M.replace(aero={**M.aero.__dict__, "density": 4e-11}),
                                        inertia_B=J)
    params = {f"J_B[{i},{j}]": J[i - 1, j - 1]
              for i, j in ((1, 1), (1, 2), (1, 3), (2, 2), (2, 3), (3, 3))}
    e = make_slave("zpm_environment").init(density=4e-11, **params)
    s = np.array([0.1, -0.2, 0.3])
    e.set("sigma_BO", s)
    np.testing.assert_allclose(e.get("tau_env_B"), env.total_B(s, 0.0), rtol=1e-12)
