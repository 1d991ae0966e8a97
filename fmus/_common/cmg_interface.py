"""What every CMG-array FMU shares (ZpmCmg, and ZpmDgcmg which replaces it): its interface,
declared once, and the extrapolation of its inputs over a step.

Bundled into the FMUs that list it under ``shared`` in their ``fmu.toml`` (as
``<stem>_cmg_interface``). Declaring the variables here, in this order, gives every CMG FMU
the same names, causalities, units, start values and value references, so that one can
replace the other in a system description; only the descriptions may differ (``describe``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

# attribute of the slave -> variable name, in declaration (value reference) order
CMG_ARRAY_VARIABLES = (
    ("vr_hmax", "h_max"), ("vr_hdmax", "hdot_max"), ("vr_h0", "h0_cmg_B"),
    ("vr_dtmax", "max_internal_step"), ("vr_order", "extrapolation_order"),
    ("vr_u", "u_cmd_B"), ("vr_ud", "u_cmd_dot_B"), ("vr_w", "omega_BI_B"),
    ("vr_wd", "omega_dot_BI_B"), ("vr_h", "h_cmg_B"), ("vr_hd", "h_cmg_dot_B"),
    ("vr_hdm", "h_cmg_dot_mean_B"), ("vr_uB", "u_B"), ("vr_env", "envelope_active"),
    ("vr_rate", "rate_active"), ("vr_hn", "h_cmg_norm"),
)

_DESCRIPTIONS = {
    "h_max": "momentum envelope radius (Eq. 5)",
    "hdot_max": "bound on |h_dot| (Eq. 6)",
    "h0_cmg_B": "initial CMG momentum, body frame (Table 1)",
    "max_internal_step": "largest internal RK4 step",
    "extrapolation_order": "order of the input extrapolation over a step: 1 linear (value and "
                           "rate), 2 quadratic (curvature from the rates of the previous step)",
    "u_cmd_B": "commanded torque at the step start, body frame (the u of Eq. 3-4)",
    "u_cmd_dot_B": "rate of u_cmd_B for its linear extrapolation over the step",
    "omega_BI_B": "inertial angular velocity of the station at the step start, body frame "
                  "(gyroscopic term of Eq. 4)",
    "omega_dot_BI_B": "rate of omega_BI_B for its linear extrapolation over the step",
    "h_cmg_B": "CMG momentum, body frame",
    "h_cmg_dot_B": "limited body-frame rate of h_cmg_B at the communication point (from the "
                   "extrapolated inputs at the step end)",
    "h_cmg_dot_mean_B": "mean rate over the last step, (h(t_k+1) - h(t_k)) / h: ramping "
                        "h_cmg_B(t_k) with it reproduces h_cmg_B(t_k+1) exactly",
    "u_B": "delivered torque h_dot + omega x h at the communication point",
    "envelope_active": "the envelope limit removed an outward component at the communication "
                       "point",
    "rate_active": "the rate limit scaled h_dot at the communication point",
    "h_cmg_norm": "|h_cmg_B|",
}


def declare_cmg_array(slave: Any, mission: Any, describe: Mapping[str, str] | None = None
                      ) -> None:
    """Declare the CMG-array variables on ``slave`` (a ZpmSlave) and set its ``vr_*``
    attributes (:data:`CMG_ARRAY_VARIABLES`); ``describe`` overrides descriptions by name."""
    unknown = set(describe or {}) - set(_DESCRIPTIONS)
    if unknown:
        raise KeyError(f"describe: no CMG-array variable {sorted(unknown)}")
    d = {**_DESCRIPTIONS, **(describe or {})}
    r, v3 = slave.real, slave.vec3
    b = mission.boundary
    z = (0.0, 0.0, 0.0)
    none: tuple[str, ...] = ()
    slave.vr_hmax = r("h_max", "parameter", mission.cmg.h_max, "N.m.s", d["h_max"],
                      lo=0.0, lo_open=True)
    slave.vr_hdmax = r("hdot_max", "parameter", mission.cmg.hdot_max, "N.m", d["hdot_max"],
                       lo=0.0, lo_open=True)
    slave.vr_h0 = v3("h0_cmg_B", "parameter", b.h0_cmg_B, "N.m.s", d["h0_cmg_B"])
    slave.vr_dtmax = r("max_internal_step", "parameter", 1.0, "s", d["max_internal_step"],
                       lo=0.0, hi=1e4, lo_open=True)
    slave.vr_order = slave.integer("extrapolation_order", "parameter", 2,
                                   d["extrapolation_order"], lo=1, hi=2)
    slave.vr_u = v3("u_cmd_B", "input", z, "N.m", d["u_cmd_B"])
    slave.vr_ud = v3("u_cmd_dot_B", "input", z, "N.m/s", d["u_cmd_dot_B"])
    slave.vr_w = v3("omega_BI_B", "input", b.omega0_BI_B, "rad/s", d["omega_BI_B"])
    slave.vr_wd = v3("omega_dot_BI_B", "input", z, "rad/s2", d["omega_dot_BI_B"])
    slave.vr_h = v3("h_cmg_B", "output", b.h0_cmg_B, "N.m.s", d["h_cmg_B"], depends=none)
    slave.vr_hd = v3("h_cmg_dot_B", "output", z, "N.m", d["h_cmg_dot_B"], depends=none)
    slave.vr_hdm = v3("h_cmg_dot_mean_B", "output", z, "N.m", d["h_cmg_dot_mean_B"],
                      depends=none)
    slave.vr_uB = v3("u_B", "output", z, "N.m", d["u_B"], depends=none)
    slave.vr_env = slave.boolean("envelope_active", "output", False, d["envelope_active"],
                                 depends=none)
    slave.vr_rate = slave.boolean("rate_active", "output", False, d["rate_active"],
                                  depends=none)
    slave.vr_hn = r("h_cmg_norm", "output", 0.0, "N.m.s", d["h_cmg_norm"], depends=none)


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
