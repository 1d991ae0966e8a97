"""zpm_models is a pure library: no plotting, no console output, nothing of FMI or cosim."""

import ast
from pathlib import Path

import zpm_models

FORBIDDEN = {"matplotlib", "rich", "tqdm", "cosim", "fmpy", "pythonfmu"}
MODULES = sorted(Path(zpm_models.__file__).parent.glob("*.py"))


def test_no_module_of_zpm_models_imports_output_or_fmi_packages():
    found = []
    for path in MODULES:
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level \
                else []
            found += [f"{path.name}:{node.lineno}: {n}" for n in names
                      if n.split(".")[0] in FORBIDDEN]
    assert len(MODULES) > 10 and found == []


def test_no_module_of_zpm_models_prints():
    calls = [f"{path.name}:{node.lineno}" for path in MODULES
             for node in ast.walk(ast.parse(path.read_text()))
             if isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
             and node.func.id == "print"]
    assert calls == []
