"""The parameter checks the C FMUs make at exitInitializationMode, traced like the physics.

A Python FMU checks its mapped parameters at initialisation with ``MissionData``'s own
validators (:meth:`zpm_models.interfaces.Interface.check`): each mapped field alone in the
base mission, then all of them together. The per-variable ranges (``mission.RANGES``,
``mission.DGCMG_RANGES``) are already in the C variable tables; what is left are the
validators that read more than one number. Those validators are numpy code (``eigvalsh``),
which a symbolic trace cannot follow, so each is restated here once as a condition on
symbols (:data:`MISSION_CHECKS`); :func:`interface_checks` applies them with the subsets of
``Interface.check`` (the field alone against the base mission, and together with the other
mapped fields), so the C FMU refuses what the Python FMU refuses (tests/cgen/test_checks.py
compares both on values either side of every condition).

A check is ``(variable, failed, rule)``: ``failed`` a symbolic condition, ``rule`` the text
the C FMU logs after ``<variable> = <values> rejected:`` (status fmi2Error).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, NamedTuple

import casadi as ca

from zpm_models.elementary import logic_or
from zpm_models.interfaces import Interface
from zpm_models.mission import MissionData

__all__ = ["MISSION_CHECKS", "Check", "FieldCheck", "interface_checks"]


class Check(NamedTuple):
    """One refusal at initialisation: ``variable`` (declared name) is rejected when
    ``failed`` holds, with ``rule`` as the reason."""

    variable: str
    failed: Any
    rule: str


@dataclass(frozen=True)
class FieldCheck:
    """A ``MissionData`` validator restated: ``ok(values)`` over the dotted ``fields``
    (vectors as 3-tuples, matrices as rows) holds for valid data; the error names
    ``field`` as ``MissionDataError.field`` does."""

    field: str
    fields: tuple[str, ...]
    ok: Callable[[Mapping[str, Any]], Any]
    rule: str


def _norm_sq(v: Any) -> Any:
    return v[0] * v[0] + v[1] * v[1] + v[2] * v[2]


def _positive_definite(J: Any) -> Any:
    """Sylvester's criterion: every leading principal minor > 0 (``eigvalsh(J)[0] > 0``)."""
    (a, b, c), (_, d, e), (_, _, f) = J
    m2 = a * d - b * b
    det = a * (d * f - e * e) - b * (b * f - e * c) + c * (b * e - d * c)
    return ca.logic_and(ca.logic_and(a > 0, m2 > 0), det > 0)


def _largest_eigenvalue(J: Any) -> Any:
    """Largest eigenvalue of the symmetric ``J`` in closed form (Smith 1961)."""
    (a, b, c), (_, d, e), (_, _, f) = J
    q = (a + d + f) / 3.0
    off = b * b + c * c + e * e
    p2 = (a - q) ** 2 + (d - q) ** 2 + (f - q) ** 2 + 2.0 * off
    p = ca.sqrt(p2 / 6.0)
    ps = ca.if_else(p > 0, p, 1.0)
    A, D, F = (a - q) / ps, (d - q) / ps, (f - q) / ps
    B, C, E = b / ps, c / ps, e / ps
    r = 0.5 * (A * (D * F - E * E) - B * (B * F - E * C) + C * (B * E - D * C))
    phi = ca.acos(ca.fmin(ca.fmax(r, -1.0), 1.0)) / 3.0
    return q + 2.0 * p * ca.cos(phi)


def _triangle(J: Any) -> Any:
    """``J1 + J2 >= J3 (1 - 1e-12)`` of the principal moments (``_inertia`` of
    zpm_models.mission): with ``J1 + J2 = tr J - J3``."""
    (a, _, _), (_, d, _), (_, _, f) = J
    top = _largest_eigenvalue(J)
    return (a + d + f) - top >= top * (1.0 - 1e-12)


MISSION_CHECKS: tuple[FieldCheck, ...] = (
    FieldCheck("inertia_B", ("inertia_B",), lambda v: _positive_definite(v["inertia_B"]),
               "inertia_B: must be positive definite (eigenvalues in (0, inf))"),
    FieldCheck("inertia_B", ("inertia_B",), lambda v: _triangle(v["inertia_B"]),
               "inertia_B: principal moments must satisfy J1 + J2 >= J3"),
    FieldCheck("tf", ("t0", "tf"), lambda v: v["tf"] > v["t0"],
               "tf: must be after t0 (of this FMU, and of the base mission)"),
    FieldCheck("boundary.sigma0_BO", ("boundary.sigma0_BO",),
               lambda v: _norm_sq(v["boundary.sigma0_BO"]) <= 1.0,
               "boundary.sigma0_BO: MRP norm must be in [0, 1] (short rotation set)"),
    FieldCheck("boundary.h0_cmg_B", ("boundary.h0_cmg_B", "cmg.h_max"),
               lambda v: _norm_sq(v["boundary.h0_cmg_B"]) <= v["cmg.h_max"] ** 2,
               "boundary.h0_cmg_B: norm must be in [0, cmg.h_max] Nms (h_max of this FMU, "
               "and of the base mission)"),
)


def _base_value(base: MissionData, path: str) -> Any:
    obj: Any = base
    for part in path.split("."):
        obj = getattr(obj, part)
    if hasattr(obj, "tolist"):
        obj = obj.tolist()
    return tuple(tuple(r) for r in obj) if isinstance(obj, list) and isinstance(
        obj[0], list) else (tuple(obj) if isinstance(obj, list) else float(obj))


def interface_checks(interface: Interface, base: MissionData,
                     value: Callable[[str], Any]) -> list[Check]:
    """The :data:`MISSION_CHECKS` of the fields ``interface`` maps, as ``Interface.check``
    applies them: failed if the field, with the other fields from ``base``, or with the
    other mapped fields (``value(name)``, the FMU's symbols), fails."""
    mapped = {v.field: v.name for v in interface if v.field is not None}
    out = []
    for chk in MISSION_CHECKS:
        if chk.field not in mapped:
            continue
        failed: Any = False
        for alone in (True, False):
            vals = {f: value(mapped[f]) if f in mapped and (not alone or f == chk.field)
                    else _base_value(base, f) for f in chk.fields}
            failed = logic_or(failed, ca.logic_not(chk.ok(vals)))
        out.append(Check(mapped[chk.field], failed, chk.rule))
    return out

