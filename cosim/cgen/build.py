"""``zpm build --backend c``: the C FMUs of :data:`cosim.cgen.models.MODELS`.

For one model: the CasADi Functions of :mod:`cosim.cgen.models` become ``<folder>_gen.c``
(``CodeGenerator``), the variable tables ``zpm_model.h`` come from ``zpm_models.interfaces``
(the same ``Interface.scalars`` the Python FMU registers), and the modelDescription.xml is
the Python FMU's own (its slave class instantiated in-process and asked for its XML, so the
two cannot differ), with this FMU's name, GUID, capabilities and ``<SourceFiles>``. With the
shared shell ``fmus/_cshell/zpm_cshell.c`` they are compiled by gcc into
``binaries/linux64/<model_name>.so`` and zipped with ``sources/`` (so ``fmpy compile`` builds
it anywhere) and ``resources/``, then checked with ``fmpy validate``.
"""

from __future__ import annotations

import importlib.util
import math
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

import casadi as ca

from cosim.c_fmu import (
    CFLAGS,
    CFmuError,
    derive_model_description,
    fmi2_headers,
    write_fmu_archive,
)
from cosim.fmu_build import DEFAULT_DEST, DEFAULT_OPTIONS, FMUS_DIR

from .checks import Check
from .models import MODELS, CModel

__all__ = ["SHELL", "build_c", "build_model", "c_model_description", "generate_sources"]

SHELL = FMUS_DIR / "_cshell" / "zpm_cshell.c"
# the math functions through pointers: no libm to link (fmus/_cshell/zpm_libm.h says why)
LIBM = FMUS_DIR / "_cshell" / "zpm_libm.h"
_KIND = {"Real": "R", "Integer": "I", "Boolean": "B", "String": "S"}


def _load(name: str, path: Path) -> Any:
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def _python_slave_xml(model: CModel) -> str:
    """The modelDescription.xml the Python FMU of ``model.folder`` writes (PythonFMU's XML
    completed by ``ZpmSlave.to_xml``), from an in-process instance of its slave class."""
    common = FMUS_DIR / "_common"
    folder = FMUS_DIR / model.folder
    added = [str(p) for p in (common, folder) if str(p) not in sys.path]
    sys.path[:0] = added
    try:
        base = _fmu_common()
        script = next(folder.glob("*.py"))
        mod = _load(f"cgen_{model.folder}", script)
        cls = next(c for c in vars(mod).values() if isinstance(c, type)
                   and issubclass(c, base.ZpmSlave) and c is not base.ZpmSlave)
        with tempfile.TemporaryDirectory() as tmp:
            slave = cls(instance_name="cgen", resources=tmp)
        root = slave.to_xml({k: str(v).lower() for k, v in DEFAULT_OPTIONS.items()})
    finally:
        for p in added:
            sys.path.remove(p)
    return ET.tostring(root, "unicode")


def c_model_description(model: CModel, reference_xml: str | None = None) -> str:
    """modelDescription.xml of the C FMU: the Python FMU's interface (``reference_xml``,
    default: from its slave class), this FMU's identity, and the sources ``fmpy compile``
    builds."""
    text = derive_model_description(reference_xml or _python_slave_xml(model),
                                    model.model_name, model.guid, model.description)
    root = ET.fromstring(text)
    cs = root.find("CoSimulation")
    sf = ET.SubElement(cs, "SourceFiles")
    for name in (SHELL.name, f"{model.folder}_gen.c"):
        ET.SubElement(sf, "File", name=name)
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, "unicode") + "\n"


# ---------------------------------------------------------------------- C sources
def _c_string(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def _c_double(x: float) -> str:
    if math.isinf(x):
        return "INFINITY" if x > 0 else "(-INFINITY)"
    return repr(float(x))


def _table(ctype: str, name: str, items: list[str], size: str) -> list[str]:
    return [f"static const {ctype} {name}[{size}] = {{", *(f"    {x}," for x in items), "};"]


def model_header(model: CModel, funcs: list[ca.Function],
                 checks: list[Check] | None = None) -> str:
    """``zpm_model.h``: identity, sizes and the variable tables by value reference (from
    ``model.interface.scalars``), the generated Functions the shell calls, and for each
    initialisation check (:meth:`CModel.trace_all`) the variable it names and its rule."""

    scalars = model.interface.scalars(model.sources())
    n = len(scalars)
    vr = {s.name: i for i, s in enumerate(scalars)}
    outs = [i for i, s in enumerate(scalars) if s.causality == "output"]
    strings = [i for i, s in enumerate(scalars) if s.kind == "String"]
    dt_vr = vr[model.dt_max] if model.dt_max else -1
    seg_vr = strings[0] if model.n_seg else -1

    def start(s: Any) -> str:
        return "0.0" if s.kind == "String" else _c_double(float(s.start))

    lines = [f"/* generated by cosim/cgen/build.py for {model.model_name}: do not edit */",
             "#ifndef ZPM_MODEL_H", "#define ZPM_MODEL_H", "#include <math.h>",
             f'#include "{model.folder}_gen.h"', "",
             f"#define MODEL_NAME {_c_string(model.model_name)}",
             f"#define MODEL_GUID {_c_string(model.guid)}",
             f"#define N_VARS {n}", f"#define N_X {max(model.n_x, 1)}",
             f"#define N_SEG {max(model.n_seg, 1)}", f"#define HAS_SEG {int(bool(model.n_seg))}",
             f"#define N_OUT {len(outs)}", f"#define FEEDTHROUGH {int(model.feedthrough)}",
             f"#define VR_DT_MAX {dt_vr}", f"#define VR_SEG_FILE {seg_vr}",
             f"#define MAX_SUBSTEPS {_fmu_common().MAX_SUBSTEPS}",
             f"#define SZ_ARG {max(f.sz_arg() for f in funcs)}",
             f"#define SZ_RES {max(f.sz_res() for f in funcs)}",
             f"#define SZ_IW {max(f.sz_iw() for f in funcs) + 1}",
             f"#define SZ_W {max(f.sz_w() for f in funcs) + 1}"]
    lines += [f"#define ZPM_{p.upper()} {model.prefix}{p}" for p in
              ("init", "pre", "sub", "post", "out", "chk")]
    checks = checks or []
    by_name = {var.name: var.names() for var in model.interface}
    lines.append(f"#define N_CHK {len(checks)}")
    lines += [f"#define {k} {v}" for k, v in model.defines.items()]
    lines.append("")
    lines += _table("char *const", "VAR_NAME", [_c_string(s.name) for s in scalars], "N_VARS")
    lines += _table("char", "VAR_TYPE", [f"'{_KIND[s.kind]}'" for s in scalars], "N_VARS")
    lines += _table("char", "VAR_CAUSALITY", [f"'{s.causality[0]}'" for s in scalars],
                    "N_VARS")
    lines += _table("char *const", "VAR_UNIT", [_c_string(s.unit or "") for s in scalars],
                    "N_VARS")
    lines += _table("double", "VAR_START", [start(s) for s in scalars], "N_VARS")
    lines += _table("char *const", "VAR_START_STR",
                    [_c_string(str(s.start)) if s.kind == "String" else "0"
                     for s in scalars], "N_VARS")
    lines += _table("double", "VAR_MIN", [_c_double(s.lo) for s in scalars], "N_VARS")
    lines += _table("double", "VAR_MAX", [_c_double(s.hi) for s in scalars], "N_VARS")
    lines += _table("unsigned char", "VAR_LO_OPEN", [str(int(s.lo_open)) for s in scalars],
                    "N_VARS")
    lines += _table("int", "OUT_VR", [str(i) for i in outs], "N_OUT")
    n_chk = str(max(len(checks), 1))
    lines += _table("int", "CHK_VR", [str(vr[by_name[c.variable][0]]) for c in checks] or
                    ["0"], n_chk)
    lines += _table("int", "CHK_NV", [str(len(by_name[c.variable])) for c in checks] or
                    ["0"], n_chk)
    lines += _table("char *const", "CHK_NAME", [_c_string(c.variable) for c in checks] or
                    ['""'], n_chk)
    lines += _table("char *const", "CHK_RULE", [_c_string(c.rule) for c in checks] or
                    ['""'], n_chk)
    lines += ["", "#endif", ""]
    return "\n".join(lines)


def _fmu_common() -> Any:
    """``fmus/_common/fmu_common.py``, the Python FMUs' base (``MAX_SUBSTEPS``, ``ZpmSlave``),
    loaded once under the name the slave scripts import it by."""
    mod = sys.modules.get("fmu_common")
    if mod is None or Path(getattr(mod, "__file__", "")) != FMUS_DIR / "_common" / "fmu_common.py":
        mod = _load("fmu_common", FMUS_DIR / "_common" / "fmu_common.py")
    return mod


def generate_sources(model: CModel, out: Path) -> list[Path]:
    """Write ``<folder>_gen.c/.h`` (CasADi), ``zpm_model.h`` and the shell into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    funcs, checks = model.trace_all()
    cg = ca.CodeGenerator(f"{model.folder}_gen.c", {"with_header": True})
    for f in funcs:
        cg.add(f)
    cg.generate(str(out) + "/")
    gen = out / f"{model.folder}_gen.c"
    text = gen.read_text()
    if text.count("#include <math.h>\n") != 1:
        raise CFmuError(f"{gen.name}: expected one '#include <math.h>' to follow with "
                        f"{LIBM.name}")
    gen.write_text(text.replace("#include <math.h>\n",
                                f'#include <math.h>\n#include "{LIBM.name}"\n'))
    (out / "zpm_model.h").write_text(model_header(model, funcs, checks))
    shutil.copy(SHELL, out / SHELL.name)
    shutil.copy(LIBM, out / LIBM.name)
    return [out / SHELL.name, gen, out / f"{model.folder}_gen.h", out / "zpm_model.h",
            out / LIBM.name]


def compile_shared(sources: list[Path], so: Path) -> None:
    """gcc the C files of ``sources`` (headers next to them) into ``so``."""
    gcc = shutil.which("gcc")
    if gcc is None:
        raise CFmuError("gcc not found on PATH: cannot compile the C FMUs")
    inc = sorted({str(p.parent) for p in sources})
    cmd = [gcc, *CFLAGS, *(f"-I{d}" for d in inc), f"-I{fmi2_headers()}",
           *[str(p) for p in sources if p.suffix == ".c"], "-o", str(so)]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise CFmuError(f"{so.name}: gcc failed:\n{' '.join(cmd)}\n{proc.stderr}")


def build_model(model: CModel, dest: Path | str = DEFAULT_DEST, validate: bool = True,
                reference_xml: str | None = None) -> Path:
    """Generate, compile and zip one C FMU into ``dest/<model_name>.fmu``."""
    dest = Path(dest).resolve()
    dest.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"zpm_cgen_{model.folder}_") as tmp:
        src = Path(tmp) / "sources"
        files = generate_sources(model, src)
        so = Path(tmp) / f"{model.model_name}.so"
        compile_shared(files, so)
        res = Path(tmp) / "resources"
        res.mkdir()
        resources = model.resources(res) if model.resources else []
        target = dest / f"{model.model_name}.fmu"
        md = c_model_description(model, reference_xml)
        entries = {"modelDescription.xml": md.encode(),
                   f"binaries/linux64/{model.model_name}.so": so.read_bytes()}
        entries.update({f"sources/{p.name}": p.read_bytes() for p in files})
        entries.update({f"resources/{r}": (res / r).read_bytes() for r in resources})
        readme = FMUS_DIR / model.folder / "readme.md"
        if readme.is_file():
            entries["documentation/readme.md"] = readme.read_bytes()
        write_fmu_archive(target, entries)
    if validate:
        from fmpy.validation import validate_fmu

        problems = validate_fmu(str(target))
        if problems:
            raise CFmuError(f"{target.name}: " + "; ".join(map(str, problems)))
    return target


def build_c(dest: Path | str = DEFAULT_DEST, names: list[str] | None = None,
            validate: bool = True) -> dict[str, Path]:
    """Build the C FMUs (``names``: Python FMU folder names; default all); folder -> .fmu."""
    unknown = sorted(set(names or ()) - set(MODELS))
    if unknown:
        raise CFmuError(f"no C backend for {unknown}; available: {sorted(MODELS)}")
    return {k: build_model(m, dest, validate) for k, m in MODELS.items()
            if not names or k in names}
