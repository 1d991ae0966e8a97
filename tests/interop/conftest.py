"""Fixtures of the interoperability tests: the session's PythonFMU FMUs (tests/conftest.py)
and the C FMU, built with gcc into the same folder."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from cosim.c_fmu import build_c_fmu
from cosim.fmu_build import FMUS_DIR

REFERENCE_NAMES = ("zpm_plant", "zpm_environment", "zpm_cmg", "zpm_guidance", "zpm_dgcmg")


def _need_gcc() -> None:
    if shutil.which("gcc") is None:
        pytest.skip("gcc not found on PATH: the C host and the C FMUs cannot be compiled")


@pytest.fixture(scope="session")
def ref_fmus(built_fmus: dict[str, Path]) -> dict[str, Path]:
    """The PythonFMU FMUs of the swap tests (the system's four and ZpmDgcmg): folder name
    -> .fmu."""
    return {name: built_fmus[name] for name in REFERENCE_NAMES}


@pytest.fixture(scope="session")
def fmu_dir(built_fmus: dict[str, Path]) -> Path:
    return built_fmus["zpm_plant"].parent


@pytest.fixture(scope="session")
def c_env_fmu(fmu_dir: Path, ref_fmus: dict[str, Path]) -> Path:
    """ZpmEnvironmentC built with gcc (its modelDescription checked against the reference)."""
    _need_gcc()
    return build_c_fmu(FMUS_DIR / "zpm_environment_c", fmu_dir,
                       reference=ref_fmus["zpm_environment"])
