"""``zpm plan``: the control weight as an option, and a wall-time bound with a clear error."""

from __future__ import annotations

import time

import numpy as np
import pytest

from cosim.cli import main
from zpm_models.mission import CMGLimits, paper_mission


@pytest.mark.parametrize("argv", [["--control-weight", "-1"], ["--max-wall-time", "0"]])
def test_bad_option_is_an_error_naming_it(capsys, argv):
    assert main(["plan", "--no-write", "-q", *argv]) == 2
    err = capsys.readouterr().err
    assert argv[0].lstrip("-").replace("-", "_") in err and "must be" in err


def test_changed_weight_does_not_overwrite_the_shipped_nominal(capsys):
    assert main(["plan", "-q", "--control-weight", "0.2"]) == 2
    assert "--output" in capsys.readouterr().err


def test_infeasible_mission_stops_at_the_wall_time_bound(tmp_path, capsys):
    """h_max = 5400 Nms cannot carry the maneuver; IPOPT needs minutes to prove it, the
    bound stops it with an error saying what happened and what to do."""
    mission = tmp_path / "m.toml"
    paper_mission().replace(cmg=CMGLimits(h_max=5400.0, hdot_max=271.16)).save(mission)
    tic = time.perf_counter()
    rc = main(["plan", "--mission", str(mission), "--no-write", "-q", "--max-wall-time", "3"])
    elapsed = time.perf_counter() - tic
    err = capsys.readouterr().err
    assert rc == 1
    assert "Maximum_WallTime_Exceeded" in err and "max_wall_time = 3 s" in err, err
    assert "--max-wall-time" in err
    assert elapsed < 60.0  # problem set-up + 3 s of IPOPT, not minutes


@pytest.mark.slow
def test_control_weight_reaches_the_solver(tmp_path, capsys):
    """A heavier control weight smooths the command: the written plan records it and its
    rate profile is smaller in the mean square."""
    from zpm_models.nominal import NominalTrajectory

    paths = {}
    for w in ("0.1", "1.0"):
        paths[w] = tmp_path / f"n{w}.npz"
        assert main(["plan", "-q", "--intervals", "16", "--control-weight", w,
                     "-o", str(paths[w])]) == 0
    noms = {w: NominalTrajectory.load(p) for w, p in paths.items()}
    for w, n in noms.items():
        assert n.metadata["planner"]["settings"]["control_weight"] == float(w)
    t = np.linspace(0.0, 6000.0, 3001)
    ms = {w: np.mean(np.sum(np.gradient(n.sample_many(t)["h_cmg_B"], t, axis=0) ** 2,
                            axis=1)) for w, n in noms.items()}
    assert ms["1.0"] < ms["0.1"]
