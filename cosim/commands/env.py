"""``zpm env``: the environment a non-Python FMI host needs to run the zpm FMUs.

A PythonFMU binary (``binaries/linux64/<model>.so``) embeds CPython but is not linked
against ``libpython``: its ``Py*`` symbols are undefined and must already be in the process
(``dlopen`` with ``RTLD_NOW`` fails with ``undefined symbol: _Py_NoneStruct`` otherwise).
On instantiation it calls a bare ``Py_Initialize()`` (PythonFMU 0.7,
``src/pythonfmu/PyState.hpp``) and inserts the FMU's ``resources`` folder in ``sys.path``;
it sets no Python home. Python then derives its prefix from the first ``python3`` on
``PATH`` (or its build-time prefix): a different ``python3`` earlier on ``PATH`` gives the
wrong standard library (``ModuleNotFoundError: No module named 'math'``). So a host needs

* ``LD_PRELOAD`` = the shared ``libpython3.x.so`` of the interpreter the FMUs were built
  and tested with (or the host links or ``dlopen(RTLD_GLOBAL)``\\ s it itself);
* ``PYTHONHOME`` = that interpreter's installation prefix (its standard library);
* ``PYTHONPATH`` = the ``site-packages`` holding numpy and scipy (this virtual environment's:
  the versions the tests use);
* ``PYTHONNOUSERSITE=1`` (recommended): no packages from ``~/.local`` shadow them.

The project itself (``zpm_models``, ``cosim``) is not needed: each FMU bundles its modules.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import subprocess
import sys
import sysconfig
from pathlib import Path

NAME = "env"
HELP = ("print the environment (LD_PRELOAD, PYTHONHOME, PYTHONPATH) a non-Python FMI host "
        "needs to load the zpm FMUs")

__all__ = ["HostEnvironment", "host_environment"]


class HostEnvironment(dict[str, str]):
    """The variables to set (name -> value), with the problems found while deriving them.

    Attributes
    ----------
    problems : list of str
        Why a host could not use these settings (e.g. no shared libpython); empty if none.
    """

    problems: list[str]


def _libpython() -> tuple[Path | None, str | None]:
    """Path of this interpreter's shared libpython, or ``(None, reason)``."""
    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        return None, (f"{sys.executable} was built without --enable-shared: there is no "
                      "libpython shared library to LD_PRELOAD; use a Python built with it")
    name = sysconfig.get_config_var("INSTSONAME") or sysconfig.get_config_var("LDLIBRARY")
    dirs = [sysconfig.get_config_var("LIBDIR"), Path(sys.base_exec_prefix) / "lib"]
    multiarch = sysconfig.get_config_var("MULTIARCH")
    if multiarch:
        dirs.append(Path(sysconfig.get_config_var("LIBDIR") or "/usr/lib") / multiarch)
    for d in dirs:
        if d and (Path(d) / name).exists():
            return (Path(d) / name).resolve(), None
    return None, f"{name} not found in {[str(d) for d in dirs if d]}"


def host_environment() -> HostEnvironment:
    """Settings for a non-Python FMI host, for the interpreter running this function.

    Returns
    -------
    HostEnvironment
        ``LD_PRELOAD``, ``PYTHONHOME``, ``PYTHONPATH`` and ``PYTHONNOUSERSITE``;
        ``.problems`` lists what is missing (then the settings are incomplete).
    """
    env = HostEnvironment()
    env.problems = []
    lib, why = _libpython()
    if lib is None:
        env.problems.append(str(why))
    else:
        env["LD_PRELOAD"] = str(lib)
    env["PYTHONHOME"] = str(Path(sys.base_prefix).resolve())
    paths: list[str] = []
    for key in ("purelib", "platlib"):
        p = str(Path(sysconfig.get_paths()[key]).resolve())
        if p not in paths:
            paths.append(p)
    env["PYTHONPATH"] = os.pathsep.join(paths)
    env["PYTHONNOUSERSITE"] = "1"
    for mod in ("numpy", "scipy"):
        try:
            m = __import__(mod)
        except ImportError:
            env.problems.append(f"{mod} is not installed in {paths}; the FMUs import it")
            continue
        if not any(Path(m.__file__).resolve().is_relative_to(p) for p in paths):
            env.problems.append(f"{mod} is imported from {m.__file__}, outside {paths}")
    return env


def check_environment(env: dict[str, str]) -> list[str]:
    """Start the base interpreter with ``env`` and import what the FMUs import.

    Parameters
    ----------
    env : dict
        Output of :func:`host_environment`.

    Returns
    -------
    list of str
        Problems (empty when numpy and scipy import from ``PYTHONPATH``).
    """
    exe = Path(sys.base_prefix) / "bin" / f"python{sys.version_info.major}.{sys.version_info.minor}"
    if not exe.exists():
        return [f"base interpreter {exe} not found"]
    code = ("import json, sys, numpy, scipy; print(json.dumps([sys.prefix, numpy.__file__, "
            "scipy.__file__]))")
    run_env = {"PATH": "/usr/bin:/bin", **{k: v for k, v in env.items() if k != "LD_PRELOAD"}}
    proc = subprocess.run([str(exe), "-c", code], env=run_env, capture_output=True, text=True,
                          check=False, timeout=60)
    if proc.returncode != 0:
        return [f"{exe} with these settings cannot import numpy and scipy: "
                f"{proc.stderr.strip()[-500:]}"]
    _prefix, np_file, sp_file = json.loads(proc.stdout)
    first = env["PYTHONPATH"].split(os.pathsep)[0]
    return [f"{f} is not from {first}" for f in (np_file, sp_file)
            if not Path(f).resolve().is_relative_to(first)]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="print a JSON object instead of "
                   "shell export lines")
    p.add_argument("--check", action="store_true", help="also start the base interpreter "
                   "with these settings and check that numpy and scipy import from PYTHONPATH")
    p.epilog = ("Example (bash): eval \"$(zpm env)\" && ./my_fmi_host build/fmus/ZpmCmg.fmu\n"
                "Without LD_PRELOAD, dlopen of a PythonFMU binary fails with "
                "'undefined symbol: _Py_NoneStruct'.")


def run(args: argparse.Namespace) -> int:
    env = host_environment()
    problems = list(env.problems)
    if args.check and not problems:
        problems += check_environment(env)
    if args.json:
        print(json.dumps({"env": dict(env), "problems": problems}, indent=2))
    else:
        print("# environment for a non-Python FMI host loading the zpm (PythonFMU) FMUs")
        for k, v in env.items():
            print(f"export {k}={shlex.quote(v)}")
        for msg in problems:
            print(f"# problem: {msg}")
    for msg in problems:
        print(f"error: {msg}", file=sys.stderr)
    return len(problems)
