"""Fixtures of the interoperability tests: the session's PythonFMU FMUs and the generated C
FMUs (tests/conftest.py)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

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
def c_env_fmu(c_fmus: dict[str, Path]) -> Path:
    """ZpmEnvironmentC: C generated from zpm_models.environment (``zpm build --backend c``)."""
    _need_gcc()
    return c_fmus["zpm_environment"]
