"""The master's system loading and wiring checks, done once before any FMU is instantiated.

From a :class:`~cosim.ssp.SystemDescription` and the FMUs' model descriptions:

* every component's FMU is found and has a co-simulation interface;
* every parameter value names a parameter (or input) of its FMU and has its type;
* a component's renames (the FMU's name -> the system's) name variables of its FMU and
  collide with none; the system then knows the variables by the renamed names;
* every connection joins an output to an input of the same type and unit, every input is
  fed by exactly one connection (or bound to a value); connections are grouped into
  :class:`Transfer` s (one per source, target, timing and type: one FMI get and one set
  per group);
* the resolution order (direct-feedthrough sources before their targets; a cycle is an
  algebraic loop) and the step order (every ``after-step`` source before its target).

Every error is an :class:`~cosim.ssp.SSPError` naming the component, variable or connection.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fmpy import read_model_description

from .interface import variable_unit
from .ssp import SSPError, SystemDescription

__all__ = ["Comp", "Transfer", "Wiring", "check_value", "wire"]

_PYTHON_TYPES = {"Real": (float, int), "Integer": (int,), "Boolean": (bool,), "String": (str,)}


@dataclass
class Comp:
    """One component: its FMU, model description and (once instantiated) its slave."""

    name: str
    fmu_path: Path
    md: Any
    variables: dict[str, Any]
    feedthrough: bool = False
    slave: Any = None  # set by cosim.slaves.instantiate
    log: Any = None  # cosim.slaves.FmuLog
    callbacks: Any = None  # kept alive as long as the instance


@dataclass
class Transfer:
    """Values moved from one source component to one target component."""

    source: str
    target: str
    src_vrs: list[int]
    dst_vrs: list[int]
    type: str


@dataclass
class Wiring:
    """The checked system: components, transfers by timing, and the two orders."""

    comps: dict[str, Comp]
    point: list[Transfer] = field(default_factory=list)
    after: list[Transfer] = field(default_factory=list)
    resolve_order: list[str] = field(default_factory=list)
    step_order: list[str] = field(default_factory=list)


def wire(system: SystemDescription, base_dir: str | Path = ".",
         fmu_files: dict[str, Path] | None = None) -> Wiring:
    """Load the model descriptions of ``system`` and check its parameters and wiring."""
    w = Wiring(_load_components(system, Path(base_dir), fmu_files or {}))
    for c in system.components:
        for pname, value in c.parameters.items():
            check_value(w.comps[c.name], pname, value)
    w.point, w.after = _build_transfers(system, w.comps)
    w.resolve_order = _order_resolution(system, w)
    names = [c.name for c in system.components]
    preds = {n: {t.source for t in w.after if t.target == n} for n in names}
    w.step_order = _toposort(names, preds, "cycle of after-step connections")
    return w


def _load_components(system: SystemDescription, base_dir: Path,
                     fmu_files: dict[str, Path]) -> dict[str, Comp]:
    comps: dict[str, Comp] = {}
    for c in system.components:
        if c.name in comps:
            raise SSPError(f"component name {c.name!r} used twice")
        path = Path(fmu_files.get(c.name) or (base_dir / c.source))
        if not path.is_file():
            raise SSPError(f"component {c.name!r}: FMU {path} not found")
        md = read_model_description(str(path))
        if md.coSimulation is None:
            raise SSPError(f"component {c.name!r}: {path.name} has no co-simulation "
                           "interface")
        comps[c.name] = Comp(c.name, path, md, _renamed_variables(c, md, path))
    return comps


def _renamed_variables(c: Any, md: Any, path: Path) -> dict[str, Any]:
    """The FMU's variables by the names the system uses (after ``c.renames``)."""
    own = {v.name: v for v in md.modelVariables}
    renames = getattr(c, "renames", {}) or {}
    unknown = sorted(set(renames) - set(own))
    if unknown:
        raise SSPError(f"component {c.name!r}: renames name variables {unknown} that "
                       f"{path.name} does not have")
    out = {renames.get(n, n): v for n, v in own.items()}
    if len(out) != len(own):
        clash = sorted(ours for theirs, ours in renames.items()
                       if ours in own and ours not in renames)
        raise SSPError(f"component {c.name!r}: renames give {clash} a second variable of "
                       f"{path.name}")
    return out



def check_value(comp: Comp, pname: str, value: Any) -> Any:
    """The model variable that parameter ``pname = value`` of ``comp`` sets, checked."""
    v = comp.variables.get(pname)
    if v is None:
        raise SSPError(f"component {comp.name!r}: unknown parameter {pname!r}")
    if v.causality not in ("parameter", "input"):
        raise SSPError(f"component {comp.name!r}: {pname!r} is an {v.causality}, "
                       "not a parameter")
    if (isinstance(value, bool) and v.type != "Boolean") or \
            not isinstance(value, _PYTHON_TYPES[v.type]):
        raise SSPError(f"component {comp.name!r}: parameter {pname!r} is {v.type}, "
                       f"got {value!r}")
    return v


def _endpoint(comps: dict[str, Comp], cn: Any, el: str, var: str, role: str) -> Any:
    if el not in comps:
        raise SSPError(f"connection {cn}: unknown component {el!r}")
    v = comps[el].variables.get(var)
    if v is None:
        raise SSPError(f"connection {cn}: {el!r} has no variable {var!r}")
    if v.causality != role:
        raise SSPError(f"connection {cn}: {el}.{var} is an {v.causality}, expected an {role}")
    return v


def _build_transfers(system: SystemDescription, comps: dict[str, Comp]
                     ) -> tuple[list[Transfer], list[Transfer]]:
    fed: dict[tuple[str, str], Any] = {}
    groups: dict[tuple[str, str, str, str], Transfer] = {}
    for cn in system.connections:
        src = _endpoint(comps, cn, cn.start_element, cn.start_connector, "output")
        dst = _endpoint(comps, cn, cn.end_element, cn.end_connector, "input")
        if src.type != dst.type:
            raise SSPError(f"connection {cn}: type mismatch {src.type} -> {dst.type}")
        u_src, u_dst = variable_unit(src), variable_unit(dst)
        if u_src and u_dst and u_src != u_dst:  # never converted
            raise SSPError(f"connection {cn}: unit mismatch {u_src} -> {u_dst}")
        key_in = (cn.end_element, cn.end_connector)
        if key_in in fed:
            raise SSPError(f"connection {cn}: input {cn.end_element}.{cn.end_connector} "
                           f"is already fed by {fed[key_in]}")
        fed[key_in] = cn
        t = groups.setdefault((cn.start_element, cn.end_element, cn.timing, src.type),
                              Transfer(cn.start_element, cn.end_element, [], [], src.type))
        t.src_vrs.append(src.valueReference)
        t.dst_vrs.append(dst.valueReference)
    fed_or_bound = set(fed) | {(c.name, p) for c in system.components for p in c.parameters}
    for comp in comps.values():
        for name, v in comp.variables.items():
            if v.causality == "input" and (comp.name, name) not in fed_or_bound:
                raise SSPError(f"component {comp.name!r}: input {name!r} is not connected")
    point = [t for k, t in groups.items() if k[2] == "point"]
    after = [t for k, t in groups.items() if k[2] == "after-step"]
    return point, after


def _order_resolution(system: SystemDescription, w: Wiring) -> list[str]:
    """Components in an order where feedthrough sources are resolved before use."""
    for comp in w.comps.values():
        deps = [u.dependencies for u in comp.md.outputs]
        comp.feedthrough = any(d is None or len(d) > 0 for d in deps)
    names = [c.name for c in system.components]
    preds = {n: {t.source for t in w.point if t.target == n and w.comps[t.source].feedthrough}
             for n in names}
    return _toposort(names, preds, "algebraic loop between direct-feedthrough components")


def _toposort(names: list[str], preds: dict[str, set[str]], what: str) -> list[str]:
    order: list[str] = []
    done: set[str] = set()
    active: list[str] = []

    def visit(n: str) -> None:
        if n in done:
            return
        if n in active:
            cycle = [*active[active.index(n):], n]
            raise SSPError(f"{what}: {' -> '.join(cycle)}")
        active.append(n)
        for p in sorted(preds[n], key=names.index):
            visit(p)
        active.pop()
        done.add(n)
        order.append(n)

    for n in names:
        visit(n)
    return order
