"""Session fixtures shared by the test packages: built FMUs, the nominal, truth runs."""

from __future__ import annotations

from pathlib import Path

import pytest

from cosim.fmu_build import build_all
from cosim.scenario import load_scenario
from zpm_models.guidance import Strategy
from zpm_models.nominal import NominalTrajectory, load_default_nominal
from zpm_models.truth import TruthResult, simulate_truth


@pytest.fixture(scope="session")
def built_fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Folder name -> path of the freshly built .fmu (every folder of fmus/)."""
    return build_all(dest=tmp_path_factory.mktemp("fmus"))


@pytest.fixture(scope="session")
def nominal() -> NominalTrajectory:
    return load_default_nominal()


@pytest.fixture(scope="session")
def truth_41(nominal: NominalTrajectory) -> dict[Strategy, TruthResult]:
    """The Section 4.1 runs of the monolithic truth model, once per session."""
    sc = load_scenario("4.1")
    return {s: simulate_truth(sc.case(s), nominal) for s in Strategy}
