"""Fixtures of the interoperability tests: the reference PythonFMU FMUs and the C FMUs are
built once per session into a temporary folder; instances are driven through fmpy's
FMU2Slave (the FMI C API)."""

from __future__ import annotations

import contextlib
import shutil
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

from cosim.c_fmu import build_c_fmu
from cosim.fmu_build import FMUS_DIR, build_all

REFERENCE_NAMES = ("zpm_plant", "zpm_environment", "zpm_cmg", "zpm_guidance", "zpm_dgcmg")


def _need_gcc() -> None:
    if shutil.which("gcc") is None:
        pytest.skip("gcc not found on PATH: the C host and the C FMUs cannot be compiled")


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("interop_fmus")


@pytest.fixture(scope="session")
def ref_fmus(fmu_dir: Path) -> dict[str, Path]:
    """The PythonFMU FMUs of the swap tests (the system's four and ZpmDgcmg): folder name
    -> .fmu."""
    return build_all(dest=fmu_dir, names=REFERENCE_NAMES)


@pytest.fixture(scope="session")
def c_env_fmu(fmu_dir: Path, ref_fmus: dict[str, Path]) -> Path:
    """ZpmEnvironmentC built with gcc (its modelDescription checked against the reference)."""
    _need_gcc()
    return build_c_fmu(FMUS_DIR / "zpm_environment_c", fmu_dir,
                       reference=ref_fmus["zpm_environment"])


class Instance:
    """One FMU instance with name-based access; ``vec`` names address ``name[1..3]``."""

    def __init__(self, fmu: Path, unzipdir: Path, instance_name: str = "inst") -> None:
        self.md = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.types = {v.name: v.type for v in self.md.modelVariables}
        self.messages: list[tuple[int, str]] = []

        def log(env: Any, inst: Any, status: int, category: Any, message: Any) -> None:
            self.messages.append((status, (message or b"").decode()))

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(log)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._cb = cb
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=str(unzipdir),
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=instance_name)
        self.fmu.instantiate(callbacks=cb, loggingOn=True)
        self.t = 0.0

    def vrs(self, name: str) -> list[int]:
        if name in self.vr:
            return [self.vr[name]]
        return [self.vr[f"{name}[{i}]"] for i in (1, 2, 3)]

    def _type(self, name: str) -> str:
        return self.types[name if name in self.vr else f"{name}[1]"]

    def init(self, start: float = 0.0, **values: Any) -> Instance:
        self.fmu.setupExperiment(startTime=start)
        self.fmu.enterInitializationMode()
        for k, x in values.items():
            self.set(k, x)
        self.fmu.exitInitializationMode()
        self.t = start
        return self

    def set(self, name: str, value: Any) -> None:
        vals = list(np.atleast_1d(value))
        if self._type(name) == "Boolean":
            self.fmu.setBoolean(self.vrs(name), [bool(x) for x in vals])
        else:
            self.fmu.setReal(self.vrs(name), [float(x) for x in vals])

    def get(self, name: str) -> Any:
        vrs = self.vrs(name)
        boolean = self._type(name) == "Boolean"
        vals = self.fmu.getBoolean(vrs) if boolean else self.fmu.getReal(vrs)
        return vals[0] if len(vrs) == 1 else np.array(vals)

    def outputs(self) -> dict[str, Any]:
        return {v.name: self.get(v.name) for v in self.md.modelVariables
                if v.causality == "output"}

    def step(self, h: float) -> None:
        self.fmu.doStep(self.t, h)
        self.t += h

    def errors(self) -> list[str]:
        return [m for s, m in self.messages if s >= 3]

    def free(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


@pytest.fixture
def make_instance(tmp_path: Path) -> Iterator[Callable[..., Instance]]:
    """``make_instance(path_to_fmu)`` -> an instantiated :class:`Instance` (freed after)."""
    made: list[Instance] = []

    def make(fmu: Path, instance_name: str = "inst") -> Instance:
        unzip = Path(extract(str(fmu), unzipdir=str(tmp_path / f"u{len(made)}")))
        inst = Instance(fmu, unzip, instance_name)
        made.append(inst)
        return inst

    yield make
    for inst in made:
        with contextlib.suppress(Exception):
            inst.free()
