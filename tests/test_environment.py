"""Environmental torques: closed forms, invariances, scaling and Eq. 33."""

import dataclasses

import numpy as np
import pytest

from zpm_models.environment import EnvironmentModel, disturbance_profile
from zpm_models.mission import paper_mission
from zpm_models.mrp import mrp_from_dcm

M = paper_mission()
ENV = EnvironmentModel.from_mission(M)


def test_gravity_gradient_vanishes_on_principal_axes():
    _, V = np.linalg.eigh(M.inertia_B)
    if np.linalg.det(V) < 0:
        V[:, 0] *= -1
    for perm in ([0, 1, 2], [1, 2, 0], [2, 0, 1]):
        C_BO = V[:, perm] * (1 if np.linalg.det(V[:, perm]) > 0 else -1)
        sigma = mrp_from_dcm(C_BO)
        assert np.linalg.norm(ENV.gravity_gradient_B(sigma)) < 1e-9


def test_gravity_gradient_closed_form_tilt_about_x():
    env = dataclasses.replace(ENV, J_B=np.diag([1e7, 2e7, 3e7]))
    phi = 0.3
    sigma = np.array([np.tan(phi / 4), 0.0, 0.0])
    tau = env.gravity_gradient_B(sigma)
    expected_x = 3 * M.orbit_rate**2 * (3e7 - 2e7) * np.sin(phi) * np.cos(phi)
    # b is o turned +phi about x: nadir in body components is [0, sin phi, cos phi].
    np.testing.assert_allclose(tau, [expected_x, 0, 0], rtol=1e-12, atol=1e-9)


def test_aero_torque_is_rcp_cross_drag_and_scales_with_density():
    env = dataclasses.replace(ENV, rotating_atmosphere=False)
    v = M.orbit_rate * M.orbit_radius
    F = -0.5 * 2e-11 * 2.2 * 500 * v * v
    tau = env.aero_B(np.zeros(3), 100.0)
    np.testing.assert_allclose(tau, np.cross(M.aero.r_cp_B, [F, 0, 0]), rtol=1e-12)
    dense = dataclasses.replace(env, density=3 * env.density)
    np.testing.assert_allclose(dense.aero_B(np.zeros(3), 100.0), 3 * tau, rtol=1e-12)
    # A few Nm: an order of magnitude below the gravity gradient, as on the ISS.
    assert 1.0 < np.linalg.norm(tau) < 20.0


def test_rotating_atmosphere_matches_inertial_computation():
    """omega_E x r computed in ECI and rotated to LVLH equals the closed form used."""
    inc, u0, we = M.aero.inclination, 0.4, M.aero.earth_rate
    env = dataclasses.replace(ENV, arg_latitude0=u0)
    r = M.orbit_radius
    for t in (0.0, 1500.0, 4321.0):
        u = u0 + M.orbit_rate * t
        r_hat = np.array([np.cos(u), np.sin(u) * np.cos(inc), np.sin(u) * np.sin(inc)])
        v_hat = np.array([-np.sin(u), np.cos(u) * np.cos(inc), np.cos(u) * np.sin(inc)])
        x_o, z_o = v_hat, -r_hat
        C_OI = np.array([x_o, np.cross(z_o, x_o), z_o])
        v_air_I = np.cross([0, 0, we], r * r_hat)
        v_rel_I = M.orbit_rate * r * v_hat - v_air_I
        np.testing.assert_allclose(env.relative_wind_O(t), C_OI @ v_rel_I, rtol=1e-12,
                                   atol=1e-9)


def test_disturbance_eq33():
    assert disturbance_profile(0.0, 0.0, 6000.0) == 0.0
    assert disturbance_profile(6000.0, 0.0, 6000.0) == pytest.approx(0.0, abs=1e-12)
    assert disturbance_profile(3000.0, 0.0, 6000.0) == pytest.approx(1.0)
    env = EnvironmentModel.from_mission(M, v_d_B=[4, 4, 4])
    np.testing.assert_allclose(env.disturbance_B(3000.0), [4, 4, 4])
    parts = env.parts_B(np.array([0.1, 0.0, 0.2]), 3000.0)
    np.testing.assert_allclose(parts["total"], parts["gg"] + parts["aero"] + parts["dist"])
    np.testing.assert_allclose(env.modelled_B(np.array([0.1, 0.0, 0.2]), 3000.0),
                               parts["gg"] + parts["aero"])


def test_bad_disturbance_is_named():
    with pytest.raises(ValueError, match="v_d_B"):
        EnvironmentModel.from_mission(M, v_d_B=[1, 2])
