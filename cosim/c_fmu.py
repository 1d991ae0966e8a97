"""Build FMUs written in C against the FMI 2.0 headers (not by PythonFMU).

A folder ``fmus/<name>/`` with a ``c_fmu.toml`` (deliberately not ``fmu.toml``, which
``zpm build`` would hand to PythonFMU) is a C FMU::

    [c_fmu]
    model_name = "ZpmEnvironmentC"       # modelName and modelIdentifier (<id>.so)
    guid = "{3f3253f4-...}"
    description = "..."
    sources = ["zpm_environment_c.c"]
    interface_of = "zpm_environment"      # optional: the PythonFMU folder whose interface
                                          # the modelDescription.xml is derived from
    documentation = ["readme.md"]

Next to it lies ``modelDescription.xml``. For an interface copy (``interface_of``) it is
written by :func:`update_model_description` from the reference FMU's model description
(units, variables, value references, start values, ranges, model structure and default
experiment unchanged; name, GUID, generation tool and CoSimulation capabilities replaced),
and ``tests/interop`` checks that it still equals what the reference FMU gives today.

:func:`build_c_fmu` generates ``<folder>_md.h`` from the modelDescription.xml (tables of
name, type, causality, unit, start, min and max by value reference, one ``VR_<name>``
macro per variable, ``MODEL_GUID``), compiles the sources with gcc against fmpy's FMI 2.0
headers (``fmpy/c-code``) into ``binaries/linux64/<model_name>.so``, zips the ``.fmu``
(with ``sources/`` and ``documentation/``) and checks it with ``fmpy validate``.
"""

from __future__ import annotations

import datetime as _dt
import math
import re
import shutil
import subprocess
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

from zpm_models.atomic import atomic_path

from .fmu_build import DEFAULT_DEST, FMUS_DIR, read_toml

__all__ = [
    "CFmuError",
    "CFmuSpec",
    "build_all_c",
    "build_c_fmu",
    "derive_model_description",
    "discover_c",
    "fmi2_headers",
    "generate_header",
    "load_c_spec",
    "update_model_description",
    "write_fmu_archive",
]

CFLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-ffp-contract=off", "-Wall", "-Wextra")
_KEYS = frozenset({"model_name", "guid", "description", "sources", "interface_of",
                   "documentation"})
_GENERATION_TOOL = "zpm-cosim cosim/c_fmu.py (gcc)"


class CFmuError(RuntimeError):
    """A C FMU could not be described, generated or built; the message says why."""


@dataclass(frozen=True)
class CFmuSpec:
    """One C FMU folder, as described by its ``c_fmu.toml``."""

    folder: Path
    model_name: str
    guid: str
    description: str
    sources: tuple[str, ...]
    interface_of: str | None = None
    documentation: tuple[str, ...] = ()

    @property
    def header_name(self) -> str:
        return f"{self.folder.name}_md.h"

    @property
    def model_description(self) -> Path:
        return self.folder / "modelDescription.xml"


def load_c_spec(folder: Path) -> CFmuSpec:
    """Read and check ``folder/c_fmu.toml``."""
    folder = Path(folder)
    path = folder / "c_fmu.toml"
    data = read_toml(path, CFmuError)
    c = data.get("c_fmu")
    if set(data) != {"c_fmu"} or not isinstance(c, dict):
        raise CFmuError(f"{path}: expected exactly one table [c_fmu]")
    bad = set(c) - _KEYS
    if bad:
        raise CFmuError(f"{path}: unknown key(s) {sorted(bad)}; allowed: {sorted(_KEYS)}")
    missing = {"model_name", "guid", "sources"} - set(c)
    if missing:
        raise CFmuError(f"{path}: missing key(s) {sorted(missing)}")
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", c["model_name"]):
        raise CFmuError(f"{path}: model_name must be a C identifier, got {c['model_name']!r}")
    spec = CFmuSpec(folder=folder, model_name=c["model_name"], guid=str(c["guid"]),
                    description=str(c.get("description", "")),
                    sources=tuple(c["sources"]), interface_of=c.get("interface_of"),
                    documentation=tuple(c.get("documentation", ())))
    for f in spec.sources + spec.documentation:
        if not (folder / f).is_file():
            raise CFmuError(f"{path}: file {f!r} not found in {folder}")
    return spec


def discover_c(fmus_dir: Path = FMUS_DIR) -> list[CFmuSpec]:
    """All C FMU folders (with a ``c_fmu.toml``) under ``fmus_dir``, sorted by name."""
    return [load_c_spec(p.parent) for p in sorted(Path(fmus_dir).glob("*/c_fmu.toml"))]


def fmi2_headers() -> Path:
    """fmpy's copy of the FMI 2.0 headers (``fmi2Functions.h`` and friends)."""
    import fmpy

    d = Path(fmpy.__file__).parent / "c-code"
    if not (d / "fmi2Functions.h").is_file():
        raise CFmuError(f"FMI 2.0 headers not found in {d}")
    return d


# ---------------------------------------------------------------------- model description
def derive_model_description(reference: Path | str, spec: CFmuSpec) -> str:
    """The model description of ``spec`` with the interface of the FMU ``reference``.

    Parameters
    ----------
    reference : Path or str
        The reference ``.fmu`` (or its ``modelDescription.xml``).
    spec : CFmuSpec
        Supplies model name, identifier, GUID and description.

    Returns
    -------
    str
        The XML text: the reference's units, log categories, default experiment, variables
        (names, value references, causalities, units, starts, ranges, descriptions) and
        model structure; the C FMU's own name, GUID and capabilities.
    """
    reference = Path(reference)
    if reference.suffix == ".fmu":
        with zipfile.ZipFile(reference) as zf:
            text = zf.read("modelDescription.xml").decode()
    else:
        text = reference.read_text()
    root = ET.fromstring(text)
    if root.get("fmiVersion") != "2.0":
        raise CFmuError(f"{reference}: not an FMI 2.0 model description")
    ref_name = root.get("modelName")
    attrib = {"fmiVersion": "2.0", "modelName": spec.model_name, "guid": spec.guid,
              "description": spec.description or f"{ref_name} written in C",
              "author": root.get("author", ""), "version": root.get("version", ""),
              "license": root.get("license", ""), "generationTool": _GENERATION_TOOL,
              "variableNamingConvention": root.get("variableNamingConvention", "flat")}
    root.attrib.clear()
    root.attrib.update({k: v for k, v in attrib.items() if v})
    for tag in ("ModelExchange",):
        for el in root.findall(tag):
            root.remove(el)
    cs = root.find("CoSimulation")
    if cs is None:
        raise CFmuError(f"{reference}: no CoSimulation element")
    cs.attrib.clear()
    cs.attrib.update({"modelIdentifier": spec.model_name, "needsExecutionTool": "false",
                      "canHandleVariableCommunicationStepSize": "true",
                      "canInterpolateInputs": "false",
                      "canBeInstantiatedOnlyOncePerProcess": "false",
                      "canNotUseMemoryManagementFunctions": "true",
                      "canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true"})
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, "unicode") + "\n"


def update_model_description(spec: CFmuSpec, reference: Path | str) -> Path:
    """Write ``spec``'s modelDescription.xml derived from the FMU ``reference``."""
    if spec.interface_of is None:
        raise CFmuError(f"{spec.folder}: c_fmu.toml has no interface_of")
    path = spec.model_description
    path.write_text(derive_model_description(reference, spec))
    return path


# ---------------------------------------------------------------------- header
def _c_string(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _c_double(x: float) -> str:
    if math.isinf(x):
        return "INFINITY" if x > 0 else "(-INFINITY)"
    return repr(float(x))


def _macro(name: str) -> str:
    return "VR_" + re.sub(r"_+$", "", re.sub(r"[^A-Za-z0-9_]+", "_", name))


def generate_header(model_description: str, guid: str) -> str:
    """C header with the variable tables of a model description (see module docstring).

    Parameters
    ----------
    model_description : str
        The XML text.
    guid : str
        Must equal the model description's GUID (the FMU checks it at instantiation).
    """
    root = ET.fromstring(model_description)
    if root.get("guid") != guid:
        raise CFmuError(f"modelDescription guid {root.get('guid')} != c_fmu.toml guid {guid}")
    rows: dict[int, tuple[str, str, str, str, float, float, float]] = {}
    for sv in root.iter("ScalarVariable"):
        vr = int(sv.get("valueReference"))
        typ = sv[0]
        kind = {"Real": "R", "Boolean": "B"}.get(typ.tag)
        if kind is None:
            raise CFmuError(f"{sv.get('name')}: type {typ.tag} not supported by the C FMUs")
        start = typ.get("start")
        if kind == "B":
            s = 1.0 if start in ("true", "1") else 0.0
        else:
            s = float(start) if start is not None else 0.0
        lo = float(typ.get("min", "-inf"))
        hi = float(typ.get("max", "inf"))
        if vr in rows:
            raise CFmuError(f"value reference {vr} used twice")
        rows[vr] = (sv.get("name"), kind, sv.get("causality", "local")[0],
                    typ.get("unit", ""), s, lo, hi)
    n = len(rows)
    if sorted(rows) != list(range(n)):
        raise CFmuError("value references must be 0..N-1")
    order = [rows[i] for i in range(n)]
    macros = [_macro(r[0]) for r in order]
    if len(set(macros)) != n:
        raise CFmuError("variable names collide as C macros")
    lines = ["/* generated by cosim/c_fmu.py from modelDescription.xml; do not edit */",
             "#ifndef ZPM_C_FMU_MD_H", "#define ZPM_C_FMU_MD_H", "#include <math.h>", "",
             f"#define MODEL_GUID {_c_string(guid)}", f"#define N_VARS {n}", ""]
    lines += [f"#define {m} {i}" for i, m in enumerate(macros)]

    def table(ctype: str, name: str, items: list[str]) -> None:
        lines.append(f"static const {ctype} {name}[N_VARS] = {{")
        lines.extend(f"    {x}," for x in items)
        lines.append("};")

    lines.append("")
    table("char *const", "VAR_NAME", [_c_string(r[0]) for r in order])
    table("char", "VAR_TYPE", [f"'{r[1]}'" for r in order])
    table("char", "VAR_CAUSALITY", [f"'{r[2]}'" for r in order])
    table("char *const", "VAR_UNIT", [_c_string(r[3]) for r in order])
    table("double", "VAR_START", [_c_double(r[4]) for r in order])
    table("double", "VAR_MIN", [_c_double(r[5]) for r in order])
    table("double", "VAR_MAX", [_c_double(r[6]) for r in order])
    lines += ["", "#endif", ""]
    return "\n".join(lines)


# ---------------------------------------------------------------------- build
def write_fmu_archive(target: Path, entries: dict[str, bytes]) -> Path:
    """Zip ``entries`` (archive name -> bytes) into ``target`` atomically, reproducibly (fixed
    time stamps and modes)."""
    stamp = _dt.datetime(2026, 1, 1).timetuple()[:6]
    with atomic_path(target) as part, zipfile.ZipFile(part, "w") as zf:
        for arcname, data in entries.items():
            info = zipfile.ZipInfo(arcname, date_time=stamp)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, data)
    return target


def build_c_fmu(folder: Path | str, dest: Path | str = DEFAULT_DEST, validate: bool = True,
                reference: Path | str | None = None) -> Path:
    """Compile the C FMU of ``folder`` into ``dest/<model_name>.fmu``.

    Parameters
    ----------
    folder : Path or str
        The FMU folder (``c_fmu.toml``, ``modelDescription.xml``, the sources).
    dest : Path or str
        Output folder.
    validate : bool
        Run ``fmpy validate`` on the result and fail on any problem.
    reference : Path or str, optional
        The built reference FMU (``interface_of``): fail unless the folder's
        modelDescription.xml equals :func:`derive_model_description` of it.

    Returns
    -------
    Path
        The ``.fmu``.

    Raises
    ------
    CFmuError
        No gcc, a compiler error, a stale model description or a validation problem.
    """
    spec = load_c_spec(Path(folder))
    gcc = shutil.which("gcc")
    if gcc is None:
        raise CFmuError("gcc not found on PATH: cannot compile the C FMUs")
    if not spec.model_description.is_file():
        raise CFmuError(f"{spec.model_description} not found (update_model_description)")
    md_text = spec.model_description.read_text()
    if reference is not None and derive_model_description(reference, spec) != md_text:
        raise CFmuError(f"{spec.model_description} differs from the interface of {reference}: "
                        "run `zpm build-c --update-model-description`")
    dest = Path(dest).resolve()
    dest.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"zpm_cbuild_{spec.folder.name}_") as tmp:
        tmpd = Path(tmp)
        header = tmpd / spec.header_name
        header.write_text(generate_header(md_text, spec.guid))
        so = tmpd / f"{spec.model_name}.so"
        cmd = [gcc, *CFLAGS, f"-I{tmpd}", f"-I{fmi2_headers()}",
               *[str(spec.folder / s) for s in spec.sources], "-o", str(so), "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if proc.returncode != 0:
            raise CFmuError(f"{spec.folder.name}: gcc failed:\n{' '.join(cmd)}\n{proc.stderr}")
        target = dest / f"{spec.model_name}.fmu"
        entries = {"modelDescription.xml": md_text.encode(),
                   f"binaries/linux64/{spec.model_name}.so": so.read_bytes()}
        entries.update({f"sources/{Path(s).name}": (spec.folder / s).read_bytes()
                        for s in spec.sources})
        entries[f"sources/{spec.header_name}"] = header.read_bytes()
        entries.update({f"documentation/{Path(d).name}": (spec.folder / d).read_bytes()
                        for d in spec.documentation})
        write_fmu_archive(target, entries)
    if validate:
        from fmpy.validation import validate_fmu

        problems = validate_fmu(str(target))
        if problems:
            raise CFmuError(f"{target.name}: " + "; ".join(map(str, problems)))
    return target


def build_all_c(dest: Path | str = DEFAULT_DEST, fmus_dir: Path = FMUS_DIR,
                validate: bool = True) -> dict[str, Path]:
    """Build every C FMU folder of ``fmus_dir``; returns folder name -> ``.fmu``."""
    return {s.folder.name: build_c_fmu(s.folder, dest, validate) for s in discover_c(fmus_dir)}
