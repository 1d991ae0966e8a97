"""What campaigns cost: the measured breakdown per campaign, against one single run.

A campaign's results carry their CPU times (:data:`cosim.campaign.runner.CPU_TIMES`,
stored per sample since schema 3). :class:`CampaignCost` sums them for one campaign, from a
:class:`~cosim.campaign.engine.CampaignSummary` (this call, with its wall time) or from the
store (every ok sample, also of earlier calls); :class:`Breakdown` prints a table of them
with each campaign's CPU per maneuver in its workers against :func:`reference_maneuver_cpu`,
the same maneuver run alone in this process by the same runner (issue 16: within 1.15x).

``benchmarks/bench_campaign.py --full`` prints it, and so can ``zpm reproduce`` after its
campaigns, from the store::

    single = reference_maneuver_cpu(engine, engine_options)
    print(breakdown_from_store(db, ["table3", "table4", "table5"], walls, single).format())
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from cosim.campaign.engine import CampaignSummary
    from cosim.campaign.store import CampaignInfo, ResultStore

__all__ = ["REFERENCE_CASE", "TARGET_RATIO", "Breakdown", "CampaignCost",
           "breakdown_from_store", "reference_maneuver_cpu"]

#: Issue 16: a maneuver in a campaign worker costs at most this times the single run.
TARGET_RATIO = 1.15

#: The single run a campaign's maneuvers are compared with: the scenario and strategy of
#: ``benchmarks/bench_cosim.py`` (Section 4.1, RTAC).
REFERENCE_CASE = ("4.1", "rtac")


@dataclass(frozen=True)
class CampaignCost:
    """The measured cost of one campaign.

    Attributes
    ----------
    label:
        What ran (the scenario's name).
    maneuvers:
        Ok maneuvers with a measured CPU time.
    cpu:
        [s] their CPU in the workers (the sum of their ``cpu_time``).
    setup_cpu:
        [s] the workers' runner setups (``setup_cpu_time``).
    wall, driver_cpu:
        [s] the wall time of the campaign and the CPU of its driver process (the store's
        writes; the local scheduler), ``None`` where not measured.
    n_workers:
        Workers of the cluster, ``None`` if not known.
    """

    label: str
    maneuvers: int
    cpu: float
    setup_cpu: float = 0.0
    wall: float | None = None
    driver_cpu: float | None = None
    n_workers: int | None = None

    @property
    def cpu_per_maneuver(self) -> float | None:
        """[s] CPU of one maneuver in its worker (setups apart)."""
        return self.cpu / self.maneuvers if self.maneuvers else None

    @property
    def total_cpu(self) -> float:
        """[s] maneuvers, setups and (when known) the driver."""
        return self.cpu + self.setup_cpu + (self.driver_cpu or 0.0)

    @classmethod
    def from_summary(cls, label: str, summary: CampaignSummary) -> CampaignCost:
        """The cost of one :func:`~cosim.campaign.engine.run_campaign` call."""
        return cls(label=label, maneuvers=summary.ok, cpu=summary.sample_cpu_time,
                   setup_cpu=summary.setup_cpu_time, wall=summary.wall_time,
                   driver_cpu=summary.driver_cpu_time, n_workers=summary.n_workers)

    @classmethod
    def from_store(cls, store: ResultStore, info: CampaignInfo, wall: float | None = None,
                   label: str | None = None) -> CampaignCost:
        """The cost of every ok sample of ``info`` in ``store`` that has a CPU time (rows
        of a store from before schema 3 have none and are not counted)."""
        rows = [r for r in store.samples(info.id) if r.cpu_time is not None]
        ok = [r for r in rows if r.status == "ok"]
        return cls(label=label or info.scenario, maneuvers=len(ok),
                   cpu=sum(float(r.cpu_time or 0.0) for r in ok),
                   setup_cpu=sum(float(r.setup_cpu_time or 0.0) for r in rows), wall=wall)


@dataclass(frozen=True)
class Breakdown:
    """Campaign costs beside the single-run reference (``single_cpu`` [s], or ``None``)."""

    rows: Sequence[CampaignCost]
    single_cpu: float | None = None

    def ratio(self, row: CampaignCost) -> float | None:
        """CPU of a maneuver of ``row`` in its worker over the single run's."""
        per = row.cpu_per_maneuver
        return None if per is None or not self.single_cpu else per / self.single_cpu

    def total(self) -> CampaignCost:
        """All rows summed (wall and driver CPU where every row has them)."""
        def add(xs: list[float | None]) -> float | None:
            return None if any(x is None for x in xs) else sum(x for x in xs if x is not None)

        rows = list(self.rows)
        return CampaignCost(label="total", maneuvers=sum(r.maneuvers for r in rows),
                            cpu=sum(r.cpu for r in rows),
                            setup_cpu=sum(r.setup_cpu for r in rows),
                            wall=add([r.wall for r in rows]),
                            driver_cpu=add([r.driver_cpu for r in rows]))

    def format(self) -> str:
        """A plain-text table, one line per campaign and the total."""
        def num(x: float | None, spec: str, width: int) -> str:
            return f"{'-':>{width}s}" if x is None else f"{x:{width}{spec}}"

        head = (f"{'campaign':16s} {'wall [s]':>9s} {'CPU [s]':>9s} {'setups [s]':>10s} "
                f"{'driver [s]':>10s} {'maneuvers':>9s} {'CPU/maneuver':>12s} "
                f"{'/ single':>8s}")
        lines = [head]
        for r in [*self.rows, self.total()]:
            lines.append(f"{r.label:16s} {num(r.wall, '.1f', 9)} {num(r.cpu, '.1f', 9)} "
                         f"{num(r.setup_cpu, '.1f', 10)} {num(r.driver_cpu, '.1f', 10)} "
                         f"{r.maneuvers:9d} {num(r.cpu_per_maneuver, '.3f', 12)} "
                         f"{num(self.ratio(r), '.2f', 7)}x")
        single = "not measured" if self.single_cpu is None else f"{self.single_cpu:.3f} s"
        lines.append(f"CPU: of the maneuvers in their workers (setups apart); single run "
                     f"({' '.join(REFERENCE_CASE)}, the same runner in one process): {single}; "
                     f"target <= {TARGET_RATIO:g}x")
        return "\n".join(lines)


def breakdown_from_store(db: str | Path, scenarios: Sequence[str],
                         walls: Mapping[str, float] | None = None,
                         single_cpu: float | None = None) -> Breakdown:
    """The :class:`Breakdown` of the newest campaign of each of ``scenarios`` in the store
    ``db`` (a scenario without a campaign there is left out), with the wall times measured
    by the caller (``walls[scenario]`` [s]) and the single run's CPU."""
    from cosim.campaign.store import ResultStore

    rows = []
    with ResultStore(db) as store:
        campaigns = store.campaigns()
        for name in scenarios:
            mine = [c for c in campaigns if c.scenario == name]
            if mine:
                newest = max(mine, key=lambda c: c.updated)
                rows.append(CampaignCost.from_store(store, newest,
                                                    wall=(walls or {}).get(name)))
    return Breakdown(rows, single_cpu)


def reference_maneuver_cpu(engine: str = "cosim",
                           engine_options: Mapping[str, Any] | None = None,
                           repeat: int = 2) -> float:
    """Best CPU [s] of the single run :data:`REFERENCE_CASE` through a campaign's runner.

    The runner is the campaign's (same engine and options: the same FMUs, step, nominal),
    set up once in this process and run ``repeat`` times; the CPU of ``run(case)`` (reset,
    run, metrics) is timed as a worker times a sample's ``cpu_time``, so the two compare
    like with like.
    """
    from cosim.campaign.runner import resolve_runner
    from cosim.scenario import load_scenario

    if isinstance(repeat, bool) or not isinstance(repeat, int) or repeat < 1:
        raise ValueError(f"repeat: must be an integer >= 1, got {repeat!r}")
    scenario, strategy = REFERENCE_CASE
    case = load_scenario(scenario).case(strategy)
    runner = resolve_runner(engine)(**dict(engine_options or {}))
    runner.setup()
    try:
        best = float("inf")
        for _ in range(repeat):
            c = time.process_time()
            runner.run(case)
            best = min(best, time.process_time() - c)
        return best
    finally:
        runner.close()
