"""ZpmGuidance through fmpy: equals the pure guidance law, rate output, bad parameters."""

import numpy as np
import pytest

from zpm_models.guidance import GuidanceController, Strategy
from zpm_models.nominal import load_default_nominal

NOM = load_default_nominal()
M = NOM.mission


def _inputs(rng, t):
    nom = NOM.sample(t)
    return {
        "sigma_BO": nom.sigma_BO + rng.normal(size=3) * 2e-3,
        "omega_BI_B": nom.omega_BI_B + rng.normal(size=3) * 2e-5,
        "h_cmg_B": nom.h_cmg_B + rng.normal(size=3) * 500.0,
    }


@pytest.mark.parametrize("strategy", list(Strategy))
def test_command_equals_pure_guidance_function(make_slave, strategy):
    J_ctrl = 1.05 * M.inertia_B
    params = {f"J_ctrl_B[{i},{j}]": J_ctrl[i - 1, j - 1]
              for i, j in ((1, 1), (1, 2), (1, 3), (2, 2), (2, 3), (3, 3))}
    g = make_slave("zpm_guidance").init(strategy=strategy.code, **params)
    ctrl = GuidanceController.from_mission(M, NOM, strategy, J_ctrl=J_ctrl)
    rng = np.random.default_rng(strategy.code)
    t = 0.0
    for h in (0.25, 7.0, 100.0, 1234.5, 2000.0):
        g.step(h)
        t += h
        x = _inputs(rng, t)
        for k, val in x.items():
            g.set(k, val)
        ref = ctrl.command(t, x["sigma_BO"], x["omega_BI_B"], x["h_cmg_B"])
        np.testing.assert_allclose(g.get("u_cmd_B"), ref.u_cmd_B, rtol=1e-13, atol=1e-11)
        np.testing.assert_allclose(g.get("delta_H_O"), ref.delta_H_O, rtol=1e-13, atol=1e-9)
        np.testing.assert_allclose(g.get("sigma_hat_BO"), ref.adjusted.sigma_hat, atol=1e-15)
        if strategy is Strategy.TRADITIONAL:
            assert not np.any(g.get("delta_sigma_BO"))
        else:
            assert np.linalg.norm(g.get("delta_sigma_BO")) > 0.0
    assert not g.errors()


def test_rate_output_is_derivative_along_the_motion(make_slave):
    g = make_slave("zpm_guidance").init()
    rng = np.random.default_rng(3)
    t = 0.0
    g.step(500.0)
    t = 500.0
    x = _inputs(rng, t)
    wd = rng.normal(size=3) * 1e-7
    hd = rng.normal(size=3) * 10.0
    for k, val in x.items():
        g.set(k, val)
    g.set("omega_dot_BI_B", wd)
    g.set("h_cmg_dot_B", hd)
    u_dot = g.get("u_cmd_dot_B")
    ctrl = GuidanceController.from_mission(M, NOM, Strategy.RTAC)
    from zpm_models.dynamics import sigma_dot
    sd = sigma_dot(x["sigma_BO"], x["omega_BI_B"], M.orbit_rate)
    e = 0.01  # independent central difference: O(e^2) ~ 1e-9 relative
    up = ctrl.command(t + e, x["sigma_BO"] + e * sd, x["omega_BI_B"] + e * wd,
                      x["h_cmg_B"] + e * hd).u_cmd_B
    um = ctrl.command(t - e, x["sigma_BO"] - e * sd, x["omega_BI_B"] - e * wd,
                      x["h_cmg_B"] - e * hd).u_cmd_B
    np.testing.assert_allclose(u_dot, (up - um) / (2 * e), rtol=0,
                               atol=1e-7 * np.linalg.norm(u_dot))
    assert np.linalg.norm(u_dot) > 0.0


@pytest.mark.parametrize(("name", "value"), [("strategy", 3), ("k_a", -1.0),
                                             ("omega_n", 0.0), ("J_ctrl_B[1,1]", -5.0)])
def test_bad_parameter_is_refused_with_its_name(make_slave, name, value):
    g = make_slave("zpm_guidance")
    g.fmu.setupExperiment(startTime=0.0)
    g.fmu.enterInitializationMode()
    g.set(name, value)
    g.fmu.exitInitializationMode()
    assert any(name in m for m in g.errors()), g.errors()


def test_non_finite_input_is_refused(make_slave):
    from fmpy.fmi1 import FMICallException
    g = make_slave("zpm_guidance").init()
    before = g.get("u_cmd_B")
    g.set("sigma_BO", [np.nan, np.inf, np.nan])
    assert any("sigma_BO[1]" in m for m in g.errors())
    with pytest.raises(FMICallException, match="discard"):
        g.fmu.doStep(0.0, 0.25)
    np.testing.assert_array_equal(g.get("u_cmd_B"), before)
