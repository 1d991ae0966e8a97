"""The measured tables of docs/ (tests/doc_tables.py) against their files in docs/measured/:
every number the doc prints, to one unit of its last digit; the command that regenerates a
table is named beside it; and (slow for the long ones) a fresh measurement still gives the
file's figures."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from doc_tables import MEASURED, ROOT, TABLES, load, measure
from zpm_doc_numbers import within_last_digit

# A number as printed: "11 332" (thousands by spaces), "2.4e-4", "0.70", not the 1 of k_r1.
_NUMBER = re.compile(r"(?<![\w.])[-−]?(?:\d{1,3}(?: \d{3})+(?![\d.])|\d+(?:\.\d+)?(?:e-?\d+)?)")


def numbers(cell: str) -> list[str]:
    """The numbers a Markdown cell prints, as printed (spaces removed, − as -)."""
    return [m.replace(" ", "").replace("−", "-") for m in _NUMBER.findall(cell)]


def _cells(line: str) -> list[str]:
    return [c.strip() for c in re.split(r"(?<!\\)\|", line.strip())[1:-1]]


def doc_rows(doc: str, header: str, after: str = "") -> list[list[str]]:
    """The body rows (cells as text) of the table of ``doc`` with this header row (the
    first after the text ``after``; without it, the only one)."""
    text = (ROOT / doc).read_text()
    assert after in text, f"{doc}: {after!r} not found"
    lines = text[text.index(after):].splitlines()
    starts = [k for k, ln in enumerate(lines) if _cells(ln) == _cells(header)]
    assert len(starts) == 1 or (after and starts), \
        f"{doc}: {len(starts)} tables with the header {header!r}"
    rows = []
    for ln in lines[starts[0] + 2:]:
        if not ln.startswith("|"):
            break
        rows.append(_cells(ln))
    return rows


def test_numbers_are_read_as_printed():
    assert numbers("15.2 / 20.1 / 14 615 / 15 916") == ["15.2", "20.1", "14615", "15916"]
    assert numbers("1.2 / 0.8 (k_r1 3.2)") == ["1.2", "0.8", "3.2"]
    assert numbers("**1.0** (all of it lost), 2.4e-4, 0.70 %") == ["1.0", "2.4e-4", "0.70"]
    assert numbers("`[12, -4458, 617]`") == ["12", "-4458", "617"]


@pytest.mark.parametrize("name", sorted(TABLES))
def test_doc_table_prints_the_measured_file(name):
    """Each cell prints the file's numbers (one unit of its last digit), and the command
    that writes the file is named within the two paragraphs before the table or the one
    after it."""
    t = TABLES[name]
    assert t.path.exists(), f"{t.path.name} missing: run {t.command}"
    data = load(name)
    assert (data["doc"], data["header"], data["command"]) == (t.doc, t.header, t.command)
    rows = doc_rows(t.doc, t.header, t.after)
    assert len(rows) == len(data["rows"]), f"{t.doc}: {len(rows)} rows, the file has " \
        f"{len(data['rows'])}"
    bad = []
    for r, (row, want) in enumerate(zip(rows, data["rows"], strict=True)):
        assert len(row) == len(want), f"{t.doc} row {r}: {row}"
        for c, (cell, values) in enumerate(zip(row, want, strict=True)):
            printed = numbers(cell)
            if len(printed) != len(values) or not all(
                    within_last_digit(p, v) for p, v in zip(printed, values, strict=True)):
                bad.append((r, c, cell, values))
    assert not bad, f"{t.doc}: cells that are not {t.path.name} (row, column, doc, file): {bad}"
    text = (ROOT / t.doc).read_text()
    blocks = re.split(r"\n\s*\n", text[text.index(t.after):])
    k = next(i for i, b in enumerate(blocks) if t.header in b)
    near = " ".join(" ".join(blocks[max(0, k - 2):k + 2]).split())
    assert f"`{t.command}`" in near, f"{t.doc}: name `{t.command}` beside the table"


def test_every_measured_file_is_a_table_of_the_command():
    # mutations.json: the run of tests/mutation_check.py, checked by test_mutation_table.py
    files = {p.stem for p in MEASURED.glob("*.json")} - {"bench_calls", "mutations"}
    assert files == set(TABLES), files ^ set(TABLES)
    for name in files:
        json.loads((MEASURED / f"{name}.json").read_text())


def _remeasure(name, fmu_dir):
    t, data = TABLES[name], load(name)
    fresh = measure(name, fmu_dir=fmu_dir)
    rtol = t.rtol if isinstance(t.rtol, tuple) else (t.rtol,) * len(fresh)
    assert len(fresh) == len(data["rows"]) == len(rtol)
    bad = [(r, c, f, w) for r, (frow, wrow, rt) in enumerate(zip(fresh, data["rows"], rtol,
                                                                   strict=True))
           for c, (f, w) in enumerate(zip(frow, wrow, strict=True))
           if len(f) != len(w) or not np.allclose(f, w, rtol=rt, atol=t.atol)]
    assert not bad, f"{name}: re-measured figures moved (row, column, fresh, file): {bad}; " \
        f"rerun {t.command} and update {t.doc}"


@pytest.mark.parametrize("name", sorted(n for n, t in TABLES.items() if not t.slow))
def test_fast_tables_measure_as_their_files(name, built_fmus):
    _remeasure(name, built_fmus["zpm_plant"].parent)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(n for n, t in TABLES.items() if t.slow))
def test_slow_tables_measure_as_their_files(name, built_fmus):
    _remeasure(name, built_fmus["zpm_plant"].parent)
