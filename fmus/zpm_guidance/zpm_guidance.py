"""ZpmGuidance: the robust tracking guidance of Section 3 (Fig. 1) as a stateless FMU.

At the FMU's time ``t`` and the measured ``sigma_BO``, ``omega_BI_B``, ``h_cmg_B``:

    dH   = R_o^b(sigma)^T (J_ctrl omega + h_c) - H~'(t)  (Eq. 13; zpm_models.target)
    ds   = -k_a C^T R dH, and its derivatives                          (Eq. 17-20)
    s^   = s~ + ds, ...                                                 (Eq. 21-23)
    u    = feedback-linearising tracking of s^                          (Eq. 24-30, 32)

with the nominal trajectory bundled in the FMU. The rate of the command along the motion,
``u_cmd_dot_B``, is exact: the same law evaluated once in complex arithmetic with the state
moving along ``(1, sigma_dot, omega_dot, h_cmg_dot)`` (complex-step derivative,
``GuidanceController.command_and_rate``); a master uses it to ramp the command over a
step. All outputs are direct feedthrough, computed on demand.
The law itself is zpm_models.guidance (bundled), so this FMU and the truth model share it.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
from fmu_common import ZpmSlave
from pythonfmu.default_experiment import DefaultExperiment

from zpm_models.dynamics import sigma_dot
from zpm_models.guidance import GuidanceController, Strategy
from zpm_models.mission import GuidanceGains
from zpm_models.nominal import load_default_nominal

_NOM = load_default_nominal()
_M = _NOM.mission
_J = _M.inertia_B
_G = _M.gains


class ZpmGuidance(ZpmSlave):
    """Trajectory adjusting (traditional / LTAC / RTAC) and tracking controller."""

    description = ("ZPM robust tracking guidance: trajectory adjusting controller "
                   "(traditional, LTAC Eq. 17, RTAC Eq. 18) and feedback-linearising "
                   "tracking controller (Eq. 24-30) with the bundled nominal trajectory")
    author = "zpm-cosim"
    version = "0.1.0"
    license = "MIT"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=6000.0, step_size=0.25)
    STATE_ATTRS: ClassVar[tuple[str, ...]] = ()

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        r, v3 = self.real, self.vec3
        self.vr_strategy = self.integer("strategy", "parameter", Strategy.RTAC.code,
                                        "trajectory adjusting strategy: 0 traditional "
                                        "tracking, 1 LTAC (Eq. 17), 2 RTAC (Eq. 18)",
                                        lo=0, hi=2)
        self.vr_ka = r("k_a", "parameter", _G.k_a, "1", "adjusting gain k_a (Eq. 17-18)",
                       lo=0.0, hi=1e-3)
        self.vr_kr1 = r("k_r1", "parameter", _G.k_r1, "1", "RTAC coupling k_r1 (Eq. 18)",
                        lo=-100.0, hi=100.0)
        self.vr_kr2 = r("k_r2", "parameter", _G.k_r2, "1", "RTAC coupling k_r2 (Eq. 18)",
                        lo=-100.0, hi=100.0)
        self.vr_wn = r("omega_n", "parameter", _G.omega_n, "rad/s",
                       "tracking bandwidth omega_n (Eq. 32)", lo=0.0, hi=10.0, lo_open=True)
        self.vr_zeta = r("zeta", "parameter", _G.zeta, "1", "tracking damping ratio (Eq. 32)",
                         lo=0.0, hi=10.0, lo_open=True)
        self.vr_J = [r(f"J_ctrl_B[{i},{j}]", "parameter", _J[i - 1, j - 1], "kg.m2",
                       f"the controller's inertia estimate, entry ({i},{j}) (symmetric)",
                       lo=(0.0 if i == j else -math.inf), lo_open=(i == j))
                     for i, j in ((1, 1), (1, 2), (1, 3), (2, 2), (2, 3), (3, 3))]
        b = _M.boundary
        self.vr_sigma = v3("sigma_BO", "input", b.sigma0_BO, "1",
                           "measured MRP of b relative to o")
        self.vr_omega = v3("omega_BI_B", "input", b.omega0_BI_B, "rad/s",
                           "measured inertial angular velocity of b, body frame")
        self.vr_h = v3("h_cmg_B", "input", b.h0_cmg_B, "N.m.s",
                       "measured CMG momentum, body frame")
        self.vr_wd = v3("omega_dot_BI_B", "input", (0.0, 0.0, 0.0), "rad/s2",
                        "rate of omega_BI_B (only for u_cmd_dot_B)")
        self.vr_hd = v3("h_cmg_dot_B", "input", (0.0, 0.0, 0.0), "N.m",
                        "body-frame rate of h_cmg_B (only for u_cmd_dot_B)")
        state = (self.vec3_names("sigma_BO") + self.vec3_names("omega_BI_B")
                 + self.vec3_names("h_cmg_B"))
        rates = state + self.vec3_names("omega_dot_BI_B") + self.vec3_names("h_cmg_dot_B")
        self.vr_u = v3("u_cmd_B", "output", (0, 0, 0), "N.m",
                       "commanded CMG torque u (Eq. 30), body frame", depends=state)
        self.vr_ud = v3("u_cmd_dot_B", "output", (0, 0, 0), "N.m/s",
                        "rate of u_cmd_B along the motion (exact, complex step)",
                        depends=rates)
        self.vr_dH = v3("delta_H_O", "output", (0, 0, 0), "N.m.s",
                        "total-momentum error H^o - H~^o, orbit frame (Eq. 13)",
                        depends=state)
        self.vr_ds = v3("delta_sigma_BO", "output", (0, 0, 0), "1",
                        "trajectory adjustment delta_sigma (Eq. 17-18)", depends=state)
        self.vr_sh = v3("sigma_hat_BO", "output", b.sigma0_BO, "1",
                        "adjusted attitude sigma^ = sigma~ + delta_sigma (Eq. 21)",
                        depends=state)
        self.vr_sn = v3("sigma_nominal_BO", "output", b.sigma0_BO, "1",
                        "nominal attitude sigma~(t)", depends=())
        self.vr_hn = v3("h_cmg_nominal_B", "output", b.h0_cmg_B, "N.m.s",
                        "nominal CMG momentum h~_c(t), body frame", depends=())
        self._ctrl: GuidanceController | None = None

    def validate_parameters(self) -> list[str]:
        a, b, c, d, e, f = (self._v[i] for i in self.vr_J)
        w = np.linalg.eigvalsh(np.array([[a, b, c], [b, d, e], [c, e, f]]))
        if w[0] <= 0.0:
            return [f"J_ctrl_B rejected: must be positive definite, eigenvalues {w.tolist()} "
                    "kg.m2"]
        return []

    def initialize(self) -> None:
        v = self._v
        a, b, c, d, e, f = (float(v[i]) for i in self.vr_J)
        gains = GuidanceGains(k_a=v[self.vr_ka], k_r1=v[self.vr_kr1], k_r2=v[self.vr_kr2],
                              omega_n=v[self.vr_wn], zeta=v[self.vr_zeta])
        strategy = list(Strategy)[int(v[self.vr_strategy])]
        self._ctrl = GuidanceController.from_mission(
            _M, _NOM, strategy, J_ctrl=np.array([[a, b, c], [b, d, e], [c, e, f]]),
            gains=gains)
        self._dirty = True

    def step(self, t: float, h: float) -> None:
        pass  # stateless: time advances in ZpmSlave.do_step, outputs are lazy

    def evaluate(self) -> None:
        ctrl = self._ctrl
        if ctrl is None:
            return
        v = self._v
        t = self._time
        s = np.array(v[self.vr_sigma:self.vr_sigma + 3])
        w = np.array(v[self.vr_omega:self.vr_omega + 3])
        h = np.array(v[self.vr_h:self.vr_h + 3])
        try:
            out, u_dot = ctrl.command_and_rate(
                t, s, w, h, sigma_dot(s, w, _M.orbit_rate),
                np.array(v[self.vr_wd:self.vr_wd + 3]), np.array(v[self.vr_hd:self.vr_hd + 3]))
        except (FloatingPointError, ValueError, ZeroDivisionError) as exc:
            self.error("outputs", f"guidance not finite at t = {t!r} s for sigma_BO = "
                                  f"{s.tolist()}, omega_BI_B = {w.tolist()}, h_cmg_B = "
                                  f"{h.tolist()}: {exc}")
            return
        if not np.all(np.isfinite(u_dot)):
            self.error("outputs", f"u_cmd_dot_B not finite at t = {t!r} s")
            return
        self._errors.pop("outputs", None)
        nom = out.nominal  # sampled once per evaluation (hot path)
        for vr, vec in ((self.vr_u, out.u_cmd_B), (self.vr_ud, u_dot),
                        (self.vr_dH, out.delta_H_O), (self.vr_ds, out.adjusted.delta_sigma),
                        (self.vr_sh, out.adjusted.sigma_hat), (self.vr_sn, nom.sigma_BO),
                        (self.vr_hn, nom.h_cmg_B)):
            v[vr:vr + 3] = [float(vec[0]), float(vec[1]), float(vec[2])]
