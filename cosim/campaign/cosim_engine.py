"""The ``cosim`` engine of campaigns: the co-simulation of the four FMUs.

:class:`cosim.run.CampaignRunner` (written with the master) does the work: four FMU
instances per worker, reset for every sample. This adds the main-process ``prepare`` hook of
the :class:`~cosim.campaign.runner.Runner` protocol, so that the FMUs are built (when
missing or stale) once before the workers start, instead of by every worker at the same
time into the same folder.
"""

from __future__ import annotations

from typing import Any

from cosim.run import CampaignRunner, ensure_fmus

__all__ = ["CosimCampaignRunner"]


class CosimCampaignRunner(CampaignRunner):
    """:class:`cosim.run.CampaignRunner` with ``prepare``: build the FMUs once, here."""

    @classmethod
    def prepare(cls, fmu_dir: str | None = None, **options: Any) -> None:
        """Build the FMUs into the default folder if they are missing or stale."""
        if fmu_dir is None:
            ensure_fmus()
