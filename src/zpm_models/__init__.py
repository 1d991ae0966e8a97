"""zpm_models: FMI-free physics and guidance of the robust-tracking ZPM (Zhang et al.).

Conventions (frames, MRPs, signs) are written down once in ``docs/conventions.md`` and in
:mod:`zpm_models.mrp`.
"""

from .cmg import CMGOutput, limit_cmg_torque
from .environment import EnvironmentModel, disturbance_profile
from .mission import MissionData, MissionDataError, paper_mission

__all__ = [
    "CMGOutput",
    "EnvironmentModel",
    "MissionData",
    "MissionDataError",
    "disturbance_profile",
    "limit_cmg_torque",
    "paper_mission",
]

__version__ = "0.1.0"
