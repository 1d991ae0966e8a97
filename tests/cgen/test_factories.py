"""The public factories the C generator builds its models with, on numbers: a model made
from the kernels' view of it computes what the model it came from computes, to the bit
(``EnvironmentModel.from_params``, ``GuidanceController.from_parts``), and the DGCMG's
Newton kernel and angle wrap are those of DGCMGArray and ``math.remainder``."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from zpm_models.dgcmg import wrap_angle
from zpm_models.environment import EnvironmentModel
from zpm_models.guidance import GuidanceController, Strategy
from zpm_models.mission import paper_mission
from zpm_models.mrp import short_set


def test_environment_from_its_params_computes_the_same_torques():
    m = paper_mission()
    ref = EnvironmentModel.from_mission(m, v_d_B=np.array([1.5, -0.5, 2.0]))
    env = EnvironmentModel.from_params(ref.params)
    assert env.params is ref.params
    rng = np.random.default_rng(1)
    for t in rng.uniform(0.0, 6000.0, 5):
        s = short_set(rng.normal(0, 0.3, 3))
        for a, b in zip(env.parts_B(s, t).values(), ref.parts_B(s, t).values(), strict=True):
            assert np.array_equal(a, b)
    assert env.inclination == pytest.approx(m.aero.inclination, rel=1e-15)
    assert 0.5 * env.density * env.drag_coefficient * env.area == ref.params.q


@pytest.mark.parametrize("strategy", list(Strategy))
def test_guidance_from_its_parts_commands_as_from_mission(nominal, strategy):
    """The parts of each strategy (traditional: R = I, k_a = 0), a controller inertia 5
    percent off the planned one (the target offset D(t)): the same command, adjustment and
    momentum error at random states, to the bit."""
    m = nominal.mission
    J = m.inertia_B * 1.05
    ref = GuidanceController.from_mission(m, nominal, strategy, J_ctrl=J)
    g = m.gains
    k_a = 0.0 if strategy is Strategy.TRADITIONAL else g.k_a
    ctrl = GuidanceController.from_parts(nominal, ref.env_model, J.tolist(), ref.R.tolist(),
                                         k_a, g.omega_n, g.zeta, ref.target_offset)
    rng = np.random.default_rng(2)
    for t in rng.uniform(0.0, 6000.0, 5):
        x = (tuple(short_set(rng.normal(0, 0.3, 3))), tuple(rng.normal(0, 1e-3, 3)),
             tuple(rng.normal(0, 4000, 3)))
        u, dH, adj, _ = ctrl.command_kernel(t, *x)
        u_ref, dH_ref, adj_ref, _ = ref.command_kernel(t, *x)
        assert u == u_ref and dH == dH_ref
        assert adj == adj_ref or (strategy is Strategy.TRADITIONAL and adj[3] == adj_ref[3])


def test_wrap_angle_on_symbols_is_math_remainder():
    x = ca.SX.sym("x")
    f = ca.Function("wrap", [x], [wrap_angle(x)])
    for v in (0.0, 3.0, 3.2, -3.2, 7.0, -40.0, 1e4 + 0.1, math.pi, -math.pi, 2 * math.pi):
        assert float(f(v)) == math.remainder(v, 2 * math.pi), v
