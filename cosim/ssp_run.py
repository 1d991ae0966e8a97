"""``zpm run X.ssp`` / ``zpm run X.ssd``: a system description run with our master.

The SSD's components, parameter bindings and connections are used as they are (ours
exported by ``zpm export-ssp``, edited, or written by another tool). Where it lacks the rate
and after-step connections of our coupling (:func:`cosim.zpm_system.missing_rate_connections`:
another tool knows nothing of them), the rate inputs left unconnected are bound to 0 and the
plant's quadratic CMG ramp is switched off: the inputs are held over each step, the plain
(first) order of docs/interop.md, and the run says so. Outputs as for a scenario: a CSV of
the recorded series, ``metrics.json`` (terminal errors when the system has our plant, CMG
and guidance) and a progress bar.
"""

from __future__ import annotations

import argparse
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from .master import Master
from .ssp import SSPError, SystemDescription, read_ssd
from .step_check import DEFAULT_STEP, check_step
from .zpm_system import RECORD, missing_rate_connections

__all__ = ["plain_order", "run_system_file", "tracking_gains"]


def plain_order(system: SystemDescription, base_dir: Path) -> list[str]:
    """Bind the rate inputs ``system`` leaves unconnected to 0 (and the plant's quadratic
    CMG ramp off) where our coupling's connections are missing; one note per change.
    Component sources are relative to ``base_dir``."""
    from fmpy import read_model_description

    inputs = {}
    for c in system.components:
        f = base_dir / c.source
        if f.is_file():  # else the master names the missing file
            inputs[c.name] = {v.name for v in read_model_description(str(f)).modelVariables
                              if v.causality == "input"}
    missing = missing_rate_connections(system, inputs)
    if not missing:
        return []
    fed = {(cn.end_element, cn.end_connector) for cn in system.connections}
    notes = [f"{len(missing)} connection(s) of our coupling missing ("
             + ", ".join(str(cn) for cn in missing[:4]) + (", ..." if len(missing) > 4 else "")
             + "): running at the plain (first) order, inputs held over each step"]
    held = []
    for cn in missing:
        comp = system.component(cn.end_element)
        if (cn.end_element, cn.end_connector) not in fed and \
                cn.end_connector not in comp.parameters:
            comp.parameters[cn.end_connector] = 0.0
            held.append(f"{cn.end_element}.{cn.end_connector}")
        if cn.end_connector.startswith("h_cmg_dot_start_B") and \
                comp.parameters.get("quadratic_cmg_ramp") is not False:
            comp.parameters["quadratic_cmg_ramp"] = False
            notes.append(f"{cn.end_element}.quadratic_cmg_ramp = false (its start rate is "
                         "not connected)")
    if held:
        notes.append(f"bound to 0 (not connected): {', '.join(held)}")
    return notes


def tracking_gains(system: SystemDescription, base_dir: Path) -> tuple[float, float] | None:
    """The guidance component's ``omega_n`` and ``zeta`` (Eq. 32): the SSD's binding, else
    the FMU's start value; ``None`` when the system has no guidance with both."""
    from fmpy import read_model_description

    try:
        comp = system.component("guidance")
    except SSPError:
        return None
    f = base_dir / comp.source
    start = {v.name: v.start for v in read_model_description(str(f)).modelVariables} \
        if f.is_file() else {}
    try:
        return tuple(float(comp.parameters.get(k, start.get(k))) for k in ("omega_n", "zeta"))
    except (TypeError, ValueError):
        return None


def _record(master: Master) -> list[str]:
    """Our recording where the system has it, else every output of every component."""
    names = []
    for name in RECORD:
        comp, _, var = name.partition(".")
        c = master.comps.get(comp)
        if c is not None and (var in c.variables or f"{var}[1]" in c.variables):
            names.append(name)
    return names or [f"{c.name}.{n}" for c in master.comps.values()
                     for n, v in c.variables.items() if v.causality == "output"]


def _metrics(master: Master) -> tuple[Any, Any] | None:
    """Terminal errors of a system with our plant, CMG and guidance, against the nominal
    the guidance flies (its ``nominal_file``, else the one it carries); ``None`` otherwise."""
    from zpm_models.metrics import terminal_metrics
    from zpm_models.nominal import NominalTrajectory

    from .run import fmu_nominal

    try:
        s, w, h = (np.asarray(master.get(c, n)) for c, n in (
            ("plant", "sigma_BO"), ("plant", "omega_BI_B"), ("cmg", "h_cmg_B")))
        J = np.array([[float(master.get("plant", f"J_B[{min(i, j)},{max(i, j)}]"))
                       for j in (1, 2, 3)] for i in (1, 2, 3)])
        guidance = master.comps["guidance"]
    except (KeyError, SSPError):
        return None
    file = master.system.component("guidance").parameters.get("nominal_file")
    nominal = NominalTrajectory.load(file) if isinstance(file, str) and file else \
        fmu_nominal(guidance.fmu_path)
    return terminal_metrics(s, w, h, J, nominal.sample(master.time),
                            nominal.mission.inertia_B), nominal


def run_system_file(args: argparse.Namespace, console: Any) -> int:
    """The body of ``zpm run`` for an ``.ssp`` or ``.ssd``."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    from .commands.run import _finite_or_none, _write_json, output_folder
    from .master import CosimError

    path = Path(args.scenario)
    if args.fmu:
        raise ValueError(f"--fmu: {path.name} names its own FMUs; edit the component's "
                         "source in the SSD (or export it with 'zpm export-ssp --fmu')")
    if args.strategy:
        raise ValueError("--strategy: an .ssp's guidance strategy is its parameter binding "
                         "guidance.strategy")
    system = read_ssd(path)
    step = args.step or system.step_size or DEFAULT_STEP
    horizon = system.stop_time - system.start_time
    with tempfile.TemporaryDirectory(prefix="zpm-ssp-") as tmp:
        base = path.parent
        if path.suffix == ".ssp":
            with zipfile.ZipFile(path) as z:
                z.extractall(tmp)
            base = Path(tmp)
        gains = tracking_gains(system, base)
        warning = None if gains is None else check_step(step, horizon, *gains)
        notes = ([] if warning is None else [warning]) + plain_order(system, base)
        out = output_folder(args.out or Path("results") / path.stem)
        for note in notes:
            console.print(f"[yellow]NOTE {note}")
        with Master(system, base_dir=base) as master, Progress(
                TextColumn("{task.description}"), BarColumn(),
                TextColumn("t = {task.completed:.0f} s"), TimeRemainingColumn(),
                console=console) as bar:
            task = bar.add_task(f"{path.name}", total=horizon)
            every = max(1, round(args.record_every / step))
            try:
                res = master.run(step_size=step, record=_record(master), record_every=every,
                                 progress=lambda t: bar.update(
                                     task, completed=t - system.start_time))
            except CosimError as exc:
                console.print(f"[red]{path.name} failed: {exc}")
                return 1
            got = _metrics(master)
    res.write_csv(out / f"{path.stem}.csv")
    metrics = None if got is None else got[0].as_dict()
    _write_json(out / "metrics.json", {
        "system": str(path.resolve()), "step_size": step,
        "nominal": None if got is None else got[1].metadata["content_hash"],
        "warnings": notes, "metrics": None if metrics is None else _finite_or_none(metrics)})
    if metrics is not None:
        print(f"**{path.name}** (co-simulation, h = {step:g} s)\n")
        print("\n".join(f"- {k}: {v:.6g}" for k, v in metrics.items()))
    console.print(f"results in {out}/ ({path.stem}.csv, metrics.json)")
    return 0 if metrics is None or got[0].is_finite() else 1
