"""ZpmGuidance with a bad parameter refuses to step (doStep returns fmi2Discard), keeps its
outputs, and says which parameter and what range, every time it is asked to step."""

from __future__ import annotations

import numpy as np
import pytest

FMI2_OK, FMI2_DISCARD = 0, 2


def _do_step(inst, t, h):
    """fmi2DoStep's status, without fmpy turning it into an exception."""
    return inst.fmu.dll.fmi2DoStep(inst.fmu.component, t, h, 1)


@pytest.mark.parametrize(("name", "value"), [
    ("strategy", 3), ("strategy", -1), ("k_a", -1.0), ("k_a", float("nan")),
    ("omega_n", 0.0), ("zeta", -0.5), ("J_ctrl_B[1,1]", -5.0),
    ("J_ctrl_B[1,2]", 4e7),  # symmetric but not positive definite with the diagonal
])
def test_bad_guidance_parameter_discards_the_step(make_slave, name, value):
    g = make_slave("zpm_guidance").init(**{name: value})
    before = g.get("u_cmd_B")
    for _ in range(2):  # refused again, not once
        assert _do_step(g, 0.0, 1.0) == FMI2_DISCARD
    np.testing.assert_array_equal(g.get("u_cmd_B"), before)
    msgs = g.errors()
    assert any(name.split("[")[0] in m for m in msgs), msgs  # J: named as a matrix
    assert any("refused" in m for m in msgs), msgs


def test_good_parameters_step(make_slave):
    g = make_slave("zpm_guidance").init(k_a=1e-7, omega_n=0.02, zeta=0.9)
    assert _do_step(g, 0.0, 1.0) == FMI2_OK
    assert not g.errors()
