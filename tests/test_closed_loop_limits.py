"""A short closed loop that rides the CMG limits (Eq. 5-6) and crosses the MRP shadow set.

Section 4 never reaches a limit, so this case is made to: traditional tracking from a 178 deg
attitude error turning at 3e-3 rad/s, with the CMG momentum 1500 Nms below ``h_max`` along
the first command. The command (thousands of Nm) is rate-limited from the start, the
momentum reaches the envelope after about 6 s and slides on it, ``|sigma_BO|`` crosses 1
near 13 s (shadow switch; the command jumps, Eq. 24-30 act on sigma) and the loop leaves the
envelope, rate-limited again. 60 s, co-simulated at h = 0.1 s (not exact in binary) and
run through the truth model, both checked against expectations that do not come from
either: the limits themselves and the momentum balance ``dH_I/dt = tau_env_I``.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from zpm_limit_case import H_MAX, HDOT_MAX, MISSION, TF, limit_case

from cosim.master import Master
from cosim.zpm_system import RECORD, zpm_system
from zpm_models.frames import to_inertial
from zpm_models.mrp import principal_angle_between
from zpm_models.truth import SolverSettings, simulate_truth

H = 0.1  # [s] communication step
CMG_SUBSTEP = 0.01  # [s] the CMG meets the envelope within a sub-step: error ~ 50 Nm x dt


@pytest.fixture(scope="module")
def truth(nominal):
    return simulate_truth(limit_case(nominal), nominal, SolverSettings(output_step=H * 10))


@pytest.fixture(scope="module")
def cosim(nominal, built_fmus):
    system = zpm_system(limit_case(nominal), nominal, fmu_dir=built_fmus["zpm_cmg"].parent,
                        step_size=H)
    system.component("cmg").parameters["max_internal_step"] = CMG_SUBSTEP
    with Master(system) as m:
        m.initialize()
        return m.run(record=[*RECORD, "cmg.h_cmg_dot_B"], record_every=1)


def _inertial(v_B, sigma, t):
    n = MISSION.orbit_rate
    return np.array([to_inertial(v, s, tk, n) for v, s, tk in zip(v_B, sigma, t, strict=True)])


def _shadow_index(sigma):
    """First sample after |sigma| stops growing (the switch to the shadow set)."""
    s = np.linalg.norm(sigma, axis=1)
    return int(np.argmax(np.diff(s) < 0)) + 1


def test_case_reaches_both_limits_and_the_shadow_set(truth, cosim):
    for env, rate in ((truth.series["envelope_active"], truth.series["rate_active"]),
                      (cosim.data["cmg.envelope_active"], cosim.data["cmg.rate_active"])):
        assert env.any() and not env[-1], "enters and leaves the envelope"
        assert rate[1:5].all() and rate[-1] and not rate.all()
    s = cosim.vector("plant", "sigma_BO")
    assert np.max(np.linalg.norm(s, axis=1)) > 0.999
    k = _shadow_index(truth.series["sigma_BO"])
    assert 5 < k < truth.t.size - 5
    assert truth.n_switches >= 2  # envelope in; shadow (and envelope out)


def test_communication_points_are_t0_plus_k_h(cosim):
    k = np.arange(cosim.time.size)
    np.testing.assert_array_equal(cosim.time, MISSION.t0 + k * H)  # not accumulated t += h
    assert cosim.time[-1] == TF


@pytest.mark.parametrize("engine", ["truth", "cosim"])
def test_momentum_never_leaves_the_envelope_and_shadow_set_is_kept(truth, cosim, engine):
    if engine == "truth":
        h, s = truth.series["h_cmg_B"], truth.series["sigma_BO"]
    else:
        h, s = cosim.vector("cmg", "h_cmg_B"), cosim.vector("plant", "sigma_BO")
    assert np.max(np.linalg.norm(h, axis=1)) <= H_MAX * (1 + 1e-12)
    assert np.max(np.linalg.norm(s, axis=1)) <= 1.0
    # the attitude itself is continuous across the switch: 3e-3 rad/s x 1 s
    steps = [principal_angle_between(a, b) for a, b in itertools.pairwise(s)]
    assert max(steps) < 4e-3 * (truth.t[1] - truth.t[0] if engine == "truth" else H)


def test_rate_limit_at_every_communication_point(cosim):
    h = cosim.vector("cmg", "h_cmg_B")
    w = cosim.vector("plant", "omega_BI_B")
    u_cmd = cosim.vector("guidance", "u_cmd_B")
    hdot = np.linalg.norm(cosim.vector("cmg", "h_cmg_dot_B"), axis=1)
    assert np.all(hdot <= HDOT_MAX * (1 + 1e-12))
    # off the envelope, a command asking more than hdot_max gets exactly hdot_max (Eq. 6)
    asked = np.linalg.norm(u_cmd - np.cross(w, h), axis=1)
    off_env = ~cosim.data["cmg.envelope_active"].astype(bool)
    beyond = off_env & (asked > 1.01 * HDOT_MAX)
    beyond[0] = False  # at t0 the outputs are those of initialisation (u_cmd not yet set)
    assert beyond.sum() > 300
    np.testing.assert_allclose(hdot[beyond], HDOT_MAX, rtol=1e-12)
    np.testing.assert_array_equal(cosim.data["cmg.rate_active"][beyond], True)
    # and the state moves no faster: mean rate over each step (chord <= arc)
    mean_rate = np.linalg.norm(np.diff(h, axis=0), axis=1) / H
    assert np.all(mean_rate <= HDOT_MAX * (1 + 1e-9))
    assert np.max(mean_rate) > 0.999 * HDOT_MAX


@pytest.mark.parametrize("engine", ["truth", "cosim"])
def test_inertial_momentum_changes_only_by_the_environment_torque(truth, cosim, engine):
    """dH_I/dt = tau_env_I: the CMG only moves momentum between wheels and body."""
    J = MISSION.inertia_B
    if engine == "truth":
        t, s, w = truth.t, truth.series["sigma_BO"], truth.series["omega_BI_B"]
        h, tau = truth.series["h_cmg_B"], truth.series["tau_env_B"]
    else:
        t, s, w = cosim.time, cosim.vector("plant", "sigma_BO"), cosim.vector("plant",
                                                                             "omega_BI_B")
        h, tau = cosim.vector("cmg", "h_cmg_B"), cosim.vector("environment", "tau_env_B")
    H_I = _inertial(w @ J.T + h, s, t)  # J symmetric: (J w)^T = w^T J
    tau_I = _inertial(tau, s, t)
    impulse = np.concatenate(([np.zeros(3)], np.cumsum(
        0.5 * (tau_I[1:] + tau_I[:-1]) * np.diff(t)[:, None], axis=0)))
    drift = np.linalg.norm(H_I - H_I[0] - impulse, axis=1)
    assert np.linalg.norm(impulse[-1]) > 100.0  # the balance is not trivially zero
    # trapezoid error of a torque varying over seconds, at a 1 s / 0.1 s sampling
    assert np.max(drift) < (0.5 if engine == "truth" else 0.05), np.max(drift)
    if engine == "cosim":  # the plant's own inertial momentum output agrees
        # (after t0: at t0 the plant's outputs predate its h_cmg_B input)
        np.testing.assert_allclose(cosim.vector("plant", "H_I")[1:], H_I[1:], rtol=1e-12,
                                   atol=1e-6)


def test_cosim_matches_truth_up_to_the_one_step_delay_of_the_shadow_jump(truth, cosim):
    """Before the shadow switch the co-simulation follows the truth model within 0.5 Nms
    (envelope entry resolved by the CMG sub-steps). The command jumps at the switch and the
    CMG sees the jump at the next communication point, at most h late: the momentum error
    stays below that jump times h, |dh_dot| <= 2 hdot_max."""
    every = round((truth.t[1] - truth.t[0]) / H)
    h_c = cosim.vector("cmg", "h_cmg_B")[::every]
    s_c = cosim.vector("plant", "sigma_BO")[::every]
    np.testing.assert_array_equal(cosim.time[::every], truth.t)
    err = np.linalg.norm(h_c - truth.series["h_cmg_B"], axis=1)
    k = _shadow_index(truth.series["sigma_BO"])
    assert np.max(err[: k - 1]) < 0.5, err[: k - 1]
    assert np.max(err) < 2 * HDOT_MAX * H, np.max(err)
    att = [np.degrees(principal_angle_between(a, b))
           for a, b in zip(s_c, truth.series["sigma_BO"], strict=True)]
    assert max(att) < 0.01


def test_truth_model_moves_no_faster_than_the_rate_limit(truth):
    """Eq. 6 in the truth model itself, not by comparison with the co-simulation: the rate
    ``h_dot = u - omega x h`` at every recorded point, and the chord of each recorded step,
    stay within hdot_max, and reach it where the loop rides the limit."""
    s = truth.series
    hdot = np.linalg.norm(s["u_B"] - np.cross(s["omega_BI_B"], s["h_cmg_B"]), axis=1)
    assert np.all(hdot <= HDOT_MAX * (1 + 1e-12)), hdot.max() / HDOT_MAX
    riding = s["rate_active"] & ~s["envelope_active"]
    assert riding.sum() > 5
    np.testing.assert_allclose(hdot[riding], HDOT_MAX, rtol=1e-9)
    mean_rate = np.linalg.norm(np.diff(s["h_cmg_B"], axis=0), axis=1) / np.diff(truth.t)
    assert np.all(mean_rate <= HDOT_MAX * (1 + 1e-9)), mean_rate.max() / HDOT_MAX
    assert np.max(mean_rate) > 0.99 * HDOT_MAX
