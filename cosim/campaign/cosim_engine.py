"""The ``cosim`` engine of campaigns: the co-simulation of the four FMUs.

:class:`cosim.run.CampaignRunner` (written with the master) does the work: four FMU
instances per worker, reset for every sample. This adds the main-process ``prepare`` hook of
the :class:`~cosim.campaign.runner.Runner` protocol, so that the FMUs are built (when
missing or stale) once before the workers start, instead of by every worker at the same
time into the same folder.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from cosim.run import DEFAULT_STEP, CampaignRunner, ensure_fmus
from cosim.step_check import check_step
from zpm_models.mission import MissionData

__all__ = ["CosimCampaignRunner"]


class CosimCampaignRunner(CampaignRunner):
    """:class:`cosim.run.CampaignRunner` with ``prepare``: build the FMUs once, here.

    The option ``step_size`` is also checked against the tracking loop of Eq. 32 (as
    ``zpm run --step``): the campaign refuses an unstable step before submitting anything.
    """

    def __init__(self, step_size: float = DEFAULT_STEP, fmu_dir: str | None = None,
                 nominal_file: str | None = None,
                 components: Mapping[str, Mapping[str, Any]] | None = None) -> None:
        super().__init__(step_size=step_size, fmu_dir=fmu_dir, nominal_file=nominal_file,
                         components=components)
        m = MissionData()
        check_step(self.step_size, m.tf - m.t0, m.gains.omega_n, m.gains.zeta,
                   option="engine option step_size")

    @classmethod
    def prepare(cls, fmu_dir: str | None = None, **options: Any) -> None:
        """Build the FMUs into the default folder if they are missing or stale."""
        if fmu_dir is None:
            ensure_fmus()
