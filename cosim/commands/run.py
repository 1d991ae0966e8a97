"""``zpm run SCENARIO``: co-simulate a Section 4 scenario with the four FMUs."""

from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path
from typing import Any

from cosim.cli import backend_argument, fmu_argument, scenario_arguments, seconds
from cosim.signals import exits_on_signals
from cosim.step_check import DEFAULT_STEP

NAME = "run"
HELP = ("co-simulate a Section 4 scenario (4.1, 4.2, 4.3) with the four FMUs, or an "
        ".ssp/.ssd system")

EPILOG = """\
examples:
  zpm run 4.1
  zpm run 4.1 --fmu cmg=build/fmus/ZpmDgcmg.fmu        # the double-gimbal CMG array
  zpm run 4.1 --fmu environment=build/fmus/ZpmEnvironmentC.fmu
  zpm run 4.1 --backend c                              # all four as C FMUs (built if needed)
  zpm run flyback --backend c --fmu cmg=build/fmus/ZpmDgcmg.fmu   # --fmu wins
  zpm run my_scenario.toml      # with a [components] table (renames, extra parameters)
  zpm run rtac.ssp              # an SSP (ours, edited, or another tool's) with our master
"""

SYSTEM_FILES = (".ssp", ".ssd")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.epilog = EPILOG
    scenario_arguments(p)
    fmu_argument(p)
    backend_argument(p)
    p.add_argument("--step", type=seconds, default=None,
                   help=f"communication step [s] (default {DEFAULT_STEP:g} s, within 1 Nms "
                   "of the truth model; an .ssp's own step if it has one); "
                   "checked against the horizon and the tracking gains of Eq. 32")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default results/<scenario>)")
    p.add_argument("--record-every", type=seconds, default=10.0, metavar="SECONDS",
                   help="recording interval of the time series [s]")
    p.add_argument("--plot", action="store_true", help="write the paper's figures as PNGs")
    p.add_argument("--rebuild", action="store_true",
                   help="rebuild the FMUs first (with --backend c also the C FMUs)")


def _finite_or_none(metrics: dict[str, float]) -> dict[str, float | None]:
    """Strict JSON has no NaN/Infinity: a non-finite metric is written as null."""
    return {k: (v if math.isfinite(v) else None) for k, v in metrics.items()}


def _write_json(path: Path, data: object) -> None:
    from zpm_models.atomic import atomic_write_text

    atomic_write_text(path, json.dumps(data, indent=2, allow_nan=False))


def output_folder(out: Path) -> Path:
    """Create ``out`` (a folder we can write) or raise ValueError naming ``--out``."""
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out: {out} exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"--out: cannot create folder {out}: {exc.strerror or exc}") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise ValueError(f"--out: folder {out} is not writable")
    return out


@exits_on_signals  # SIGINT/SIGTERM: close the FMUs, remove their folder, exit 130/143
def run(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    from cosim.components import merge_swaps, require_swaps, swap_record
    from cosim.master import CosimError
    from cosim.run import CosimRunner, ensure_fmus
    from cosim.scenario import load_scenario
    from cosim.step_check import check_step
    from cosim.tables import format_single_table
    from cosim.zpm_system import zpm_system
    from zpm_models.guidance import Strategy

    console = Console(stderr=True)
    if Path(args.scenario).suffix in SYSTEM_FILES:
        from cosim.ssp_run import run_system_file

        return run_system_file(args, console)
    sc = load_scenario(args.scenario)
    if sc.dispersion is not None:
        console.print(f"[red]{sc.name} is a Monte-Carlo scenario: use 'zpm mc {sc.name}'")
        return 2
    step = args.step or DEFAULT_STEP
    m = sc.mission
    warning = check_step(step, m.tf - m.t0, m.gains.omega_n, m.gains.zeta)
    if args.record_every > m.tf - m.t0:
        raise ValueError(f"--record-every: {args.record_every:g} s is longer than the "
                         f"maneuver ({m.tf - m.t0:g} s)")
    if warning:
        console.print(f"[bold red]WARNING {warning}")
    strategies = [Strategy.parse(s) for s in args.strategy] if args.strategy else sc.strategies
    out = output_folder(args.out or Path("results") / sc.name)
    with console.status("building FMUs (if needed) ..."):
        fmu_dir = ensure_fmus(rebuild=args.rebuild)
    ours, paper, runs, problems = {}, {}, {}, 0
    nominal = sc.nominal() if sc.nominal_file is not None else None  # None: the FMU's own
    with console.status(f"preparing the {args.backend} FMUs ..."):
        if args.rebuild and args.backend == "c":
            from cosim.c_fmu import build_backend_c

            build_backend_c(nominal.path if nominal is not None else None, fmu_dir,
                            rebuild=True)
        runner = CosimRunner(fmu_dir, step, nominal=nominal, backend=args.backend,
                             components=merge_swaps(sc.components, args.fmu))
    swaps = runner.components  # with --backend c: the C FMUs under the explicit ones
    if swaps:  # every problem listed before anything runs
        require_swaps(swaps, fmu_dir, lambda: zpm_system(
            sc.case(strategies[0]), runner.nominal, fmu_dir, step, components=swaps))
        for comp, sw in sorted(swaps.items()):
            console.print(f"{comp}: {sw.fmu} (interface checked"
                          f"{', ' + str(len(sw.renames)) + ' renames' if sw.renames else ''})")
    with runner, Progress(
            TextColumn("{task.description}"), BarColumn(), TextColumn("t = {task.completed:.0f} s"),
            TimeRemainingColumn(), console=console) as bar:
        for s in strategies:
            task = bar.add_task(f"{sc.name} {s.value:<11}", total=m.tf - m.t0)
            try:
                res = runner.run(sc.case(s), record_every_s=args.record_every,
                                 progress=lambda t, task=task: bar.update(
                                     task, completed=t - m.t0))
            except CosimError as exc:
                console.print(f"[red]{s.value} failed: {exc}")
                problems += 1
                continue
            res.result.write_csv(out / f"{s.value}.csv")
            ours[s] = res.metrics.as_dict()
            if not res.metrics.is_finite():
                console.print(f"[red]{s.value}: non-finite terminal errors {ours[s]}")
                problems += 1
            paper[s] = {k: sc.paper_value(s, k) for k in ours[s]}
            runs[s] = res
    _write_json(out / "metrics.json", {"scenario": sc.name, "step_size": step,
                                       "backend": args.backend,
                                       "mission": sc.mission.fingerprint(),
                                       "nominal": runner.nominal.metadata["content_hash"],
                                       "components": swap_record(swaps),
                                       "warnings": [warning] if warning else [],
                                       "metrics": {s.value: _finite_or_none(v)
                                                   for s, v in ours.items()}})
    print(format_single_table(f"{sc.title} (co-simulation, h = {step:g} s)", ours, paper,
                              [s for s in strategies if s in ours]))
    if args.plot and runs:
        for path in _plot(sc.name, runs, out, sc.nominal()):
            console.print(f"wrote {path}")
    console.print(f"results in {out}/ (time series CSV per strategy, metrics.json)")
    return problems


def _plot(scenario: str, runs: dict, out: Path, nom: Any) -> list[Path]:
    from cosim.campaign.report import FIGURES, FigureSpec, SingleRun, nominal_series
    from cosim.campaign.report import plot_figure as draw

    singles = {s: SingleRun(t=r.result.time, sigma_BO=r.result.vector("plant", "sigma_BO"),
                            h_cmg_B=r.result.vector("cmg", "h_cmg_B"),
                            delta_H_O=r.result.vector("guidance", "delta_H_O"),
                            metrics=r.metrics.as_dict())
               for s, r in runs.items()}
    nominal = nominal_series(nom)  # the scenario's own nominal (flyback: not the paper's)
    specs = [f for f in FIGURES if f.scenario == scenario]
    if not any(f.quantity == "dH_norm" for f in specs):
        specs.append(FigureSpec(0, scenario, "dH_norm", f"total momentum error ({scenario})"))
    paths = []
    for spec in specs:
        name = f"fig{spec.number}_{spec.quantity}.png" if spec.number else \
            f"{spec.quantity}.png"
        draw(spec, singles, nominal, out / name)
        paths.append(out / name)
    return paths
