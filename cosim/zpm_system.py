"""The ZPM system of four FMUs as a system description, from a scenario case.

Components ``plant`` (ZpmPlant), ``environment`` (ZpmEnvironment), ``cmg`` (ZpmCmg) and
``guidance`` (ZpmGuidance). The coupling keeps the physics across the split:

* the plant integrates total momentum and takes the CMG momentum at the step start with the
  CMG's *mean* rate over the step (``after-step``), so its CMG ramp ends exactly at the CMG's
  new momentum and total angular momentum is exchanged, never created;
* the environment torque enters the plant with its exact rate along the motion (a ramp);
* the commanded torque enters the CMG with its rate (the guidance's ``u_cmd_dot_B``) and the
  gyroscopic term uses the body rate with its derivative (``omega_dot_BI_B``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from zpm_models.case import Case
from zpm_models.guidance import NominalLike

from .ssp import (
    Component,
    Connection,
    SystemDescription,
    connectors_from_model_description,
    export_ssp,
)

__all__ = ["COMPONENT_FMUS", "CONNECTIONS", "RECORD", "case_parameters", "export_zpm_ssp",
           "zpm_system"]

# component name -> model identifier (the .fmu file is <identifier>.fmu)
COMPONENT_FMUS = {"plant": "ZpmPlant", "environment": "ZpmEnvironment", "cmg": "ZpmCmg",
                  "guidance": "ZpmGuidance"}

_V = ("[1]", "[2]", "[3]")


def _vec(src: str, out: str, dst: str, inp: str, timing: str = "point") -> list[Connection]:
    return [Connection(src, out + i, dst, inp + i, timing) for i in _V]


CONNECTIONS: list[Connection] = [
    *_vec("plant", "sigma_BO", "environment", "sigma_BO"),
    *_vec("plant", "omega_BI_B", "environment", "omega_BI_B"),
    *_vec("plant", "sigma_BO", "guidance", "sigma_BO"),
    *_vec("plant", "omega_BI_B", "guidance", "omega_BI_B"),
    *_vec("plant", "omega_dot_BI_B", "guidance", "omega_dot_BI_B"),
    *_vec("cmg", "h_cmg_B", "guidance", "h_cmg_B"),
    *_vec("cmg", "h_cmg_dot_B", "guidance", "h_cmg_dot_B"),
    *_vec("guidance", "u_cmd_B", "cmg", "u_cmd_B"),
    *_vec("guidance", "u_cmd_dot_B", "cmg", "u_cmd_dot_B"),
    *_vec("plant", "omega_BI_B", "cmg", "omega_BI_B"),
    *_vec("plant", "omega_dot_BI_B", "cmg", "omega_dot_BI_B"),
    *_vec("environment", "tau_env_B", "plant", "tau_env_B"),
    *_vec("environment", "tau_env_dot_B", "plant", "tau_env_dot_B"),
    *_vec("cmg", "h_cmg_B", "plant", "h_cmg_B"),
    *_vec("cmg", "h_cmg_dot_mean_B", "plant", "h_cmg_dot_B", "after-step"),
    *_vec("cmg", "h_cmg_dot_B", "plant", "h_cmg_dot_start_B"),
]

# What `zpm run` records (vectors expand to [1..3]).
RECORD = ["plant.sigma_BO", "plant.omega_BI_B", "plant.H_O", "plant.H_I", "cmg.h_cmg_B",
          "cmg.u_B", "cmg.envelope_active", "cmg.rate_active", "guidance.u_cmd_B",
          "guidance.delta_H_O", "guidance.delta_sigma_BO", "guidance.sigma_hat_BO",
          "guidance.sigma_nominal_BO", "guidance.h_cmg_nominal_B", "environment.tau_env_B"]


def _sym(prefix: str, J: np.ndarray) -> dict[str, float]:
    return {f"{prefix}[{i},{j}]": float(J[i - 1, j - 1])
            for i, j in ((1, 1), (1, 2), (1, 3), (2, 2), (2, 3), (3, 3))}


def _v3(prefix: str, v: np.ndarray) -> dict[str, float]:
    return {f"{prefix}[{i + 1}]": float(v[i]) for i in range(3)}


def case_parameters(case: Case, nominal: NominalLike, max_internal_step: float = 1.0
                    ) -> dict[str, dict[str, float | int | bool]]:
    """FMU parameter values that realise ``case`` (initial state = nominal + errors)."""
    m = case.mission
    x0 = case.initial_state(nominal)
    a = m.aero
    g = m.gains
    return {
        "plant": {**_sym("J_B", case.J_true), "orbit_rate": m.orbit_rate, "t0": m.t0,
                  **_v3("sigma0_BO", x0[0:3]), **_v3("omega0_BI_B", x0[3:6]),
                  "max_internal_step": max_internal_step, "quadratic_cmg_ramp": True},
        "environment": {**_sym("J_B", case.J_true), "orbit_rate": m.orbit_rate,
                        "area": a.area, "drag_coefficient": a.drag_coefficient,
                        "density": a.density, **_v3("r_cp_B", a.r_cp_B),
                        "rotating_atmosphere": a.rotating_atmosphere,
                        "earth_rate": a.earth_rate, "inclination": a.inclination,
                        "arg_latitude0": a.arg_latitude0, "earth_mu": a.earth_mu,
                        "t0": m.t0, "tf": m.tf, **_v3("v_d_B", case.v_d_B)},
        "cmg": {"h_max": m.cmg.h_max, "hdot_max": m.cmg.hdot_max,
                **_v3("h0_cmg_B", x0[6:9]), "max_internal_step": max_internal_step},
        "guidance": {"strategy": case.strategy.code, "k_a": g.k_a, "k_r1": g.k_r1,
                     "k_r2": g.k_r2, "omega_n": g.omega_n, "zeta": g.zeta,
                     **_sym("J_ctrl_B", case.J_ctrl)},
    }


def zpm_system(case: Case, nominal: NominalLike, fmu_dir: str | Path = "fmus",
               step_size: float = 1.0, name: str = "zpm") -> SystemDescription:
    """The four-FMU system for ``case``; component sources are ``fmu_dir/<Id>.fmu``."""
    params = case_parameters(case, nominal, max_internal_step=step_size)
    comps = [Component(c, f"{Path(fmu_dir).as_posix()}/{ident}.fmu", params[c])
             for c, ident in COMPONENT_FMUS.items()]
    return SystemDescription(name, comps, list(CONNECTIONS), case.mission.t0,
                             case.mission.tf, step_size)


def export_zpm_ssp(case: Case, nominal: NominalLike, fmu_dir: str | Path, path: str | Path,
                   step_size: float = 1.0) -> Path:
    """An ``.ssp`` archive of the system for ``case``: SSD (with every component's
    connectors) and the four FMUs under ``resources/``."""
    from fmpy import read_model_description

    fmu_dir = Path(fmu_dir)
    system = zpm_system(case, nominal, fmu_dir=fmu_dir, step_size=step_size)
    files = {}
    for comp in system.components:
        f = fmu_dir / f"{COMPONENT_FMUS[comp.name]}.fmu"
        comp.connectors = connectors_from_model_description(read_model_description(str(f)))
        files[comp.name] = f
    return export_ssp(system, files, path)
