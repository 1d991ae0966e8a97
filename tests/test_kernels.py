"""The scalar kernels of zpm_models run unchanged on floats, complex numbers and CasADi SX.

For every kernel and at points on both sides of its branches:

* complex arguments with zero imaginary part give the float result;
* a CasADi SX trace (one ``casadi.Function`` per kernel, built once) evaluates to the float
  result at every point: the trace followed the branches instead of freezing the ones taken
  when it was built;
* the complex-step derivative ``Im f(x + i e v) / e`` equals CasADi's algorithmic
  derivative along ``v`` (two independent exact derivatives), and a central difference.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np
import pytest

from zpm_models import elementary as el
from zpm_models.cmg import limit_cmg_kernel, limit_h_dot
from zpm_models.dgcmg import DGCMGArray, command_kernel, momentum_kernel
from zpm_models.dynamics import (
    h_dot_kernel,
    omega_dot_kernel,
    plant_rhs_kernel,
    sigma_dot_kernel,
)
from zpm_models.environment import (
    EnvironmentModel,
    aero_torque_kernel,
    disturbance_kernel,
    drag_force_kernel,
    environment_rate_kernel,
    environment_torques_kernel,
    gravity_gradient_kernel,
    relative_wind_kernel,
)
from zpm_models.frames import dcm_OI_rows
from zpm_models.mission import paper_mission
from zpm_models.mrp import T_inverse_times, T_times, dcm_rows, short_set_kernel
from zpm_models.pytrace import Recorder, compile_kernel
from zpm_models.vec3 import rows

M = paper_mission()
ENV = EnvironmentModel.from_mission(M, v_d_B=np.array([1.5, -1.0, 0.5])).params
J = rows(np.array(M.inertia_B))
J_INV = rows(np.linalg.inv(np.array(M.inertia_B)))
HMAX, HDMAX = M.cmg.h_max, M.cmg.hdot_max
E_H = (0.6, 0.0, 0.8)  # unit vector


def _flat(x: Any) -> list[Any]:
    if isinstance(x, tuple | list):
        return [y for item in x for y in _flat(item)]
    return [x]


def _unflat(template: Any, it: Any) -> Any:
    if isinstance(template, tuple | list):
        items = [_unflat(t, it) for t in template]
        return type(template)(*items) if hasattr(template, "_fields") else tuple(items)
    return next(it)


def _num(x: Any) -> float:
    return float(x) if not isinstance(x, complex) else x


# name -> (kernel on the varying arguments, fixed keyword arguments, points)
Kernel = Callable[..., Any]


def _limit(e, h):
    return limit_h_dot(e, h, HMAX, HDMAX)


def _limit_forced(e, h):
    return limit_h_dot(e, h, HMAX, HDMAX, on_envelope=True)


def _limit_sliding(e, h):
    return limit_h_dot(e, h, HMAX, HDMAX, on_envelope=True, sliding=True)


def _cmg(u, h, w):
    return limit_cmg_kernel(u, h, w, HMAX, HDMAX)


def _env_parts(s, t):
    return environment_torques_kernel(dcm_rows(s), t, ENV)


def _env_rate(s, w, t):
    return environment_rate_kernel(dcm_rows(s), w, t, ENV)


def _dgcmg(p, d, u, w):
    return command_kernel(p, list(d), u, w)


def _dgcmg_envelope(p, d, u, w):
    return command_kernel(p, list(d), u, w, on_envelope=True)


DG = DGCMGArray()
DG_P = DG.kernel_params()  # the axes and limits are arguments too (C generation)
_E = np.array(E_H)
_DG_KICK = np.array([1.0, -1.0, 0.5, 0.3, -0.2, 0.4, -0.6, 0.1])
dg_free = tuple(DG.default_angles().tolist())  # m = 4.26
dg_sat = tuple((DG.saturation_angles(_E) + 0.05 * _DG_KICK).tolist())  # gimbal-rate limited
dg_int = tuple((DG.internal_singular_angles(_E) + 0.02 * _DG_KICK).tolist())  # m = 0.07


s1, s2 = (0.1, -0.2, 0.3), (0.5, 0.6, -0.7)  # inside and outside the short set
w1 = (1e-3, -1.1e-3, 2e-4)
on = tuple(1.001 * HMAX * x for x in E_H)  # on the envelope (a margin for the differences)
inner = tuple(0.5 * HMAX * x for x in E_H)
out_e = (200.0, -30.0, 100.0)  # radial part > 0 on `on`
in_e = (-100.0, 50.0, -60.0)  # radial part < 0 on `on`
small_e = (20.0, -10.0, 5.0)

CASES: dict[str, tuple[Kernel, list[tuple[Any, ...]]]] = {
    "dcm_rows": (dcm_rows, [(s1,), (s2,)]),
    "T_times": (T_times, [(s1, w1), (s2, w1)]),
    "T_inverse_times": (T_inverse_times, [(s1, w1), (s2, w1)]),
    "short_set_kernel": (short_set_kernel, [(s1,), (s2,)]),
    "dcm_OI_rows": (lambda t: dcm_OI_rows(t, M.orbit_rate, 10.0), [(1234.5,), (4321.0,)]),
    "sigma_dot_kernel": (lambda s, w: sigma_dot_kernel(s, w, M.orbit_rate),
                         [(s1, w1), (s2, w1)]),
    "omega_dot_kernel": (lambda w, tau, u: omega_dot_kernel(w, J, J_INV, tau, u),
                         [(w1, (1.0, -2.0, 0.5), (30.0, 10.0, -5.0))]),
    "h_dot_kernel": (h_dot_kernel, [(inner, w1, (30.0, 10.0, -5.0))]),
    "plant_rhs_kernel": (lambda s, H, h, tau: plant_rhs_kernel(s, H, h, tau, J_INV,
                                                               M.orbit_rate),
                         [(s1, (1e4, -2e4, 5e3), inner, (1.0, -2.0, 0.5))]),
    "gravity_gradient_kernel": (lambda s: gravity_gradient_kernel(dcm_rows(s), M.orbit_rate, J),
                                [(s1,), (s2,)]),
    "relative_wind_kernel": (lambda t: relative_wind_kernel(t, ENV), [(100.0,), (3000.0,)]),
    "drag_force_kernel": (lambda s, t: drag_force_kernel(dcm_rows(s), t, ENV),
                          [(s1, 100.0), (s2, 3000.0)]),
    "aero_torque_kernel": (lambda s, t: aero_torque_kernel(dcm_rows(s), t, ENV),
                           [(s1, 100.0), (s2, 3000.0)]),
    "disturbance_kernel": (lambda t: disturbance_kernel(t, ENV), [(700.0,), (4500.0,)]),
    "environment_torques_kernel": (_env_parts, [(s1, 100.0), (s2, 3000.0)]),
    "environment_rate_kernel": (_env_rate, [(s1, w1, 100.0), (s2, w1, 3000.0)]),
    # every branch of the limiter: free, rate limit, envelope out / in, both, sliding
    "limit_h_dot": (_limit, [(small_e, inner), (out_e, inner), (out_e, on), (in_e, on),
                             (tuple(5 * x for x in out_e), on), (small_e, on)]),
    "limit_h_dot forced": (_limit_forced, [(small_e, inner), (out_e, on), (in_e, on)]),
    "limit_h_dot sliding": (_limit_sliding, [(out_e, on), (in_e, on), (small_e, inner)]),
    # DGCMG steering: free, Eq. 6 rate limit, gimbal-rate limit, near-internal singularity
    "dgcmg command_kernel": (_dgcmg, [(DG_P, dg_free, (30.0, 10.0, -5.0), w1),
                                      (DG_P, dg_free, (900.0, -300.0, 400.0), w1),
                                      (DG_P, dg_sat, out_e, w1),
                                      (DG_P, dg_int, (30.0, 10.0, -5.0), w1)]),
    "dgcmg command_kernel on envelope": (_dgcmg_envelope, [(DG_P, dg_sat, out_e, w1),
                                                           (DG_P, dg_sat, in_e, w1)]),
    "dgcmg momentum_kernel": (lambda p, d: momentum_kernel(p, list(d)),
                              [(DG_P, dg_free), (DG_P, dg_sat)]),
    "limit_cmg_kernel": (_cmg, [(small_e, inner, w1), (out_e, on, w1), (in_e, on, w1),
                                ((900.0, 0.0, 0.0), inner, w1)]),
}


def _trace(f: Kernel, args: tuple[Any, ...]) -> tuple[ca.Function, Any]:
    n = len(_flat(args))
    x = ca.SX.sym("x", n)
    sym_args = _unflat(args, iter([x[i] for i in range(n)]))
    out = _flat(f(*sym_args))
    y = ca.vertcat(*[ca.SX(o) if not isinstance(o, ca.SX) else o for o in out])
    v = ca.SX.sym("v", n)
    return ca.Function("f", [x, v], [y, ca.jtimes(y, x, v)]), len(out)


@pytest.mark.parametrize("name", list(CASES))
def test_kernel_on_float_complex_and_casadi(name):
    hstep = 1e-4  # central differences
    f, points = CASES[name]
    fun, _ = _trace(f, points[0])  # one trace for all points
    rng = np.random.default_rng(7)
    for args in points:
        xf = _flat(args)
        ref = [float(o) for o in _flat(f(*args))]
        assert all(math.isfinite(r) for r in ref)
        # complex with zero imaginary part: the float result
        zc = [_num(o) for o in _flat(f(*_unflat(args, iter(complex(x, 0.0) for x in xf))))]
        np.testing.assert_allclose(np.real(zc), ref, rtol=1e-15, atol=1e-300, err_msg=name)
        # the CasADi trace, evaluated here
        v = rng.normal(size=len(xf)) * np.maximum(np.abs(xf), 1.0) * 1e-3
        y, jv = (np.array(a).ravel() for a in fun(xf, v))
        np.testing.assert_allclose(y, ref, rtol=1e-13, atol=1e-13 * max(map(abs, ref)),
                                   err_msg=name)
        # complex step == CasADi AD == central difference along v
        e = 1e-20
        cs = [_num(o) for o in _flat(f(*_unflat(args, iter(complex(x, e * d)
                                                         for x, d in zip(xf, v, strict=True)))))]
        d_cs = np.imag(np.array(cs, dtype=complex)) / e
        scale = max(np.abs(jv).max(), 1e-300)
        np.testing.assert_allclose(d_cs, jv, rtol=1e-9, atol=1e-12 * scale, err_msg=name)
        def at(k: float, xf=xf, v=v, args=args) -> np.ndarray:
            pts = iter(x + k * hstep * d for x, d in zip(xf, v, strict=True))
            return np.array([float(o) for o in _flat(f(*_unflat(args, pts)))])

        np.testing.assert_allclose((at(1.0) - at(-1.0)) / (2 * hstep), jv, rtol=1e-4,
                                   atol=1e-6 * scale, err_msg=name)


@pytest.mark.parametrize("name", list(CASES))
def test_kernel_on_numpy_arrays_equals_floats_point_by_point(name):
    """One call on arrays (a component per argument, a column per point, points on both
    sides of the branches) gives each point's float result: elementary dispatches to numpy
    and if_else to numpy.where."""
    f, points = CASES[name]
    cols = np.array([_flat(a) for a in points], dtype=float).T
    out = _flat(f(*_unflat(points[0], iter(cols))))
    ref = np.array([[float(o) for o in _flat(f(*a))] for a in points]).T
    assert len(out) == len(ref)
    for o, r in zip(out, ref, strict=True):
        np.testing.assert_allclose(np.broadcast_to(o, r.shape), r, rtol=2e-16,
                                   atol=1e-300, err_msg=name)


def test_limiter_branches_follow_the_point_in_one_trace():
    """One trace of limit_h_dot reproduces each branch's closed form: free, rate limited,
    outward part removed on the envelope, inward command passed."""
    fun, _ = _trace(_limit, (small_e, on))
    for e_cmd, h in [(small_e, inner), (out_e, inner), (out_e, on), (in_e, on)]:
        y = np.array(fun(_flat((e_cmd, h)), np.zeros(6))[0]).ravel()
        e = np.array(e_cmd)
        hv = np.array(h)
        if np.linalg.norm(hv) >= HMAX and e @ hv > 0:
            e = e - (e @ hv) / (hv @ hv) * hv
        if np.linalg.norm(e) > HDMAX:
            e = e * HDMAX / np.linalg.norm(e)
        np.testing.assert_allclose(y[:3], e, rtol=1e-13)
        assert bool(y[3]) == (np.linalg.norm(hv) >= HMAX and np.array(e_cmd) @ hv > 0)


def test_float_kernels_need_no_casadi_import():
    """The FMU hot path stays on math: a float evaluation never returns a CasADi type."""
    for name, (f, points) in CASES.items():
        for o in _flat(f(*points[0])):
            assert not el.is_symbolic(o), name


@pytest.mark.parametrize("s", [s1, s2])
@pytest.mark.parametrize("t", [100.0, 2500.0, 5100.0])
def test_environment_rate_is_the_complex_step_derivative_along_the_motion(s, t):
    """environment_rate_kernel = Im tau(sigma + i e sigma_dot, t + i e) / e: the exact
    derivative of the torque kernels along sigma_dot = T (omega - omega_o) (Eq. 2)."""
    e = 1e-20
    sd = sigma_dot_kernel(s, w1, M.orbit_rate)
    sc = tuple(complex(a, e * b) for a, b in zip(s, sd, strict=True))
    parts = environment_torques_kernel(dcm_rows(sc), complex(t, e), ENV)
    d_cs = np.imag(np.sum(np.array(parts), axis=0)) / e
    rate = environment_rate_kernel(dcm_rows(s), w1, t, ENV)
    np.testing.assert_allclose(rate, d_cs, rtol=1e-12, atol=1e-15 * np.abs(d_cs).max())


@pytest.mark.parametrize("x", [(3.0, 4.0, 12.0), (1e155, -2e155, 2e155), (1e-160, 0.0, 0.0),
                               (0.0, 0.0, 0.0)])
def test_norm3_neither_overflows_nor_underflows(x):
    expect = math.sqrt(sum((a / max(map(abs, x)) if any(x) else 0.0) ** 2 for a in x))
    expect *= max(map(abs, x))
    assert el.norm3(*x) == pytest.approx(expect, rel=1e-15)
    if x == (3.0, 4.0, 12.0):
        assert el.norm3(*x) == 13.0


def test_elementary_functions_dispatch_on_type():
    z = complex(0.3, 1e-20)
    for f, g in [(el.sqrt, math.sqrt), (el.sin, math.sin), (el.cos, math.cos),
                 (el.exp, math.exp)]:
        assert f(0.3) == g(0.3)
        assert isinstance(f(z), complex)
        d = (g(0.3 + 1e-7) - g(0.3 - 1e-7)) / 2e-7
        assert f(z).imag / 1e-20 == pytest.approx(d, rel=1e-7)
        assert el.is_symbolic(f(ca.SX.sym("x")))
    a = el.atan2(complex(0.4, 1e-20), complex(-0.3, 0.0))
    assert a.real == math.atan2(0.4, -0.3)
    assert a.imag / 1e-20 == pytest.approx(-0.3 / 0.25, rel=1e-12)
    assert el.fabs(complex(-2.0, 1.0)) == complex(2.0, -1.0)
    assert el.if_else(True, (1.0, 2.0), (3.0, 4.0)) == (1.0, 2.0)
    x = ca.SX.sym("x")
    sel = ca.Function("s", [x], [el.if_else(el.gt(x, 0.0), x, -x)])
    assert float(sel(-3.0)) == 3.0 and float(sel(2.0)) == 2.0


# ---------------------------------------------------------------- traced to straight-line code
def _jitter(args: tuple[Any, ...], rng: np.random.Generator) -> tuple[Any, ...]:
    """``args`` with every number scaled by 1 + 1e-3 N(0, 1): nearby points on both sides."""
    return _unflat(args, iter(x * (1.0 + 1e-3 * rng.normal()) for x in _flat(args)))


@pytest.mark.parametrize("name", list(CASES))
def test_traced_kernel_is_bit_identical_to_its_float_evaluation(name):
    """compile_kernel (the FMUs' hot path): one trace, run at every point and near it, gives
    the float kernel's results bit for bit, through every branch."""
    f, points = CASES[name]
    n = len(_flat(points[0]))
    g = compile_kernel(lambda *x: f(*_unflat(points[0], iter(x))), n, "k")
    assert "(" in g.source  # single-use values were written into their users
    rng = np.random.default_rng(3)
    for args in points:
        for a in (args, *(_jitter(args, rng) for _ in range(30))):
            ref = tuple(_flat(f(*a)))
            assert g(*_flat(a)) == ref, name


def test_traced_kernel_keeps_norm3_safe_for_huge_and_tiny_vectors():
    g = compile_kernel(lambda x, y, z: el.norm3(x, y, z) * 1.0, 3, "n")
    for x in [(3.0, 4.0, 12.0), (1e155, -2e155, 2e155), (1e-160, 0.0, 0.0)]:
        assert g(*x) == (el.norm3(*x) * 1.0,)


def test_traced_values_refuse_a_python_branch():
    rec = Recorder()
    with pytest.raises(TypeError, match="if_else"):
        bool(rec.var("x") > 0.0)


def test_rk4_program_is_the_float_rk4_bit_for_bit():
    """The generated sub-step loop (plant-like stage, a mode and an after map with a flag)
    equals _rk4_substep run on floats with the same mode and map."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "fmus" / "_common" / "fmu_common.py"
    spec = importlib.util.spec_from_file_location("fmu_common_for_test", path)
    fc = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fc)

    def stage(y, c, P, m):
        tau = (P[0] + P[1] * c, P[2], -P[0] * c)
        sd, Hd, _ = plant_rhs_kernel(y[0:3], y[3:6], (1.0, -2.0, 3.0), tau, J_INV,
                                     P[3] * 2.0 if m else P[3])
        return sd + Hd

    def mode(y, P):
        return y[0] * y[0] > P[4]

    def after(y, P):
        s, switched = short_set_kernel(y[0:3])
        return (*s, *y[3:6]), switched

    loop = fc.rk4_program(stage, 6, 5, mode=mode, after=after)
    rng = np.random.default_rng(11)
    seen = set()
    for _ in range(40):
        y = tuple(rng.uniform(-0.9, 0.9, 3).tolist() + rng.normal(0, 3e4, 3).tolist())
        P = (rng.normal(0, 2.0), rng.normal(0, 0.1), 0.3, M.orbit_rate, rng.uniform(0, 0.5))
        h, dt_max = rng.uniform(0.5, 40.0), rng.uniform(0.5, 10.0)
        got, count = fc.ZpmSlave.rk4_traced(loop, y, P, h, dt_max)
        nsub, dt, half, w = fc._substeps(h, dt_max)
        ref, n_switch = y, 0
        for j in range(nsub):
            m = mode(ref, P)
            seen.add(("mode", m))
            ref = fc._rk4_substep(lambda yy, c, mm, P=P: stage(yy, c, P, mm), ref, j * dt, half,
                                  dt, w, m)
            ref, sw = after(ref, P)
            n_switch += sw
        assert got == list(ref) and count == n_switch
        seen.add(("switched", n_switch > 0))
    assert len(seen) == 4  # both modes, sub-steps with and without the shadow switch
