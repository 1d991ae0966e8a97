"""The README's Python API section, run block by block as a reader would paste it."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parents[1] / "README.md"


def _api_blocks() -> list[str]:
    text = README.read_text()
    section = text.split("## Python API", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```python\n(.*?)```", section, flags=re.S)


def test_readme_api_blocks_run(built_fmus, monkeypatch, tmp_path, capsys):
    blocks = _api_blocks()
    assert len(blocks) == 3
    # the session's FMUs stand in for build/fmus, and the reader's cwd is a fresh folder
    fmu_dir = built_fmus["zpm_plant"].parent
    monkeypatch.setattr("cosim.run.ensure_fmus", lambda *a, **k: fmu_dir)
    monkeypatch.chdir(tmp_path)
    ns: dict = {}
    for block in blocks:
        exec(compile(block, "README.md", "exec"), ns)
    printed = capsys.readouterr().out
    assert "TerminalMetrics(" in printed
    # one case: RTAC removes the 4500 Nms and agrees with the truth model (Table 2)
    assert ns["run"].metrics.h_cmg_error < 2.0
    assert abs(ns["ref"].metrics.h_cmg_error - ns["run"].metrics.h_cmg_error) < 1.0
    assert ns["h_c"].shape == (601, 3)
    # the system: the interval and step are the caller's
    assert ns["res"].time[-1] == 600.0 and ns["res"].step_size == 0.5
    assert ns["system"].component("guidance").parameters["k_a"] == 5e-8  # rebuilt
    # the swap ran the double-gimbal FMU (it has outputs the momentum-level one lacks)
    assert (tmp_path / "build" / "fmus" / "ZpmDgcmg.fmu").is_file()
    assert np.all(ns["res_dg"].data["cmg.singularity_measure"] > 0.5)
    dh = ns["res_dg"].vector("cmg", "h_cmg_B")[-1] - ns["res"].vector("cmg", "h_cmg_B")[-1]
    assert 0.0 < np.linalg.norm(dh) < 0.05  # only the steering error differs
