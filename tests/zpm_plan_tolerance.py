"""How close two plans of the same mission must be (shared by the planner and missions tests).

Iteration counts and the content hash are results, not settings: IPOPT's path follows
round-off. Measured (issue 13): scaling the torque model by 1 +- 1e-15 moves a fresh plan of
the paper's mission by up to 5e-7 in sigma and 2.2 Nms in h (mostly near t = 5945 s, where
the min-peak objective is flat); tracing the kernels instead of the hand-typed CasADi model
(same functions within 7e-15 relative) moved it by 9.3e-7 and 4.1 Nms, peak_h by 0.02 Nms.
The tolerances are about twice that; a modelling change moves h by far more.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pytest

SIGMA_ATOL = 2e-6  # [1]
H_ATOL = 10.0  # [Nms]
PEAK_H_ATOL = 0.05  # [Nms]


def assert_same_plan(grid: Mapping[str, np.ndarray], other: Mapping[str, np.ndarray],
                     peak_h: float, other_peak_h: float) -> None:
    """Same knots, and sigma, h_c and the peak |h_c| within IPOPT's round-off sensitivity."""
    np.testing.assert_allclose(grid["t"], other["t"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(grid["sigma_BO"], other["sigma_BO"], rtol=0, atol=SIGMA_ATOL)
    np.testing.assert_allclose(grid["h_cmg_B"], other["h_cmg_B"], rtol=0, atol=H_ATOL)
    assert peak_h == pytest.approx(other_peak_h, abs=PEAK_H_ATOL)
