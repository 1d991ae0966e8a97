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

import dataclasses
import fnmatch
import tempfile
import zipfile
from collections.abc import Mapping
from pathlib import Path

from zpm_models.case import Case
from zpm_models.guidance import NominalLike
from zpm_models.interfaces import INTERFACES

from .components import ComponentSwap
from .ssp import (
    Component,
    Connection,
    SystemDescription,
    connectors_from_model_description,
    export_ssp,
)

__all__ = ["COMPONENT_FMUS", "CONNECTIONS", "RECORD", "case_parameters", "export_zpm_ssp",
           "missing_rate_connections", "nominal_file_parameter", "zpm_system"]

# component name -> model identifier (the .fmu file is <identifier>.fmu)
COMPONENT_FMUS = {"plant": "ZpmPlant", "environment": "ZpmEnvironment", "cmg": "ZpmCmg",
                  "guidance": "ZpmGuidance"}

_V = ("[1]", "[2]", "[3]")

# Where the guidance FMU bundles its nominal data file (fmus/zpm_guidance/fmu.toml 'data')
BUNDLED_NOMINAL = "resources/*_models/data/nominal_v*.npz"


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

def missing_rate_connections(system: SystemDescription,
                             inputs: Mapping[str, set[str]] | None = None) -> list[Connection]:
    """The connections of our coupling that carry rates or after-step values (the second
    order of the scheme) whose input ``system`` does not feed with that timing (from any
    source: a renamed output counts), among its components of our names; ``inputs``
    (component -> its FMU's inputs) limits them to inputs the FMUs have. Without them a
    master runs at the plain (first) order: inputs held over the step."""
    fed = {(cn.end_element, cn.end_connector, cn.timing) for cn in system.connections}
    names = {c.name for c in system.components}
    return [cn for cn in CONNECTIONS
            if ("_dot" in cn.end_connector or cn.timing != "point")
            and {cn.start_element, cn.end_element} <= names
            and (inputs is None or cn.end_connector in inputs.get(cn.end_element, ()))
            and (cn.end_element, cn.end_connector, cn.timing) not in fed]


# What `zpm run` records (vectors expand to [1..3]).
RECORD = ["plant.sigma_BO", "plant.omega_BI_B", "plant.H_O", "plant.H_I", "cmg.h_cmg_B",
          "cmg.u_B", "cmg.envelope_active", "cmg.rate_active", "guidance.u_cmd_B",
          "guidance.delta_H_O", "guidance.delta_sigma_BO", "guidance.sigma_hat_BO",
          "guidance.sigma_nominal_BO", "guidance.h_cmg_nominal_B", "environment.tau_env_B"]


def case_parameters(case: Case, nominal: NominalLike, max_internal_step: float = 1.0
                    ) -> dict[str, dict[str, float | int | bool]]:
    """FMU parameter values that realise ``case`` (initial state = nominal + errors).

    Each component gets the parameters its interface (``zpm_models.interfaces``) maps to a
    ``MissionData`` field, read from the mission as that component sees it (the plant and
    the environment the true inertia, the guidance its estimate), plus the few parameters
    no mission field holds. A ``nominal`` loaded from a file (``nominal.path``) is named in
    the guidance's ``nominal_file``; one without (the FMU's own) leaves the bundled default.
    """
    m = case.mission
    x0 = case.initial_state(nominal)
    start = m.replace(boundary=dataclasses.replace(
        m.boundary, sigma0_BO=x0[0:3], omega0_BI_B=x0[3:6], h0_cmg_B=x0[6:9]))
    seen = {"plant": start.replace(inertia_B=case.J_true),
            "environment": m.replace(inertia_B=case.J_true), "cmg": start,
            "guidance": m.replace(inertia_B=case.J_ctrl)}
    other = {"plant": {"max_internal_step": max_internal_step, "quadratic_cmg_ramp": True},
             "environment": {"v_d_B": case.v_d_B},
             "cmg": {"max_internal_step": max_internal_step},
             "guidance": {"strategy": case.strategy.code, **nominal_file_parameter(nominal)}}
    return {c: INTERFACES[ident].parameters(seen[c], other[c])
            for c, ident in COMPONENT_FMUS.items()}


def nominal_file_parameter(nominal: NominalLike) -> dict[str, str]:
    """``{"nominal_file": absolute path}`` of a nominal loaded from a file, else ``{}``."""
    path = getattr(nominal, "path", None)
    return {} if path is None else {"nominal_file": str(Path(path).resolve())}


def zpm_system(case: Case, nominal: NominalLike, fmu_dir: str | Path = "fmus",
               step_size: float = 1.0, name: str = "zpm",
               components: Mapping[str, ComponentSwap] | None = None) -> SystemDescription:
    """The four-FMU system for ``case``; component sources are ``fmu_dir/<Id>.fmu``, or
    the replacement FMUs of ``components`` (with their renames and extra parameters; check
    them first with :func:`cosim.components.check_swaps`)."""
    params = case_parameters(case, nominal, max_internal_step=step_size)
    swaps = components or {}
    comps = []
    for c, ident in COMPONENT_FMUS.items():
        swap = swaps.get(c)
        if swap is None:
            comps.append(Component(c, f"{Path(fmu_dir).as_posix()}/{ident}.fmu", params[c]))
        else:
            comps.append(Component(c, Path(swap.fmu).resolve().as_posix(),
                                   {**params[c], **swap.parameters},
                                   renames=dict(swap.renames)))
    return SystemDescription(name, comps, list(CONNECTIONS), case.mission.t0,
                             case.mission.tf, step_size)


def export_zpm_ssp(case: Case, nominal: NominalLike, fmu_dir: str | Path, path: str | Path,
                   step_size: float = 1.0,
                   components: Mapping[str, ComponentSwap] | None = None) -> Path:
    """An ``.ssp`` archive of the system for ``case``: SSD (with every component's
    connectors) and the four FMUs under ``resources/`` (a replaced component's FMU instead
    of ours; the SSD names its variables by the FMU's own names, renames undone).

    A ``nominal`` loaded from a file travels inside the archive: the guidance FMU's
    bundled default is replaced by it in the archive's copy, so that the SSD sets no String
    parameter (fmpy.ssp cannot) and any master runs the archive as is."""
    from fmpy import read_model_description

    fmu_dir = Path(fmu_dir)
    system = zpm_system(case, nominal, fmu_dir=fmu_dir, step_size=step_size,
                        components=components)
    files = {}
    for comp in system.components:
        f = Path(comp.source) if comp.name in (components or {}) else \
            fmu_dir / f"{COMPONENT_FMUS[comp.name]}.fmu"
        comp.connectors = connectors_from_model_description(read_model_description(str(f)))
        files[comp.name] = f
    path_of_nominal = system.component("guidance").parameters.pop("nominal_file", None)
    if path_of_nominal is None:
        return export_ssp(system, files, path)
    with tempfile.TemporaryDirectory(prefix="zpm-ssp-") as tmp:
        files["guidance"] = _guidance_with_nominal(files["guidance"], Path(path_of_nominal),
                                                   Path(tmp))
        return export_ssp(system, files, path)


def _guidance_with_nominal(fmu: Path, nominal_file: Path, tmp: Path) -> Path:
    """A copy of the guidance FMU whose bundled default nominal is ``nominal_file``."""
    out = tmp / fmu.name
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        default = [n for n in zin.namelist() if fnmatch.fnmatch(n, BUNDLED_NOMINAL)]
        if len(default) != 1:
            raise ValueError(f"{fmu}: expected one bundled nominal ({BUNDLED_NOMINAL}), "
                             f"found {default}")
        for info in zin.infolist():
            if info.filename == default[0]:
                z.write(nominal_file, info.filename)
            else:
                z.writestr(info, zin.read(info.filename))
    return out
