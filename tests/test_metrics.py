"""Terminal metrics of Tables 2-5 from their definitions, with a plant inertia != planned."""

from __future__ import annotations

import math

import numpy as np
import pytest

from zpm_models.metrics import terminal_metrics
from zpm_models.mission import paper_mission
from zpm_models.mrp import dcm, mrp_compose, mrp_from_axis_angle

M = paper_mission()
J = M.inertia_B


@pytest.mark.parametrize("scale", [1.0, 1.1, 0.9])
def test_the_nominal_motion_with_the_actual_inertia_has_zero_error(nominal, scale):
    """Sec. 4.3: the target is the nominal motion's momentum with the actual inertia, so a
    plant exactly on the nominal attitude, rate and CMG momentum has no error at all."""
    s = nominal.sample(M.tf)
    m = terminal_metrics(s.sigma_BO, s.omega_BI_B, s.h_cmg_B, scale * J, s, J)
    assert m.attitude_error_deg == 0.0 and m.omega_error == 0.0 and m.h_cmg_error == 0.0
    assert m.H_error < 1e-9 * np.linalg.norm(s.H_O)


def test_errors_are_the_norms_of_known_offsets(nominal):
    s = nominal.sample(M.tf)
    J_true = 1.1 * J
    dh = np.array([30.0, -40.0, 0.0])  # 50 Nms
    dw = np.array([0.0, 3e-6, -4e-6])  # 5e-6 rad/s
    m = terminal_metrics(s.sigma_BO, s.omega_BI_B + dw, s.h_cmg_B + dh, J_true, s, J)
    assert m.h_cmg_error == pytest.approx(50.0, rel=1e-12)
    assert m.omega_error == pytest.approx(5e-6, rel=1e-9)
    # H^o = [BO]^T (J_true omega + h): the offset maps through the actual inertia
    expect = np.linalg.norm(dcm(s.sigma_BO).T @ (J_true @ dw + dh))
    assert m.H_error == pytest.approx(expect, rel=1e-9)
    assert abs(expect - np.linalg.norm(J @ dw + dh)) > 1.0  # J_true, not J, matters here
    # a known rotation on top of the nominal attitude
    sig = mrp_compose(mrp_from_axis_angle(np.array([0.0, 0.6, 0.8]), math.radians(0.25)),
                      s.sigma_BO)
    m2 = terminal_metrics(sig, s.omega_BI_B, s.h_cmg_B, J_true, s, J)
    assert m2.attitude_error_deg == pytest.approx(0.25, rel=1e-9)
    assert m2.h_cmg_error == 0.0
