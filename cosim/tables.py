"""Paper-style tables: our terminal errors beside the paper's (Tables 2-5)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from zpm_models.guidance import Strategy
from zpm_models.metrics import TERMINAL_METRIC_NAMES

__all__ = ["METRIC_LABELS", "fmt", "format_single_table"]

METRIC_LABELS = {
    "attitude_error_deg": "attitude error [deg]",
    "omega_error": "|omega error| [rad/s]",
    "h_cmg_error": "|h_c error| [Nms]",
    "H_error": "|H^o error| [Nms]",
}

STRATEGY_LABELS = {
    Strategy.TRADITIONAL: "Traditional tracking",
    Strategy.LTAC: "Robust tracking, LTAC",
    Strategy.RTAC: "Robust tracking, RTAC",
}


def fmt(x: float | None) -> str:
    """Four significant digits, as the paper prints them; '-' when absent."""
    if x is None:
        return "-"
    if x == 0 or 1e-3 <= abs(x) < 1e4:
        return f"{x:.4g}"
    if 1e4 <= abs(x) < 1e6:
        return f"{x:.0f}"
    return f"{x:.4e}"


def format_single_table(title: str, ours: Mapping[Strategy, Mapping[str, float]],
                        paper: Mapping[Strategy, Mapping[str, float | None]],
                        strategies: Sequence[Strategy]) -> str:
    """Markdown table: one row per strategy, each metric as 'ours (paper)'."""
    head = "| strategy | " + " | ".join(METRIC_LABELS[m].replace("|", "\\|") + " ours (paper)"
                                        for m in TERMINAL_METRIC_NAMES) + " |"
    rule = "|---" * (len(TERMINAL_METRIC_NAMES) + 1) + "|"
    rows = [f"**{title}**", "", head, rule]
    for s in strategies:
        cells = [f"{fmt(ours[s].get(m))} ({fmt(paper.get(s, {}).get(m))})"
                 for m in TERMINAL_METRIC_NAMES]
        rows.append(f"| {STRATEGY_LABELS[s]} | " + " | ".join(cells) + " |")
    return "\n".join(rows)
