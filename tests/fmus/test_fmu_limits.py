"""Issue 15 items 6 and 7 at the FMI boundary: a huge command saturates the CMG array, and a
doStep that would need too many internal steps is refused (fmi2Discard) instead of run."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from zpm_models.mission import paper_mission

FMI2_DISCARD = 2
M = paper_mission()
SUBSTEPPED = ["zpm_plant", "zpm_cmg", "zpm_dgcmg"]  # the FMUs with internal RK4 steps


@pytest.mark.parametrize("name", SUBSTEPPED)
@pytest.mark.parametrize("h", [1e12, 1e300])
def test_a_step_needing_too_many_internal_steps_is_refused(make_slave, name, h):
    s = make_slave(name).init()
    s.step(0.5)
    before = s.outputs()
    with pytest.raises(FMICallException) as exc:
        s.fmu.doStep(s.t, h)
    assert exc.value.status == FMI2_DISCARD
    log = "\n".join(s.errors())
    assert "internal steps" in log and "max_internal_step" in log and repr(h) in log, log
    assert "Traceback" not in log  # a refusal, not a crash
    after = s.outputs()
    for k in before:  # state and outputs untouched
        assert np.array_equal(np.asarray(before[k]), np.asarray(after[k])), k
    s.step(0.5)  # still usable: the refusal does not latch


def test_a_large_step_within_the_bound_is_taken(make_slave):
    """1e4 s at max_internal_step = 1 s is 1e4 internal steps, within the bound: taken."""
    s = make_slave("zpm_plant").init()
    s.step(1e4)
    assert not s.errors()
    assert np.all(np.isfinite(s.get("sigma_BO")))


@pytest.mark.parametrize("name", ["zpm_cmg", "zpm_dgcmg"])
def test_a_huge_command_saturates_the_cmg_array(make_slave, name):
    """A 1e155 Nm command (its square overflows) gives |h_dot| = hdot_max along it."""
    d = np.array([1.0, -2.0, 2.0]) / 3.0
    s = make_slave(name).init(extrapolation_order=1, omega_BI_B=np.zeros(3))
    h0 = s.get("h_cmg_B")
    s.set("u_cmd_B", 1e155 * d)
    s.step(1.0)
    assert not s.errors()
    assert s.get("rate_active")
    hd = s.get("h_cmg_dot_mean_B")
    tol = 1e-9 if name == "zpm_cmg" else 1e-3  # the double-gimbal array steers to it
    np.testing.assert_allclose(hd, M.cmg.hdot_max * d, rtol=tol, atol=tol * M.cmg.hdot_max)
    np.testing.assert_allclose(s.get("h_cmg_B"), h0 + hd, rtol=1e-12)
