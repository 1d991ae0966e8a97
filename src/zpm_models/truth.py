"""Monolithic closed-loop truth model: plant + CMG limits + environment + guidance, one ODE.

The state is ``x = [sigma_BO, omega_BI_B, h_cmg_B]`` (Eq. 2-4). The momentum-envelope
limit is discontinuous (the outward part of the command is cut on ``|h| = h_max``), so the
integration is split where the envelope mode switches (sliding on/off) and at MRP shadow
switches, located by ``solve_ivp`` events; inside a segment the right-hand side is smooth in
the envelope. The rate limit is a saturation, continuous in the state, so it needs no event:
treating it as a mode made the integrator chatter along the surface
``|h_dot_cmd| = hdot_max`` when the loop rides the limit. Results converge as the tolerance
tightens (tests/test_truth.py).

This is the reference every co-simulation result is compared with.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from .case import Case
from .cmg import limit_h_dot
from .dynamics import sigma_dot
from .environment import EnvironmentModel
from .guidance import GuidanceController, NominalLike
from .metrics import TerminalMetrics, terminal_metrics
from .mrp import cross, dcm, shadow
from .vec3 import xyz

__all__ = ["SolverSettings", "TruthResult", "simulate_truth"]


@dataclass(frozen=True)
class SolverSettings:
    """Integrator choice; the default is tight enough to be a reference."""

    method: str = "DOP853"
    rtol: float = 1e-9
    atol_sigma: float = 1e-12
    atol_omega: float = 1e-15
    atol_h: float = 1e-7
    output_step: float = 10.0  # [s] spacing of the recorded time series
    max_events: int = 20000

    def atol(self) -> np.ndarray:
        return np.repeat([self.atol_sigma, self.atol_omega, self.atol_h], 3)


@dataclass
class TruthResult:
    """Time series (arrays, first axis time) and the terminal metrics."""

    t: np.ndarray
    series: dict[str, np.ndarray]
    metrics: TerminalMetrics
    n_switches: int
    n_rhs: int


class _Loop:
    """The closed loop's right-hand side in one limiter mode, with a one-entry cache."""

    def __init__(self, case: Case, nominal: NominalLike) -> None:
        m = case.mission
        self.guidance = GuidanceController.from_mission(m, nominal, case.strategy,
                                                        J_ctrl=case.J_ctrl)
        self.env = EnvironmentModel.from_mission(m, inertia_B=case.J_true, v_d_B=case.v_d_B)
        self.J = case.J_true
        self.J_inv = np.linalg.inv(self.J)
        self.n = m.orbit_rate
        self.h_max = m.cmg.h_max
        self.hdot_max = m.cmg.hdot_max
        self.envelope = False
        self.n_rhs = 0
        self._key: tuple[float, bytes] | None = None
        self._val: tuple[np.ndarray, ...] = ()

    def evaluate(self, t: float, x: np.ndarray) -> tuple[np.ndarray, ...]:
        """(x_dot, u_cmd, h_dot_raw, h_dot_limited, tau_env) at (t, x) in the current mode."""
        key = (t, x.tobytes())
        if key == self._key:
            return self._val
        self.n_rhs += 1
        s, w, h = x[0:3], x[3:6], x[6:9]
        u_cmd = self.guidance.command(t, s, w, h).u_cmd_B
        gyro = cross(w, h)
        hd_raw = u_cmd - gyro
        # Eq. 5-6; the envelope mode is followed by events, so on it the projection slides
        hd = np.array(limit_h_dot(xyz(hd_raw), xyz(h), self.h_max, self.hdot_max,
                                  self.envelope, sliding=True)[0])
        u = hd + gyro
        tau = self.env.total_B(s, t)
        w_dot = self.J_inv @ (tau - u - cross(w, self.J @ w))
        s_dot = sigma_dot(s, w, self.n)
        x_dot = np.concatenate((s_dot, w_dot, hd))
        self._key, self._val = key, (x_dot, u_cmd, hd_raw, hd, tau)
        return self._val

    def rhs(self, t: float, x: np.ndarray) -> np.ndarray:
        return self.evaluate(t, x)[0]

    # Event functions: zero crossings of the limiter's switching surfaces.
    def ev_envelope(self, t: float, x: np.ndarray) -> float:
        if self.envelope:  # leave when the command turns inward
            h = x[6:9]
            return float(self.evaluate(t, x)[2] @ h) / float(np.linalg.norm(h))
        return float(np.linalg.norm(x[6:9])) - self.h_max

    @staticmethod
    def ev_shadow(t: float, x: np.ndarray) -> float:
        return float(x[0:3] @ x[0:3]) - 1.0

    def set_modes(self, t: float, x: np.ndarray) -> None:
        """Choose the modes that hold just after (t, x)."""
        self.envelope = False
        self._key = None
        h = x[6:9]
        hd_raw = self.evaluate(t, x)[2]
        if limit_h_dot(xyz(hd_raw), xyz(h), self.h_max * (1 - 1e-12), self.hdot_max)[1]:
            self.envelope = True  # on the envelope and the command points outward
        self._key = None

    def events(self) -> list[Callable[[float, np.ndarray], float]]:
        """Terminal events for the current mode, as fresh closures."""
        def envelope(t: float, x: np.ndarray) -> float:
            return self.ev_envelope(t, x)

        def leave_short_set(t: float, x: np.ndarray) -> float:
            return self.ev_shadow(t, x)

        envelope.direction = -1.0 if self.envelope else 1.0  # type: ignore[attr-defined]
        leave_short_set.direction = 1.0  # type: ignore[attr-defined]
        for ev in (envelope, leave_short_set):
            ev.terminal = True  # type: ignore[attr-defined]
        return [envelope, leave_short_set]


def simulate_truth(case: Case, nominal: NominalLike,
                   settings: SolverSettings | None = None,
                   t_out: np.ndarray | None = None) -> TruthResult:
    """Integrate the closed loop from t0 to tf and record the time series.

    Parameters
    ----------
    case:
        What to simulate.
    nominal:
        The nominal trajectory the guidance tracks.
    settings:
        Integrator and tolerances (:class:`SolverSettings`).
    t_out:
        Recording times; default every ``settings.output_step`` seconds and tf.
    """
    settings = settings or SolverSettings()
    m = case.mission
    loop = _Loop(case, nominal)
    x = case.initial_state(nominal)
    t = m.t0
    if t_out is None:
        k = math.floor(m.duration / settings.output_step + 1e-9)
        t_out = m.t0 + settings.output_step * np.arange(k + 1)
        if t_out[-1] < m.tf - 1e-9:
            t_out = np.append(t_out, m.tf)
    t_out = np.asarray(t_out, dtype=float)
    wanted = set(t_out.tolist())
    recorded: dict[float, tuple[np.ndarray, bool, bool]] = {}
    if m.t0 in wanted:
        recorded[m.t0] = (x.copy(), *_modes_at(loop, t, x))
    switches = 0
    atol = settings.atol()
    loop.set_modes(t, x)
    first_step = None
    for t_break in _breakpoints(nominal, m.t0, m.tf, t_out):
        # The reference is piecewise polynomial: integrating knot to knot keeps every
        # solver step inside a smooth piece (high order holds, no step collapse at knots).
        while t < t_break:
            sol = solve_ivp(loop.rhs, (t, t_break), x, method=settings.method,
                            rtol=settings.rtol, atol=atol, events=loop.events(),
                            first_step=min(first_step, t_break - t) if first_step else None)
            if sol.status == -1:
                raise RuntimeError(f"truth model: integration failed at t = {sol.t[-1]:g} s: "
                                   f"{sol.message}")
            if sol.t.size > 1:
                first_step = float(sol.t[-1] - sol.t[-2])
            t, x = float(sol.t[-1]), sol.y[:, -1].copy()
            if sol.status == 1:
                switches += 1
                if switches > settings.max_events:
                    raise RuntimeError(
                        f"truth model: more than {settings.max_events} limiter switches by "
                        f"t = {t:g} s (chattering)")
                # Flip the mode whose switching surface was crossed: re-deciding from the
                # state would see the surface value ~0 and could keep the old mode forever.
                fired = [i for i, te in enumerate(sol.t_events) if te.size]
                if 0 in fired:
                    loop.envelope = not loop.envelope
                if 1 in fired or x[0:3] @ x[0:3] > 1.0:
                    x[0:3] = shadow(x[0:3])
                    # The command is not shadow-invariant (Eq. 24-30 act on sigma): it
                    # jumps here, so the envelope mode is decided again from the new state.
                    loop.set_modes(t, x)
                loop._key = None
        if t_break in wanted:
            recorded[t_break] = (x.copy(), loop.envelope)
    series = _record(loop, [recorded[tk] for tk in t_out.tolist()], t_out)
    final = series["x"][-1]
    metrics = terminal_metrics(final[0:3], final[3:6], final[6:9], case.J_true,
                               nominal.sample(m.tf), m.inertia_B)
    return TruthResult(np.asarray(t_out, dtype=float), series, metrics, switches, loop.n_rhs)


def _breakpoints(nominal: NominalLike, t0: float, tf: float, t_out: np.ndarray) -> list[float]:
    """Knots of the nominal and recording times inside (t0, tf], sorted."""
    grid = getattr(nominal, "grid", None)
    knots = np.asarray(grid["t"], float) if grid is not None and "t" in grid else np.array([])
    pts = np.concatenate((knots, t_out, [tf]))
    pts = np.unique(pts[(pts > t0) & (pts <= tf)])
    return pts.tolist()


def _modes_at(loop: _Loop, t: float, x: np.ndarray) -> tuple[bool]:
    loop.set_modes(t, x)
    return (loop.envelope,)


def _record(loop: _Loop, states: list[tuple[np.ndarray, bool]], t_out: np.ndarray
            ) -> dict[str, np.ndarray]:
    """Re-evaluate the loop at the recording times, each in its own limiter mode."""
    keys = ("sigma_BO", "omega_BI_B", "h_cmg_B", "H_O", "delta_H_O", "delta_sigma",
            "sigma_hat", "u_cmd_B", "u_B", "tau_env_B")
    out: dict[str, list] = {k: [] for k in keys}
    out["x"] = []
    flags_env, flags_rate = [], []
    for tk, (x, env_mode) in zip(t_out.tolist(), states, strict=True):
        loop.envelope, loop._key = env_mode, None
        _, u_cmd, hd_raw, hd, tau = loop.evaluate(tk, x)
        rate_mode = bool(limit_h_dot(xyz(hd_raw), xyz(x[6:9]), loop.h_max, loop.hdot_max,
                                     env_mode, sliding=True)[2])
        g = loop.guidance.command(tk, x[0:3], x[3:6], x[6:9])
        s, w, h = x[0:3], x[3:6], x[6:9]
        out["x"].append(x)
        out["sigma_BO"].append(s)
        out["omega_BI_B"].append(w)
        out["h_cmg_B"].append(h)
        out["H_O"].append(dcm(s).T @ (loop.J @ w + h))
        out["delta_H_O"].append(g.delta_H_O)
        out["delta_sigma"].append(g.adjusted.delta_sigma)
        out["sigma_hat"].append(g.adjusted.sigma_hat)
        out["u_cmd_B"].append(u_cmd)
        out["u_B"].append(hd + cross(w, h))
        out["tau_env_B"].append(tau)
        flags_env.append(env_mode)
        flags_rate.append(rate_mode)
    series = {k: np.array(v) for k, v in out.items()}
    series["envelope_active"] = np.array(flags_env)
    series["rate_active"] = np.array(flags_rate)
    return series
