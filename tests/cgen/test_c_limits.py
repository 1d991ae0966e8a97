"""The C FMUs at the limits, checked against the limits themselves (not against the Python
FMUs, which share their kernels: a change of ``zpm_models.cmg`` or ``zpm_models.mrp``, or of
their use in ``cosim.cgen.models``, moves both alike and a comparison misses it).

ZpmCmgC: a command asking 0.01 % to 200 % more than hdot_max moves h at exactly hdot_max
(Eq. 6); on the envelope an outward command is removed, an inward one passes, and a
slanted one slides h along the sphere as the closed form does (Eq. 5).
ZpmPlantC: a spin that turns the body through 180 deg keeps ``|sigma_BO| <= 1`` (the shadow
set) with the attitude continuous. The mutation check (tests/mutation_check.py) runs them on
the C FMUs built from a mutated copy.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from zpm_models.mission import paper_mission
from zpm_models.mrp import principal_angle_between

M = paper_mission()
HMAX, HDMAX = M.cmg.h_max, M.cmg.hdot_max
E = np.array([2.0, -1.0, 2.0]) / 3.0


@pytest.mark.parametrize("factor", [1.0001, 1.03, 3.0])
def test_c_cmg_moves_h_at_exactly_hdot_max_beyond_the_limit(c_fmus, make_instance, factor):
    c = make_instance(c_fmus["zpm_cmg"]).init(h0_cmg_B=np.zeros(3), omega_BI_B=np.zeros(3),
                                              max_internal_step=0.5)
    c.set("u_cmd_B", factor * HDMAX * E)
    for _ in range(4):
        c.step(1.0)
        assert c.get("rate_active") and not c.get("envelope_active")
    np.testing.assert_allclose(c.get("h_cmg_B"), 4.0 * HDMAX * E, rtol=1e-12)
    np.testing.assert_allclose(c.get("h_cmg_dot_B"), HDMAX * E, rtol=1e-12)


def test_c_cmg_passes_a_command_below_the_limit(c_fmus, make_instance):
    c = make_instance(c_fmus["zpm_cmg"]).init(h0_cmg_B=np.zeros(3), omega_BI_B=np.zeros(3))
    c.set("u_cmd_B", 0.999 * HDMAX * E)
    c.step(4.0)
    assert not c.get("rate_active")
    np.testing.assert_allclose(c.get("h_cmg_B"), 4.0 * 0.999 * HDMAX * E, rtol=1e-12)


def test_c_cmg_on_the_envelope_removes_outward_and_passes_inward(c_fmus, make_instance):
    e1 = np.array([1.0, 0.0, 0.0])
    c = make_instance(c_fmus["zpm_cmg"]).init(h0_cmg_B=HMAX * e1, omega_BI_B=np.zeros(3))
    c.set("u_cmd_B", 100.0 * e1)  # outward
    for _ in range(4):
        c.step(0.5)
    np.testing.assert_allclose(c.get("h_cmg_B"), HMAX * e1, rtol=1e-12)
    assert c.get("envelope_active")
    np.testing.assert_allclose(c.get("u_B"), np.zeros(3), atol=1e-9)
    c.set("u_cmd_B", -100.0 * e1)  # inward
    c.step(2.0)
    np.testing.assert_allclose(c.get("h_cmg_B"), (HMAX - 200.0) * e1, rtol=1e-12)
    assert not c.get("envelope_active")


def test_c_cmg_slides_on_the_envelope_as_the_closed_form(c_fmus, make_instance):
    """h on the sphere |h| = R, constant u at angle alpha from h, omega = 0: only the
    tangential part moves h, R theta_dot = |u| sin(alpha - theta), so
    tan((alpha - theta)/2) = tan(alpha/2) exp(-|u| t / R)."""
    a, un = 1.2, 150.0
    e1, e2 = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    c = make_instance(c_fmus["zpm_cmg"]).init(h0_cmg_B=HMAX * e1, omega_BI_B=np.zeros(3),
                                              max_internal_step=0.5)
    c.set("u_cmd_B", un * (np.cos(a) * e1 + np.sin(a) * e2))
    t = np.arange(1.0, 401.0)
    h = []
    for _ in t:
        c.step(1.0)
        h.append(c.get("h_cmg_B"))
    assert c.get("envelope_active")
    assert np.max(np.linalg.norm(h, axis=1)) <= HMAX * (1 + 1e-15)
    th = a - 2.0 * np.arctan(np.tan(a / 2) * np.exp(-un * t / HMAX))
    np.testing.assert_allclose(h, HMAX * np.column_stack((np.cos(th), np.sin(th), 0 * t)),
                               rtol=1e-9, atol=1e-9 * HMAX)


def test_c_plant_keeps_the_short_set_through_a_half_turn(c_fmus, make_instance):
    """0.02 rad/s about z, no torque: the body turns through 180 deg relative to the orbit
    frame within 300 s, so the MRP must switch to its shadow set (|sigma| <= 1 always) and
    the attitude moves at most |omega_BO| h per step."""
    w0 = np.array([0.0, 0.0, 0.02])
    p = make_instance(c_fmus["zpm_plant"]).init(sigma0_BO=np.zeros(3), omega0_BI_B=w0,
                                                h_cmg_B=np.zeros(3))
    p.set("h_cmg_B", np.zeros(3))
    s0, sigmas = p.get("sigma_BO"), []
    for _ in range(300):
        p.step(1.0)
        sigmas.append(p.get("sigma_BO"))
    s = np.array(sigmas)
    assert np.max(np.einsum("ij,ij->i", s, s)) <= 1.0
    turned = [principal_angle_between(x, s0) for x in s]
    assert max(turned) > np.radians(179.0)  # the shadow set was needed
    steps = [principal_angle_between(a, b) for a, b in itertools.pairwise(s)]
    assert max(steps) < 0.021  # continuous: |omega_BO| <= 0.02 + n rad/s, h = 1 s
