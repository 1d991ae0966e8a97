"""``zpm plan``: plan the momentum-optimal nominal ZPM trajectory (Section 4).

Solves the optimal control problem with CasADi/IPOPT (see ``docs/planner.md``), writes the
nominal data file (default: the shipped ``src/zpm_models/data/nominal_v1.npz``) and, with
``--plot``, PNGs of the reference against the limits.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from zpm_models.mission import MissionData
    from zpm_models.planner import PlanResult

from zpm_models.planner import OBJECTIVES, PlannerSettings

NAME = "plan"
PLAN_DEFAULTS = PlannerSettings()
MAX_WALL_TIME = 120.0  # [s] of each IPOPT solve
HELP = "plan the momentum-optimal nominal trajectory (CasADi/IPOPT) and write its data file"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--mission", metavar="FILE",
                   help="mission file (.json or .toml); default: the paper's (Section 4)")
    p.add_argument("--objective", choices=OBJECTIVES, default=PLAN_DEFAULTS.objective,
                   help="minimum peak |h_c|, integral of |h_c|^2 or control effort "
                   "(integral of |hdot|^2)")
    p.add_argument("--intervals", type=int, default=None,
                   help="collocation intervals between the end windows (default "
                   f"{PLAN_DEFAULTS.n_intervals})")
    p.add_argument("--degree", type=int, default=None,
                   help=f"Radau collocation degree (default {PLAN_DEFAULTS.degree})")
    p.add_argument("--control-weight", type=float, default=None, metavar="W",
                   help="weight of the control regularisation int |hdot/hdot_plan|^2 "
                   f"(default {PLAN_DEFAULTS.control_weight:g}; >= 0)")
    p.add_argument("--max-wall-time", type=float, default=MAX_WALL_TIME, metavar="SECONDS",
                   help="stop IPOPT after this wall time [s] with an error (a normal plan "
                   "takes seconds, an infeasible mission can take IPOPT many minutes to "
                   "prove)")
    p.add_argument("--output", "-o", metavar="PATH",
                   help="data file to write; default: the shipped nominal_v1.npz (only for the "
                   "default settings and the paper's mission)")
    p.add_argument("--no-write", action="store_true", help="plan and report, write nothing")
    p.add_argument("--plot", nargs="?", const=".", metavar="DIR",
                   help="write PNGs of sigma, omega, |h_c| and |h_c dot| to DIR (default .)")
    p.add_argument("--verbose", "-v", action="store_true", help="show IPOPT's iterations")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress display")


def run(args: argparse.Namespace) -> int:
    from zpm_models.mission import MissionData, paper_mission
    from zpm_models.planner import PlannerError, PlannerSettings, plan, write_nominal_file

    mission = MissionData.load(args.mission) if args.mission else paper_mission()
    changes: dict = {"objective": args.objective}
    if args.intervals is not None:
        changes["n_intervals"] = args.intervals
    if args.degree is not None:
        changes["degree"] = args.degree
    if args.control_weight is not None:
        changes["control_weight"] = args.control_weight
    if not args.max_wall_time > 0:
        raise ValueError(f"max_wall_time: --max-wall-time must be > 0 s, got "
                         f"{args.max_wall_time!r}")
    settings = PlannerSettings(**changes)
    shipped = args.output is None and not args.no_write
    if shipped and (settings != PlannerSettings()
                    or mission.fingerprint() != paper_mission().fingerprint()):
        print("error: the shipped nominal file holds the default plan of the paper's mission; "
              "give --output PATH (or --no-write) for other settings or missions",
              file=sys.stderr)
        return 2
    try:
        with _progress(args.quiet) as callbacks:
            result = plan(mission, settings, verbose=args.verbose, max_wall_time=args.max_wall_time,
                          **callbacks)
    except PlannerError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    s = result.summary()
    total = sum(result.timings.values())
    print(f"planned in {total:.1f} s ({result.solution.iterations} IPOPT iterations, "
          f"{result.solution.status})")
    print(f"peak |h_c| = {s['peak_h']:.1f} Nms ({100 * s['peak_h_over_h_max']:.1f} % of h_max), "
          f"max |h_c dot| = {s['max_hdot']:.2f} Nm "
          f"({100 * s['max_hdot_over_plan_limit']:.2f} % of the planning limit)")
    print(f"boundary errors: sigma {max(s['sigma0_error'], s['sigmaf_error']):.2e}, "
          f"omega {max(s['omega0_error'], s['omegaf_error']):.2e} rad/s, "
          f"h_c {max(s['h0_error'], s['hf_error']):.2e} Nms")
    if not args.no_write:
        path = write_nominal_file(result, args.output)
        print(f"wrote {path}")
    if args.plot is not None:
        for f in plot_result(result, mission, Path(args.plot)):
            print(f"wrote {f}")
    return 0


@contextlib.contextmanager
def _progress(quiet: bool) -> Iterator[dict[str, Any]]:
    """The planner's callbacks as a rich status line and a log of the phases (stderr)."""
    if quiet:
        yield {}
        return
    from rich.console import Console

    console = Console(stderr=True, log_path=False)
    with console.status("planning") as st:
        def iteration(label: str, k: int, f: float, viol: float) -> None:
            st.update(f"[bold]{label}[/bold]: IPOPT iteration {k}, objective {f:.6g}, "
                      f"constraint violation {viol:.1e}")

        yield {"on_phase": lambda name: st.update(f"[bold]{name}[/bold]"),
               "on_done": lambda name, s, extra: console.log(f"{name}: {s:.2f} s {extra}"),
               "on_iteration": iteration}


def plot_result(result: PlanResult, mission: MissionData, outdir: str | Path = "."
                ) -> list[Path]:
    """Write PNGs of sigma~, omega~, |h~_c| and |h~_c dot| against their limits.

    Returns the paths written: ``nominal_sigma.png``, ``nominal_omega.png``,
    ``nominal_h_norm.png``, ``nominal_hdot_norm.png`` in ``outdir``.
    """
    import matplotlib
    import numpy as np

    from zpm_models.atomic import atomic_path

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    a = result.arrays
    t = a["t"]
    sol = result.solution
    obj = result.metadata["planner"]["settings"]["objective"]
    r_plan = mission.plan_rate_factor * mission.cmg.hdot_max
    written = []

    def save(fig: Any, ax: Any, name: str) -> None:
        ax.legend()
        ax.grid(True)
        fig.tight_layout()
        with atomic_path(outdir / name) as tmp:
            fig.savefig(tmp, dpi=120, format="png")
        plt.close(fig)
        written.append(outdir / name)

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for i in range(3):
        ax.plot(t, a["sigma_BO"][:, i], label=f"σ{i + 1}")
    ax.plot(sol.t_nodes, sol.x_nodes[:, 0:3], "k.", ms=1, alpha=0.4, label="_colloc")
    ax.set(xlabel="t [s]", ylabel="σ_BO [-]", title=f"nominal attitude (MRP), objective {obj}")
    save(fig, ax, "nominal_sigma.png")

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for i in range(3):
        ax.plot(t, a["omega_BI_B"][:, i] * 1e3, label=f"ω{i + 1}")
    ax.set(xlabel="t [s]", ylabel="ω_BI_B [mrad/s]", title="nominal body rate")
    save(fig, ax, "nominal_omega.png")

    fig, ax = plt.subplots(figsize=(8, 4.5))
    ax.plot(t, np.linalg.norm(a["h_cmg_B"], axis=1), label="|h̃_c| (reference)")
    ax.plot(sol.t_nodes, np.linalg.norm(sol.x_nodes[:, 6:9], axis=1), "k.", ms=1, alpha=0.4,
            label="collocation")
    ax.axhline(mission.cmg.h_max, color="r", ls="--", label="h_max")
    ax.set(xlabel="t [s]", ylabel="|h_c| [Nms]", title="CMG momentum magnitude (Eq. 5)")
    save(fig, ax, "nominal_h_norm.png")

    fig, ax = plt.subplots(figsize=(8, 4.5))
    ax.plot(t, np.linalg.norm(a["h_cmg_dot_B"], axis=1), label="|dh̃_c/dt| (reference)")
    ax.plot(sol.t_nodes[1:], np.linalg.norm(sol.hdot, axis=1), "k.", ms=1, alpha=0.4,
            label="collocation")
    ax.axhline(r_plan, color="r", ls="--", label=f"{mission.plan_rate_factor:g} ḣ_max")
    ax.axhline(mission.cmg.hdot_max, color="r", ls=":", label="ḣ_max")
    ax.set(xlabel="t [s]", ylabel="|ḣ_c| [Nm]", title="CMG momentum rate (Eq. 6)")
    save(fig, ax, "nominal_hdot_norm.png")
    return written
