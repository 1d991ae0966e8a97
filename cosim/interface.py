"""Is one FMU a drop-in replacement for another? Compare their interfaces by variable name.

A master connects FMUs by variable name (``sigma_BO[1]``, ``h_cmg_B[2]``), so a replacement
(an FMU from another tool, or a different model of the same component) must offer every
variable of the component it replaces with the same causality, type and unit, must not
need inputs the system does not provide, and must not make an output depend directly on
inputs it did not depend on before (that could close an algebraic loop the master does not
expect). :func:`check_interface` lists every difference by name; :func:`require_interface`
raises :class:`InterfaceError` with that list (for a master to call before a run).

Examples
--------
>>> problems = check_interface("build/fmus/ZpmEnvironment.fmu",
...                            "build/fmus/ZpmEnvironmentC.fmu")   # doctest: +SKIP
>>> problems                                                       # doctest: +SKIP
[]
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

__all__ = ["InterfaceError", "Variable", "check_interface", "interface", "require_interface"]

CAUSALITIES = ("parameter", "input", "output")


class InterfaceError(ValueError):
    """A replacement FMU does not match the interface of the component it replaces.

    Attributes
    ----------
    problems : list of str
        One message per difference, each naming the variable.
    """

    def __init__(self, problems: list[str], reference: str = "", replacement: str = "") -> None:
        self.problems = list(problems)
        head = (f"{replacement} cannot replace {reference}" if reference or replacement
                else "interface mismatch")
        super().__init__(head + ": " + "; ".join(self.problems))


class Variable(dict[str, Any]):
    """One scalar variable of an interface: ``causality``, ``type``, ``unit``, ``start``,
    ``variability`` and ``depends`` (names of the inputs an output depends on directly;
    ``None`` if not declared, i.e. it may depend on all)."""


def _model_description(md: Any) -> Any:
    if isinstance(md, str | Path):
        from fmpy import read_model_description

        return read_model_description(str(md), validate=False)
    return md


def interface(md: Any, causalities: Iterable[str] = CAUSALITIES) -> dict[str, Variable]:
    """The interface of an FMU: variable name -> :class:`Variable`.

    Parameters
    ----------
    md : str, Path or fmpy ModelDescription
        An ``.fmu``, a ``modelDescription.xml``, an extracted FMU folder, or a model
        description read by ``fmpy.read_model_description``.
    causalities : iterable of str
        Which causalities to include.
    """
    md = _model_description(md)
    wanted = set(causalities)
    deps: dict[str, tuple[str, ...] | None] = {}
    for u in md.outputs:
        d = u.dependencies
        deps[u.variable.name] = None if d is None else tuple(sorted(v.name for v in d))
    out: dict[str, Variable] = {}
    for v in md.modelVariables:
        if v.causality not in wanted:
            continue
        unit = v.unit
        if unit is None and v.declaredType is not None:
            unit = getattr(v.declaredType, "unit", None)
        out[v.name] = Variable(causality=v.causality, type=v.type, unit=unit or "",
                               start=v.start, variability=v.variability,
                               depends=deps.get(v.name))
    return out


def _describe(v: Variable) -> str:
    unit = f", {v['unit']}" if v["unit"] else ""
    return f"{v['causality']} {v['type']}{unit}"


def _sorted_names(names: Iterable[str]) -> list[str]:
    return sorted(names, key=lambda n: (n.split("[")[0], n))


def check_interface(reference_md: Any, replacement_md: Any, *, allow_extra_outputs: bool = False,
                    allow_extra_parameters: bool = False, compare_start: bool = False,
                    check_dependencies: bool = True) -> list[str]:
    """Differences that keep ``replacement_md`` from replacing ``reference_md``.

    Parameters
    ----------
    reference_md, replacement_md : str, Path or fmpy ModelDescription
        The FMU the system was made for, and the candidate (see :func:`interface`).
    allow_extra_outputs, allow_extra_parameters : bool
        Accept outputs / parameters the reference does not have (a richer model, such as
        the double-gimbal CMG array with its gimbal angles). Extra inputs are always a
        problem: nothing in the system would drive them.
    compare_start : bool
        Also require equal start values of parameters and inputs (an exact re-implementation).
    check_dependencies : bool
        Report outputs that depend directly on inputs the reference's output does not
        depend on (new direct feedthrough: possible algebraic loop).

    Returns
    -------
    list of str
        One message per difference, each naming the variable; empty if it can replace it.
    """
    ref = interface(reference_md)
    new = interface(replacement_md)
    problems: list[str] = []
    for name in _sorted_names(set(ref) - set(new)):
        problems.append(f"missing variable {name} ({_describe(ref[name])})")
    for name in _sorted_names(set(new) - set(ref)):
        c = new[name]["causality"]
        if (c == "output" and allow_extra_outputs) or (
                c == "parameter" and allow_extra_parameters):
            continue
        problems.append(f"extra variable {name} ({_describe(new[name])})")
    for name in _sorted_names(set(ref) & set(new)):
        a, b = ref[name], new[name]
        for key in ("causality", "type", "unit"):
            if a[key] != b[key]:
                problems.append(f"{key} of {name}: {b[key] or '(none)'!s}, expected "
                                f"{a[key] or '(none)'!s}")
        if a["causality"] != b["causality"]:
            continue
        if compare_start and a["causality"] in ("parameter", "input") and a["start"] != b[
                "start"]:
            problems.append(f"start of {name}: {b['start']}, expected {a['start']}")
        if check_dependencies and a["causality"] == "output":
            da, db = a["depends"], b["depends"]
            if da is not None and (db is None or set(db) - set(da)):
                more = "all inputs" if db is None else ", ".join(sorted(set(db) - set(da)))
                problems.append(f"dependencies of {name}: depends directly on {more}, "
                                "which the reference's output does not")
    return problems


def require_interface(reference_md: Any, replacement_md: Any, **kwargs: Any) -> None:
    """Raise :class:`InterfaceError` unless ``replacement_md`` can replace ``reference_md``.

    Keyword arguments are those of :func:`check_interface`.
    """
    problems = check_interface(reference_md, replacement_md, **kwargs)
    if problems:
        raise InterfaceError(problems, str(getattr(reference_md, "modelName", reference_md)),
                             str(getattr(replacement_md, "modelName", replacement_md)))
