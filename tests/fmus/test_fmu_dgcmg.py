"""ZpmDgcmg (four double-gimbal CMGs, SR steering) through the FMI API: the interface of
ZpmCmg (swappable), the same results as zpm_models.dgcmg, torque error near singular
configurations, gimbal-rate limit, and the Section 4.1 nominal command run through both
CMG models."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException

from cosim.interface import check_interface
from zpm_models.dgcmg import DGCMGArray
from zpm_models.mission import paper_mission
from zpm_models.nominal import load_default_nominal

M = paper_mission()
FMI2_DISCARD = 2


def test_interface_contains_zpm_cmg_with_the_same_value_references(built_fmus):
    cmg, dg = built_fmus["zpm_cmg"], built_fmus["zpm_dgcmg"]
    assert check_interface(cmg, dg, allow_extra_outputs=True, allow_extra_parameters=True) == []
    strict = check_interface(cmg, dg)
    assert strict and all(p.startswith("extra variable") for p in strict)
    assert "extra variable singularity_measure (output Real, 1)" in strict
    vr_cmg = {v.name: v.valueReference for v in read_model_description(str(cmg)).modelVariables}
    vr_dg = {v.name: v.valueReference for v in read_model_description(str(dg)).modelVariables}
    assert all(vr_dg[n] == vr for n, vr in vr_cmg.items())


def _rk4_reference(arr, d, u, ud, w, wd, h, nsteps):
    """Independent numpy RK4 of the gimbal angles, same sub-steps as the FMU (h <= 1 s)."""
    def f(x, c):
        return arr.command(x, u + c * ud, w + c * wd).delta_dot

    for _ in range(nsteps):
        k1 = f(d, 0.0)
        k2 = f(d + 0.5 * h * k1, 0.5 * h)
        k3 = f(d + 0.5 * h * k2, 0.5 * h)
        k4 = f(d + h * k3, h)
        d = d + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        u, w = u + h * ud, w + h * wd
    return d


def test_steps_equal_the_numpy_model(make_slave):
    arr = DGCMGArray()
    d0 = arr.gimbal_angles_for(M.boundary.h0_cmg_B)
    u, ud = np.array([120.0, -60.0, 40.0]), np.array([0.2, 0.1, -0.3])
    w, wd = np.array([2e-4, -1.1e-3, 5e-5]), np.array([1e-7, 0.0, -2e-7])
    s = make_slave("zpm_dgcmg").init()
    np.testing.assert_allclose(s.get("h_cmg_B"), M.boundary.h0_cmg_B, atol=1e-8)
    angles0 = np.array([s.get(f"{k}_gimbal_angle[{i}]") for k in ("outer", "inner")
                        for i in range(1, 5)])
    np.testing.assert_allclose(angles0, d0, atol=1e-15)
    h_prev = s.get("h_cmg_B")
    d = d0
    for k in range(5):  # re-set the extrapolated inputs at each step, as a master would
        uk, wk = u + k * ud, w + k * wd
        s.set("u_cmd_B", uk)
        s.set("u_cmd_dot_B", ud)
        s.set("omega_BI_B", wk)
        s.set("omega_dot_BI_B", wd)
        s.step(1.0)
        d = _rk4_reference(arr, d, uk, ud, wk, wd, 1.0, 1)
        h_now = s.get("h_cmg_B")
        np.testing.assert_allclose(h_now, arr.momentum_B(d), rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(s.get("h_cmg_dot_mean_B"), h_now - h_prev, rtol=1e-12,
                                   atol=1e-9)
        ref = arr.command(d, uk + ud, wk + wd)  # outputs at the communication point
        np.testing.assert_allclose(s.get("u_B"), ref.u_B, rtol=1e-11, atol=1e-9)
        np.testing.assert_allclose(s.get("torque_error_B"), ref.torque_error_B, atol=1e-9)
        assert s.get("singularity_measure") == pytest.approx(ref.singularity_measure, rel=1e-12)
        h_prev = h_now
    np.testing.assert_allclose(s.get("u_B"), u + 5 * ud, rtol=1e-10)  # regular: delivered


def test_near_saturation_the_delivered_torque_departs_from_the_command(make_slave):
    """Start 0.1 percent inside the saturation sphere along e; command 100 Nm along e and
    along a normal: the first is mostly lost, the second delivered."""
    e = np.array([0.0, 0.6, 0.8])
    h0 = 0.999 * M.cmg.h_max * e
    out = {}
    for name, u in (("along", 100.0 * e), ("normal", np.array([100.0, 0.0, 0.0]))):
        s = make_slave("zpm_dgcmg", instance_name=name).init(
            h0_cmg_B=h0, omega_BI_B=[0.0, 0.0, 0.0], u_cmd_B=u)
        assert s.get("singularity_measure") < 0.5
        s.step(0.25)
        err = s.get("torque_error_B")
        out[name] = np.linalg.norm(err) / 100.0
        assert not s.get("envelope_active") and not s.get("rate_active")
    assert out["along"] > 0.5
    assert out["normal"] < 0.01


def test_gimbal_rate_limit_through_the_fmu(make_slave):
    s = make_slave("zpm_dgcmg").init(gimbal_rate_max=0.005, u_cmd_B=[200.0, -100.0, 80.0])
    s.step(0.5)
    rates = np.array([s.get(f"{k}_gimbal_rate[{i}]") for k in ("outer", "inner")
                      for i in range(1, 5)])
    assert s.get("gimbal_rate_active")
    assert np.abs(rates).max() == pytest.approx(0.005, rel=1e-12)
    assert np.linalg.norm(s.get("torque_error_B")) > 10.0


def test_h0_beyond_the_array_capacity_is_refused(make_slave):
    s = make_slave("zpm_dgcmg").init(h_wheel=1000.0)  # |h0| = 5325 > 4 h_wheel
    with pytest.raises(FMICallException) as exc:
        s.fmu.doStep(0.0, 0.5)
    assert exc.value.status == FMI2_DISCARD
    assert any("h0_cmg_B" in m and "4 h_wheel" in m for m in s.errors())


def _nominal_drive(slave, nom, h, T, record=("h_cmg_B",)):
    """Drive a CMG FMU with the nominal command u = h_dot + omega x h and the nominal body
    rate (with their rates for the ramps); return the nominal h_cmg_B and the recorded
    outputs after each step."""
    t = np.arange(0.0, T + h / 2, h)
    dt = 1e-3
    a, ap, am = nom.sample_many(t), nom.sample_many(t + dt), nom.sample_many(t - dt)

    def cmd(x):
        return x["h_cmg_dot_B"] + np.cross(x["omega_BI_B"], x["h_cmg_B"])

    u, ud = cmd(a), (cmd(ap) - cmd(am)) / (2 * dt)
    wd = (ap["omega_BI_B"] - am["omega_BI_B"]) / (2 * dt)
    out = {name: [] for name in record}
    for k in range(len(t) - 1):
        slave.set("u_cmd_B", u[k])
        slave.set("u_cmd_dot_B", ud[k])
        slave.set("omega_BI_B", a["omega_BI_B"][k])
        slave.set("omega_dot_BI_B", wd[k])
        slave.step(h)
        for name in record:
            out[name].append(slave.get(name))
    return a["h_cmg_B"][1:], {k: np.array(x) for k, x in out.items()}


def test_section_4_1_nominal_command_through_both_cmg_models(make_slave):
    """The Section 4.1 nominal manoeuvre's command (planned at 0.8 hdot_max, so no limit
    acts) fed open-loop, with the nominal body rate, to ZpmCmg and to ZpmDgcmg over the
    6000 s at h = 1 s. Both follow the nominal CMG momentum (ZpmCmg within 5.2 Nms of the
    plan's h_cmg_B, open loop); the double-gimbal array's singularity measure stays in
    [1.24, 3.48], its torque error below 1.7e-7 Nm and its h_cmg_B within 4.6e-5 Nms of
    ZpmCmg's (measured 2026-12-16; ``pytest -s`` prints them)."""
    nom = load_default_nominal()
    T, h = 6000.0, 1.0
    h_nom, rec = _nominal_drive(make_slave("zpm_cmg").init(), nom, h, T)
    h_cmg = rec["h_cmg_B"]
    _, rec = _nominal_drive(make_slave("zpm_dgcmg").init(), nom, h, T,
                            ("h_cmg_B", "torque_error_B", "singularity_measure"))
    h_dg, err_dg, m = rec["h_cmg_B"], rec["torque_error_B"], rec["singularity_measure"]
    d_nom = np.abs(h_cmg - h_nom).max()
    d_models = np.abs(h_dg - h_cmg).max()
    assert d_nom < 10.0  # the momentum-level array follows the plan (Nms)
    print(f"nominal 4.1 open loop: |h_cmg - h_nom| <= {d_nom:.3g} Nms, "
          f"|h_dgcmg - h_cmg| <= {d_models:.3g} Nms, |u_dgcmg - u_cmd| <= "
          f"{np.abs(err_dg).max():.3g} Nm, m in [{m.min():.3g}, {m.max():.3g}]")
    assert d_models < 0.05
    assert np.abs(err_dg).max() < 1e-4
    assert m.min() > 0.5  # measured 1.24: never near a singularity
    _docs_quote_the_open_loop_figures(d_nom, d_models, np.abs(err_dg).max(), m.min(), m.max())


def _docs_quote_the_open_loop_figures(d_nom, d_models, err, m_min, m_max) -> None:
    """docs/interop.md's open-loop bullet: bounds ("below X", "within X") hold and are tight
    (the value above X / 2), the interval of m is printed to its last digit."""
    import re
    from pathlib import Path

    from zpm_doc_numbers import within_last_digit

    doc = Path(__file__).resolve().parents[2] / "docs" / "interop.md"
    text = " ".join(doc.read_text().split())
    f = re.search(r"The singularity measure stays in \[([\d.]+), ([\d.]+)\], the torque error "
                  r"below ([\d.e-]+) Nm, and `h_cmg_B` within ([\d.e-]+) Nms of ZpmCmg's \(which "
                  r"is itself within ([\d.]+) Nms of the plan's", text)
    assert f, "docs/interop.md: the open-loop bullet moved; update this test with it"
    assert within_last_digit(f.group(1), m_min) and within_last_digit(f.group(2), m_max)
    for bound, value in ((f.group(3), err), (f.group(4), d_models), (f.group(5), d_nom)):
        assert float(bound) / 2 < value <= float(bound), (bound, value)
