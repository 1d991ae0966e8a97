"""One closed-loop run at model level: the input of both engines.

A :class:`Case` (mission, strategy, initial errors, actual and controller inertia,
disturbance) is what a scenario file describes and what a Monte-Carlo sample draws. The
truth model (:mod:`zpm_models.truth`) integrates it as one ODE; the co-simulation
(``cosim``) turns it into FMU parameter values. Both start from
:meth:`Case.initial_state`, written here once.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .guidance import NominalLike, Strategy
from .mission import MissionData, MissionDataError
from .mrp import mrp_compose

__all__ = ["Case"]


@dataclass(frozen=True)
class Case:
    """One closed-loop run at model level (what a scenario file describes).

    Parameters
    ----------
    mission:
        Mission data; its inertia is the nominal J the trajectory was planned with.
    strategy:
        Traditional tracking, LTAC or RTAC.
    attitude_error_BO:
        MRP of the initial attitude error, applied on top of the nominal: ``sigma(t0) =
        attitude_error (+) sigma~(t0)``.
    omega_error_B, h_cmg_error_B:
        Initial errors in rate [rad/s] and CMG momentum [Nms], body frame.
    inertia_true_B:
        The plant's actual inertia (default: the mission's J).
    inertia_ctrl_B:
        The controller's inertia (default: the actual inertia, "obtained on-line", Sec. 4.3).
    v_d_B:
        Amplitude of the Eq. 33 disturbance [Nm], body frame; unknown to the guidance.
    """

    mission: MissionData
    strategy: Strategy = Strategy.RTAC
    attitude_error_BO: np.ndarray = field(default_factory=lambda: np.zeros(3))
    omega_error_B: np.ndarray = field(default_factory=lambda: np.zeros(3))
    h_cmg_error_B: np.ndarray = field(default_factory=lambda: np.zeros(3))
    inertia_true_B: np.ndarray | None = None
    inertia_ctrl_B: np.ndarray | None = None
    v_d_B: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        object.__setattr__(self, "strategy", Strategy.parse(self.strategy))
        for name in ("attitude_error_BO", "omega_error_B", "h_cmg_error_B", "v_d_B"):
            v = np.array(getattr(self, name), dtype=float)
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise MissionDataError(f"{name}: expected 3 finite numbers, got {v.tolist()}")
            object.__setattr__(self, name, v)

    @property
    def J_true(self) -> np.ndarray:
        return np.array(self.mission.inertia_B if self.inertia_true_B is None
                        else self.inertia_true_B, dtype=float)

    @property
    def J_ctrl(self) -> np.ndarray:
        return self.J_true if self.inertia_ctrl_B is None else np.array(self.inertia_ctrl_B,
                                                                         dtype=float)

    def initial_state(self, nominal: NominalLike) -> np.ndarray:
        """``x(t0) = [sigma_BO, omega_BI_B, h_cmg_B]``: the nominal at t0 with the errors.

        ``sigma(t0) = attitude_error (+) sigma~(t0)`` (MRP composition), ``omega(t0) =
        omega~(t0) + omega_error``, ``h_c(t0) = h~_c(t0) + h_cmg_error`` (Eq. 2-4 states).
        """
        nom0 = nominal.sample(self.mission.t0)
        sigma0 = mrp_compose(self.attitude_error_BO, nom0.sigma_BO)
        return np.concatenate((sigma0, nom0.omega_BI_B + self.omega_error_B,
                               nom0.h_cmg_B + self.h_cmg_error_B))
