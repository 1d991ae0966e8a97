"""Momentum-optimal nominal ZPM trajectory planner (Section 4), CasADi + IPOPT.

The paper plans its nominal trajectory off-line with GPOPS; this module solves the same
optimal control problem by direct collocation and turns the solution into the nominal data
file that :mod:`zpm_models.nominal` loads.

Optimal control problem
-----------------------
States ``x = [sigma_BO, omega_BI_B, h_cmg_B]`` with Eq. 2-4 and the modelled environment
(gravity gradient + aerodynamic drag in a rotating atmosphere). The control is the CMG
momentum rate ``hdot = dh_c/dt`` of Eq. 4 (body frame), so that the torque of Eq. 3-4 is
``u = hdot + omega x h_c`` and Eq. 3 reads ``J omega_dot = tau_e - hdot - omega x (J omega + h_c)``.

* every Table 1 boundary value is a hard constraint (18 equalities);
* path constraints ``|h_c| <= h_max`` (Eq. 5) and ``|hdot| <= plan_rate_factor * hdot_max``
  (Eq. 6 tightened to 0.8 hdot_max), in square-norm form;
* objective ``min_peak`` (default): minimise an auxiliary bound ``p >= |h_c|^2`` (plus a
  small multiple of the integral so that the solution is unique): the largest CMG momentum
  margin, "the largest CMGs angular momentum redundancy" the paper asks of the
  momentum-optimal trajectory (Section 1); or ``integral``: ``int h_c^T h_c dt``; or
  ``effort``: ``int |hdot|^2 dt`` (minimum control effort, no momentum term);
* optionally a tighter momentum bound ``|h_c| <= h_limit_factor * h_max`` (a margin).

A small control regularisation ``control_weight * int |hdot|^2 dt`` (scaled units) removes
singular arcs; it is recorded in the metadata.

Discretisation: Radau IIA collocation of degree ``degree`` on a mesh clustered towards t0
and tf, where the rate limit is active. Time is normalised to ``[0, 1]``; ``omega`` is
scaled by ``n``, ``h_c`` by ``h_max`` and ``hdot`` by the planning rate limit.

Reference construction (what the guidance tracks)
-------------------------------------------------
Replaying the planned control open loop diverges, so the nominal is rebuilt from the
attitude alone:

1. sample the collocation polynomials of ``sigma`` on a dense uniform grid and fit a C2
   cubic spline through the samples, with end slopes ``sigma_dot = T(sigma)(omega - omega_o)``
   from the Table 1 values (Eq. 2);
2. ``omega~ = T^-1 sigma_dot + R_o^b [0, -n, 0]`` (inverse kinematics of Eq. 2);
3. ``H~^o`` integrated along ``sigma~`` with Eq. 8 (as Eq. 9 in the inertial frame, Gauss-
   Legendre quadrature per grid interval) from ``H~^o(t0) = R(sigma0)^T (J omega0 + h0)``;
4. ``h~_c = R_o^b H~^o - J omega~`` (Eq. 7, 13);
5. ``C = d tau_e^o / d sigma`` and its first three total time derivatives (Eq. 14-20) by
   exact CasADi Jacobians at the grid points.

Only this module and :mod:`zpm_models.casadi_model` import CasADi.
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .atomic import atomic_write_bytes
from .environment import EnvironmentModel
from .frames import dcm_OI
from .mission import MissionData, paper_mission
from .mrp import (
    T_dot,
    T_inverse,
    T_matrix,
    dcm,
    mrp_from_quat,
    principal_angle_between,
    quat_from_mrp,
)
from .nominal import content_hash

__all__ = [
    "FORMAT_VERSION",
    "OBJECTIVES",
    "InfeasibleMissionError",
    "PlanResult",
    "PlannerError",
    "PlannerSettings",
    "build_nominal_data",
    "check_mission",
    "content_hash",
    "default_data_path",
    "plan",
    "solve_ocp",
    "write_nominal_file",
]

FORMAT_VERSION = 1
DEFAULT_FILE_NAME = f"nominal_v{FORMAT_VERSION}.npz"

# Objective -> its definition as recorded in the metadata (scaled units, tau in [0, 1]).
_OBJECTIVE_DEFINITIONS = {
    "integral": "int |h_c/h_max|^2 dtau",
    "min_peak": "p >= |h_c/h_max|^2 + w int |h_c/h_max|^2 dtau",
    "effort": "int |hdot/hdot_plan|^2 dtau",
}
OBJECTIVES = tuple(_OBJECTIVE_DEFINITIONS)

# Settings added after format version 1, with their defaults: recorded in the metadata only
# when set, so that a default plan's metadata stays that of the shipped files.
_LATER_SETTINGS = {"h_limit_factor": 1.0}


class PlannerError(RuntimeError):
    """The planner failed; ``status`` is IPOPT's return status (or a short reason)."""

    def __init__(self, message: str, status: str | None = None) -> None:
        super().__init__(message)
        self.status = status


class InfeasibleMissionError(PlannerError):
    """The mission data cannot be planned: a necessary condition of the OCP is violated."""


def default_data_path() -> Path:
    """Path of the shipped nominal data file, ``src/zpm_models/data/nominal_v1.npz``."""
    return Path(__file__).resolve().parent / "data" / DEFAULT_FILE_NAME


# ---------------------------------------------------------------------------- settings
@dataclass(frozen=True)
class PlannerSettings:
    """Numerical settings of the planner; all of them are recorded in the data file.

    Parameters
    ----------
    objective:
        ``"min_peak"`` (min max |h_c|, default), ``"integral"`` (int h_c^T h_c dt) or
        ``"effort"`` (int |hdot|^2 dt; ``control_weight`` then has no role).
    n_intervals, degree:
        Collocation mesh: number of intervals between the end windows, and Radau degree.
    end_window, end_interval:
        The first and last ``end_window`` seconds are meshed uniformly with intervals of
        about ``end_interval`` seconds (the rate limit is active there).
    end_clustering:
        Mesh grading ``a`` in [0, 1): 0 is uniform; the mesh is
        ``tau = s - a sin(2 pi s) / (2 pi)`` for uniform ``s``, so that the intervals at t0
        and tf are ``(1 - a) / (1 + a)`` times those at mid-manoeuvre.
    control_weight:
        Weight of ``int |hdot / hdot_plan|^2 dtau`` (regularisation of singular arcs).
    peak_integral_weight:
        For ``min_peak``: weight of the integral objective added to the peak bound.
    tol, max_iter, max_wall_time:
        IPOPT tolerance, iteration limit and wall-clock limit [s] (a failing solve ends with
        a clear error instead of running on).
    dense_dt, dense_dt_end:
        Spacing [s] of the dense reference grid (spline knots) between and in the end
        windows.
    warm_start_intervals:
        If set, solve first on a uniform-degree mesh with this many intervals and use the
        result as the initial guess (0 or None: slerp initial guess only).
    h_limit_factor:
        Path constraint ``|h_c| <= h_limit_factor * h_max`` (Eq. 5 with a margin), in
        (0, 1]; 1 is Eq. 5 as printed.
    """

    objective: str = "min_peak"
    n_intervals: int = 60
    degree: int = 3
    end_window: float = 150.0
    end_interval: float = 1.0
    end_clustering: float = 0.9
    control_weight: float = 0.1
    peak_integral_weight: float = 1e-2
    tol: float = 1e-9
    max_iter: int = 3000
    max_wall_time: float = 600.0
    dense_dt: float = 4.0
    dense_dt_end: float = 0.5
    warm_start_intervals: int | None = None
    h_limit_factor: float = 1.0

    def __post_init__(self) -> None:
        if self.objective not in OBJECTIVES:
            raise ValueError(f"objective: must be one of {OBJECTIVES}, got {self.objective!r}")
        if int(self.n_intervals) != self.n_intervals or self.n_intervals < 4:
            raise ValueError(f"n_intervals: must be an integer >= 4, got {self.n_intervals!r}")
        if self.degree not in (2, 3, 4, 5, 6):
            raise ValueError(f"degree: must be in 2..6, got {self.degree!r}")
        if not self.end_window >= 0.0:
            raise ValueError(f"end_window: must be >= 0 s, got {self.end_window!r}")
        if not self.end_interval > 0.0:
            raise ValueError(f"end_interval: must be > 0 s, got {self.end_interval!r}")
        if not 0.0 <= self.end_clustering < 1.0:
            raise ValueError(f"end_clustering: must be in [0, 1), got {self.end_clustering!r}")
        for name in ("control_weight", "peak_integral_weight"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"{name}: must be >= 0, got {getattr(self, name)!r}")
        if not self.tol > 0.0:
            raise ValueError(f"tol: must be > 0, got {self.tol!r}")
        if not self.max_wall_time > 0.0:
            raise ValueError(f"max_wall_time: must be > 0 s, got {self.max_wall_time!r}")
        if int(self.max_iter) != self.max_iter or self.max_iter < 1:
            raise ValueError(f"max_iter: must be a positive integer, got {self.max_iter!r}")
        for name in ("dense_dt", "dense_dt_end"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name}: must be > 0 s, got {getattr(self, name)!r}")
        if not 0.0 < self.h_limit_factor <= 1.0:
            raise ValueError(f"h_limit_factor: must be in (0, 1], got {self.h_limit_factor!r}")

    def replace(self, **changes: Any) -> PlannerSettings:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict for the metadata (settings added after version 1 only when set)."""
        d = dataclasses.asdict(self)
        for name, default in _LATER_SETTINGS.items():
            if d[name] == default:
                del d[name]
        return d


def _ipopt_options(settings: PlannerSettings, verbose: bool,
                   max_wall_time: float | None = None) -> dict[str, Any]:
    """Fixed IPOPT options: deterministic (MUMPS, exact Hessian, no randomness).

    ``max_wall_time`` [s] overrides ``settings.max_wall_time`` for one call (a budget, not a
    setting of the plan: a converged solution does not depend on it)."""
    if max_wall_time is not None and not max_wall_time > 0.0:
        raise ValueError(f"max_wall_time: must be > 0 s, got {max_wall_time!r}")
    return {
        "ipopt.tol": settings.tol,
        "ipopt.constr_viol_tol": 1e-10,
        "ipopt.acceptable_iter": 0,  # never stop on the 'acceptable' criterion
        "ipopt.max_iter": int(settings.max_iter),
        "ipopt.max_wall_time": float(settings.max_wall_time if max_wall_time is None
                                     else max_wall_time),
        "ipopt.mu_strategy": "adaptive",
        "ipopt.linear_solver": "mumps",
        "ipopt.hessian_approximation": "exact",
        "ipopt.print_level": 5 if verbose else 0,
        "ipopt.sb": "yes",
        "print_time": bool(verbose),
    }


# ---------------------------------------------------------------------------- checks
def _tau_max_bound(mission: MissionData) -> float:
    """Upper bound [Nm] of |tau_gg| + |tau_aero| over every attitude and time."""
    lam = np.linalg.eigvalsh(mission.inertia_B)
    n = mission.orbit_rate
    gg = 1.5 * n**2 * (lam[-1] - lam[0])
    a = mission.aero
    r = mission.orbit_radius
    v = n * r + (a.earth_rate * r if a.rotating_atmosphere else 0.0)
    aero = float(np.linalg.norm(a.r_cp_B)) * 0.5 * a.density * a.drag_coefficient * a.area * v**2
    return gg + aero


def check_mission(mission: MissionData) -> None:
    """Necessary conditions for a feasible plan; raise :class:`InfeasibleMissionError`.

    Checks, each with a message naming the quantity:

    * boundary CMG momentum within ``h_max`` (Eq. 5);
    * ``|h_f - h_0| <= hdot_plan (tf - t0)``: the body-frame CMG momentum can only change
      at the planning rate (Eq. 6 tightened);
    * ``|H^i(tf) - H^i(t0)| <= tau_max (tf - t0)`` (Eq. 9): the total momentum can only be
      changed by the environmental torque, which is bounded;
    * the principal angle between sigma0 and sigmaf is reachable with the largest body rate
      that the momentum bound allows.
    """
    b = mission.boundary
    cmg = mission.cmg
    T = mission.duration
    rate = mission.plan_rate_factor * cmg.hdot_max
    for name in ("h0_cmg_B", "hf_cmg_B"):
        h = float(np.linalg.norm(getattr(b, name)))
        if h > cmg.h_max:
            raise InfeasibleMissionError(
                f"boundary.{name}: |h_c| = {h:.1f} Nms exceeds h_max = {cmg.h_max:g} Nms (Eq. 5)",
                "boundary_momentum")
    dh = float(np.linalg.norm(b.hf_cmg_B - b.h0_cmg_B))
    if dh > rate * T:
        raise InfeasibleMissionError(
            f"tf too short: the CMG momentum must change by {dh:.1f} Nms but the planning rate "
            f"limit {rate:g} Nm allows at most {rate * T:.1f} Nms in tf - t0 = {T:g} s "
            f"(needs tf - t0 >= {dh / rate:.1f} s)", "tf_too_short")
    J = mission.inertia_B
    n = mission.orbit_rate
    H0_O = dcm(b.sigma0_BO).T @ (J @ b.omega0_BI_B + b.h0_cmg_B)
    Hf_O = dcm(b.sigmaf_BO).T @ (J @ b.omegaf_BI_B + b.hf_cmg_B)
    H0_I = dcm_OI(mission.t0, n, mission.t0).T @ H0_O
    Hf_I = dcm_OI(mission.tf, n, mission.t0).T @ Hf_O
    dH = float(np.linalg.norm(Hf_I - H0_I))
    tau_max = _tau_max_bound(mission)
    if dH > tau_max * T:
        raise InfeasibleMissionError(
            f"tf too short (or boundary values unreachable): the total momentum must change by "
            f"|dH^i| = {dH:.0f} Nms (Eq. 9), but the environmental torque is at most "
            f"{tau_max:.1f} Nm, i.e. {tau_max * T:.0f} Nms in tf - t0 = {T:g} s "
            f"(needs tf - t0 >= {dH / tau_max:.0f} s)", "momentum_unreachable")
    lam_min = float(np.linalg.eigvalsh(J)[0])
    H0 = float(np.linalg.norm(H0_O))
    # |omega - omega_o| <= (|H0| + tau_max t + h_max) / lam_min + n, integrated over [0, T].
    reach = ((H0 + cmg.h_max) * T + 0.5 * tau_max * T**2) / lam_min + n * T
    theta = principal_angle_between(b.sigmaf_BO, b.sigma0_BO)
    if theta > reach:
        raise InfeasibleMissionError(
            f"tf too short: the rotation from sigma0 to sigmaf is {math.degrees(theta):.1f} deg "
            f"but at most {math.degrees(reach):.1f} deg can be covered in {T:g} s with "
            f"|h_c| <= h_max", "rotation_unreachable")


# ---------------------------------------------------------------------------- OCP
def _IterationCallback(nx: int, ng: int, lbg: np.ndarray, ubg: np.ndarray,
                       report: Callable[[int, float, float], None]) -> Any:
    """A CasADi iteration callback that reports (iteration, objective, max violation)."""
    import casadi as ca

    class _CB(ca.Callback):
        def __init__(self) -> None:
            ca.Callback.__init__(self)
            self.iteration = 0
            self.construct("zpm_plan_progress", {})

        def get_n_in(self) -> int:
            return ca.nlpsol_n_out()

        def get_n_out(self) -> int:
            return 1

        def get_name_in(self, i: int) -> str:
            return ca.nlpsol_out(i)

        def get_name_out(self, i: int) -> str:
            return "ret"

        def get_sparsity_in(self, i: int) -> Any:
            name = ca.nlpsol_out(i)
            if name == "f":
                return ca.Sparsity.scalar()
            if name in ("x", "lam_x"):
                return ca.Sparsity.dense(nx)
            if name in ("g", "lam_g"):
                return ca.Sparsity.dense(ng)
            return ca.Sparsity(0, 0)

        def eval(self, arg: list) -> list:
            g = np.asarray(arg[ca.nlpsol_out().index("g")]).ravel()
            viol = float(np.max(np.maximum(np.maximum(lbg - g, g - ubg), 0.0), initial=0.0))
            report(self.iteration, float(arg[ca.nlpsol_out().index("f")]), viol)
            self.iteration += 1
            return [0]

    return _CB()


@dataclass
class OCPSolution:
    """Collocation solution in SI units.

    ``t_nodes`` (K,) are all collocation nodes (mesh points and interior Radau points, in
    time order); ``x_nodes`` (K, 9) the states ``[sigma, omega, h_c]`` there; ``hdot`` (K-1, 3)
    the control at the collocation points ``t_nodes[1:]``; ``mesh`` (N+1,) the mesh times.
    """

    t_nodes: np.ndarray
    x_nodes: np.ndarray
    hdot: np.ndarray
    mesh: np.ndarray
    degree: int
    tau_colloc: np.ndarray
    status: str
    iterations: int
    objective: float
    solve_time: float
    peak_bound: float | None = None

    def interval_nodes(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Times and states of the d + 1 nodes of interval k."""
        d = self.degree
        return self.t_nodes[k * d:k * d + d + 1], self.x_nodes[k * d:k * d + d + 1]

    def evaluate(self, t: np.ndarray) -> np.ndarray:
        """States (len(t), 9) from the collocation polynomials (Lagrange interpolation)."""
        t = np.atleast_1d(np.asarray(t, float))
        k = np.clip(np.searchsorted(self.mesh, t, side="right") - 1, 0, len(self.mesh) - 2)
        out = np.empty((t.size, self.x_nodes.shape[1]))
        for kk in np.unique(k):
            sel = k == kk
            tn, xn = self.interval_nodes(int(kk))
            out[sel] = _lagrange(tn, xn, t[sel])
        return out


def _lagrange(tn: np.ndarray, xn: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Lagrange interpolation through (tn, xn) at t (barycentric-free, small degree)."""
    L = np.ones((t.size, tn.size))
    for j in range(tn.size):
        for m in range(tn.size):
            if m != j:
                L[:, j] *= (t - tn[m]) / (tn[j] - tn[m])
    return L @ xn


def _mesh(settings: PlannerSettings, duration: float) -> np.ndarray:
    """Normalised mesh in [0, 1], fine near both ends where the rate limit is active.

    Uniform intervals of about ``end_interval`` seconds over the first and last
    ``end_window`` seconds, and ``n_intervals`` intervals in between, graded by
    ``tau = s - a sin(2 pi s) / (2 pi)`` (``a = end_clustering``) so that their size grows
    smoothly away from the end windows.
    """
    W = min(settings.end_window, 0.25 * duration)
    n_end = max(math.ceil(round(W / settings.end_interval, 9)), 1) if W > 0 else 0
    s = np.linspace(0.0, 1.0, settings.n_intervals + 1)
    a = settings.end_clustering
    mid = W + (duration - 2 * W) * (s - a * np.sin(2.0 * np.pi * s) / (2.0 * np.pi))
    ends = np.linspace(0.0, W, n_end + 1)[:-1] if n_end else np.zeros(0)
    t = np.concatenate((ends, mid, (duration - ends)[::-1]))
    tau = t / duration
    tau[0], tau[-1] = 0.0, 1.0
    return tau


def _initial_guess(mission: MissionData, tau: np.ndarray) -> np.ndarray:
    """States (len(tau), 9) in SI: slerp attitude, inverse-kinematics rate, linear h_c."""
    b = mission.boundary
    q0 = quat_from_mrp(b.sigma0_BO)
    qf = quat_from_mrp(b.sigmaf_BO)
    if q0 @ qf < 0:
        qf = -qf
    ang = math.acos(min(1.0, float(q0 @ qf)))

    def slerp(s: np.ndarray) -> np.ndarray:
        if ang < 1e-9:
            return np.outer(1 - s, q0) + np.outer(s, qf)
        return (np.outer(np.sin((1 - s) * ang), q0) + np.outer(np.sin(s * ang), qf)) / math.sin(ang)

    sig = np.array([mrp_from_quat(q) for q in slerp(tau)])
    eps = 1e-6
    sig_p = np.array([mrp_from_quat(q) for q in slerp(np.minimum(tau + eps, 1.0))])
    sig_m = np.array([mrp_from_quat(q) for q in slerp(np.maximum(tau - eps, 0.0))])
    dtau = np.minimum(tau + eps, 1.0) - np.maximum(tau - eps, 0.0)
    sdot = (sig_p - sig_m) / dtau[:, None] / mission.duration
    n = mission.orbit_rate
    om = np.array([T_inverse(s) @ sd + dcm(s) @ np.array([0.0, -n, 0.0])
                   for s, sd in zip(sig, sdot, strict=True)])
    h = np.outer(1 - tau, b.h0_cmg_B) + np.outer(tau, b.hf_cmg_B)
    return np.hstack((sig, om, h))


def solve_ocp(mission: MissionData, settings: PlannerSettings | None = None, *,
              n_intervals: int = 40, uniform: bool = False,
              guess: OCPSolution | None = None, verbose: bool = False,
              on_iteration: Callable[[int, float, float], None] | None = None,
              max_wall_time: float | None = None) -> OCPSolution:
    """Solve the momentum-optimal OCP by Radau collocation with IPOPT.

    Parameters
    ----------
    mission:
        Mission data (Table 1 boundary values, limits, environment).
    settings:
        Planner settings; default :class:`PlannerSettings`.
    n_intervals, uniform:
        With ``uniform``: a uniform mesh of ``n_intervals`` intervals (warm-start solve).
    guess:
        A previous solution used as the initial guess (interpolated onto the new mesh).
    verbose:
        Show IPOPT's iteration output.
    on_iteration:
        Called after every IPOPT iteration with (iteration, objective, max constraint
        violation); used for the progress display.
    max_wall_time:
        Wall-clock budget [s] of this solve instead of ``settings.max_wall_time``.

    Raises
    ------
    PlannerError
        IPOPT did not converge; the message carries IPOPT's return status.
    """
    import casadi as ca

    from . import casadi_model as cm

    settings = settings or PlannerSettings()
    d = settings.degree
    env = EnvironmentModel.from_mission(mission)
    b = mission.boundary
    n = mission.orbit_rate
    J = np.asarray(mission.inertia_B, float)
    h_max = mission.cmg.h_max
    r_plan = mission.plan_rate_factor * mission.cmg.hdot_max
    t0, T = mission.t0, mission.duration

    mesh = np.linspace(0.0, 1.0, int(n_intervals) + 1) if uniform else _mesh(settings, T)
    N = len(mesh) - 1
    c = np.array(ca.collocation_points(d, "radau"))
    tc = np.concatenate(([0.0], c))
    # Lagrange basis derivative matrix D[r, j] = l_r'(tc[j]) and quadrature weights B[j].
    D = np.zeros((d + 1, d + 1))
    B = np.zeros(d + 1)
    for r in range(d + 1):
        p = np.poly1d([1.0])
        for m in range(d + 1):
            if m != r:
                p *= np.poly1d([1.0, -tc[m]]) / (tc[r] - tc[m])
        dp = np.polyder(p)
        for j in range(d + 1):
            D[r, j] = dp(tc[j])

    # Radau quadrature weights on the d collocation points (exact to degree 2d - 2).
    for j in range(d):
        p = np.poly1d([1.0])
        for m in range(d):
            if m != j:
                p *= np.poly1d([1.0, -c[m]]) / (c[j] - c[m])
        B[j + 1] = np.polyint(p)(1.0)

    # --- scaled dynamics: z = [sigma, omega / n, h / h_max], v = hdot / r_plan, tau in [0,1]
    zs = ca.SX.sym("z", 9)
    vs = ca.SX.sym("v", 3)
    ts = ca.SX.sym("tau")
    sig = zs[0:3]
    om = n * zs[3:6]
    hc = h_max * zs[6:9]
    hdot = r_plan * vs
    t_abs = t0 + T * ts
    tauB = cm.tau_env_B(env, sig, t_abs)
    sd = cm.sigma_dot(sig, om, n)
    wd = cm.omega_dot(om, J, tauB, hdot + ca.cross(om, hc))  # u = hdot + omega x h
    f = ca.vertcat(T * sd, T / n * wd, T / h_max * hdot)
    fun = ca.Function("f", [zs, vs, ts], [f])

    K = N * d + 1
    Z = ca.MX.sym("Z", 9, K)
    V = ca.MX.sym("V", 3, K - 1)
    peak = ca.MX.sym("p") if settings.objective == "min_peak" else None

    tau_nodes = np.concatenate(
        [mesh[k] + (mesh[k + 1] - mesh[k]) * (tc[1:] if k else tc) for k in range(N)])
    tau_colloc = tau_nodes[1:]
    hk = np.repeat(np.diff(mesh), d)  # interval length of each collocation point

    # Collocation: sum_r Z[:, k d + r] D[r, j] = h_k f(Z_kj, V_kj, tau_kj), j = 1..d, written
    # per collocation index j for all intervals at once (sparse slices, no dense matrices).
    Zc = Z[:, 1:]
    F = fun.map(K - 1)(Zc, V, ca.DM(tau_colloc).T)
    inv_h = ca.DM(np.tile(1.0 / np.diff(mesh), (9, 1)))
    g_col = []
    for j in range(1, d + 1):
        deriv = sum(float(D[r, j]) * Z[:, [k * d + r for k in range(N)]] for r in range(d + 1))
        g_col.append(ca.vec(deriv * inv_h - F[:, [k * d + j - 1 for k in range(N)]]))
    g_h = ca.sum1(Z[6:9, :] ** 2)  # |h_c / h_max|^2 at every node
    g_v = ca.sum1(V**2)  # |hdot / r_plan|^2 at every collocation point

    w_q = (hk * np.tile(B[1:], N))  # quadrature weights in tau
    J_int = ca.dot(ca.DM(w_q), ca.sum1(Zc[6:9, :] ** 2).T)
    J_ctl = settings.control_weight * ca.dot(ca.DM(w_q), g_v.T)

    g = [*g_col, g_h.T, g_v.T]
    lbg = [np.zeros(9 * (K - 1)), -np.inf * np.ones(K), -np.inf * np.ones(K - 1)]
    ubg = [np.zeros(9 * (K - 1)), np.full(K, settings.h_limit_factor**2), np.ones(K - 1)]
    xs = [ca.vec(Z), ca.vec(V)]
    if peak is not None:
        g.append((g_h - peak).T)
        lbg.append(-np.inf * np.ones(K))
        ubg.append(np.zeros(K))
        xs.append(peak)
        obj = peak + settings.peak_integral_weight * J_int + J_ctl
    elif settings.objective == "effort":
        obj = ca.dot(ca.DM(w_q), g_v.T)
    else:
        obj = J_int + J_ctl

    # --- bounds: boundary values fixed, sigma in the unit ball box, h and v boxes
    def scale(sig_: np.ndarray, om_: np.ndarray, h_: np.ndarray) -> np.ndarray:
        return np.concatenate((sig_, om_ / n, h_ / h_max))

    lbz = np.tile(np.r_[-np.ones(3), -50 * np.ones(3), -np.ones(3)][:, None], (1, K))
    ubz = -lbz
    z0 = scale(b.sigma0_BO, b.omega0_BI_B, b.h0_cmg_B)
    zf = scale(b.sigmaf_BO, b.omegaf_BI_B, b.hf_cmg_B)
    lbz[:, 0] = ubz[:, 0] = z0
    lbz[:, -1] = ubz[:, -1] = zf
    lbx = [lbz.ravel(order="F"), -np.ones(3 * (K - 1))]
    ubx = [ubz.ravel(order="F"), np.ones(3 * (K - 1))]

    # --- initial guess
    t_nodes = t0 + T * tau_nodes
    if guess is not None:
        xg = guess.evaluate(t_nodes)
        kk = np.clip(np.searchsorted(guess.t_nodes[1:], t_nodes[1:]), 0, len(guess.hdot) - 1)
        vg = guess.hdot[kk] / r_plan
    else:
        xg = _initial_guess(mission, tau_nodes)
        vg = np.tile(((b.hf_cmg_B - b.h0_cmg_B) / T / r_plan)[None, :], (K - 1, 1))
    zg = np.column_stack([scale(x[0:3], x[3:6], x[6:9]) for x in xg])
    x_init = [zg.ravel(order="F"), vg.T.ravel(order="F")]
    if peak is not None:
        lbx.append([0.0])
        ubx.append([1.0])
        x_init.append([float(np.max(np.sum(zg[6:9] ** 2, axis=0)))])

    nlp = {"x": ca.vertcat(*xs), "f": obj, "g": ca.vertcat(*g)}
    opts = _ipopt_options(settings, verbose, max_wall_time)
    lbg_all, ubg_all = np.concatenate(lbg), np.concatenate(ubg)
    callback = None
    if on_iteration is not None:
        callback = _IterationCallback(nlp["x"].numel(), nlp["g"].numel(), lbg_all, ubg_all,
                                      on_iteration)
        opts["iteration_callback"] = callback
    solver = ca.nlpsol("zpm_plan", "ipopt", nlp, opts)
    tic = time.perf_counter()
    sol = solver(x0=np.concatenate([np.ravel(a) for a in x_init]),
                 lbx=np.concatenate([np.ravel(a) for a in lbx]),
                 ubx=np.concatenate([np.ravel(a) for a in ubx]),
                 lbg=lbg_all, ubg=ubg_all)
    elapsed = time.perf_counter() - tic
    stats = solver.stats()
    status = str(stats.get("return_status", "unknown"))
    if not stats.get("success", False):
        hint = {
            "Infeasible_Problem_Detected": "the boundary values of Table 1 cannot be joined "
            "under the limits |h_c| <= h_max and |hdot| <= plan_rate_factor * hdot_max: "
            "relax cmg.h_max, cmg.hdot_max or plan_rate_factor, lengthen tf, or bring the "
            "boundary states closer",
            "Maximum_Iterations_Exceeded": "no convergence within max_iter iterations: the "
            "limits may be too tight for the maneuver (relax cmg.h_max, cmg.hdot_max, "
            "plan_rate_factor or lengthen tf), or try --intervals",
            "Maximum_WallTime_Exceeded": "no convergence within max_wall_time = "
            f"{opts['ipopt.max_wall_time']:g} s: the limits may not allow the maneuver "
            "(IPOPT is slow to prove it), or give it more time ('zpm plan --max-wall-time')",
            "Restoration_Failed": "IPOPT could not find a feasible point: the boundary "
            "states may not be joinable under the CMG limits (relax cmg.h_max, "
            "cmg.hdot_max or plan_rate_factor, or lengthen tf)",
        }.get(status, "see IPOPT's output with --verbose")
        raise PlannerError(f"trajectory planning failed: IPOPT returned {status} "
                           f"after {stats.get('iter_count', '?')} iterations ({hint})", status)
    xopt = np.asarray(sol["x"]).ravel()
    Zo = xopt[:9 * K].reshape((9, K), order="F")
    Vo = xopt[9 * K:9 * K + 3 * (K - 1)].reshape((3, K - 1), order="F")
    x_nodes = np.column_stack((Zo[0:3].T, n * Zo[3:6].T, h_max * Zo[6:9].T))
    return OCPSolution(
        t_nodes=t_nodes, x_nodes=x_nodes, hdot=r_plan * Vo.T, mesh=t0 + T * mesh, degree=d,
        tau_colloc=tau_colloc, status=status, iterations=int(stats.get("iter_count", -1)),
        objective=float(sol["f"]), solve_time=elapsed,
        peak_bound=(math.sqrt(float(xopt[-1])) * h_max if peak is not None else None))


# ---------------------------------------------------------------------------- reference
def _clamped_spline(t: np.ndarray, y: np.ndarray, d0: np.ndarray, d1: np.ndarray) -> Any:
    """The C2 cubic spline through (t, y) with end slopes d0, d1 (scipy CubicSpline)."""
    from scipy.interpolate import CubicSpline

    return CubicSpline(t, y, bc_type=((1, d0), (1, d1)))


def dense_grid(mission: MissionData, settings: PlannerSettings) -> np.ndarray:
    """Spline knots [s]: spacing ``dense_dt_end`` in the end windows, ``dense_dt`` between."""
    t0, T = mission.t0, mission.duration
    W = min(settings.end_window, 0.25 * T)

    def lin(a: float, b: float, dt: float) -> np.ndarray:
        m = max(math.ceil(round((b - a) / dt, 9)), 1)
        return a + (b - a) * np.arange(m) / m

    rel = np.concatenate((lin(0.0, W, settings.dense_dt_end), lin(W, T - W, settings.dense_dt)))
    rel = np.concatenate((rel, (T - rel)[::-1]))
    rel = np.unique(np.round(rel, 9))
    t = t0 + rel
    t[0], t[-1] = t0, mission.tf
    return t


def build_nominal_data(mission: MissionData, sol: OCPSolution, settings: PlannerSettings
                       ) -> dict[str, np.ndarray]:
    """Dense nominal data (arrays, SI) from a collocation solution; see the module doc.

    Returns arrays on the dense grid ``t`` (M,) of :func:`dense_grid`: ``sigma_BO``, ``sigma_dot``,
    ``sigma_ddot``, ``omega_BI_B``, ``h_cmg_B``, ``h_cmg_dot_B``, ``H_O``, ``H_O_dot``,
    ``tau_env_O`` (M, 3); ``C``, ``C_dot``, ``C_ddot`` (M, 3, 3); ``C_dddot_start``,
    ``C_dddot_end`` (M-1, 3, 3) (the one-sided third derivatives at the start and end of
    each grid interval: the spline's third derivative is piecewise constant); and the raw
    collocation solution ``colloc_t``, ``colloc_x``, ``colloc_hdot``, ``colloc_mesh``.
    """
    import casadi as ca

    from . import casadi_model as cm

    env = EnvironmentModel.from_mission(mission)
    fns = cm.env_torque_functions(env)
    b = mission.boundary
    n = mission.orbit_rate
    J = np.asarray(mission.inertia_B, float)
    t0 = mission.t0
    t = dense_grid(mission, settings)
    M = t.size

    # 1. C2 spline of sigma through the collocation polynomials, Table 1 end slopes (Eq. 2).
    sig_s = sol.evaluate(t)[:, 0:3]
    sig_s[0], sig_s[-1] = b.sigma0_BO, b.sigmaf_BO
    wo = np.array([0.0, -n, 0.0])
    sd0 = T_matrix(b.sigma0_BO) @ (b.omega0_BI_B - dcm(b.sigma0_BO) @ wo)
    sdf = T_matrix(b.sigmaf_BO) @ (b.omegaf_BI_B - dcm(b.sigmaf_BO) @ wo)
    cs = _clamped_spline(t, sig_s, sd0, sdf)
    sigma = cs(t)
    sigma_dot = cs(t, 1)
    sigma_ddot = cs(t, 2)
    c3 = cs.c[0]  # (M-1, 3): sigma''' / 6 on each interval

    # 2. omega from inverse kinematics of Eq. 2.
    omega = np.array([T_inverse(s) @ sd + dcm(s) @ wo
                      for s, sd in zip(sigma, sigma_dot, strict=True)])

    # 3. H^o along sigma~: Eq. 9 in the inertial frame, Gauss-Legendre per interval.
    xg, wg = np.polynomial.legendre.leggauss(6)
    tau_O_map = fns["tau_O"].map(len(xg) * (M - 1))
    dt = np.diff(t)
    tq = (t[:-1, None] + 0.5 * dt[:, None] * (xg[None, :] + 1.0)).ravel()
    tau_q = np.asarray(tau_O_map(cs(tq).T, tq[None, :])).T  # (Q, 3)
    a = -n * (tq - t0)  # [OI] is a rotation by -n (t - t0) about y
    cq, sq = np.cos(a), np.sin(a)
    # tau^i = [OI]^T tau^o
    tau_I = np.column_stack((cq * tau_q[:, 0] + sq * tau_q[:, 2], tau_q[:, 1],
                             -sq * tau_q[:, 0] + cq * tau_q[:, 2]))
    inc = (tau_I.reshape(M - 1, len(xg), 3) * wg[None, :, None]).sum(axis=1) * 0.5 * dt[:, None]
    H0_O = dcm(b.sigma0_BO).T @ (J @ b.omega0_BI_B + b.h0_cmg_B)
    H_I = H0_O[None, :] + np.vstack((np.zeros(3), np.cumsum(inc, axis=0)))  # [OI](t0) = I
    H_O = np.array([dcm_OI(tk, n, t0) @ Hk for tk, Hk in zip(t, H_I, strict=True)])
    tau_env_O = np.asarray(fns["tau_O"].map(M)(sigma.T, t[None, :])).T
    H_O_dot = -np.cross(wo[None, :], H_O) + tau_env_O  # Eq. 8

    # 4. h_c = R_o^b H^o - J omega (Eq. 7) and its body-frame rate (Eq. 3-4 summed).
    R = np.array([dcm(s) for s in sigma])
    H_B = np.einsum("kij,kj->ki", R, H_O)
    h_cmg = H_B - omega @ J.T
    tau_B = np.einsum("kij,kj->ki", R, tau_env_O)
    # omega_dot from d/dt (T^-1 sigma_dot + R wo): T^-1 (sigma_ddot - Tdot (omega - omega_o))
    # + Rdot wo with Rdot = -[(omega - omega_o) x] R.
    omega_dot = np.empty_like(omega)
    for k in range(M):
        w_rel = omega[k] - R[k] @ wo
        omega_dot[k] = (T_inverse(sigma[k]) @ (sigma_ddot[k] - T_dot(sigma[k], sigma_dot[k])
                                               @ w_rel) - np.cross(w_rel, R[k] @ wo))
    h_cmg_dot = tau_B - np.cross(omega, H_B) - omega_dot @ J.T  # J w' = tau - hdot - w x H

    # 5. C and its total time derivatives (exact, CasADi), one-sided third derivatives.
    def fmap(name: str, m: int, *args: np.ndarray) -> np.ndarray:
        out = np.asarray(fns[name].map(m)(*[ca.DM(np.atleast_2d(x).T) if x.ndim == 2
                                            else ca.DM(x[None, :]) for x in args]))
        return out.reshape(3, m, 3).transpose(1, 0, 2)  # (m, 3, 3)

    Cm = fmap("C", M, sigma, t)
    Cd = fmap("C_dot", M, sigma, sigma_dot, t)
    Cdd = fmap("C_ddot", M, sigma, sigma_dot, sigma_ddot, t)
    s3 = 6.0 * c3
    C3s = fmap("C_dddot", M - 1, sigma[:-1], sigma_dot[:-1], sigma_ddot[:-1], s3, t[:-1])
    C3e = fmap("C_dddot", M - 1, sigma[1:], sigma_dot[1:], sigma_ddot[1:], s3, t[1:])

    return {
        "t": t, "sigma_BO": sigma, "sigma_dot": sigma_dot, "sigma_ddot": sigma_ddot,
        "omega_BI_B": omega, "h_cmg_B": h_cmg, "h_cmg_dot_B": h_cmg_dot, "H_O": H_O,
        "H_O_dot": H_O_dot, "tau_env_O": tau_env_O, "C": Cm, "C_dot": Cd, "C_ddot": Cdd,
        "C_dddot_start": C3s, "C_dddot_end": C3e,
        "colloc_t": sol.t_nodes, "colloc_x": sol.x_nodes, "colloc_hdot": sol.hdot,
        "colloc_mesh": sol.mesh,
    }


# ---------------------------------------------------------------------------- driver
@dataclass
class PlanResult:
    """What :func:`plan` returns: the dense arrays, their metadata and the raw solution."""

    arrays: dict[str, np.ndarray]
    metadata: dict[str, Any]
    solution: OCPSolution
    timings: dict[str, float] = field(default_factory=dict)

    def summary(self) -> dict[str, float]:
        """Key numbers of the stored reference (boundary errors, peaks, rate ratio)."""
        return dict(self.metadata["summary"])


def _summary(mission: MissionData, a: dict[str, np.ndarray]) -> dict[str, float]:
    b = mission.boundary
    hn = np.linalg.norm(a["h_cmg_B"], axis=1)
    hdn = np.linalg.norm(a["h_cmg_dot_B"], axis=1)
    r_plan = mission.plan_rate_factor * mission.cmg.hdot_max
    return {
        "sigma0_error": float(np.max(np.abs(a["sigma_BO"][0] - b.sigma0_BO))),
        "sigmaf_error": float(np.max(np.abs(a["sigma_BO"][-1] - b.sigmaf_BO))),
        "omega0_error": float(np.max(np.abs(a["omega_BI_B"][0] - b.omega0_BI_B))),
        "omegaf_error": float(np.max(np.abs(a["omega_BI_B"][-1] - b.omegaf_BI_B))),
        "h0_error": float(np.max(np.abs(a["h_cmg_B"][0] - b.h0_cmg_B))),
        "hf_error": float(np.max(np.abs(a["h_cmg_B"][-1] - b.hf_cmg_B))),
        "peak_h": float(hn.max()),
        "peak_h_over_h_max": float(hn.max() / mission.cmg.h_max),
        "max_hdot": float(hdn.max()),
        "max_hdot_over_plan_limit": float(hdn.max() / r_plan),
    }


def plan(mission: MissionData | None = None, settings: PlannerSettings | None = None, *,
         verbose: bool = False, on_phase: Callable[[str], None] | None = None,
         on_done: Callable[[str, float, str], None] | None = None,
         on_iteration: Callable[[str, int, float, float], None] | None = None,
         max_wall_time: float | None = None
         ) -> PlanResult:
    """Plan the nominal ZPM trajectory and build the dense reference data.

    The library prints nothing; a caller shows progress through the callbacks (``zpm
    plan`` draws them with rich, :mod:`cosim.commands.plan`).

    Parameters
    ----------
    mission:
        Mission data; default :func:`zpm_models.mission.paper_mission`.
    settings:
        Planner settings; default :class:`PlannerSettings` (min-peak objective).
    verbose:
        Show IPOPT's iteration output.
    on_phase:
        Called with the description of each phase as it starts.
    on_done:
        Called when a phase ends with its key (``check``, ``coarse``, ``solve``,
        ``reference``; also those of :attr:`PlanResult.timings`), its duration [s] and a
        short note (iterations, status).
    on_iteration:
        Called after every IPOPT iteration of the main solve with the phase description,
        the iteration, the objective and the largest constraint violation.
    max_wall_time:
        Wall-clock budget [s] of each IPOPT solve, instead of ``settings.max_wall_time``
        (not recorded: it does not change a converged plan).

    Raises
    ------
    InfeasibleMissionError
        A necessary condition fails (tf too short, boundary momentum beyond h_max, ...).
    PlannerError
        IPOPT failed; ``status`` is its return status.
    """
    import casadi as ca

    mission = mission or paper_mission()
    settings = settings or PlannerSettings()
    timings: dict[str, float] = {}

    def phase(name: str) -> float:
        if on_phase is not None:
            on_phase(name)
        return time.perf_counter()

    def done(name: str, tic: float, extra: str = "") -> None:
        timings[name] = time.perf_counter() - tic
        if on_done is not None:
            on_done(name, timings[name], extra)

    tic = phase("checking mission data")
    check_mission(mission)
    done("check", tic)
    guess = None
    if settings.warm_start_intervals:
        tic = phase(f"coarse solve ({settings.warm_start_intervals} intervals)")
        guess = solve_ocp(mission, settings, n_intervals=settings.warm_start_intervals,
                          uniform=True, verbose=verbose, max_wall_time=max_wall_time)
        done("coarse", tic, f"({guess.iterations} iterations)")
    tic = phase(f"solving OCP (Radau {settings.degree}, objective {settings.objective})")
    label = (f"solving OCP ({len(_mesh(settings, mission.duration)) - 1} intervals, "
             f"Radau {settings.degree}, objective {settings.objective})")
    report = None if on_iteration is None else (
        lambda k, f, viol: on_iteration(label, k, f, viol))
    sol = solve_ocp(mission, settings, guess=guess, verbose=verbose, on_iteration=report,
                    max_wall_time=max_wall_time)
    done("solve", tic, f"({sol.iterations} iterations, {sol.status})")
    tic = phase("building the dense reference")
    arrays = build_nominal_data(mission, sol, settings)
    done("reference", tic)

    metadata: dict[str, Any] = {
        "format": "zpm-cosim nominal trajectory",
        "version": FORMAT_VERSION,
        "planner": {
            "settings": settings.to_dict(),
            "ipopt_options": _ipopt_options(settings, False),
            "collocation": "radau",
            "mesh": "uniform end windows + tau = s - a sin(2 pi s) / (2 pi) in between",
            "n_mesh_intervals": len(sol.mesh) - 1,
            "casadi_version": ca.__version__,
            "objective_definition": _OBJECTIVE_DEFINITIONS[settings.objective],
        },
        "mission": mission.to_dict(),
        "mission_fingerprint": mission.fingerprint(),
        "solve": {"status": sol.status, "iterations": sol.iterations,
                  "objective": sol.objective},
        "summary": _summary(mission, arrays),
        "content_hash": content_hash(arrays),
    }
    return PlanResult(arrays=arrays, metadata=metadata, solution=sol, timings=timings)


def write_nominal_file(result: PlanResult, path: str | Path | None = None) -> Path:
    """Write the dense arrays and the JSON metadata to an ``.npz`` file atomically.

    The metadata is stored as the 0-d string array ``metadata_json``.
    """
    path = Path(path) if path is not None else default_data_path()
    path.parent.mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()
    np.savez_compressed(buf, metadata_json=np.array(json.dumps(result.metadata, sort_keys=True)),
                        **result.arrays)
    return atomic_write_bytes(path, buf.getvalue())
