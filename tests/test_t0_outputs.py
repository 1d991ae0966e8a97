"""The recorded t0 row is the state of the system at t0: the master transfers the initial
inputs in Initialization Mode, so outputs fixed at ``exitInitializationMode`` (no direct
feedthrough) already see them (cosim.master.Master._settle_initial_inputs)."""

import numpy as np
import pytest

from cosim.master import Master
from cosim.scenario import load_scenario
from cosim.zpm_system import zpm_system
from zpm_models.cmg import limit_cmg_kernel
from zpm_models.guidance import Strategy

REC = ["guidance.u_cmd_B", "cmg.h_cmg_B", "cmg.h_cmg_dot_B", "cmg.u_B", "plant.omega_BI_B",
       "plant.h_cmg_used_B", "plant.H_B"]


@pytest.fixture(scope="module")
def first_steps(built_fmus, nominal):
    # 4.1: the CMG starts 4500 Nms away from the mission's h0, the start value of the
    # plant's h_cmg_B input, so a stale t0 output differs by that much
    case = load_scenario("4.1").case(Strategy.RTAC)
    system = zpm_system(case, nominal, fmu_dir=built_fmus["zpm_plant"].parent, step_size=1.0)
    with Master(system) as m:
        m.initialize()
        res = m.run(stop_time=system.start_time + 2.0, record=REC)
    return case, res


def test_cmg_rate_at_t0_is_that_of_the_command_at_t0(first_steps):
    """Eq. 4-6 at t0 from the recorded u_cmd, h and omega at t0 (the kernel the FMU uses
    between steps), not from the input start values (u_cmd = 0)."""
    case, res = first_steps
    u, h, w = (res.vector(*n.split("."))[0] for n in
               ("guidance.u_cmd_B", "cmg.h_cmg_B", "plant.omega_BI_B"))
    assert np.linalg.norm(u) > 100.0  # a command the start value 0 is far from
    cmg = case.mission.cmg
    u_B, h_dot, _, _ = limit_cmg_kernel(tuple(u), tuple(h), tuple(w),
                                        cmg.h_max * (1.0 - 1e-12), cmg.hdot_max)
    np.testing.assert_allclose(res.vector("cmg", "h_cmg_dot_B")[0], h_dot, rtol=1e-12,
                               atol=1e-9)
    np.testing.assert_allclose(res.vector("cmg", "u_B")[0], u_B, rtol=1e-12, atol=1e-9)


def test_plant_momentum_at_t0_includes_the_cmg_momentum_at_t0(first_steps):
    """Eq. 7 at t0: H_B = J omega + h_cmg with the CMG's h_cmg_B(t0), not the mission's
    h0 that is only the input's start value."""
    case, res = first_steps
    h = res.vector("cmg", "h_cmg_B")[0]
    np.testing.assert_array_equal(res.vector("plant", "h_cmg_used_B")[0], h)
    H = case.J_true @ res.vector("plant", "omega_BI_B")[0] + h
    np.testing.assert_allclose(res.vector("plant", "H_B")[0], H, rtol=1e-12)
