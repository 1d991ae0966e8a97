"""System descriptions as SSP 1.0 System Structure Descriptions (``.ssd``, ``.ssp``).

A :class:`SystemDescription` lists components (an FMU each, with parameter values) and the
connections between their variables. It is written and read as a standard
``SystemStructure.ssd`` (validated against the SSP 1.0 schema that fmpy ships), so third-party
masters can load the same file. One extension travels as an SSP annotation (ignored by other
tools): a connection may be marked ``timing="after-step"`` — its value is taken after the
source component has stepped in the current macro step (Gauss-Seidel), e.g. the CMG's mean
momentum rate over the step; all other connections carry values at the communication point.
"""

from __future__ import annotations

import posixpath
import zipfile
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any
from xml.etree import ElementTree as ET

from zpm_models.atomic import atomic_path, atomic_write_bytes

__all__ = [
    "Component",
    "Connection",
    "SSPError",
    "SystemDescription",
    "export_ssp",
    "read_ssd",
    "write_ssd",
]

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "zpm": "https://zpm-cosim.example/ssp/1",
}
ANNOTATION_TYPE = "org.zpm-cosim.coupling"
MASTER_ANNOTATION = "org.zpm-cosim.master"
FMU_MIME = "application/x-fmu-sharedlibrary"
TIMINGS = ("point", "after-step")

for _p, _u in NS.items():
    ET.register_namespace(_p, _u)


class SSPError(ValueError):
    """A system description that cannot be used; the message names the element."""


@dataclass
class Connector:
    """A variable of a component exposed in the SSD (``kind``: input/output/parameter)."""

    name: str
    kind: str
    type: str = "Real"


@dataclass
class Component:
    """One FMU in the system."""

    name: str
    source: str  # path of the .fmu, relative to the .ssd's folder (or inside the .ssp)
    parameters: dict[str, float | int | bool | str] = field(default_factory=dict)
    connectors: list[Connector] = field(default_factory=list)
    # the FMU's variable name -> the name the system's connections and parameters use
    # (a third-party FMU connected without editing it; docs/interop.md)
    renames: dict[str, str] = field(default_factory=dict)

    def fmu_name(self, name: str) -> str:
        """The FMU's own name of the variable the system calls ``name``."""
        return next((theirs for theirs, ours in self.renames.items() if ours == name), name)


@dataclass(frozen=True)
class Connection:
    """``start_element.start_connector -> end_element.end_connector``."""

    start_element: str
    start_connector: str
    end_element: str
    end_connector: str
    timing: str = "point"

    def __str__(self) -> str:
        t = "" if self.timing == "point" else f" [{self.timing}]"
        return (f"{self.start_element}.{self.start_connector} -> "
                f"{self.end_element}.{self.end_connector}{t}")


@dataclass
class SystemDescription:
    """Components, connections and the default experiment of a system of FMUs."""

    name: str
    components: list[Component]
    connections: list[Connection]
    start_time: float = 0.0
    stop_time: float = 1.0
    step_size: float | None = None  # our master's communication step (an annotation)

    def component(self, name: str) -> Component:
        for c in self.components:
            if c.name == name:
                return c
        raise SSPError(f"no component named {name!r}; components: "
                       f"{[c.name for c in self.components]}")


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _value_element(parent: ET.Element, value: float | int | bool | str, ns: str) -> None:
    if isinstance(value, str):
        ET.SubElement(parent, _q(ns, "String"), value=value)
    elif isinstance(value, bool):
        ET.SubElement(parent, _q(ns, "Boolean"), value="true" if value else "false")
    elif isinstance(value, int):
        ET.SubElement(parent, _q(ns, "Integer"), value=str(value))
    else:
        ET.SubElement(parent, _q(ns, "Real"), value=repr(float(value)))


def to_xml(system: SystemDescription) -> bytes:
    """The ``SystemStructure.ssd`` document of ``system``."""
    system = _fmu_names(system)
    root = ET.Element(_q("ssd", "SystemStructureDescription"), version="1.0",
                      name=system.name, generationTool="zpm-cosim")
    sysel = ET.SubElement(root, _q("ssd", "System"), name=system.name)
    elements = ET.SubElement(sysel, _q("ssd", "Elements"))
    for comp in system.components:
        c = ET.SubElement(elements, _q("ssd", "Component"), name=comp.name, type=FMU_MIME,
                          source=comp.source)
        if comp.connectors:
            conns = ET.SubElement(c, _q("ssd", "Connectors"))
            for k in comp.connectors:
                ke = ET.SubElement(conns, _q("ssd", "Connector"), name=k.name, kind=k.kind)
                ET.SubElement(ke, _q("ssc", k.type))
        if comp.parameters:
            pbs = ET.SubElement(c, _q("ssd", "ParameterBindings"))
            pb = ET.SubElement(pbs, _q("ssd", "ParameterBinding"))
            pv = ET.SubElement(pb, _q("ssd", "ParameterValues"))
            ps = ET.SubElement(pv, _q("ssv", "ParameterSet"), version="1.0", name=comp.name)
            params = ET.SubElement(ps, _q("ssv", "Parameters"))
            for pname, value in comp.parameters.items():
                p = ET.SubElement(params, _q("ssv", "Parameter"), name=pname)
                _value_element(p, value, "ssv")
    conns = ET.SubElement(sysel, _q("ssd", "Connections"))
    for cn in system.connections:
        e = ET.SubElement(conns, _q("ssd", "Connection"), startElement=cn.start_element,
                          startConnector=cn.start_connector, endElement=cn.end_element,
                          endConnector=cn.end_connector)
        if cn.timing != "point":
            anns = ET.SubElement(e, _q("ssd", "Annotations"))
            ann = ET.SubElement(anns, _q("ssc", "Annotation"), type=ANNOTATION_TYPE)
            ET.SubElement(ann, _q("zpm", "Coupling"), timing=cn.timing)
    de = ET.SubElement(root, _q("ssd", "DefaultExperiment"), startTime=repr(system.start_time),
                       stopTime=repr(system.stop_time))
    if system.step_size is not None:
        anns = ET.SubElement(de, _q("ssd", "Annotations"))
        ann = ET.SubElement(anns, _q("ssc", "Annotation"), type=MASTER_ANNOTATION)
        ET.SubElement(ann, _q("zpm", "Master"), stepSize=repr(system.step_size))
    ET.indent(root)
    return ET.tostring(root, xml_declaration=True, encoding="UTF-8")


def _fmu_names(system: SystemDescription) -> SystemDescription:
    """``system`` with every renamed variable under the FMU's own name (what an SSD holds:
    other masters know nothing of our renames)."""
    if not any(c.renames for c in system.components):
        return system
    comps = {c.name: c for c in system.components}

    def name(element: str, var: str) -> str:
        c = comps.get(element)
        return var if c is None else c.fmu_name(var)

    out = [Component(c.name, c.source, {c.fmu_name(k): v for k, v in c.parameters.items()},
                     list(c.connectors)) for c in system.components]
    conns = [Connection(cn.start_element, name(cn.start_element, cn.start_connector),
                        cn.end_element, name(cn.end_element, cn.end_connector), cn.timing)
             for cn in system.connections]
    return SystemDescription(system.name, out, conns, system.start_time, system.stop_time,
                             system.step_size)


def validate_schema(xml: bytes, where: str) -> None:
    """Validate against the SSP 1.0 SystemStructureDescription schema shipped with fmpy."""
    import fmpy.ssp
    from lxml import etree

    xsd = Path(fmpy.ssp.__file__).parent / "schema" / "SystemStructureDescription.xsd"
    schema = etree.XMLSchema(file=str(xsd))
    try:
        doc = etree.fromstring(xml)
    except etree.XMLSyntaxError as exc:
        raise SSPError(f"{where}: not well-formed XML: {exc}") from None
    if not schema.validate(doc):
        errs = "; ".join(f"line {e.line}: {e.message}" for e in schema.error_log)
        raise SSPError(f"{where}: not a valid SSP 1.0 system structure description: {errs}")


def write_ssd(system: SystemDescription, path: str | Path) -> Path:
    """Write ``system`` as an .ssd file (schema-checked, atomically)."""
    path = Path(path)
    xml = to_xml(system)
    validate_schema(xml, str(path))
    return atomic_write_bytes(path, xml)


def _parse_value(p: ET.Element, where: str) -> float | int | bool | str:
    e = p.find("ssv:String", NS)
    if e is not None:
        if e.get("value") is None:
            raise SSPError(f"{where}: String without a value")
        return str(e.get("value"))
    for tag, conv in (("Real", float), ("Integer", int), ("Boolean", None)):
        e = p.find(f"ssv:{tag}", NS)
        if e is not None:
            raw = e.get("value")
            if raw is None:
                raise SSPError(f"{where}: {tag} without a value")
            if conv is None:
                if raw not in ("true", "false", "1", "0"):
                    raise SSPError(f"{where}: Boolean value must be true/false, got {raw!r}")
                return raw in ("true", "1")
            try:
                return conv(raw)
            except ValueError:
                raise SSPError(f"{where}: {tag} value {raw!r} is not a number") from None
    raise SSPError(f"{where}: parameter without a Real, Integer, Boolean or String value")


def from_xml(xml: bytes, where: str = "<ssd>") -> SystemDescription:
    """Parse an SSD document (schema-validated first)."""
    validate_schema(xml, where)
    root = ET.fromstring(xml)
    sysel = root.find("ssd:System", NS)
    if sysel is None:
        raise SSPError(f"{where}: no ssd:System")
    comps: list[Component] = []
    for c in sysel.findall("ssd:Elements/ssd:Component", NS):
        name = c.get("name", "")
        comp = Component(name=name, source=c.get("source", ""))
        for k in c.findall("ssd:Connectors/ssd:Connector", NS):
            typ = "Real"
            for t in ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary"):
                if k.find(f"ssc:{t}", NS) is not None:
                    typ = t
            comp.connectors.append(Connector(k.get("name", ""), k.get("kind", ""), typ))
        for p in c.findall("ssd:ParameterBindings/ssd:ParameterBinding/ssd:ParameterValues/"
                           "ssv:ParameterSet/ssv:Parameters/ssv:Parameter", NS):
            pname = p.get("name", "")
            comp.parameters[pname] = _parse_value(p, f"{where}: component {name!r}, "
                                                     f"parameter {pname!r}")
        for pb in c.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
            if pb.get("source"):
                raise SSPError(f"{where}: component {name!r}: external parameter files "
                               f"({pb.get('source')!r}) are not supported; inline them")
        comps.append(comp)
    connections = []
    for e in sysel.findall("ssd:Connections/ssd:Connection", NS):
        timing = "point"
        ann = e.find(f"ssd:Annotations/ssc:Annotation[@type='{ANNOTATION_TYPE}']/zpm:Coupling",
                     NS)
        if ann is not None:
            timing = ann.get("timing", "point")
        cn = Connection(e.get("startElement", ""), e.get("startConnector", ""),
                        e.get("endElement", ""), e.get("endConnector", ""), timing)
        if timing not in TIMINGS:
            raise SSPError(f"{where}: connection {cn}: timing must be one of {TIMINGS}")
        connections.append(cn)
    start, stop, step = 0.0, 1.0, None
    de = root.find("ssd:DefaultExperiment", NS)
    if de is not None:
        start = float(de.get("startTime", 0.0))
        stop = float(de.get("stopTime", 1.0))
        m = de.find(f"ssd:Annotations/ssc:Annotation[@type='{MASTER_ANNOTATION}']/zpm:Master",
                    NS)
        if m is not None and m.get("stepSize"):
            step = float(m.get("stepSize", "0"))
    return SystemDescription(root.get("name", "system"), comps, connections, start, stop, step)


def read_ssd(path: str | Path) -> SystemDescription:
    """Read an ``.ssd`` file, or the ``SystemStructure.ssd`` inside an ``.ssp`` archive."""
    path = Path(path)
    if not path.is_file():
        raise SSPError(f"{path}: no such system description")
    if path.suffix != ".ssp":
        return from_xml(path.read_bytes(), str(path))
    try:
        with zipfile.ZipFile(path) as z:
            try:
                xml = z.read("SystemStructure.ssd")
            except KeyError:
                raise SSPError(f"{path}: no SystemStructure.ssd in the archive") from None
            members = set(z.namelist())
    except zipfile.BadZipFile as exc:
        raise SSPError(f"{path}: not an SSP (zip) archive: {exc}") from None
    system = from_xml(xml, str(path))
    for c in system.components:
        _confine(c, members, path)
    return system


def _confine(comp: Component, members: set[str], archive: Path) -> None:
    """An archive's component loads an FMU of the archive: a relative path without ``..``
    that names one of its members (no absolute path, no URI, nothing outside)."""
    src = comp.source
    parts = PurePosixPath(src).parts
    if not src or "\\" in src or ":" in src or PurePosixPath(src).is_absolute() or \
            ".." in parts or posixpath.normpath(src) not in members:
        raise SSPError(f"{archive}: component {comp.name!r}: source {src!r} is not a file "
                       f"inside the archive; an .ssp's FMUs must be its members (e.g. "
                       f"resources/{comp.name}.fmu)")


def export_ssp(system: SystemDescription, fmu_files: dict[str, Path], path: str | Path
               ) -> Path:
    """Write an ``.ssp`` archive: the SSD plus the FMUs under ``resources/``.

    ``fmu_files`` maps each component's name to its built .fmu; the archive's SSD points
    ``source`` at ``resources/<file>``.
    """
    path = Path(path)
    comps = []
    for c in system.components:
        if c.name not in fmu_files:
            raise SSPError(f"export: no FMU file for component {c.name!r}")
        comps.append(Component(c.name, f"resources/{Path(fmu_files[c.name]).name}",
                               dict(c.parameters), list(c.connectors), dict(c.renames)))
    packed = SystemDescription(system.name, comps, list(system.connections),
                               system.start_time, system.stop_time, system.step_size)
    xml = to_xml(packed)
    validate_schema(xml, str(path))
    with atomic_path(path) as tmp, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", xml)
        for name in sorted({Path(f).name: f for f in fmu_files.values()}):
            src = next(Path(f) for f in fmu_files.values() if Path(f).name == name)
            z.write(src, f"resources/{name}")
    return path


def connectors_from_model_description(md: Any) -> list[Connector]:
    """Connectors for every input and output of an fmpy ModelDescription."""
    out = []
    for v in md.modelVariables:
        if v.causality in ("input", "output"):
            out.append(Connector(v.name, v.causality, v.type))
    return out
