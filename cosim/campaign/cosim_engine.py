"""The ``cosim`` engine of campaigns: the co-simulation of the four FMUs.

:class:`cosim.run.CampaignRunner` (written with the master) does the work: four FMU
instances per worker, reset for every sample. This adds the main-process ``prepare`` hook of
the :class:`~cosim.campaign.runner.Runner` protocol, so that the FMUs are built (when
missing or stale) once before the workers start, instead of by every worker at the same
time into the same folder.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from cosim.run import DEFAULT_STEP, CampaignRunner, ensure_fmus
from cosim.step_check import check_mission_step

if TYPE_CHECKING:
    from cosim.scenario import Scenario
    from zpm_models.case import Case
    from zpm_models.metrics import TerminalMetrics

__all__ = ["CosimCampaignRunner"]


class CosimCampaignRunner(CampaignRunner):
    """:class:`cosim.run.CampaignRunner` with ``prepare``: build the FMUs once, here.

    The option ``step_size`` is also checked against the tracking loop of Eq. 32 with the
    scenario's gains ``omega_n``, ``zeta`` and horizon (as ``zpm run --step``): the
    campaign refuses an unstable step before submitting anything (:meth:`check_scenario`),
    and every sample is checked against its own case's mission again.
    """

    def __init__(self, step_size: float = DEFAULT_STEP, fmu_dir: str | None = None,
                 nominal_file: str | None = None,
                 components: Mapping[str, Mapping[str, Any]] | None = None) -> None:
        super().__init__(step_size=step_size, fmu_dir=fmu_dir, nominal_file=nominal_file,
                         components=components)

    @classmethod
    def check_scenario(cls, scenario: Scenario, step_size: float = DEFAULT_STEP,
                       **options: Any) -> None:
        """Raise ``ValueError`` if ``step_size`` is unstable for the scenario's gains."""
        check_mission_step(step_size, scenario.mission, option="engine option step_size")

    def run(self, case: Case) -> TerminalMetrics:
        check_mission_step(self.step_size, case.mission, option="engine option step_size")
        return super().run(case)

    @classmethod
    def prepare(cls, fmu_dir: str | None = None, **options: Any) -> None:
        """Build the FMUs into the default folder if they are missing or stale."""
        if fmu_dir is None:
            ensure_fmus()
