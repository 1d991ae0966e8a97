"""What the C FMUs compute, traced as CasADi Functions on the zpm_models kernels.

Every C FMU runs the same life cycle in the shared shell ``fmus/_cshell/zpm_cshell.c``, over
a vector ``v`` of all its variables (by value reference; Booleans and Integers as doubles)
and an internal state ``x``. Six Functions, all of the arguments ``(x, v, t, h, c, dt,
seg)``, are generated:

* ``init``: ``x`` at exitInitializationMode (and for the initialization-mode preview);
* ``pre``: ``x`` at the start of a doStep of size ``h``;
* ``sub``: one RK4 sub-step ``[c, c + dt]`` of the step (the shell splits the step into
  ``ceil(h / max_internal_step)`` equal sub-steps as ``ZpmSlave.rk4`` does);
* ``post``: ``x`` after the sub-steps;
* ``out``: the output values (in value-reference order) at time ``t``, ``h`` the step just
  taken (0 at initialization). A ``feedthrough`` model (no state) has them recomputed from
  the current inputs on demand; the others at initialization and after every step, as the
  Python FMUs do;
* ``chk``: at exitInitializationMode, on ``x`` from ``init``, 1 for each parameter check
  that refuses (:mod:`cosim.cgen.checks` and the model's own, :meth:`CModel.trace_all`).

``seg`` carries what the shell looked up in a resource (the guidance's nominal segment).

The physics is the kernels' (Eq. 2-8, 33, 5-6, 13-30; the DGCMG's steering of
``zpm_models.dgcmg``): the code here only wires FMU
variables to kernel arguments, ramps the inputs over a step as the Python FMUs do, and
writes the RK4 stages once, symbolically (:func:`rk4_substep`).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import casadi as ca

from zpm_models.cmg import envelope_radius, limit_cmg_kernel, limit_h_dot
from zpm_models.dynamics import plant_rhs_kernel
from zpm_models.elementary import ge, gt, if_else, is_symbolic, logic_and, norm3
from zpm_models.environment import (
    EnvironmentModel,
    EnvParams,
    environment_rate_kernel,
    environment_torques_kernel,
)
from zpm_models.frames import dcm_OI_rows
from zpm_models.interfaces import CMG, DGCMG, ENVIRONMENT, GUIDANCE, PLANT, Interface
from zpm_models.mrp import dcm_rows, short_set_kernel
from zpm_models.vec3 import add, cross, mtv, mv, sub

from .checks import Check, interface_checks

__all__ = ["ARGS", "CModel", "Symbols", "rk4_substep"]

ARGS = ("x", "v", "t", "h", "c", "dt", "seg")
PHASES = ("init", "pre", "sub", "post", "out")


class Symbols:
    """The symbolic arguments of one model's Functions, with the FMU variables by name."""

    def __init__(self, interface: Interface, n_x: int, n_seg: int) -> None:
        self.interface = interface
        names = [n for var in interface for n in var.names()]
        self.index = {n: i for i, n in enumerate(names)}
        self.x = ca.SX.sym("x", max(n_x, 1))
        self.v = ca.SX.sym("v", len(names))
        self.t, self.h, self.c, self.dt = (ca.SX.sym(a) for a in ("t", "h", "c", "dt"))
        self.seg = ca.SX.sym("seg", max(n_seg, 1))
        self._vars = interface.by_name()

    def __call__(self, name: str) -> Any:
        """Variable ``name``: a scalar, a 3-tuple (vec3) or three rows (sym3)."""
        var = self._vars[name]
        vals = [self.v[self.index[n]] for n in var.names()]
        if var.shape == "scalar":
            return vals[0]
        if var.shape == "sym3":
            return tuple(tuple(r) for r in var.value(vals))
        return tuple(vals)

    def xs(self, lo: int, n: int = 3) -> tuple[Any, ...]:
        """``x[lo:lo + n]`` as a tuple of scalars."""
        return tuple(self.x[k] for k in range(lo, lo + n))

    def flag(self, name: str) -> Any:
        """A Boolean or Integer variable as a symbolic condition ``!= 0``."""
        return self(name) != 0


def rk4_substep(f: Callable[[list[Any], Any, Any], list[Any]], y: list[Any], c: Any, dt: Any,
                m: Any = None) -> list[Any]:
    """One classical RK4 step of ``y' = f(y, c, m)`` from ``c`` over ``dt``: the arithmetic
    of ``ZpmSlave.rk4`` (``fmus/_common/fmu_common.py``), once, for the generated C."""
    half, w = 0.5 * dt, dt / 6.0
    a = f(y, c, m)
    b = f([yj + half * aj for yj, aj in zip(y, a, strict=True)], c + half, m)
    cc = f([yj + half * bj for yj, bj in zip(y, b, strict=True)], c + half, m)
    d = f([yj + dt * cj for yj, cj in zip(y, cc, strict=True)], c + dt, m)
    return [yj + w * (aj + 2.0 * (bj + cj) + dj)
            for yj, aj, bj, cj, dj in zip(y, a, b, cc, d, strict=True)]


def _sym_inverse(J: Any) -> tuple[Any, ...]:
    """Upper triangle of ``J^-1`` (J symmetric rows)."""
    Ji = ca.inv(ca.SX(ca.vertcat(*[ca.horzcat(*r) for r in J])))
    return Ji[0, 0], Ji[0, 1], Ji[0, 2], Ji[1, 1], Ji[1, 2], Ji[2, 2]


def _rows_of_upper(a: tuple[Any, ...]) -> tuple[tuple[Any, ...], ...]:
    a11, a12, a13, a22, a23, a33 = a
    return (a11, a12, a13), (a12, a22, a23), (a13, a23, a33)


def _positive(h: Any) -> Any:
    """``h`` where it is > 0, else 1 (a denominator guarded for the h = 0 of initialization)."""
    return if_else(gt(h, 0.0), h, 1.0)


# ---------------------------------------------------------------------- ZpmPlant
def _plant(s: Symbols) -> dict[str, Any]:
    """ZpmPlant (fmus/zpm_plant): ``x = [sigma_BO, H_B, started, J^-1 upper]``."""
    J, n, t0 = s("J_B"), s("orbit_rate"), s("t0")
    w0, hc_in = s("omega0_BI_B"), s("h_cmg_B")
    Ji_upper = s.xs(7, 6)
    Ji = _rows_of_upper(Ji_upper)
    sig, H = s.xs(0), s.xs(3)
    H_start = add(mv(J, w0), hc_in)  # H_B(t_start) = J omega0 + h_cmg_B (Eq. 7)
    init = [*short_set_kernel(s("sigma0_BO"))[0], *H_start, 0.0, *_sym_inverse(J)]
    started = s.x[6] != 0
    pre = [*sig, *if_else(started, H, H_start), 1.0, *Ji_upper]

    h = s.h
    hd, tau, taud = s("h_cmg_dot_B"), s("tau_env_B"), s("tau_env_dot_B")
    quad = s.flag("quadratic_cmg_ramp")
    b = if_else(quad, s("h_cmg_dot_start_B"), hd)
    g = if_else(quad, tuple((hd[k] - b[k]) / _positive(h) for k in range(3)), (0.0,) * 3)

    def ramp(x0: Any, r: Any, q: Any, c: Any) -> tuple[Any, ...]:
        return tuple(x0[k] + (r[k] + q[k] * c) * c for k in range(3))

    def f(y: list[Any], c: Any, _: Any) -> list[Any]:
        sd, Hd, _w = plant_rhs_kernel(tuple(y[0:3]), tuple(y[3:6]), ramp(hc_in, b, g, c),
                                      ramp(tau, taud, (0.0,) * 3, c), Ji, n)
        return [*sd, *Hd]

    y = rk4_substep(f, [*sig, *H], s.c, s.dt)
    sub_x = [*short_set_kernel(tuple(y[0:3]))[0], *y[3:6], s.x[6], *Ji_upper]

    # outputs at the communication point: the ramps' ends (at initialization: the inputs)
    stepped = gt(h, 0.0)
    hc = ramp(hc_in, hd, (0.0,) * 3, h)
    hd_end = if_else(stepped, tuple(b[k] + 2.0 * g[k] * h for k in range(3)), hd)
    tau_end = ramp(tau, taud, (0.0,) * 3, h)
    w = mv(Ji, sub(H, hc))
    H_O = mtv(dcm_rows(sig), H)  # Eq. 8
    out = {"sigma_BO": sig, "omega_BI_B": w,
           "omega_dot_BI_B": mv(Ji, sub(sub(tau_end, cross(w, H)), hd_end)),
           "H_B": H, "H_O": H_O, "H_I": mtv(dcm_OI_rows(s.t, n, t0), H_O),
           "h_cmg_used_B": hc}
    return {"init": init, "pre": pre, "sub": sub_x, "post": list(s.x.elements()), "out": out}


# ---------------------------------------------------------------------- ZpmEnvironment
def _environment(s: Symbols) -> dict[str, Any]:
    """ZpmEnvironment (fmus/zpm_environment): stateless, direct feedthrough."""
    n = s("orbit_rate")
    p = EnvParams(n, s("J_B"), 0.5 * s("density") * s("drag_coefficient") * s("area"),
                  s("r_cp_B"), (s("earth_mu") / (n * n)) ** (1.0 / 3.0),
                  if_else(s.flag("rotating_atmosphere"), s("earth_rate"), 0.0),
                  ca.cos(s("inclination")), ca.sin(s("inclination")), s("arg_latitude0"),
                  s("t0"), s("tf"), s("v_d_B"))
    C = dcm_rows(s("sigma_BO"))
    gg, aero, dist = environment_torques_kernel(C, s.t, p)
    mod = add(gg, aero)
    out = {"tau_env_B": add(mod, dist), "tau_gg_B": gg, "tau_aero_B": aero,
           "tau_dist_B": dist, "tau_modelled_B": mod,
           "tau_env_dot_B": environment_rate_kernel(C, s("omega_BI_B"), s.t, p)}
    keep = list(s.x.elements())
    return {"init": keep, "pre": keep, "sub": keep, "post": keep, "out": out}


# ---------------------------------------------------------------------- ZpmCmg
def _cmg(s: Symbols) -> dict[str, Any]:
    """ZpmCmg (fmus/zpm_cmg): ``x = [h_cmg_B, h_cmg_B at the step start, prev (have, h,
    u_cmd_dot_B, omega_dot_BI_B), half curvatures (6)]``; the extrapolation of
    ``fmus/_common/cmg_interface.py`` (``input_curvature``), its formula traced."""
    from fmus_cmg_interface import input_curvature

    hmax, hdmax = s("h_max"), s("hdot_max")
    hx, h_old = s.xs(0), s.xs(3)
    have_prev, h_prev, prev_rates = s.x[6], s.x[7], s.xs(8, 6)
    curv = s.xs(14, 6)
    u, ud, w, wd = s("u_cmd_B"), s("u_cmd_dot_B"), s("omega_BI_B"), s("omega_dot_BI_B")
    rates = (*ud, *wd)
    init = [*s("h0_cmg_B"), *s("h0_cmg_B"), 0.0, 0.0, *(0.0,) * 6, *(0.0,) * 6]
    second = logic_and(s("extrapolation_order") == 2, have_prev != 0)
    q = if_else(second, tuple(input_curvature(rates, [h_prev, *prev_rates], 2)), (0.0,) * 6)
    pre = [*hx, *hx, have_prev, h_prev, *prev_rates, *q]

    def at(c: Any) -> tuple[tuple[Any, ...], tuple[Any, ...]]:
        cc = c * c
        return (tuple(u[k] + ud[k] * c + curv[k] * cc for k in range(3)),
                tuple(w[k] + wd[k] * c + curv[3 + k] * cc for k in range(3)))

    def f(x: list[Any], c: Any, sat: Any) -> list[Any]:
        uc, wc = at(c)
        xt = tuple(x)
        return list(limit_h_dot(sub(uc, cross(wc, xt)), xt, hmax, hdmax, sat)[0])

    sat = ge(hx[0] * hx[0] + hx[1] * hx[1] + hx[2] * hx[2], envelope_radius(hmax) ** 2)
    y = rk4_substep(f, list(hx), s.c, s.dt, sat)
    hn = norm3(*y)
    outside = gt(hn, hmax)
    y = if_else(outside, tuple(y[k] * (hmax / if_else(outside, hn, 1.0)) for k in range(3)),
                tuple(y))
    sub_x = [*y, *s.xs(3, 17)]
    post = [*hx, *h_old, 1.0, s.h, *rates, *curv]

    uc, wc = at(s.h)
    u_B, h_dot, env, rate = limit_cmg_kernel(uc, hx, wc, envelope_radius(hmax), hdmax)
    stepped = gt(s.h, 0.0)
    out = {"h_cmg_B": hx, "h_cmg_dot_B": h_dot,
           "h_cmg_dot_mean_B": if_else(stepped, tuple((hx[k] - h_old[k]) / _positive(s.h)
                                                      for k in range(3)), (0.0,) * 3),
           "u_B": u_B, "envelope_active": if_else(env, 1.0, 0.0),
           "rate_active": if_else(rate, 1.0, 0.0), "h_cmg_norm": norm3(*hx)}
    return {"init": init, "pre": pre, "sub": sub_x, "post": post, "out": out}


# ---------------------------------------------------------------------- ZpmDgcmg
def _dgcmg(s: Symbols) -> dict[str, Any]:
    """ZpmDgcmg (fmus/zpm_dgcmg): ``x = [delta (8), have_prev, h_prev, prev (u_cmd_dot_B,
    omega_dot_BI_B), half curvatures (6), h_cmg_B at the step start (3), Newton failed]``;
    the initial angles by the Newton iterations of ``DGCMGArray.gimbal_angles_for``
    (unrolled), the gimbal rates by ``command_kernel``, the angles wrapped after each step."""
    from fmus_cmg_interface import input_curvature

    from zpm_models.dgcmg import (
        DGCMGArray,
        command_kernel,
        gimbal_angles_kernel,
        momentum_kernel,
        wrap_angle,
    )

    geo = DGCMGArray()  # the FMU's outer axes (the defaults), numbers in the code
    hmax, hw = s("h_max"), s("h_wheel")
    p = (*geo.axis_params(), hw, s("gimbal_rate_max"), s("sr_lambda0"), s("sr_mu"), hmax,
         s("hdot_max"))
    d = s.xs(0, 8)
    have_prev, h_prev, prev_rates = s.x[8], s.x[9], s.xs(10, 6)
    curv, h_old, failed = s.xs(16, 6), s.xs(22, 3), s.x[25]
    u, ud, w, wd = s("u_cmd_B"), s("u_cmd_dot_B"), s("omega_BI_B"), s("omega_dot_BI_B")
    rates = (*ud, *wd)
    h0 = s("h0_cmg_B")
    d0, ok, _ = gimbal_angles_kernel(p, h0, geo.default_angles().tolist())
    init = [*d0, 0.0, 0.0, *(0.0,) * 6, *(0.0,) * 6, *(0.0,) * 3, if_else(ok, 0.0, 1.0)]
    second = logic_and(s("extrapolation_order") == 2, have_prev != 0)
    q = if_else(second, tuple(input_curvature(rates, [h_prev, *prev_rates], 2)), (0.0,) * 6)
    pre = [*d, have_prev, h_prev, *prev_rates, *q, *momentum_kernel(p, list(d)), failed]

    def at(c: Any, k: tuple[Any, ...]) -> tuple[tuple[Any, ...], tuple[Any, ...]]:
        cc = c * c
        return (tuple(u[j] + c * ud[j] + cc * k[j] for j in range(3)),
                tuple(w[j] + c * wd[j] + cc * k[3 + j] for j in range(3)))

    def on_envelope(dd: Any) -> Any:
        h1, h2, h3 = momentum_kernel(p, list(dd))
        return ge(h1 * h1 + h2 * h2 + h3 * h3, envelope_radius(hmax) ** 2)

    def f(y: list[Any], c: Any, sat: Any) -> list[Any]:
        uc, wc = at(c, curv)
        return list(command_kernel(p, list(y), uc, wc, sat)[0])

    y = rk4_substep(f, list(d), s.c, s.dt, on_envelope(d))
    sub_x = [*y, *s.xs(8, 18)]
    post = [*(wrap_angle(a) for a in d), 1.0, s.h, *rates, *curv, *h_old, failed]

    stepped = gt(s.h, 0.0)
    uc, wc = at(s.h, tuple(if_else(stepped, c, 0.0) for c in curv))
    dd, r = command_kernel(p, list(d), uc, wc, on_envelope(d))
    h1, h2, h3, hd1, hd2, hd3, ub1, ub2, ub3, m, _lam, env, rate, grate = r
    h_now = momentum_kernel(p, list(d))
    out = {"h_cmg_B": (h1, h2, h3), "h_cmg_dot_B": (hd1, hd2, hd3),
           "h_cmg_dot_mean_B": if_else(stepped, tuple((h_now[k] - h_old[k]) / _positive(s.h)
                                                      for k in range(3)), (0.0,) * 3),
           "u_B": (ub1, ub2, ub3), "envelope_active": if_else(env, 1.0, 0.0),
           "rate_active": if_else(rate, 1.0, 0.0),
           "h_cmg_norm": ca.sqrt(h1 * h1 + h2 * h2 + h3 * h3),
           "outer_gimbal_angle": d[:4], "inner_gimbal_angle": d[4:],
           "outer_gimbal_rate": tuple(dd[:4]), "inner_gimbal_rate": tuple(dd[4:]),
           "singularity_measure": m,
           "torque_error_B": (ub1 - uc[0], ub2 - uc[1], ub3 - uc[2]),
           "gimbal_rate_active": if_else(grate, 1.0, 0.0)}
    cap = ca.fmin(hmax, 4.0 * hw)
    checks = [Check("h0_cmg_B", _norm_sq(h0) > cap * cap,
                    "its norm must be <= min(h_max, 4 h_wheel) N.m.s"),
              Check("h0_cmg_B", ca.logic_not(ok), "no gimbal angles found: the minimum-norm "
                    "Newton iterations of DGCMGArray.gimbal_angles_for did not converge")]
    return {"init": init, "pre": pre, "sub": sub_x, "post": post, "out": out,
            "checks": checks}


def _norm_sq(v: Any) -> Any:
    return v[0] * v[0] + v[1] * v[1] + v[2] * v[2]


def _traced_dgcmg(s: Symbols) -> dict[str, Any]:
    _shared_module()
    return _dgcmg(s)


def _dgcmg_sources() -> dict[str, Any]:
    from zpm_models.dgcmg import DGCMGArray
    from zpm_models.mission import paper_mission

    return {"mission": paper_mission(), "array": DGCMGArray()}


# ---------------------------------------------------------------------- ZpmGuidance
@contextlib.contextmanager
def _symbolic_isfinite() -> Any:
    """``GuidanceController.command_kernel`` refuses a non-finite command with
    ``cmath.isfinite``, which a CasADi symbol cannot answer: during the trace the check
    passes symbols (the C shell checks the generated outputs instead)."""
    import cmath
    import types

    from zpm_models import guidance

    shim = types.SimpleNamespace(isfinite=lambda x: True if is_symbolic(x)
                                 else cmath.isfinite(x))
    saved = guidance.cmath
    guidance.cmath = shim
    try:
        yield
    finally:
        guidance.cmath = saved


def _guidance(s: Symbols) -> dict[str, Any]:
    """ZpmGuidance (fmus/zpm_guidance): stateless; the nominal from the segment ``seg``;
    ``u_cmd_dot_B`` by forward AD along ``(1, sigma_dot, omega_dot, h_cmg_dot)`` where the
    Python FMU takes the complex step (``rate_kernel``)."""
    from zpm_models.dynamics import sigma_dot_kernel
    from zpm_models.guidance import GuidanceController, Strategy, coupling_matrix

    from .nominal import SegmentNominal

    nom = SegmentNominal(s.seg)
    k = nom.const
    Jm = s("J_ctrl_B")
    n = k["n"]
    env = EnvironmentModel.from_params(EnvParams(
        n, Jm, k["q"], (k["r_cp1"], k["r_cp2"], k["r_cp3"]), k["orbit_radius"],
        k["earth_rate"], k["cos_i"], k["sin_i"], k["arg_latitude0"], k["t0"], k["tf"],
        (0.0, 0.0, 0.0)))
    code = s("strategy")
    rtac = [[e for e in r] for r in coupling_matrix(Strategy.RTAC, s("k_r1"), s("k_r2"))]
    Rm = tuple(tuple(if_else(code == Strategy.RTAC.code, rtac[i][j], float(i == j))
                     for j in range(3)) for i in range(3))
    k_a = if_else(code == Strategy.TRADITIONAL.code, 0.0, s("k_a"))  # traditional: ds = 0
    ctrl = GuidanceController.from_parts(nom, env, Jm, Rm, k_a, s("omega_n"), s("zeta"),
                                         nom.offset(Jm))
    sig, w, h = s("sigma_BO"), s("omega_BI_B"), s("h_cmg_B")
    with _symbolic_isfinite():
        u, dH, adj, sample = ctrl.command_kernel(s.t, sig, w, h)
    state = ca.vertcat(s.t, *sig, *w, *h)
    rate = ca.vertcat(1.0, *sigma_dot_kernel(sig, w, n), *s("omega_dot_BI_B"),
                      *s("h_cmg_dot_B"))
    u_dot = ca.jtimes(ca.vertcat(*u), state, rate)
    ok = abs(s("orbit_rate") - n) <= 1e-12 * abs(n)  # nominal.check_orbit_rate
    keep = [0.0]
    out = {"u_cmd_B": u, "u_cmd_dot_B": tuple(u_dot[i] for i in range(3)), "delta_H_O": dH,
           "delta_sigma_BO": adj[0], "sigma_hat_BO": adj[3],
           "sigma_nominal_BO": tuple(sample.sigma_BO.tolist()),
           "h_cmg_nominal_B": tuple(sample.h_cmg_B.tolist())}
    checks = [Check("orbit_rate", ca.logic_not(ok), "disagrees with the orbit rate of the "
                    "mission of the nominal of nominal_file (1e-12 relative): plan a nominal "
                    "for this mission or set orbit_rate to the nominal's")]
    return {"init": keep, "pre": [s.x[0]], "sub": [s.x[0]], "post": [s.x[0]], "out": out,
            "checks": checks}


def _guidance_sources() -> dict[str, Any]:
    from zpm_models.guidance import Strategy
    from zpm_models.nominal import default_nominal_path, load_default_nominal

    return {"mission": load_default_nominal().mission, "strategy": Strategy,
            "default_nominal": default_nominal_path()}


def _guidance_resources(res: Any) -> list[str]:
    from zpm_models.nominal import default_nominal_path

    from .nominal import export_table

    name = default_nominal_path().name + ".seg"
    export_table(default_nominal_path(), res / name)
    return [name]


@dataclass(frozen=True)
class CModel:
    """One generated C FMU: the Python FMU folder it replaces, its identity and its trace.

    ``sources`` gives the start-value sources of :meth:`Interface.scalars` (as the Python
    FMU's ``declare`` call); ``dt_max`` names the parameter bounding the RK4 sub-steps
    (``None``: one call of ``sub`` per step); ``resources`` writes files into the FMU's
    ``resources/`` folder."""

    folder: str
    model_name: str
    guid: str
    interface: Interface
    description: str
    trace: Callable[[Symbols], dict[str, Any]]
    sources: Callable[[], dict[str, Any]]
    n_x: int
    feedthrough: bool
    dt_max: str | None = "max_internal_step"
    n_seg: int = 0
    resources: Callable[[Any], list[str]] | None = None
    defines: dict[str, str] = field(default_factory=dict)

    @property
    def prefix(self) -> str:
        return self.folder + "_"

    def functions(self) -> list[ca.Function]:
        """The Functions of the module docstring, named ``<folder>_<phase>``."""
        return self.trace_all()[0]

    def trace_all(self) -> tuple[list[ca.Function], list[Check]]:
        """The Functions ``init, pre, sub, post, out, chk`` and the checks ``chk`` evaluates
        (1 where refused; at exitInitializationMode, ``x`` the result of ``init``): the
        model's own and the mission's (:func:`cosim.cgen.checks.interface_checks`)."""
        s = Symbols(self.interface, self.n_x, self.n_seg)
        traced = self.trace(s)
        checks = [*interface_checks(self.interface, self.sources()["mission"], s),
                  *traced.get("checks", [])]
        args = [s.x, s.v, s.t, s.h, s.c, s.dt, s.seg]
        funcs = []
        for phase in PHASES:
            expr = traced[phase]
            if phase == "out":
                expr = [e for var in self.interface if var.causality == "output"
                        for e in _flat(expr[var.name])]
            funcs.append(ca.Function(self.prefix + phase, args, [ca.vertcat(*expr)],
                                     list(ARGS), [phase]))
        flags = [if_else(c.failed, 1.0, 0.0) for c in checks] or [0.0]
        funcs.append(ca.Function(self.prefix + "chk", args, [ca.vertcat(*flags)], list(ARGS),
                                 ["chk"]))
        return funcs, checks

    def output_count(self) -> int:
        return sum(len(v.names()) for v in self.interface if v.causality == "output")


def _flat(e: Any) -> list[Any]:
    return list(e) if isinstance(e, tuple | list) else [e]


def _seg_size() -> int:
    from .nominal import seg_size

    return seg_size()


def _paper_sources() -> dict[str, Any]:
    from zpm_models.mission import paper_mission

    return {"mission": paper_mission()}


def _shared_module() -> None:
    """Make ``fmus/_common/cmg_interface.py`` importable as ``fmus_cmg_interface``: the CMG
    FMUs' input extrapolation has one source, which the trace calls."""
    import importlib.util
    import sys

    from cosim.fmu_build import FMUS_DIR

    if "fmus_cmg_interface" not in sys.modules:
        spec = importlib.util.spec_from_file_location(
            "fmus_cmg_interface", FMUS_DIR / "_common" / "cmg_interface.py")
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        sys.modules["fmus_cmg_interface"] = mod


def _traced_cmg(s: Symbols) -> dict[str, Any]:
    _shared_module()
    return _cmg(s)


MODELS: dict[str, CModel] = {m.folder: m for m in (
    CModel("zpm_plant", "ZpmPlantC", "{6a1f3c52-1d7e-4b2a-9a1e-17c0f0a1b001}", PLANT,
           "ZPM space-station plant (MRP attitude sigma_BO, total momentum H_B), C generated "
           "by CasADi from zpm_models.dynamics: the interface of ZpmPlant",
           _plant, _paper_sources, n_x=13, feedthrough=False),
    CModel("zpm_environment", "ZpmEnvironmentC", "{3f3253f4-4831-44f9-bf34-ee00ebd14609}",
           ENVIRONMENT,
           "ZPM environment (gravity-gradient, aerodynamic and Eq. 33 disturbance torques, "
           "body frame, and their rate), C generated by CasADi from zpm_models.environment: "
           "the interface of ZpmEnvironment",
           _environment, _paper_sources, n_x=0, feedthrough=True, dt_max=None),
    CModel("zpm_cmg", "ZpmCmgC", "{6a1f3c52-1d7e-4b2a-9a1e-17c0f0a1b003}", CMG,
           "ZPM CMG array at momentum level (Eq. 4-6 limits), C generated by CasADi from "
           "zpm_models.cmg: the interface of ZpmCmg",
           _traced_cmg, _paper_sources, n_x=20, feedthrough=False),
    CModel("zpm_guidance", "ZpmGuidanceC", "{6a1f3c52-1d7e-4b2a-9a1e-17c0f0a1b004}", GUIDANCE,
           "ZPM robust tracking guidance (traditional, LTAC Eq. 17, RTAC Eq. 18; tracking Eq. "
           "24-30) along the nominal of nominal_file, C generated by CasADi from "
           "zpm_models.guidance: the interface of ZpmGuidance",
           _guidance, _guidance_sources, n_x=1, feedthrough=True, dt_max=None,
           n_seg=_seg_size(), resources=_guidance_resources),
    CModel("zpm_dgcmg", "ZpmDgcmgC", "{6a1f3c52-1d7e-4b2a-9a1e-17c0f0a1b005}", DGCMG,
           "ZPM CMG array of four double-gimbal CMGs with gimbal-rate limits and a "
           "singularity-robust inverse steering law, C generated by CasADi from "
           "zpm_models.dgcmg: the interface of ZpmDgcmg",
           _traced_dgcmg, _dgcmg_sources, n_x=26, feedthrough=False),
)}
