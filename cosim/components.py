"""Swapping one of the four components for another FMU: ``--fmu COMPONENT=PATH`` and a
scenario's ``[components]`` table (docs/interop.md, "From the command line").

A :class:`ComponentSwap` names the component (``plant``, ``environment``, ``cmg``,
``guidance``), the replacement FMU, an optional rename table (the FMU's variable name -> the
name our system connects) and values of the replacement's *extra* parameters (the others
are set by the case, as for our FMU; extra parameters not given stay at their start
values). :func:`check_swaps` lists, before anything runs, every reason the replacements
cannot be connected, each naming the component and the variable: what
:func:`cosim.interface.check_interface` finds against the FMU it replaces (seen through the
renames), bad parameter values, and the wiring of the swapped system (an algebraic loop
closed by new direct feedthrough, a unit mismatch).
"""

from __future__ import annotations

import argparse
import hashlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["ComponentSwap", "SwapError", "check_swaps", "file_sha256", "fmu_option",
           "merge_swaps", "require_swaps", "swap_record", "swaps_from_options",
           "swaps_to_options"]

#: The components a swap may replace (cosim.zpm_system.COMPONENT_FMUS, not imported here
#: so that the command line starts fast; tests/swap checks they agree).
COMPONENTS = ("plant", "environment", "cmg", "guidance")

Value = float | int | bool | str


class SwapError(ValueError):
    """Replacements that cannot be connected; ``problems`` lists every reason."""

    def __init__(self, problems: list[str]) -> None:
        self.problems = list(problems)
        super().__init__("component replacement refused:\n  " + "\n  ".join(self.problems))


@dataclass(frozen=True)
class ComponentSwap:
    """One component replaced by ``fmu``.

    Attributes
    ----------
    component:
        ``plant``, ``environment``, ``cmg`` or ``guidance``.
    fmu:
        The replacement ``.fmu``.
    renames:
        The FMU's variable name -> the name our system uses (``"torque_demand[1]" =
        "u_cmd_B[1]"``); applied to the system's connections and parameter values.
    parameters:
        Values of parameters the FMU has beyond the interface it replaces.
    """

    component: str
    fmu: Path
    renames: Mapping[str, str] = field(default_factory=dict)
    parameters: Mapping[str, Value] = field(default_factory=dict)


def fmu_option(text: str) -> tuple[str, Path]:
    """argparse type of ``--fmu COMPONENT=PATH``."""
    comp, sep, path = text.partition("=")
    if not sep or not path:
        raise argparse.ArgumentTypeError(f"expected COMPONENT=PATH, got {text!r}")
    if comp not in COMPONENTS:
        raise argparse.ArgumentTypeError(f"component must be one of {list(COMPONENTS)}, "
                                         f"got {comp!r}")
    return comp, Path(path)


def merge_swaps(scenario: Mapping[str, ComponentSwap],
                command_line: list[tuple[str, Path]] | None) -> dict[str, ComponentSwap]:
    """The scenario's ``[components]`` with ``--fmu`` replacing their FMU (renames and
    parameters of the scenario kept: they describe the component's connection)."""
    out = dict(scenario)
    for comp, path in command_line or []:
        old = out.get(comp)
        out[comp] = ComponentSwap(comp, path, old.renames if old else {},
                                  old.parameters if old else {})
    return out


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes (an FMU's identity in results and campaigns)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _check_parameters(swap: ComponentSwap, reference: Path, where: str) -> list[str]:
    from .interface import interface

    ref = interface(reference)
    new = interface(swap.fmu, renames=swap.renames)
    problems = []
    for name, value in swap.parameters.items():
        v = new.get(name)
        if name in ref:
            problems.append(f"{where}: parameters.{name} is set by the case (scenario, "
                            "mission, step), not here")
        elif v is None or v["causality"] != "parameter":
            problems.append(f"{where}: parameters.{name}: {swap.fmu.name} has no parameter "
                            f"{name}")
        elif not _type_ok(v["type"], value):
            problems.append(f"{where}: parameters.{name} is {v['type']}, got {value!r}")
    return problems


def _type_ok(typ: str, value: Any) -> bool:
    if typ == "Boolean" or isinstance(value, bool):
        return typ == "Boolean" and isinstance(value, bool)
    return isinstance(value, {"Real": (int, float), "Integer": int, "String": str}.get(
        typ, ()))


def check_swaps(swaps: Mapping[str, ComponentSwap], fmu_dir: str | Path,
                system_of: Callable[[], Any] | None = None) -> list[str]:
    """Every problem of ``swaps`` against our FMUs in ``fmu_dir``, each naming the
    component and variable; empty if they can be connected.

    ``system_of()`` builds the swapped system description: once every replacement has the
    interface asked for, its wiring is checked too (direct feedthrough that closes an
    algebraic loop, a unit mismatch through a rename).
    """
    from .interface import check_interface
    from .zpm_system import COMPONENT_FMUS

    problems: list[str] = []
    structural = False  # a problem that makes wiring the system pointless
    for comp, swap in swaps.items():
        where = f"{comp} ({swap.fmu})"
        if comp not in COMPONENT_FMUS:
            problems.append(f"{comp}: not a component; components: {list(COMPONENT_FMUS)}")
            structural = True
            continue
        if not Path(swap.fmu).is_file():
            problems.append(f"{where}: no such FMU file")
            structural = True
            continue
        reference = Path(fmu_dir) / f"{COMPONENT_FMUS[comp]}.fmu"
        try:
            found = check_interface(reference, swap.fmu, allow_extra_outputs=True,
                                    allow_extra_parameters=True, renames=swap.renames)
        except Exception as exc:  # not an FMU, a broken model description ...
            problems.append(f"{where}: cannot read its model description: {exc}")
            structural = True
            continue
        problems += [f"{where}: {p}" for p in found]
        structural |= any(not p.startswith("dependencies of ") for p in found)
        problems += _check_parameters(swap, reference, where)
    loop = _algebraic_loop(swaps, Path(fmu_dir)) if not any(
        p.endswith(("no such FMU file", "not a component")) or "cannot read" in p
        for p in problems) else None
    if loop:
        problems.append("algebraic loop closed by direct feedthrough: " + " -> ".join(loop))
    elif not structural and system_of is not None:
        from .ssp import SSPError
        from .wiring import wire

        try:
            wire(system_of())
        except SSPError as exc:
            problems.append(f"swapped system: {exc}")
    return problems


def _algebraic_loop(swaps: Mapping[str, ComponentSwap], fmu_dir: Path) -> list[str] | None:
    """A cycle of ``component.variable`` through the point connections of our system and
    the direct dependencies of every output (each replacement's, seen through its
    renames); ``None`` if there is none. After-step connections break loops."""
    from .interface import interface
    from .zpm_system import COMPONENT_FMUS, CONNECTIONS

    edges: dict[str, set[str]] = {}
    for cn in CONNECTIONS:
        if cn.timing == "point":
            edges.setdefault(f"{cn.start_element}.{cn.start_connector}", set()).add(
                f"{cn.end_element}.{cn.end_connector}")
    for comp, ident in COMPONENT_FMUS.items():
        s = swaps.get(comp)
        iface = interface(s.fmu, renames=s.renames) if s else interface(
            fmu_dir / f"{ident}.fmu")
        inputs = [n for n, v in iface.items() if v["causality"] == "input"]
        for n, v in iface.items():
            if v["causality"] == "output":
                for d in inputs if v["depends"] is None else v["depends"]:
                    edges.setdefault(f"{comp}.{d}", set()).add(f"{comp}.{n}")
    state: dict[str, int] = {}  # 1 on the path, 2 done
    for root in sorted(edges):
        if root in state:
            continue
        path, stack = [root], [iter(sorted(edges.get(root, ())))]
        state[root] = 1
        while stack:
            nxt = next(stack[-1], None)
            if nxt is None:
                state[path.pop()] = 2
                stack.pop()
            elif state.get(nxt) == 1:
                return [*path[path.index(nxt):], nxt]
            elif nxt not in state:
                state[nxt] = 1
                path.append(nxt)
                stack.append(iter(sorted(edges.get(nxt, ()))))
    return None


def require_swaps(swaps: Mapping[str, ComponentSwap], fmu_dir: str | Path,
                  system_of: Callable[[], Any] | None = None) -> None:
    """Raise :class:`SwapError` listing every problem of :func:`check_swaps`."""
    problems = check_swaps(swaps, fmu_dir, system_of)
    if problems:
        raise SwapError(problems)


def swap_record(swaps: Mapping[str, ComponentSwap]) -> dict[str, dict[str, Any]]:
    """What a run's metrics.json records of its replacements: file, content hash, renames,
    parameters."""
    return {c: {"fmu": str(Path(s.fmu).resolve()), "sha256": file_sha256(s.fmu),
                "renames": dict(s.renames), "parameters": dict(s.parameters)}
            for c, s in sorted(swaps.items())}


def swaps_to_options(swaps: Mapping[str, ComponentSwap], ship: Callable[[Path], str]
                     ) -> dict[str, dict[str, Any]]:
    """The JSON engine option of a campaign: each FMU by ``ship(path)``, its content
    reference (the campaign's identity holds the content, never a path)."""
    return {c: {"fmu": ship(Path(s.fmu)), "renames": dict(s.renames),
                "parameters": dict(s.parameters)} for c, s in sorted(swaps.items())}


def swaps_from_options(options: Mapping[str, Mapping[str, Any]],
                       resolve: Callable[[str], Path]) -> dict[str, ComponentSwap]:
    """The inverse of :func:`swaps_to_options` in a worker: ``resolve(ref)`` is the local
    copy of the shipped FMU."""
    out = {}
    for comp, o in options.items():
        bad = set(o) - {"fmu", "renames", "parameters"}
        if comp not in COMPONENTS or bad or "fmu" not in o:
            raise ValueError(f"engine option components.{comp}: expected a component of "
                             f"{list(COMPONENTS)} with keys fmu, renames, parameters; got "
                             f"{dict(o)!r}")
        out[comp] = ComponentSwap(comp, resolve(str(o["fmu"])), dict(o.get("renames", {})),
                                  dict(o.get("parameters", {})))
    return out
