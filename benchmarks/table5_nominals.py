"""Table 5's two lost RTAC samples against the nominal trajectory (issue 12).

docs/conventions.md, "Table 5: two RTAC samples", "Other nominals": samples 43 and 50 of
seed 5 ride the CMG momentum envelope after a large first adjustment step
``delta_sigma(t0) = -k_a C^T R delta_H^o(t0)`` (Eq. 18) and never leave it. This script
asks whether another nominal (the paper's GPOPS nominal is not given) would keep them:
it plans alternatives of the paper's mission with other planner objectives (into
``build/nominals/``, never the shipped data), flies Table 5 samples and Sections
4.1-4.3 on the truth model with each, and prints one table.

Run (each ``run`` is one process; run at most two at a time on the shared machine)::

    .venv/bin/python benchmarks/table5_nominals.py plan            # all variants
    .venv/bin/python benchmarks/table5_nominals.py run shipped     # -> build/nominals/shipped.json
    .venv/bin/python benchmarks/table5_nominals.py run integral
    .venv/bin/python benchmarks/table5_nominals.py table           # the markdown table

A full Table 5 with one of them: ``zpm mc table5 --engine truth --engine-option
nominal_file='"build/nominals/NAME.npz"' --db build/nominals/NAME.db``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

OUT = Path("build/nominals")

# Name -> planner settings changes from the defaults; "shipped" is the shipped file.
VARIANTS: dict[str, dict[str, Any]] = {
    "shipped": {},
    "integral": {"objective": "integral"},
    "integral_cap65": {"objective": "integral", "h_limit_factor": 0.65},
    "effort": {"objective": "effort"},
    "effort_cap60": {"objective": "effort", "h_limit_factor": 0.6},
    "min_peak_wu1": {"control_weight": 1.0},
}

TABLE5_SAMPLES = (43, 50, 60, 32, *range(20))
SECTIONS = ("4.1", "4.2", "4.3")
STRATEGIES = ("traditional", "ltac", "rtac")
# A sample is lost when it ends this far off in attitude [deg]: the lost RTAC samples end
# 3-171 deg (and > 1000 Nms) off, the kept ones of every strategy at most 1.4 deg
# (docs/conventions.md, "Table 5: two RTAC samples").
LOST_DEG = 2.0


def nominal_path(name: str, out: Path = OUT) -> Path | None:
    """File of a variant (None: the shipped nominal)."""
    return None if name == "shipped" else out / f"{name}.npz"


def load_nominal(name: str, out: Path = OUT) -> Any:
    from zpm_models.nominal import NominalTrajectory, load_default_nominal

    p = nominal_path(name, out)
    return load_default_nominal() if p is None else NominalTrajectory.load(p)


def plan_variants(names: list[str], out: Path = OUT) -> None:
    from zpm_models.nominal import load_default_nominal
    from zpm_models.planner import PlannerSettings, plan, write_nominal_file

    mission = load_default_nominal().mission
    out.mkdir(parents=True, exist_ok=True)
    for name in names:
        p = nominal_path(name, out)
        if p is None:
            continue
        tic = time.process_time()
        r = plan(mission, PlannerSettings(**VARIANTS[name]))
        write_nominal_file(r, p)
        s = r.summary()
        print(f"{name}: peak |h_c| {s['peak_h']:.0f} Nms, rate {s['max_hdot_over_plan_limit']:.4f}"
              f", {r.solution.iterations} iterations, {time.process_time() - tic:.1f} s CPU -> {p}",
              flush=True)


def first_step_deg(sc: Any, nom: Any, strategy: str, index: int) -> tuple[float, float]:
    """Principal angle [deg] of delta_sigma(t0) (Eq. 18) and |delta_H^o(t0)| [Nms]."""
    from zpm_models.guidance import GuidanceController

    case, _ = sc.sample_case(strategy, index)
    x = case.initial_state(nom)
    g = GuidanceController.from_mission(sc.mission, nom, strategy, J_ctrl=case.J_ctrl)
    c = g.command(sc.mission.t0, x[0:3], x[3:6], x[6:9])
    ds = np.asarray(c.adjusted.delta_sigma)
    return (math.degrees(4.0 * math.atan(float(np.linalg.norm(ds)))),
            float(np.linalg.norm(c.delta_H_O)))


def nominal_info(nom: Any) -> dict[str, Any]:
    """Where the nominal places its momentum: peak, and |h~_c| over the first 500 s (where
    the lost samples reach the envelope, t = 70-190 s)."""
    t = np.linspace(nom.t0, nom.tf, 6001)
    h = np.linalg.norm(nom.sample_many(t)["h_cmg_B"], axis=1)
    early = t <= nom.t0 + 500.0
    h_max = nom.mission.cmg.h_max
    return {"peak_h": float(h.max()), "peak_h_early": float(h[early].max()),
            "mean_h": float(h.mean()), "h_max": h_max,
            "objective": nom.metadata["planner"]["settings"]["objective"],
            "settings": nom.metadata["planner"]["settings"]}


def run(name: str, out: Path = OUT, samples: tuple[int, ...] = TABLE5_SAMPLES,
        strategies: tuple[str, ...] = ("rtac", "ltac", "traditional"),
        sections: bool = True, tag: str = "") -> Path:
    """Truth runs of one nominal; results written after every run (a partial file is
    usable) to ``NAME.json``, or ``NAME+TAG.json`` (more runs, merged by :func:`table`)."""
    from cosim.scenario import load_scenario
    from zpm_models.truth import simulate_truth

    nom = load_nominal(name, out)
    res: dict[str, Any] = {"name": name, "nominal": nominal_info(nom), "runs": [],
                           "steps": {}}
    sc5 = load_scenario("table5")
    for strat in ("ltac", "rtac"):
        st = [first_step_deg(sc5, nom, strat, i) for i in range(sc5.dispersion.samples)]
        res["steps"][strat] = {"deg": [s[0] for s in st], "dH0": [s[1] for s in st]}
    path = out / f"{name}{'+' + tag if tag else ''}.json"
    out.mkdir(parents=True, exist_ok=True)

    def record(scenario: str, strategy: str, index: int | None, case: Any) -> None:
        tic = time.process_time()
        r = simulate_truth(case, nom)
        env = r.series["envelope_active"]
        res["runs"].append({
            "scenario": scenario, "strategy": strategy, "index": index,
            **r.metrics.as_dict(), "envelope_fraction": float(env.mean()),
            "switches": r.n_switches, "cpu_s": time.process_time() - tic})
        path.write_text(json.dumps(res, indent=1))
        m = r.metrics
        print(f"{name} {scenario} {strategy} {index}: {m.h_cmg_error:.2f} Nms, "
              f"{m.attitude_error_deg:.4g} deg, envelope {env.mean():.2f}", flush=True)

    for sec in SECTIONS if sections else ():
        sc = load_scenario(sec)
        for strat in STRATEGIES:
            record(sec, strat, None, sc.case(strat))
    for strat in strategies:
        for i in samples:
            record("table5", strat, i, sc5.sample_case(strat, i)[0])
    return path


def _get(runs: list[dict], scenario: str, strategy: str, index: int | None = None
         ) -> dict | None:
    for r in runs:
        if (r["scenario"], r["strategy"], r["index"]) == (scenario, strategy, index):
            return r
    return None


def _fmt(x: float) -> str:
    return f"{x:.0f}" if abs(x) >= 100 else f"{x:.3g}"


def table(names: list[str], out: Path = OUT) -> str:
    """Markdown table of the variants run so far."""
    head = ("| nominal | peak `\\|h̃_c\\|` (first 500 s) [Nms] | RTAC step 43 / 50 / max "
            "[deg] | RTAC 43 / 50 [Nms] | RTAC 0-19 avg / max [Nms] | lost / run RTAC / LTAC "
            "/ trad. | avg of the 24 RTAC / LTAC / trad. [Nms] | 4.1 trad. / LTAC / RTAC "
            "[Nms] | 4.2 RTAC | 4.3 trad. / LTAC / RTAC |")
    lines = [head, "|" + "---|" * 10]
    for name in names:
        p = out / f"{name}.json"
        if not p.exists():
            continue
        d = json.loads(p.read_text())
        runs, nm, st = d["runs"], d["nominal"], d["steps"]["rtac"]["deg"]
        for more in sorted(out.glob(f"{name}+*.json")):
            runs = runs + [r for r in json.loads(more.read_text())["runs"]
                           if _get(runs, r["scenario"], r["strategy"], r["index"]) is None]

        def h(scn: str, s: str, i: int | None = None, runs: list = runs) -> str:
            r = _get(runs, scn, s, i)
            return "-" if r is None else _fmt(r["h_cmg_error"])

        def lost(s: str, runs: list = runs) -> str:  # over every Table 5 run
            rs = [r for r in runs if r["scenario"] == "table5" and r["strategy"] == s]
            bad = [str(r["index"]) for r in rs if r["attitude_error_deg"] > LOST_DEG]
            return f"{len(bad)}/{len(rs)}" + (f" ({', '.join(bad)})" if bad else "")

        def mean(s: str, runs: list = runs) -> str:  # over the 24 of TABLE5_SAMPLES
            rs = [r["h_cmg_error"] for r in runs if r["scenario"] == "table5"
                  and r["strategy"] == s and r["index"] in TABLE5_SAMPLES]
            return _fmt(float(np.mean(rs))) if rs else "-"

        first = [r["h_cmg_error"] for r in runs if r["scenario"] == "table5"
                 and r["strategy"] == "rtac" and r["index"] in range(20)]
        avg = f"{_fmt(np.mean(first))} / {_fmt(np.max(first))}" if first else "-"
        lines.append(
            f"| {name} | {nm['peak_h']:.0f} ({nm['peak_h_early']:.0f}) | {st[43]:.1f} / "
            f"{st[50]:.1f} / {max(st):.1f} | {h('table5', 'rtac', 43)} / "
            f"{h('table5', 'rtac', 50)} | {avg} | {lost('rtac')} / {lost('ltac')} / "
            f"{lost('traditional')} | {mean('rtac')} / {mean('ltac')} / "
            f"{mean('traditional')} | {h('4.1', 'traditional')} / {h('4.1', 'ltac')} / "
            f"{h('4.1', 'rtac')} | {h('4.2', 'rtac')} | {h('4.3', 'traditional')} / "
            f"{h('4.3', 'ltac')} / {h('4.3', 'rtac')} |")
    return "\n".join(lines)


def campaigns(names: list[str], out: Path = OUT) -> str:
    """Full Table 5 campaigns of the variants (``zpm mc table5 --engine truth --db
    build/nominals/NAME.db``, see the module doc), per strategy, against the paper."""
    import sqlite3

    from cosim.scenario import load_scenario

    sc = load_scenario("table5")
    lines = ["| nominal | strategy | n | avg / max `\\|h_c error\\|` [Nms] | avg / max "
             "attitude [deg] | avg `\\|H^o error\\|` [Nms] | lost (> 2 deg) |",
             "|" + "---|" * 7]
    for name in [*names, "paper"]:
        if name == "paper":
            for st in STRATEGIES:
                a, m = (sc.paper.get(st, {}).get(k, {}) for k in ("average", "maximum"))
                if a:
                    lines.append(
                        f"| paper | {st} | 100 | {_fmt(a['h_cmg_error'])} / "
                        f"{_fmt(m['h_cmg_error'])} | {a['attitude_error_deg']:.3g} / "
                        f"{m['attitude_error_deg']:.3g} | {_fmt(a['H_error'])} | |")
            continue
        db = out / f"{name}.db"
        if not db.exists():
            continue
        with sqlite3.connect(db) as con:
            rows = con.execute("SELECT strategy, sample_index, h_cmg_error, "
                               "attitude_error_deg, H_error FROM sample WHERE status = 'ok' "
                               "ORDER BY strategy, sample_index").fetchall()
        for st in STRATEGIES:
            r = [x for x in rows if x[0] == st]
            if not r:
                continue
            h, att, H = (np.array([x[k] for x in r]) for k in (2, 3, 4))
            lost = [x[1] for x in r if x[3] > LOST_DEG]
            lines.append(f"| {name} | {st} | {len(r)} | {_fmt(h.mean())} / {_fmt(h.max())} | "
                         f"{att.mean():.3g} / {att.max():.3g} | {_fmt(H.mean())} | "
                         f"{len(lost)}: {', '.join(map(str, lost))} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("command", choices=("plan", "run", "table"))
    ap.add_argument("names", nargs="*", help=f"variants (default all: {', '.join(VARIANTS)})")
    ap.add_argument("--dir", type=Path, default=OUT, help="where nominals and results go")
    ap.add_argument("--samples", type=int, nargs="+", default=list(TABLE5_SAMPLES),
                    help="Table 5 sample indices (run)")
    ap.add_argument("--no-sections", action="store_true",
                    help="skip Sections 4.1-4.3 (run)")
    ap.add_argument("--tag", default="", help="write NAME+TAG.json (run; more runs, merged "
                    "by table)")
    ap.add_argument("--strategies", nargs="+", choices=STRATEGIES,
                    default=["rtac", "ltac", "traditional"],
                    help="strategies of the Table 5 runs (run; Sections 4.1-4.3: all three)")
    args = ap.parse_args(argv)
    names = args.names or list(VARIANTS)
    unknown = [n for n in names if n not in VARIANTS]
    if unknown:
        ap.error(f"names: unknown variant(s) {unknown}; allowed: {list(VARIANTS)}")
    if args.command == "plan":
        plan_variants(names, args.dir)
    elif args.command == "run":
        for n in names:
            run(n, args.dir, tuple(args.samples), tuple(args.strategies),
                not args.no_sections, args.tag)
    else:
        print(table(names, args.dir))
        print()
        print(campaigns(names, args.dir))
    return 0


if __name__ == "__main__":
    sys.exit(main())
