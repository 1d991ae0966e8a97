"""Eq. 5 removes only an *outward* radial part on the envelope: a command that points
inward, however slightly, passes untouched and takes the momentum off the envelope (found
by a mutation that also cut inward parts below 50 Nm: no test noticed)."""

from __future__ import annotations

import numpy as np
import pytest

from zpm_models.cmg import limit_cmg_torque, limit_h_dot

H_MAX, HDOT_MAX = 19524.0, 271.16
E_H = np.array([2.0, -1.0, 2.0]) / 3.0  # direction of h, on the envelope
E_T = np.array([1.0, 2.0, 0.0]) / np.sqrt(5.0)  # tangential, normal to E_H


@pytest.mark.parametrize("inward", [1e-9, 1e-3, 10.0, 49.0, 200.0])
def test_an_inward_command_on_the_envelope_passes_untouched(inward):
    h = H_MAX * E_H
    hd = -inward * E_H + 100.0 * E_T  # |hd| < hdot_max: no rate limit either
    out, env, rate = limit_h_dot(tuple(hd), tuple(h), H_MAX, HDOT_MAX)
    assert not env and not rate
    np.testing.assert_array_equal(np.array(out), hd)
    # the momentum leaves the envelope: d|h|^2/dt = 2 h . h_dot < 0
    assert float(h @ np.array(out)) < 0.0


@pytest.mark.parametrize("outward", [1e-9, 10.0, 200.0])
def test_an_outward_command_on_the_envelope_loses_exactly_its_radial_part(outward):
    h = H_MAX * E_H
    w = np.array([1e-3, -2e-3, 5e-4])
    u_cmd = outward * E_H + 100.0 * E_T + np.cross(w, h)  # h_dot = outward e_h + 100 e_t
    o = limit_cmg_torque(u_cmd, h, w, H_MAX, HDOT_MAX)
    assert o.envelope_active and not o.rate_active
    np.testing.assert_allclose(o.h_dot_B, 100.0 * E_T, rtol=0, atol=1e-9 * (1 + outward))
