"""Nominal trajectory planner (issue 3): symbolic model, OCP, data file, CLI, bad missions.

The full default plan runs once per module (a few seconds); behaviour checks (objectives,
failures) use coarse meshes.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

casadi = pytest.importorskip("casadi")

from zpm_plan_tolerance import assert_same_plan  # noqa: E402

from zpm_models import casadi_model as cm  # noqa: E402
from zpm_models import mrp  # noqa: E402
from zpm_models.environment import EnvironmentModel  # noqa: E402
from zpm_models.mission import CMGLimits, MissionData, MissionDataError, paper_mission  # noqa: E402
from zpm_models.nominal import NominalTrajectory  # noqa: E402
from zpm_models.planner import (  # noqa: E402
    InfeasibleMissionError,
    PlannerError,
    PlannerSettings,
    check_mission,
    default_data_path,
    plan,
    write_nominal_file,
)

M = paper_mission()
ENV = EnvironmentModel.from_mission(M)
COARSE = PlannerSettings(n_intervals=24, end_interval=5.0, dense_dt_end=2.5, dense_dt=10.0)
RNG = np.random.default_rng(20240603)


def _np(x) -> np.ndarray:
    return np.asarray(casadi.DM(x)).squeeze()


@pytest.fixture(scope="module")
def fresh():
    """A fresh plan with default settings (what 'zpm plan' records)."""
    return plan(M)


@pytest.fixture(scope="module")
def stored() -> NominalTrajectory:
    return NominalTrajectory.load(default_data_path())


# ---------------------------------------------------------------- symbolic == numpy
def _dcm_closed_form(s: np.ndarray) -> np.ndarray:
    """``I + (8 [s x]^2 - 4 (1 - s^2) [s x]) / (1 + s^2)^2``, written here independently."""
    S = mrp.skew(s)
    return np.eye(3) + (8 * S @ S - 4 * (1 - s @ s) * S) / (1 + s @ s) ** 2


@pytest.mark.parametrize("rotating", [True, False])
def test_casadi_model_traced_once_equals_numpy_at_random_points(rotating):
    """The planner's model is the kernels traced once on SX; evaluated at random points it
    gives the float physics (the trace followed every branch) and the closed forms."""
    env = EnvironmentModel.from_mission(M, rotating_atmosphere=rotating)
    J = M.inertia_B
    n = M.orbit_rate
    s_, w_, h_, u_, tau_ = (casadi.SX.sym(k, 3) for k in ("s", "w", "h", "u", "tau"))
    t_ = casadi.SX.sym("t")
    f = casadi.Function("f", [s_, w_, h_, u_, tau_, t_], [
        cm.dcm(s_), cm.T_matrix(s_), cm.sigma_dot(s_, w_, n), cm.omega_dot(w_, J, tau_, u_),
        cm.h_dot(h_, w_, u_), cm.tau_env_B(env, s_, t_), cm.tau_env_O(env, s_, t_)])
    for _ in range(25):
        s = RNG.uniform(-0.6, 0.6, 3)
        w = RNG.normal(0.0, 2e-3, 3)
        h = RNG.normal(0.0, 8e3, 3)
        u = RNG.normal(0.0, 100.0, 3)
        t = RNG.uniform(-100.0, 7000.0)
        tau = env.modelled_B(s, t)
        C, T, sd, wd, hd, tB, tO = (_np(x) for x in f(s, w, h, u, tau, t))
        np.testing.assert_allclose(C, _dcm_closed_form(s), rtol=0, atol=1e-15)
        np.testing.assert_allclose(T, mrp.T_matrix(s), atol=1e-15)
        np.testing.assert_allclose(sd, T @ (w - C @ [0.0, -n, 0.0]), rtol=1e-13, atol=1e-18)
        np.testing.assert_allclose(
            wd, np.linalg.solve(J, tau - u - np.cross(w, J @ w)), rtol=1e-10, atol=1e-20)
        np.testing.assert_allclose(hd, u - np.cross(w, h), rtol=1e-13, atol=1e-12)
        np.testing.assert_allclose(tB, tau, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(tO, env.modelled_O(s, t), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(tO, C.T @ tB, rtol=1e-12, atol=1e-12)


def test_C_and_its_time_derivatives_match_finite_differences():
    """C = d tau_e^o/d sigma and its total derivatives along a smooth test path sigma(t),
    including the explicit time dependence of the rotating atmosphere."""
    f = cm.env_torque_functions(ENV)

    def path(t):  # a smooth attitude path and its derivatives
        a = np.array([3e-4, -2e-4, 5e-4])
        b = np.array([0.05, -0.1, 0.2])
        s = b * np.sin(a * t) + 0.01
        return s, a * b * np.cos(a * t), -a**2 * b * np.sin(a * t), -a**3 * b * np.cos(a * t)

    def C_of(t):
        return np.asarray(f["C"](path(t)[0], t))

    for t in (300.0, 2500.0, 5100.0):
        s, s1, s2, s3 = path(t)
        eps = 1e-6
        Cfd = np.column_stack([(ENV.modelled_O(s + eps * e, t) - ENV.modelled_O(s - eps * e, t))
                               / (2 * eps) for e in np.eye(3)])
        np.testing.assert_allclose(C_of(t), Cfd, rtol=0, atol=1e-6 * np.abs(Cfd).max())
        dt = 1.0
        C1 = np.asarray(f["C_dot"](s, s1, t))
        C2 = np.asarray(f["C_ddot"](s, s1, s2, t))
        C3 = np.asarray(f["C_dddot"](s, s1, s2, s3, t))
        np.testing.assert_allclose(C1, (C_of(t + dt) - C_of(t - dt)) / (2 * dt),
                                   rtol=0, atol=1e-5 * np.abs(C1).max())

        def C1_of(tt):
            p = path(tt)
            return np.asarray(f["C_dot"](p[0], p[1], tt))

        def C2_of(tt):
            p = path(tt)
            return np.asarray(f["C_ddot"](p[0], p[1], p[2], tt))

        np.testing.assert_allclose(C2, (C1_of(t + dt) - C1_of(t - dt)) / (2 * dt),
                                   rtol=0, atol=1e-5 * np.abs(C2).max())
        np.testing.assert_allclose(C3, (C2_of(t + dt) - C2_of(t - dt)) / (2 * dt),
                                   rtol=0, atol=1e-5 * np.abs(C3).max())


# ---------------------------------------------------------------- the default plan
def test_fresh_plan_solves_and_meets_table1_and_limits(fresh):
    s = fresh.summary()
    assert fresh.solution.status == "Solve_Succeeded"
    assert max(s["sigma0_error"], s["sigmaf_error"]) < 1e-4
    assert max(s["omega0_error"], s["omegaf_error"]) < 1e-7
    assert max(s["h0_error"], s["hf_error"]) < 1.0
    assert s["peak_h_over_h_max"] <= 1.01
    assert s["max_hdot_over_plan_limit"] <= 1.01


def test_collocation_solution_meets_constraints_exactly(fresh):
    sol = fresh.solution
    b = M.boundary
    x0, xf = sol.x_nodes[0], sol.x_nodes[-1]
    np.testing.assert_allclose(x0, np.r_[b.sigma0_BO, b.omega0_BI_B, b.h0_cmg_B], rtol=1e-12)
    np.testing.assert_allclose(xf, np.r_[b.sigmaf_BO, b.omegaf_BI_B, b.hf_cmg_B], rtol=1e-12)
    assert np.linalg.norm(sol.x_nodes[:, 6:9], axis=1).max() <= M.cmg.h_max * (1 + 1e-8)
    r_plan = M.plan_rate_factor * M.cmg.hdot_max
    assert np.linalg.norm(sol.hdot, axis=1).max() <= r_plan * (1 + 1e-8)
    # the rate limit is active near both ends (Section 4), not in the middle
    t = sol.t_nodes[1:]
    active = np.linalg.norm(sol.hdot, axis=1) > 0.999 * r_plan
    assert active[t < 60].any() and active[t > M.tf - 60].any()
    assert not active[(t > 500) & (t < M.tf - 500)].any()


def test_reference_is_close_to_the_collocation_solution(fresh):
    a = fresh.arrays
    x = fresh.solution.evaluate(a["t"])
    np.testing.assert_allclose(a["sigma_BO"], x[:, 0:3], rtol=0, atol=1e-9)
    assert np.abs(a["omega_BI_B"] - x[:, 3:6]).max() < 2e-7  # [rad/s], 2e-4 of n
    assert np.abs(a["h_cmg_B"] - x[:, 6:9]).max() < 5.0  # [Nms]


def test_stored_file_matches_a_fresh_default_plan(fresh, stored):
    """The shipped file is what 'zpm plan' writes: same metadata, the same solution within
    IPOPT's sensitivity to round-off."""
    meta = json.loads(json.dumps(fresh.metadata))  # as it would be stored
    keys = ("format", "version", "planner", "mission", "mission_fingerprint")
    for k in keys:
        assert stored.metadata[k] == meta[k], f"metadata[{k!r}] differs: re-run 'zpm plan'"
    assert stored.metadata["solve"]["status"] == meta["solve"]["status"]
    # Iteration counts and the content hash follow round-off: tests/zpm_plan_tolerance.py.
    assert_same_plan(stored.grid, fresh.arrays, stored.metadata["summary"]["peak_h"],
                     fresh.summary()["peak_h"])


def test_metadata_records_settings_mission_versions(fresh):
    md = fresh.metadata
    assert md["version"] == 1
    assert md["mission_fingerprint"] == M.fingerprint()
    assert MissionData.from_dict(md["mission"]).fingerprint() == M.fingerprint()
    assert md["planner"]["settings"] == PlannerSettings().to_dict()
    assert md["planner"]["casadi_version"] == casadi.__version__
    assert md["planner"]["ipopt_options"]["ipopt.tol"] == PlannerSettings().tol
    assert len(md["content_hash"]) == 64


def test_write_is_atomic_and_round_trips(fresh, tmp_path):
    p = write_nominal_file(fresh, tmp_path / "nom.npz")
    assert sorted(x.name for x in tmp_path.iterdir()) == ["nom.npz"]
    nt = NominalTrajectory.load(p)
    assert nt.metadata["content_hash"] == fresh.metadata["content_hash"]
    np.testing.assert_array_equal(nt.grid["sigma_BO"], fresh.arrays["sigma_BO"])


# ---------------------------------------------------------------- objectives
def test_min_peak_objective_gives_lower_peak_than_integral():
    r_int = plan(M, COARSE.replace(objective="integral"))
    r_pk = plan(M, COARSE.replace(objective="min_peak"))
    p_int = r_int.summary()["peak_h"]
    p_pk = r_pk.summary()["peak_h"]
    assert p_pk < 0.9 * p_int
    # the auxiliary bound is the peak over the collocation nodes
    nodes_peak = np.linalg.norm(r_pk.solution.x_nodes[:, 6:9], axis=1).max()
    assert r_pk.solution.peak_bound == pytest.approx(nodes_peak, rel=1e-5)
    assert r_pk.metadata["planner"]["settings"]["objective"] == "min_peak"


# ---------------------------------------------------------------- bad mission data
def test_negative_limits_are_rejected_with_the_field_name():
    with pytest.raises(MissionDataError, match=r"cmg\.h_max"):
        M.replace(cmg=CMGLimits(h_max=-1.0))
    with pytest.raises(MissionDataError, match=r"cmg\.hdot_max"):
        M.replace(cmg=CMGLimits(hdot_max=-271.16))


def test_tf_too_short_is_caught_before_solving():
    with pytest.raises(InfeasibleMissionError, match="tf too short") as exc:
        plan(M.replace(tf=200.0))
    assert "Nms" in str(exc.value)


def test_rate_limit_too_small_for_the_momentum_change():
    m = M.replace(cmg=CMGLimits(h_max=19524.0, hdot_max=1.0))
    with pytest.raises(InfeasibleMissionError, match="planning rate limit"):
        check_mission(m)


def test_unreachable_boundary_values_end_in_ipopt_status():
    """Boundary momenta inside h_max, but the manoeuvre needs far more: IPOPT detects it."""
    m = M.replace(cmg=CMGLimits(h_max=5400.0, hdot_max=271.16))
    check_mission(m)  # passes the necessary conditions
    with pytest.raises(PlannerError, match="Infeasible_Problem_Detected") as exc:
        plan(m, COARSE.replace(objective="integral", max_iter=400))  # min_peak: iterates on
    assert exc.value.status == "Infeasible_Problem_Detected"


def test_iteration_limit_is_a_clear_failure():
    with pytest.raises(PlannerError, match="Maximum_Iterations_Exceeded"):
        plan(M, COARSE.replace(max_iter=2))


def test_bad_settings_are_rejected():
    with pytest.raises(ValueError, match="objective"):
        PlannerSettings(objective="fastest")
    with pytest.raises(ValueError, match="degree"):
        PlannerSettings(degree=9)


# ---------------------------------------------------------------- CLI
def test_cli_plan_writes_file_and_plots(tmp_path):
    from cosim.cli import main

    out = tmp_path / "nom.npz"
    rc = main(["plan", "-q", "--intervals", "24", "--output", str(out),
               "--plot", str(tmp_path / "plots")])
    assert rc == 0
    nt = NominalTrajectory.load(out)
    assert nt.metadata["planner"]["settings"]["n_intervals"] == 24
    for name in ("sigma", "omega", "h_norm", "hdot_norm"):
        png = tmp_path / "plots" / f"nominal_{name}.png"
        assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_plan_failure_exits_nonzero_and_writes_nothing(tmp_path, capsys):
    from cosim.cli import main

    bad = tmp_path / "short.json"
    M.replace(tf=200.0).save(bad)
    out = tmp_path / "nom.npz"
    rc = main(["plan", "-q", "--mission", str(bad), "--output", str(out)])
    assert rc != 0
    assert "tf too short" in capsys.readouterr().err
    assert not out.exists()
    assert list(tmp_path.iterdir()) == [bad]


def test_cli_plan_negative_limit_in_mission_file(tmp_path, capsys):
    from cosim.cli import main

    d = M.to_dict()
    d["cmg"]["hdot_max"] = -5.0
    bad = tmp_path / "neg.json"
    bad.write_text(json.dumps(d))
    assert main(["plan", "-q", "--mission", str(bad), "--no-write"]) != 0
    assert "cmg.hdot_max" in capsys.readouterr().err


def test_planner_is_the_only_casadi_user():
    """nominal.py and the numpy physics load without casadi (the guidance FMU has none)."""
    code = ("import sys; import zpm_models, zpm_models.nominal; "
            "zpm_models.nominal.load_default_nominal().sample(100.0); "
            "assert 'casadi' not in sys.modules, 'casadi imported'")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_progress_reports_phases_and_iterations():
    phases: list[str] = []
    done: list[str] = []
    reported: list[tuple[str, int, float, float]] = []
    r = plan(M, COARSE, on_phase=phases.append, on_done=lambda k, s, e: done.append(k),
             on_iteration=lambda *a: reported.append(a))
    assert phases[0].startswith("checking") and phases[-1].startswith("building")
    assert any(p.startswith("solving OCP") for p in phases)
    assert done == list(r.timings) and done[-1] == "reference"
    assert len(reported) == r.solution.iterations + 1 and reported[-1][0].startswith("solving")
    from zpm_models.planner import solve_ocp

    its: list[tuple[int, float, float]] = []
    sol = solve_ocp(M, COARSE, on_iteration=lambda k, f, v: its.append((k, f, v)))
    assert len(its) == sol.iterations + 1
    assert its[-1][2] < 1e-8  # feasible at the end
    np.testing.assert_allclose(sol.x_nodes, r.solution.x_nodes, rtol=0, atol=1e-12)


def test_stored_nominal_is_converged_in_the_mesh(stored):
    """A finer mesh (half the end intervals, twice the middle ones, Radau 4) changes the
    reference by far less than the acceptance tolerances: the discretisation is resolved."""
    r = plan(M, PlannerSettings(n_intervals=120, end_interval=0.5, degree=4))
    d = stored.sample_many(r.arrays["t"])
    assert np.abs(d["sigma_BO"] - r.arrays["sigma_BO"]).max() < 1e-6
    assert np.abs(d["omega_BI_B"] - r.arrays["omega_BI_B"]).max() < 2e-7
    assert np.abs(d["h_cmg_B"] - r.arrays["h_cmg_B"]).max() < 5.0
    # the min-peak objective is a maximum over the nodes: resolved to 0.05 %
    assert r.summary()["peak_h"] == pytest.approx(stored.metadata["summary"]["peak_h"], abs=5.0)


def test_cli_refuses_to_overwrite_the_shipped_file_with_other_settings(capsys):
    from cosim.cli import main

    before = default_data_path().read_bytes()
    assert main(["plan", "-q", "--objective", "integral"]) == 2
    assert "--output" in capsys.readouterr().err
    assert default_data_path().read_bytes() == before
