"""The shipped nominal trajectory and its reference (numpy/scipy only, no casadi).

Acceptance of issue 3: Table 1 boundary values, limits on the dense grid, and dynamic
consistency of the reference at any t (not only on the knots).
"""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from zpm_models import dynamics
from zpm_models.environment import EnvironmentModel
from zpm_models.mission import paper_mission
from zpm_models.mrp import T_inverse, T_matrix, dcm
from zpm_models.nominal import (
    NominalDataError,
    NominalSample,
    NominalTrajectory,
    default_nominal_path,
    load_default_nominal,
)

M = paper_mission()
B = M.boundary
H_MAX = M.cmg.h_max
R_PLAN = M.plan_rate_factor * M.cmg.hdot_max


@pytest.fixture(scope="module")
def nom() -> NominalTrajectory:
    return load_default_nominal()


@pytest.fixture(scope="module")
def fine(nom):
    """The reference on a grid 4x finer than the knots near the ends, off the knots."""
    t = np.concatenate((np.linspace(0.0, 200.0, 1601), np.linspace(200.0, 5800.0, 2801),
                        np.linspace(5800.0, 6000.0, 1601)))
    t = np.unique(t + 0.0371)  # off-knot
    t = t[t < nom.tf]
    return nom.sample_many(t)


def test_shipped_file_is_the_mission_of_section_4(nom):
    assert nom.t0 == M.t0 and nom.tf == M.tf
    assert nom.metadata["mission_fingerprint"] == M.fingerprint()
    assert nom.metadata["version"] == 1
    assert nom.metadata["planner"]["settings"]["objective"] == "min_peak"
    assert default_nominal_path().stat().st_size < 4e6


def test_load_default_is_cached(nom):
    assert load_default_nominal() is nom
    assert NominalTrajectory.load(None).metadata == nom.metadata


@pytest.mark.parametrize("end", ["t0", "tf"])
def test_stored_nominal_meets_table1(nom, end):
    t, s, w, h = ((nom.t0, B.sigma0_BO, B.omega0_BI_B, B.h0_cmg_B) if end == "t0"
                  else (nom.tf, B.sigmaf_BO, B.omegaf_BI_B, B.hf_cmg_B))
    x = nom.sample(t)
    assert np.abs(x.sigma_BO - s).max() < 1e-4
    assert np.abs(x.omega_BI_B - w).max() < 1e-7
    assert np.abs(x.h_cmg_B - h).max() < 1.0
    k = 0 if end == "t0" else -1
    g = nom.grid
    assert np.abs(g["sigma_BO"][k] - s).max() < 1e-4
    assert np.abs(g["omega_BI_B"][k] - w).max() < 1e-7
    assert np.abs(g["h_cmg_B"][k] - h).max() < 1.0


def test_limits_hold_on_the_dense_grid(nom):
    g = nom.grid
    assert np.linalg.norm(g["h_cmg_B"], axis=1).max() <= 1.01 * H_MAX
    assert np.linalg.norm(g["h_cmg_dot_B"], axis=1).max() <= 1.01 * R_PLAN


def test_limits_hold_between_the_knots(fine):
    assert np.linalg.norm(fine["h_cmg_B"], axis=1).max() <= 1.01 * H_MAX
    assert np.linalg.norm(fine["h_cmg_dot_B"], axis=1).max() <= 1.01 * R_PLAN
    # and the rate limit is really used (momentum-optimal: fast at both ends)
    assert np.linalg.norm(fine["h_cmg_dot_B"], axis=1).max() >= 0.99 * R_PLAN


def test_sample_equals_sample_many_and_the_grid(nom, fine):
    for i in (0, 777, 2500, len(fine["t"]) - 1):
        x = nom.sample(fine["t"][i])
        assert isinstance(x, NominalSample)
        for name in ("sigma_BO", "sigma_dot", "sigma_ddot", "omega_BI_B", "h_cmg_B", "H_O",
                     "C", "C_dot", "C_ddot"):
            np.testing.assert_allclose(getattr(x, name), fine[name][i], rtol=1e-12,
                                       atol=1e-12 * np.abs(fine[name]).max(), err_msg=name)
    g = nom.grid
    for k in (0, 1, 500, len(g["t"]) - 2, len(g["t"]) - 1):
        x = nom.sample(g["t"][k])
        for name in ("sigma_BO", "sigma_dot", "sigma_ddot", "omega_BI_B", "h_cmg_B", "H_O",
                     "C", "C_dot", "C_ddot"):
            np.testing.assert_allclose(getattr(x, name), g[name][k], rtol=1e-9,
                                       atol=1e-10 * np.abs(g[name]).max(), err_msg=name)


def test_sample_is_clamped_to_the_time_span(nom):
    a, b = nom.sample(nom.t0 - 10.0), nom.sample(nom.t0)
    np.testing.assert_array_equal(a.sigma_BO, b.sigma_BO)
    a, b = nom.sample(nom.tf + 10.0), nom.sample(nom.tf)
    np.testing.assert_array_equal(a.h_cmg_B, b.h_cmg_B)


def test_kinematics_and_momentum_relations_at_any_t(nom, fine):
    """omega from Eq. 2, h_c from Eq. 7, at off-knot times."""
    n = M.orbit_rate
    J = M.inertia_B
    for i in range(0, len(fine["t"]), 97):
        s, sd = fine["sigma_BO"][i], fine["sigma_dot"][i]
        w = fine["omega_BI_B"][i]
        np.testing.assert_allclose(dynamics.sigma_dot(s, w, n), sd, rtol=1e-10, atol=1e-16)
        np.testing.assert_allclose(w, T_inverse(s) @ sd + dcm(s) @ [0.0, -n, 0.0], rtol=1e-12)
        np.testing.assert_allclose(fine["H_O"][i],
                                   dynamics.total_momentum_O(s, w, fine["h_cmg_B"][i], J),
                                   rtol=1e-12, atol=1e-7)


def test_derivatives_are_consistent_between_knots(nom):
    """sigma_dot, sigma_ddot, C_dot, C_ddot are the time derivatives of sigma, C (central
    differences at off-knot times, with a step much smaller than the knot spacing)."""
    dt = 1e-3
    for t in (0.3, 47.1, 55.55, 333.3, 2999.9, 5951.7, 5999.1):
        a, b, c = nom.sample(t - dt), nom.sample(t), nom.sample(t + dt)
        np.testing.assert_allclose(b.sigma_dot, (c.sigma_BO - a.sigma_BO) / (2 * dt),
                                   rtol=1e-6, atol=1e-13)
        np.testing.assert_allclose(b.sigma_ddot, (c.sigma_dot - a.sigma_dot) / (2 * dt),
                                   rtol=1e-5, atol=1e-14)
        np.testing.assert_allclose(b.C_dot, (c.C - a.C) / (2 * dt), rtol=0,
                                   atol=1e-5 * np.abs(b.C_dot).max() + 1e-9)
        np.testing.assert_allclose(b.C_ddot, (c.C_dot - a.C_dot) / (2 * dt), rtol=0,
                                   atol=1e-3 * np.abs(b.C_ddot).max() + 1e-11)


def test_C_is_the_jacobian_of_the_environment_model(nom):
    """Independent check with the numpy environment: C = d tau_e^o / d sigma (Eq. 14)."""
    env = EnvironmentModel.from_mission(M)
    for t in (12.34, 1500.5, 4321.0, 5990.25):
        x = nom.sample(t)
        eps = 1e-6
        Cfd = np.column_stack([(env.modelled_O(x.sigma_BO + eps * e, t)
                                - env.modelled_O(x.sigma_BO - eps * e, t)) / (2 * eps)
                               for e in np.eye(3)])
        np.testing.assert_allclose(x.C, Cfd, rtol=0, atol=1e-6 * np.abs(Cfd).max())


def test_C_dot_includes_the_explicit_time_dependence(nom):
    """Along sigma~, dC/dt = dC/dsigma sigma_dot + dC/dt|sigma (rotating atmosphere)."""
    env = EnvironmentModel.from_mission(M)
    t, dt, eps = 3000.3, 0.5, 1e-5

    def C_at(s, tt):
        return np.column_stack([(env.modelled_O(s + eps * e, tt)
                                 - env.modelled_O(s - eps * e, tt)) / (2 * eps)
                                for e in np.eye(3)])

    x = nom.sample(t)
    explicit = (C_at(x.sigma_BO, t + dt) - C_at(x.sigma_BO, t - dt)) / (2 * dt)
    assert np.abs(explicit).max() > 1e-3 * np.abs(x.C_dot).max()  # not negligible
    along = (C_at(nom.sample(t + dt).sigma_BO, t + dt)
             - C_at(nom.sample(t - dt).sigma_BO, t - dt)) / (2 * dt)
    np.testing.assert_allclose(x.C_dot, along, rtol=0, atol=2e-4 * np.abs(x.C_dot).max())


def test_H_O_integrates_eq8_along_sigma_at_any_t(nom):
    """Integrate Eq. 8 with the numpy environment along nom.sample(t).sigma_BO (the ODE
    solver chooses its own times); H^o and h_c at tf agree with the stored reference."""
    env = EnvironmentModel.from_mission(M)
    n = M.orbit_rate
    x0 = nom.sample(nom.t0)

    def rhs(t, H):
        return dynamics.H_O_dot(H, env.modelled_O(nom.sample(t).sigma_BO, t), n)

    sol = solve_ivp(rhs, (nom.t0, nom.tf), x0.H_O, method="DOP853", rtol=1e-11, atol=1e-6,
                    dense_output=True)
    assert sol.success
    for t in (50.0, 1234.5, 4000.0, nom.tf):
        np.testing.assert_allclose(sol.sol(t), nom.sample(t).H_O, rtol=0, atol=0.05)
    xf = nom.sample(nom.tf)
    h_f = dcm(xf.sigma_BO) @ sol.y[:, -1] - M.inertia_B @ xf.omega_BI_B
    assert np.abs(h_f - B.hf_cmg_B).max() < 1.0


def test_sample_many_rate_and_torque(nom):
    """h_cmg_dot_B is the time derivative of h_cmg_B; tau_env_O is the numpy model."""
    env = EnvironmentModel.from_mission(M)
    t = np.array([0.7, 30.2, 58.9, 1000.1, 3333.3, 5970.4, 5999.5])
    dt = 1e-3
    d = nom.sample_many(t)
    hp = nom.sample_many(t + dt)["h_cmg_B"]
    hm = nom.sample_many(t - dt)["h_cmg_B"]
    np.testing.assert_allclose(d["h_cmg_dot_B"], (hp - hm) / (2 * dt), rtol=0, atol=1e-3)
    for i, ti in enumerate(t):
        np.testing.assert_allclose(d["tau_env_O"][i], env.modelled_O(d["sigma_BO"][i], ti),
                                   rtol=1e-12, atol=1e-12)


def test_end_slopes_come_from_table1(nom):
    n = M.orbit_rate
    for t, s, w in ((nom.t0, B.sigma0_BO, B.omega0_BI_B), (nom.tf, B.sigmaf_BO, B.omegaf_BI_B)):
        sd = T_matrix(s) @ (w - dcm(s) @ [0.0, -n, 0.0])
        np.testing.assert_allclose(nom.sample(t).sigma_dot, sd, rtol=1e-10, atol=1e-17)


def test_corrupt_or_foreign_files_are_rejected(nom, tmp_path):
    with pytest.raises(NominalDataError, match="not found"):
        NominalTrajectory.load(tmp_path / "missing.npz")
    with np.load(default_nominal_path(), allow_pickle=False) as f:
        arrays = {k: f[k] for k in f.files}
    meta = json.loads(str(arrays["metadata_json"]))
    edited = dict(arrays)
    edited["sigma_BO"] = arrays["sigma_BO"] * (1 + 1e-9)
    np.savez(tmp_path / "edited.npz", **edited)
    with pytest.raises(NominalDataError, match="content hash"):
        NominalTrajectory.load(tmp_path / "edited.npz")
    other = dict(arrays)
    other["metadata_json"] = np.array(json.dumps({**meta, "version": 99}))
    np.savez(tmp_path / "v99.npz", **other)
    with pytest.raises(NominalDataError, match="version"):
        NominalTrajectory.load(tmp_path / "v99.npz")
    shutil.copy(default_nominal_path(), tmp_path / "copy.npz")
    assert NominalTrajectory.load(tmp_path / "copy.npz").metadata == nom.metadata


def test_tracking_the_reference_lands_on_table1(nom):
    """Closed loop on the plant of Eq. 2-4 (no limits, no disturbance) with a feedback-
    linearising tracker of sigma~ (Eq. 24-30, gains of Eq. 32, written out here): starting
    exactly at Table 1, the final state is Table 1 and the peak is the nominal's. This is the
    dynamic consistency the guidance relies on (open-loop replay of the plan diverges)."""
    from zpm_models.mrp import T_dot

    env = EnvironmentModel.from_mission(M)
    J = M.inertia_B
    J_inv = np.linalg.inv(J)
    n = M.orbit_rate
    wo = np.array([0.0, -n, 0.0])
    kp, kd = M.gains.k_p, M.gains.k_d

    def rhs(t, x):
        s, w, h = x[0:3], x[3:6], x[6:9]
        r = nom.sample(t)
        R = dcm(s)
        om_o = R @ wo
        w_rel = w - om_o
        T = T_matrix(s)
        sd = T @ w_rel
        v = r.sigma_ddot + kp * (s - r.sigma_BO) + kd * (sd - r.sigma_dot)
        tau = env.modelled_B(s, t)
        u = tau - np.cross(w, J @ w) - J @ T_inverse(s) @ (
            -T_dot(s, sd) @ w_rel + T @ (-np.cross(w_rel, om_o)) + v)  # Eq. 30
        return np.concatenate((sd, J_inv @ (tau - u - np.cross(w, J @ w)), u - np.cross(w, h)))

    x0 = np.r_[B.sigma0_BO, B.omega0_BI_B, B.h0_cmg_B]
    atol = np.r_[1e-10 * np.ones(3), 1e-11 * np.ones(3), 1e-4 * np.ones(3)]
    sol = solve_ivp(rhs, (nom.t0, nom.tf), x0, method="DOP853", rtol=1e-8, atol=atol)
    assert sol.success
    xf = sol.y[:, -1]
    assert np.abs(xf[0:3] - B.sigmaf_BO).max() < 1e-6
    assert np.abs(xf[3:6] - B.omegaf_BI_B).max() < 1e-8
    assert np.abs(xf[6:9] - B.hf_cmg_B).max() < 1.0
    peak = np.linalg.norm(sol.y[6:9], axis=0).max()
    assert peak == pytest.approx(nom.metadata["summary"]["peak_h"], abs=5.0)
