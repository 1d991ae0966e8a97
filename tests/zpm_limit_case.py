"""A closed-loop case made to ride the CMG limits and cross the MRP shadow set (shared by
tests/test_closed_loop_limits.py and tests/test_truth.py; see the first for what it does)."""

from __future__ import annotations

import numpy as np

from cosim.scenario import load_scenario
from zpm_models.case import Case
from zpm_models.guidance import GuidanceController, Strategy
from zpm_models.mrp import dcm, mrp_from_axis_angle, mrp_from_dcm

TF = 60.0  # [s]
MISSION = load_scenario("4.1").mission.replace(tf=TF)
H_MAX, HDOT_MAX = MISSION.cmg.h_max, MISSION.cmg.hdot_max


def limit_case(nominal) -> Case:
    """Traditional tracking from 178 deg off, turning at 3e-3 rad/s, the CMG momentum
    1500 Nms inside the envelope along the first (rate-limited) command."""
    n0 = nominal.sample(MISSION.t0)
    e = np.array([1.0, 0.0, 0.0])
    sigma0 = mrp_from_axis_angle(e, np.radians(178.0))
    omega_err = 3e-3 * e
    g = GuidanceController.from_mission(MISSION, nominal, Strategy.TRADITIONAL)
    u0 = g.command(MISSION.t0, sigma0, n0.omega_BI_B + omega_err, n0.h_cmg_B).u_cmd_B
    h0 = (H_MAX - 1500.0) * u0 / np.linalg.norm(u0)
    return Case(MISSION, Strategy.TRADITIONAL,
                attitude_error_BO=mrp_from_dcm(dcm(sigma0) @ dcm(n0.sigma_BO).T),
                omega_error_B=omega_err, h_cmg_error_B=h0 - n0.h_cmg_B)
