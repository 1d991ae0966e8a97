"""Fly any ZPM (issue 14): mission files, scenarios naming a mission, a nominal and gains,
and the shipped example missions flown from the command line without rebuilding an FMU."""

from __future__ import annotations

import json
import re
import shlex
import shutil
from pathlib import Path

import numpy as np
import pytest
import tomli_w
from zpm_plan_tolerance import assert_same_plan

from cosim.cli import main
from cosim.scenario import SCENARIO_DIR, ScenarioError, load_scenario
from cosim.zpm_system import case_parameters
from zpm_models.mission import MissionData, MissionDataError, paper_mission
from zpm_models.nominal import NominalTrajectory, default_nominal_path

FLYBACK_MISSION = SCENARIO_DIR / "missions" / "flyback.toml"
FLYBACK_NOMINAL = default_nominal_path().parent / "flyback_v1.npz"
REPO = SCENARIO_DIR.parent
README = REPO / "README.md"


def readme_examples() -> dict[str, dict[str, list[str]]]:
    """The README's example lines, one per shipped example with its three commands:
    ``run`` scenario name -> ``{"plan": argv, "run": argv, "mc": argv}``."""
    out = {}
    for line in README.read_text().splitlines():
        cmds = [shlex.split(c) for c in re.findall(r"`zpm ((?:plan|run|mc) [^`]+)`", line)]
        if [c[0] for c in cmds] == ["plan", "run", "mc"]:
            argv = {c[0]: c for c in cmds}
            out[argv["run"][1]] = argv
    return out


EXAMPLES = readme_examples()


def _mission_file(tmp_path: Path, edit) -> Path:
    d = paper_mission().to_dict()
    edit(d)
    p = tmp_path / "m.toml"
    p.write_text(tomli_w.dumps(d))
    return p


def _drop_h_max(d):
    del d["cmg"]["h_max"]


def _unit_text(d):
    d["orbit_rate"] = "1.1461e-3 rad/s"


def _not_pd(d):
    d["inertia_B"][0][0] = -d["inertia_B"][0][0]


def _h0_beyond_envelope(d):
    d["boundary"]["h0_cmg_B"] = [20000.0, 0.0, 0.0]  # > h_max = 19524 Nms


@pytest.mark.parametrize(("edit", "field"), [
    (_drop_h_max, "cmg.h_max: missing"), (_unit_text, "orbit_rate: expected a real number"),
    (_not_pd, "inertia_B: must be positive definite"),
    (_h0_beyond_envelope, "boundary.h0_cmg_B: norm must be in [0, cmg.h_max")])
def test_bad_mission_file_is_refused_naming_file_and_field(tmp_path, edit, field):
    p = _mission_file(tmp_path, edit)
    with pytest.raises(MissionDataError) as exc:
        MissionData.load(p)
    assert str(exc.value).startswith(f"{p}: ") and field in str(exc.value), exc.value


def test_shipped_flyback_is_the_paper_maneuver_reversed():
    m, p = MissionData.load(FLYBACK_MISSION), paper_mission()
    np.testing.assert_array_equal(m.boundary.sigma0_BO, p.boundary.sigmaf_BO)
    np.testing.assert_array_equal(m.boundary.hf_cmg_B, p.boundary.h0_cmg_B)
    nom = NominalTrajectory.load(FLYBACK_NOMINAL)
    assert nom.mission.fingerprint() == m.fingerprint()
    # the planned nominal meets the swapped Table 1 states
    start, end = nom.sample(m.t0), nom.sample(m.tf)
    np.testing.assert_allclose(start.sigma_BO, m.boundary.sigma0_BO, atol=1e-9)
    np.testing.assert_allclose(end.h_cmg_B, m.boundary.hf_cmg_B, atol=1e-2)


def _scenario(tmp_path: Path, **top) -> Path:
    data = {"name": "mine", "title": "a mission of my own", "strategies": ["rtac"],
            "initial_error": {"h_cmg_B": [4500.0, 0.0, 0.0]}, **top}
    p = tmp_path / "mine.toml"
    p.write_text(tomli_w.dumps(data))
    return p


def test_scenario_flies_its_nominal_mission_and_gains(tmp_path):
    p = _scenario(tmp_path, mission_file=str(FLYBACK_MISSION), nominal_file="flyback_v1.npz",
                  gains={"k_a": 4e-8, "omega_n": 0.02})
    sc = load_scenario(p)
    assert sc.nominal_file == FLYBACK_NOMINAL.resolve()
    assert sc.mission.gains.k_a == 4e-8 and sc.mission.gains.omega_n == 0.02
    assert sc.mission.gains.k_r1 == MissionData.load(FLYBACK_MISSION).gains.k_r1  # the mission's
    params = case_parameters(sc.case("rtac"), sc.nominal())
    g = params["guidance"]
    assert g["nominal_file"] == str(FLYBACK_NOMINAL.resolve())
    assert g["k_a"] == 4e-8 and g["omega_n"] == 0.02
    # the plant starts on the flyback nominal (+ the CMG error)
    np.testing.assert_allclose([params["plant"][f"sigma0_BO[{i}]"] for i in (1, 2, 3)],
                               sc.nominal().sample(0.0).sigma_BO, atol=1e-15)


def test_scenario_mission_that_is_not_the_nominals_is_refused_naming_both(tmp_path):
    p = _scenario(tmp_path, mission_file=str(FLYBACK_MISSION),
                  nominal_file=str(default_nominal_path()))
    with pytest.raises(ScenarioError) as exc:
        load_scenario(p)
    msg = str(exc.value)
    assert str(FLYBACK_MISSION) in msg and str(default_nominal_path()) in msg, msg


@pytest.mark.parametrize(("top", "fragment"), [
    ({"nominal_file": "nowhere.npz"}, "nominal_file = 'nowhere.npz': no such file"),
    ({"gains": {"k_a": 1.0}}, "gains.k_a: must be in [0, 0.001]"),
    ({"gains": {"kp": 1.0}}, "gains: unknown key(s) ['kp']"),
])
def test_bad_scenario_mission_keys_are_refused_naming_them(tmp_path, top, fragment):
    with pytest.raises(ScenarioError) as exc:
        load_scenario(_scenario(tmp_path, **top))
    assert fragment in str(exc.value), exc.value


def test_scenario_nominal_of_another_version_is_refused(tmp_path):
    bad = tmp_path / "v2.npz"
    with np.load(FLYBACK_NOMINAL, allow_pickle=False) as f:
        arrays = {k: f[k] for k in f.files}
    meta = json.loads(str(arrays.pop("metadata_json")))
    meta["version"] = 2
    np.savez(bad, metadata_json=np.array(json.dumps(meta)), **arrays)
    with pytest.raises(ScenarioError, match=r"nominal_file: .*v2\.npz: format version 2"):
        load_scenario(_scenario(tmp_path, nominal_file=str(bad)))


def _fmu_mtimes(fmu_dir: Path) -> dict[str, int]:
    return {p.name: p.stat().st_mtime_ns for p in fmu_dir.glob("*.fmu")}


def test_readme_example_lines_name_the_shipped_files():
    """Each README example line plans the mission its scenarios fly into the nominal they
    name; the campaign is the Monte-Carlo twin of the single run."""
    assert set(EXAMPLES) == {"flyback", "three_cmg"}
    for argv in EXAMPLES.values():
        plan = argv["plan"]
        mission = REPO / plan[plan.index("--mission") + 1]
        target = (REPO / plan[plan.index("-o") + 1]).resolve()
        single, mc = load_scenario(argv["run"][1]), load_scenario(argv["mc"][1])
        assert single.dispersion is None and mc.dispersion is not None
        assert MissionData.load(mission).fingerprint() == single.mission.fingerprint() \
            == mc.mission.fingerprint() == single.nominal().mission.fingerprint()
        assert single.nominal_file == mc.nominal_file == target


@pytest.mark.slow
@pytest.mark.parametrize("name", ["flyback", "three_cmg"])
def test_readme_plan_line_reproduces_the_shipped_nominal(tmp_path, name):
    """The README's plan command (output redirected) writes the shipped nominal: the same
    mission (gains included), the same plan within IPOPT's round-off sensitivity."""
    plan = EXAMPLES[name]["plan"]
    out = tmp_path / "n.npz"
    argv = [*plan[:plan.index("-o")], "-o", str(out), "-q"]
    argv[argv.index("--mission") + 1] = str(REPO / argv[argv.index("--mission") + 1])
    assert main(argv) == 0
    new, shipped = NominalTrajectory.load(out), load_scenario(name).nominal()
    assert new.mission.fingerprint() == shipped.mission.fingerprint()
    assert_same_plan(new.grid, shipped.grid, new.metadata["summary"]["peak_h"],
                     shipped.metadata["summary"]["peak_h"])


@pytest.mark.parametrize("name", ["flyback", "three_cmg"])
def test_readme_run_and_campaign_lines_fly_the_example(tmp_path, built_fmus, monkeypatch,
                                                        capsys, name):
    """The README's run (RTAC) and campaign (2 samples, RTAC) commands of each shipped
    example: the same built FMUs fly it, with the nominal passed at instantiation; RTAC
    ends within the issue's 2 Nms of the nominal after the single run's initial CMG error,
    and removes 95 % of the campaign's 1000 Nms CMG error (plus attitude and rate errors)."""
    fmu_dir = built_fmus["zpm_plant"].parent
    monkeypatch.setattr("cosim.run.ensure_fmus", lambda *a, **k: fmu_dir)
    before = _fmu_mtimes(fmu_dir)
    run, mc = EXAMPLES[name]["run"], EXAMPLES[name]["mc"]
    out = tmp_path / "run"
    assert main([*run, "--strategy", "rtac", "--out", str(out)]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    nom = load_scenario(run[1]).nominal()
    assert metrics["nominal"] == nom.metadata["content_hash"]
    assert metrics["mission"] == nom.mission.fingerprint()
    assert metrics["metrics"]["rtac"]["h_cmg_error"] < 2.0
    db = tmp_path / "c.db"
    assert main([*mc, "--samples", "2", "--strategy", "rtac", "--workers", "1", "--db",
                 str(db), "--no-progress", "--engine-option", f"fmu_dir={fmu_dir}"]) == 0
    from cosim.campaign.store import ResultStore
    with ResultStore(db) as store:
        (camp,) = store.campaigns()
        rows = store.samples(camp.id)
    assert [r.status for r in rows] == ["ok", "ok"], [r.error for r in rows]
    assert all(r.nominal_version.startswith(
        f"{nom.metadata['content_hash']}/mission={nom.mission.fingerprint()[:16]}")
        for r in rows)
    dispersion = load_scenario(mc[1]).dispersion
    assert all(r.metrics["h_cmg_error"] < 0.05 * dispersion.h_cmg_error for r in rows), \
        [r.metrics for r in rows]
    assert _fmu_mtimes(fmu_dir) == before  # no FMU was rebuilt
    capsys.readouterr()


@pytest.mark.slow
def test_plan_then_fly_a_new_mission_end_to_end(tmp_path, built_fmus, monkeypatch):
    """Plan (about 10 s CPU), then run the planned nominal: command line alone."""
    fmu_dir = built_fmus["zpm_plant"].parent
    monkeypatch.setattr("cosim.run.ensure_fmus", lambda *a, **k: fmu_dir)
    mission = tmp_path / "flyback.toml"
    shutil.copyfile(FLYBACK_MISSION, mission)
    assert main(["plan", "-q", "--mission", str(mission), "-o", str(tmp_path / "n.npz")]) == 0
    sc = _scenario(tmp_path, mission_file="flyback.toml", nominal_file="n.npz")
    assert main(["run", str(sc), "--out", str(tmp_path / "r")]) == 0
    m = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert m["metrics"]["rtac"]["h_cmg_error"] < 10.0


def test_exported_ssp_carries_the_scenarios_nominal(tmp_path, built_fmus, monkeypatch,
                                                    make_instance):
    """The .ssp of the flyback scenario holds its nominal as the guidance FMU's bundled
    default and sets no String parameter: an instance unpacked from the archive, with the
    SSD's values only, flies it."""
    import xml.etree.ElementTree as ET
    import zipfile

    from cosim.run import fmu_nominal

    fmu_dir = built_fmus["zpm_plant"].parent
    monkeypatch.setattr("cosim.run.ensure_fmus", lambda *a, **k: fmu_dir)
    ssp = tmp_path / "fb.ssp"
    assert main(["export-ssp", "flyback", "--out", str(ssp)]) == 0
    with zipfile.ZipFile(ssp) as z:
        ssd = ET.fromstring(z.read("SystemStructure.ssd"))
        (guidance,) = [n for n in z.namelist() if n.endswith("ZpmGuidance.fmu")]
        (tmp_path / "g.fmu").write_bytes(z.read(guidance))
    assert not [e for e in ssd.iter() if e.tag.endswith("}String")]
    nom = NominalTrajectory.load(FLYBACK_NOMINAL)
    assert fmu_nominal(tmp_path / "g.fmu").metadata["content_hash"] == \
        nom.metadata["content_hash"]
    g = make_instance(tmp_path / "g.fmu").init()
    assert g.errors() == []
    np.testing.assert_allclose(g.get("sigma_nominal_BO"), nom.sample(0.0).sigma_BO,
                               atol=1e-12)


def test_nominals_lists_the_library_and_names_a_bad_file(tmp_path, capsys):
    shutil.copyfile(FLYBACK_NOMINAL, tmp_path / "fb.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    assert main(["nominals", str(tmp_path)]) == 1  # one file does not load
    out = capsys.readouterr().out
    nom = NominalTrajectory.load(FLYBACK_NOMINAL)
    peak = np.max(np.linalg.norm(nom.grid["h_cmg_B"], axis=1))
    (row,) = [line for line in out.splitlines() if line.startswith("| fb.npz")]
    assert nom.mission.fingerprint()[:12] in row and nom.metadata["content_hash"][:12] in row
    assert f"{peak:.1f}" in row and "0 .. 6000" in row
    assert "| junk.npz | not loaded:" in out


@pytest.fixture(scope="module")
def example_runs(built_fmus):
    """Co-simulation and truth model of each shipped example scenario, per strategy."""
    from cosim.run import CosimRunner
    from zpm_models.truth import simulate_truth

    fmu_dir = built_fmus["zpm_plant"].parent
    rec = ["plant.sigma_BO", "plant.omega_BI_B", "cmg.h_cmg_B"]
    runs = {}
    for name in EXAMPLES:
        sc = load_scenario(name)
        nom = sc.nominal()
        with CosimRunner(fmu_dir, nominal=nom) as r:
            cosim = {s: r.run(sc.case(s), record=rec, record_every_s=1000.0)
                     for s in sc.strategies}
        runs[name] = cosim, {s: simulate_truth(sc.case(s), nom) for s in sc.strategies}
    return runs


@pytest.mark.slow
@pytest.mark.parametrize("name", ["flyback", "three_cmg"])
@pytest.mark.parametrize("strategy", ["traditional", "ltac", "rtac"])
def test_example_cosim_matches_truth(example_runs, name, strategy):
    """Each shipped example: the co-simulation ends within 1 Nms of the truth model, RTAC
    within 2 Nms of the nominal (h = 1 s), traditional tracking with its initial error."""
    from zpm_models.guidance import Strategy

    sc = load_scenario(name)
    cosim, truth = example_runs[name]
    s = Strategy.parse(strategy)
    h = cosim[s].result.vector("cmg", "h_cmg_B")[-1]
    x = truth[s].series["x"][-1]
    assert np.linalg.norm(h - x[6:9]) < 1.0
    if s is Strategy.RTAC:
        assert cosim[s].metrics.h_cmg_error < 2.0
        assert truth[s].metrics.h_cmg_error < 2.0
    if s is Strategy.TRADITIONAL:  # keeps the initial error (Eq. 12)
        assert cosim[s].metrics.h_cmg_error == pytest.approx(
            np.linalg.norm(sc.h_cmg_error_B), abs=1.0)
