"""The guidance's traced law and rate (``GuidanceController.rate_program``) is the law of
``rate_kernel`` (complex step): the same command and the same exact rate to round-off, inside
and outside ``[t0, tf]``, for every strategy and with a controller inertia off the planned
one, at random states and along a closed-loop co-simulation; and the forward-mode duals of
``zpm_models.pytrace`` differentiate the elementary functions as the complex step does."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cosim.master import Master
from cosim.scenario import load_scenario
from cosim.zpm_system import zpm_system
from zpm_models import elementary as el
from zpm_models.dynamics import sigma_dot_kernel
from zpm_models.guidance import RATE_OUTPUTS, GuidanceController, Strategy
from zpm_models.pytrace import Dual, Recorder

REL = 1e-12  # the brief of issue 16: the same law, relative 1e-12 on u_cmd and u_cmd_dot


def _reference(ctrl: GuidanceController, t: float, s, w, h, wd, hd) -> np.ndarray:
    """The 21 outputs from ``rate_kernel`` (complex step), in RATE_OUTPUTS order."""
    sd = sigma_dot_kernel(s, w, ctrl.env_model.n)
    u, ud, dH, adj, nom = ctrl.rate_kernel(t, s, w, h, sd, wd, hd)
    return np.array([*u, *ud, *dH, *adj[0], *adj[3], *(x.real for x in nom.sigma_BO),
                     *(x.real for x in nom.h_cmg_B)])


def _rel_errors(out, ref, H) -> dict[str, float]:
    """Normwise relative difference of each 3-vector output. ``delta_H_O`` is a difference
    of momenta of size ``|H|`` (the body momentum ``J_ctrl w + h``), which RTAC drives to
    zero, and ``delta_sigma_BO`` its image added to ``sigma~``: their round-off is relative
    to those (``|H|``, ``|sigma_hat_BO|``), not to their own vanishing size."""
    out, ref = np.reshape(out, (-1, 3)), np.reshape(ref, (-1, 3))
    scale = {"delta_H_O": np.linalg.norm(H), "delta_sigma_BO": np.linalg.norm(ref[4])}
    return {name: float(np.linalg.norm(a - b) / max(scale.get(name, np.linalg.norm(b)), 1e-300))
            for name, a, b in zip(RATE_OUTPUTS, out, ref, strict=True)}


def _H(ctrl, w, h) -> np.ndarray:
    return ctrl.J_ctrl @ np.asarray(w) + np.asarray(h)


@pytest.mark.parametrize("strategy", list(Strategy))
@pytest.mark.parametrize("J_scale", [1.0, 1.1])
def test_rate_program_is_the_complex_step_law(nominal, strategy, J_scale):
    J = J_scale * np.array(nominal.mission.inertia_B)
    ctrl = GuidanceController.from_mission(nominal.mission, nominal, strategy, J_ctrl=J)
    assert (ctrl.target_offset is None) == (J_scale == 1.0)
    prog = ctrl.rate_program()
    rng = np.random.default_rng(7)
    for t in (-30.0, 0.0, 0.4, 1000.25, 2999.5, 5999.9, 6000.0, 6100.0):
        nom = nominal.sample(t)
        s = tuple(nom.sigma_BO + 0.02 * rng.standard_normal(3))
        w = tuple(nom.omega_BI_B + 1e-4 * rng.standard_normal(3))
        h = tuple(nom.h_cmg_B + 300.0 * rng.standard_normal(3))
        wd, hd = tuple(1e-6 * rng.standard_normal(3)), tuple(rng.standard_normal(3))
        ref = _reference(ctrl, t, s, w, h, wd, hd)
        err = _rel_errors(prog(t, s, w, h, wd, hd), ref, _H(ctrl, w, h))
        assert max(err.values()) <= REL, (t, err)
        assert np.linalg.norm(ref[3:6]) > 0.0  # a rate that could be wrong


def test_rate_program_refuses_a_non_finite_command(nominal):
    prog = GuidanceController.from_mission(nominal.mission, nominal).rate_program()
    with pytest.raises(FloatingPointError, match="non-finite command"):
        prog(10.0, (0.0, 0.0, 0.0), (math.inf, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0,) * 3,
             (0.0,) * 3)


def test_closed_loop_outputs_are_the_complex_step_law_of_their_inputs(nominal, built_fmus):
    """Along a whole Section 4.3 RTAC co-simulation (J_ctrl off the planned inertia, so the
    target offset D(t) is traced too), every recorded guidance output equals rate_kernel at
    the recorded inputs."""
    case = load_scenario("4.3").case("rtac")
    system = zpm_system(case, nominal, fmu_dir=built_fmus["zpm_guidance"].parent,
                        step_size=1.0)
    ins = ["sigma_BO", "omega_BI_B", "h_cmg_B", "omega_dot_BI_B", "h_cmg_dot_B"]
    with Master(system, backend="python") as m:
        m.initialize()
        res = m.run(record=[f"guidance.{n}" for n in (*ins, *RATE_OUTPUTS)], record_every=7)
        J = np.array([[m.get("guidance", f"J_ctrl_B[{min(i, j)},{max(i, j)}]")
                       for j in (1, 2, 3)] for i in (1, 2, 3)])
    ctrl = GuidanceController.from_mission(nominal.mission, nominal, Strategy.RTAC, J_ctrl=J)
    assert ctrl.target_offset is not None
    x = {n: res.vector("guidance", n) for n in (*ins, *RATE_OUTPUTS)}
    worst = dict.fromkeys(RATE_OUTPUTS, 0.0)
    for k, t in enumerate(res.time):
        ref = _reference(ctrl, float(t), *(tuple(x[n][k]) for n in ins))
        out = np.concatenate([x[n][k] for n in RATE_OUTPUTS])
        H = _H(ctrl, x["omega_BI_B"][k], x["h_cmg_B"][k])
        for name, e in _rel_errors(out, ref, H).items():
            worst[name] = max(worst[name], e)
    assert len(res.time) > 800
    print("closed loop, worst relative difference:", worst)
    assert max(worst.values()) <= REL, worst


def _probe(x, y):
    """Every elementary function and operation a kernel may use on a dual."""
    a = el.sqrt(x * x + 1.0) / (2.0 + el.cos(y)) - el.sin(x) ** 3
    b = el.exp(0.1 * y) * el.atan2(y, x) + el.norm3(x, y, 2.0) - el.fabs(x - 1.0)
    c = el.if_else(el.gt(x, y), x * y, x / y) + el.fmax(x, 0.5 * y) - 3.0 / (1.0 + y * y)
    return a, b, c


@pytest.mark.parametrize(("x", "y"), [(0.3, -0.7), (1.7, 0.2), (-2.5, 1.1)])
def test_dual_derivative_equals_the_complex_step(x, y):
    rec = Recorder()
    dx, dy = 0.6, -1.3
    out = _probe(Dual(rec.var("x"), rec.var("dx")), Dual(rec.var("y"), rec.var("dy")))
    f = rec.compile("probe", ["x", "y", "dx", "dy"], rec.body(
        [v for o in out for v in (o.v, o.d)]),
        "(" + "".join(f"{rec.src(o.v)}, {rec.src(o.d)}, " for o in out) + ")")
    got = f(x, y, dx, dy)
    e = 1e-20
    cs = _probe(complex(x, e * dx), complex(y, e * dy))
    for k, c in enumerate(cs):
        assert got[2 * k] == pytest.approx(c.real, rel=1e-15)
        assert got[2 * k + 1] == pytest.approx(c.imag / e, rel=1e-13)


def test_dual_refuses_what_it_cannot_differentiate():
    rec = Recorder()
    x = Dual(rec.var("x"), 1.0)
    with pytest.raises(TypeError, match="constant exponent"):
        _ = x ** rec.var("p")
    with pytest.raises(TypeError, match="no derivative rule"):
        rec.call(math.log, x)
    with pytest.raises(TypeError, match="dual number in a float operation"):
        rec.emit("{} + 1.0", x)


def test_a_controller_inertia_is_an_argument_of_the_trace_not_a_constant(nominal):
    """Two controllers that differ only in J_ctrl (two Monte-Carlo samples) share one trace
    and each gets its own law."""
    J = np.array(nominal.mission.inertia_B)
    ctrls = [GuidanceController.from_mission(nominal.mission, nominal, Strategy.RTAC,
                                             J_ctrl=k * J) for k in (1.1, 0.95)]
    progs = [c.rate_program() for c in ctrls]
    assert progs[0].inside is progs[1].inside
    nom = nominal.sample(1500.0)
    s, w, h = tuple(nom.sigma_BO), tuple(nom.omega_BI_B), tuple(nom.h_cmg_B)
    wd, hd = (1e-7, 0.0, -1e-7), (0.5, -0.2, 0.1)
    outs = [np.array(p(1500.0, s, w, h, wd, hd)) for p in progs]
    for c, out in zip(ctrls, outs, strict=True):
        err = _rel_errors(out, _reference(c, 1500.0, s, w, h, wd, hd), _H(c, w, h))
        assert max(err.values()) <= REL, err
    assert not np.allclose(outs[0][:6], outs[1][:6])  # the inertia reaches the command
