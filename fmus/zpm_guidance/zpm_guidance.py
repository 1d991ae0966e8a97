"""ZpmGuidance: the robust tracking guidance of Section 3 (Fig. 1) as a stateless FMU.

At the FMU's time ``t`` and the measured ``sigma_BO``, ``omega_BI_B``, ``h_cmg_B``:

    dH   = R_o^b(sigma)^T (J_ctrl omega + h_c) - H~'(t)  (Eq. 13; zpm_models.target)
    ds   = -k_a C^T R dH, and its derivatives                          (Eq. 17-20)
    s^   = s~ + ds, ...                                                 (Eq. 21-23)
    u    = feedback-linearising tracking of s^                          (Eq. 24-30, 32)

with the nominal trajectory of the ``nominal_file`` parameter (default: the one bundled in
the FMU), read and checked at initialisation; its mission gives the controller's orbit rate
and environment model, and the ``orbit_rate`` parameter must agree with it
(docs/missions.md). The rate of the command along the motion,
``u_cmd_dot_B``, is exact: the derivative of the law with the state moving along
``(1, sigma_dot, omega_dot, h_cmg_dot)`` by forward-mode differentiation, law and rate
traced once into straight-line Python (``GuidanceController.rate_program``, the same law
as the complex step of ``rate_kernel`` to round-off); a master uses it to ramp the command
over a step. All outputs are direct feedthrough, computed on demand.
The law itself is zpm_models.guidance (bundled), so this FMU and the truth model share it.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from fmu_common import ZpmSlave

from zpm_models.guidance import RATE_OUTPUTS, GuidanceController, RateProgram, Strategy
from zpm_models.interfaces import GUIDANCE
from zpm_models.mission import GuidanceGains
from zpm_models.nominal import (
    NominalDataError,
    NominalTrajectory,
    check_orbit_rate,
    default_nominal_path,
    load_default_nominal,
)

_M = load_default_nominal().mission  # start values of the declared parameters


# The previews of Initialization Mode and every reset (PythonFMU's fmi2Reset makes a new
# slave object) rebuild the controller; these caches, per process, keep a rebuild with the
# same file and parameters from reading and hashing the file again and, for an inertia
# other than the planned one, from solving the momentum target basis of
# zpm_models.target again (tens of ms each, against ~1 s for a whole maneuver).
@functools.lru_cache(maxsize=2)
def _load_nominal(path: str, stat: tuple[int, ...]) -> NominalTrajectory:
    """The checked nominal of file ``path`` as it is now (``stat``: inode, size, mtime and
    ctime, so a file rewritten or replaced since is read again)."""
    return NominalTrajectory.load(path)


@functools.lru_cache(maxsize=2)
def _controller(nom: NominalTrajectory, strategy: Strategy, gains: GuidanceGains,
                J: tuple[float, ...]) -> tuple[GuidanceController, RateProgram]:
    """The controller of ``nom`` (immutable) for the symmetric ``J_ctrl`` entries ``J``, and
    its traced law and rate (tens of ms to trace: once per process and parameter set)."""
    a, b, c, d, e, f = J
    ctrl = GuidanceController.from_mission(
        nom.mission, nom, strategy, J_ctrl=np.array([[a, b, c], [b, d, e], [c, e, f]]),
        gains=gains)
    return ctrl, ctrl.rate_program()


class ZpmGuidance(ZpmSlave):
    """Trajectory adjusting (traditional / LTAC / RTAC) and tracking controller."""

    description = ("ZPM robust tracking guidance: trajectory adjusting controller "
                   "(traditional, LTAC Eq. 17, RTAC Eq. 18) and feedback-linearising "
                   "tracking controller (Eq. 24-30) along the nominal trajectory of nominal_file")
    STATE_ATTRS: ClassVar[tuple[str, ...]] = ()

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.declare(GUIDANCE, _M, strategy=Strategy,  # zpm_models.interfaces
                     default_nominal=default_nominal_path())
        self._prog: RateProgram | None = None
        self._outs = self.output_slice(RATE_OUTPUTS)  # where RateProgram's outputs go

    def _nominal(self) -> NominalTrajectory | None:
        """The nominal of ``nominal_file`` (relative: to the bundled data folder), checked
        (format version, content hash, orbit rate); None after an error naming the file."""
        name = str(self._v[self.vr_nomfile])
        p = Path(name) if Path(name).is_absolute() else self.data_path(name)
        try:
            if p.is_file():
                st = p.stat()
                nom = _load_nominal(str(p.resolve()), (st.st_ino, st.st_size, st.st_mtime_ns,
                                                       st.st_ctime_ns))
            else:
                nom = NominalTrajectory.load(p)  # raises its "not found"
            check_orbit_rate(nom, float(self._v[self.vr_n]), "orbit_rate")
        except (NominalDataError, OSError, ValueError, KeyError) as exc:
            self.error("nominal_file", f"nominal_file = {name!r} ({p}) refused: {exc}")
            return None
        return nom

    def initialize(self) -> None:
        nom = self._nominal()
        if nom is None:
            return
        v = self._v
        a, b, c, d, e, f = (float(v[i]) for i in self.vr_J)
        gains = GuidanceGains(k_a=v[self.vr_ka], k_r1=v[self.vr_kr1], k_r2=v[self.vr_kr2],
                              omega_n=v[self.vr_wn], zeta=v[self.vr_zeta])
        strategy = list(Strategy)[int(v[self.vr_strategy])]
        self._prog = _controller(nom, strategy, gains, (a, b, c, d, e, f))[1]
        self._dirty = True

    def step(self, t: float, h: float) -> None:
        pass  # stateless: time advances in ZpmSlave.do_step, outputs are lazy

    def evaluate(self) -> None:
        prog = self._prog
        if prog is None:
            return
        v = self._v
        t = self._time
        i = self.vr_sigma
        s, w, h = v[i:i + 3], v[self.vr_omega:self.vr_omega + 3], v[self.vr_h:self.vr_h + 3]
        try:
            out = prog(t, s, w, h, v[self.vr_wd:self.vr_wd + 3], v[self.vr_hd:self.vr_hd + 3])
        except (FloatingPointError, ValueError, ZeroDivisionError, OverflowError) as exc:
            self.error("outputs", f"guidance not finite at t = {t!r} s for sigma_BO = "
                                  f"{list(s)}, omega_BI_B = {list(w)}, h_cmg_B = "
                                  f"{list(h)}: {exc}")
            return
        chk = out[3] + out[4] + out[5]  # u_cmd_dot_B
        if chk - chk != 0.0:  # NaN or inf
            self.error("outputs", f"u_cmd_dot_B not finite at t = {t!r} s")
            return
        self._errors.pop("outputs", None)
        v[self._outs] = out
