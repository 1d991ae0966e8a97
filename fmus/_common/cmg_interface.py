"""What every CMG-array FMU shares (ZpmCmg, and ZpmDgcmg which replaces it) besides its
interface: the extrapolation of its inputs over a step.

Bundled into the FMUs that list it under ``shared`` in their ``fmu.toml`` (as
``<stem>_cmg_interface``). The interface itself (same names, causalities, units, start
values and value references for both) is data in ``zpm_models.interfaces.CMG_ARRAY``.
"""

from __future__ import annotations

from collections.abc import Sequence


def input_curvature(rates: Sequence[float], prev: Sequence[float], order: int) -> list[float]:
    """Half curvatures of ``u_cmd_B`` and ``omega_BI_B`` over the coming step (6 numbers).

    The inputs are extrapolated as ``x + s x_dot + s^2 q``. With ``order == 2``,
    ``q = (x_dot - x_dot_prev) / (2 h_prev)`` from ``rates`` (``u_cmd_dot_B``,
    ``omega_dot_BI_B``) and ``prev = [h_prev, rates of the previous step]``, so the input
    error over a step is O(h^3); zeros for order 1 or before the first step.
    """
    if order != 2 or not prev:
        return [0.0] * 6
    hp = prev[0]
    return [0.5 * (r - p) / hp for r, p in zip(rates, prev[1:], strict=True)]
