"""Terminal state errors exactly as Tables 2-5 define them, against the nominal at tf."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from .mrp import dcm, principal_angle_between
from .target import terminal_momentum_O

__all__ = ["TERMINAL_METRIC_NAMES", "TerminalMetrics", "terminal_metrics"]

TERMINAL_METRIC_NAMES = ("attitude_error_deg", "omega_error", "h_cmg_error", "H_error")


@dataclass(frozen=True)
class TerminalMetrics:
    """The four columns of Tables 2-5."""

    attitude_error_deg: float  # principal rotation angle of the attitude error [deg]
    omega_error: float  # |omega - omega~| [rad/s]
    h_cmg_error: float  # |h_c - h~_c| [Nms]
    H_error: float  # |H^o - H~^o| [Nms], H with the actual inertia

    def as_dict(self) -> dict[str, float]:
        return asdict(self)

    def is_finite(self) -> bool:
        return all(math.isfinite(v) for v in asdict(self).values())


def terminal_metrics(sigma_BO: np.ndarray, omega_BI_B: np.ndarray, h_cmg_B: np.ndarray,
                     J_true: np.ndarray, nominal_tf: object,
                     J_nominal: np.ndarray | None = None) -> TerminalMetrics:
    """Errors of the final state against the nominal sample at tf.

    ``nominal_tf`` has ``sigma_BO``, ``omega_BI_B``, ``h_cmg_B`` and ``H_O``
    (a :class:`zpm_models.nominal.NominalSample`). The total-momentum error compares the
    actual momentum with the required terminal momentum for the actual inertia,
    ``R(s~_f)^T (J_true w~_f + h~_c(tf))`` (:func:`zpm_models.target.terminal_momentum_O`);
    ``J_nominal`` is the planned inertia.
    """
    H_O = dcm(sigma_BO).T @ (J_true @ omega_BI_B + h_cmg_B)
    H_nom = terminal_momentum_O(nominal_tf, J_true, J_nominal)
    return TerminalMetrics(
        attitude_error_deg=math.degrees(principal_angle_between(sigma_BO, nominal_tf.sigma_BO)),
        omega_error=float(np.linalg.norm(omega_BI_B - nominal_tf.omega_BI_B)),
        h_cmg_error=float(np.linalg.norm(h_cmg_B - nominal_tf.h_cmg_B)),
        H_error=float(np.linalg.norm(H_O - H_nom)),
    )
