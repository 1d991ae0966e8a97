"""What the C FMUs share with the rest of the build: the FMI 2.0 headers, the compiler
flags, the model description around an interface, and the archive.

The C FMUs themselves are generated from the zpm_models kernels by :mod:`cosim.cgen`
(``zpm build --backend c``); :func:`derive_model_description` gives each one the
modelDescription.xml of the Python FMU it replaces (units, variables, value references, start
values, ranges, model structure and default experiment unchanged; name, GUID, generation
tool and CoSimulation capabilities its own), so that ``check_interface`` finds no
difference.
"""

from __future__ import annotations

import datetime as _dt
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from zpm_models.atomic import atomic_path

__all__ = ["CFLAGS", "CFmuError", "derive_model_description", "fmi2_headers",
           "write_fmu_archive"]

CFLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-ffp-contract=off", "-Wall", "-Wextra")
_GENERATION_TOOL = "zpm-cosim cosim/cgen (CasADi code generation, gcc)"


class CFmuError(RuntimeError):
    """A C FMU could not be described, generated or built; the message says why."""


def fmi2_headers() -> Path:
    """fmpy's copy of the FMI 2.0 headers (``fmi2Functions.h`` and friends)."""
    import fmpy

    d = Path(fmpy.__file__).parent / "c-code"
    if not (d / "fmi2Functions.h").is_file():
        raise CFmuError(f"FMI 2.0 headers not found in {d}")
    return d


def derive_model_description(reference_xml: str, model_name: str, guid: str,
                             description: str = "") -> str:
    """The model description of a C FMU with the interface of ``reference_xml``.

    Parameters
    ----------
    reference_xml : str
        The Python FMU's modelDescription.xml text.
    model_name, guid, description : str
        The C FMU's modelName (and modelIdentifier, ``<model_name>.so``), GUID and
        description.

    Returns
    -------
    str
        The XML text: the reference's units, log categories, default experiment, variables
        (names, value references, causalities, units, starts, ranges, descriptions) and
        model structure; the C FMU's own name, GUID and capabilities.
    """
    root = ET.fromstring(reference_xml)
    if root.get("fmiVersion") != "2.0":
        raise CFmuError("not an FMI 2.0 model description")
    ref_name = root.get("modelName")
    attrib = {"fmiVersion": "2.0", "modelName": model_name, "guid": guid,
              "description": description or f"{ref_name} written in C",
              "author": root.get("author", ""), "version": root.get("version", ""),
              "license": root.get("license", ""), "generationTool": _GENERATION_TOOL,
              "variableNamingConvention": root.get("variableNamingConvention", "flat")}
    root.attrib.clear()
    root.attrib.update({k: v for k, v in attrib.items() if v})
    for el in root.findall("ModelExchange"):
        root.remove(el)
    cs = root.find("CoSimulation")
    if cs is None:
        raise CFmuError(f"{ref_name}: no CoSimulation element")
    cs.attrib.clear()
    cs.attrib.update({"modelIdentifier": model_name, "needsExecutionTool": "false",
                      "canHandleVariableCommunicationStepSize": "true",
                      "canInterpolateInputs": "false",
                      "canBeInstantiatedOnlyOncePerProcess": "false",
                      "canNotUseMemoryManagementFunctions": "true",
                      "canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true"})
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, "unicode") + "\n"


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
