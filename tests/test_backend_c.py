"""``--backend c`` (issue 17): ``zpm run``, ``zpm mc``, ``zpm reproduce`` and ``zpm report``
with the four generated C FMUs in place of the PythonFMU ones.

The C FMUs are built on demand into ``build/fmus`` (reused while their sources' digest is
unchanged), the guidance for the scenario's own nominal; an explicit ``--fmu`` wins; a
campaign with them is another campaign than one with the Python FMUs; and every result
equals the Python FMUs' within 1e-9 relative (they trace the same kernels), also the Table 5
samples whose controller knows each sample's own inertia (``J_ctrl_B``).
"""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from cosim import c_fmu
from cosim.c_fmu import BACKENDS, build_backend_c, carried_nominal_file, with_backend
from cosim.campaign import shipping
from cosim.campaign.store import ResultStore
from cosim.cli import build_parser, main
from cosim.commands.mc import _shipped_options
from cosim.components import ComponentSwap, file_sha256
from cosim.run import CosimRunner
from cosim.scenario import load_scenario
from cosim.zpm_system import COMPONENT_FMUS
from zpm_models.nominal import default_nominal_path

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None,
                                reason="gcc not found: the C FMUs cannot be compiled")

REL = 1e-9  # the C FMUs against the Python FMUs (tests/cgen/test_closed_loop.py)
METRICS = ("attitude_error_deg", "omega_error", "h_cmg_error", "H_error")
C_NAMES = {"plant": "ZpmPlantC", "environment": "ZpmEnvironmentC", "cmg": "ZpmCmgC",
           "guidance": "ZpmGuidanceC"}


def _close(a: dict[str, float], b: dict[str, float], where: str) -> None:
    for k in METRICS:
        assert a[k] == pytest.approx(b[k], rel=REL), f"{where} {k}: {a[k]!r} vs {b[k]!r}"


@pytest.fixture(scope="module")
def c_default() -> dict[str, Path]:
    """The C FMUs of the shipped nominal in build/fmus (what --backend c uses)."""
    return build_backend_c()


@pytest.mark.parametrize("command", [["run", "4.1"], ["mc", "table5"], ["reproduce"],
                                     ["report"]])
def test_backend_option_parses_with_python_the_default(command):
    parser = build_parser()
    assert parser.parse_args(command).backend == "python"
    assert parser.parse_args([*command, "--backend", "c"]).backend == "c"
    assert BACKENDS == ("python", "c")


def test_an_unknown_backend_is_a_usage_error_naming_the_choices(capsys):
    assert main(["run", "4.1", "--backend", "fortran"]) == 2
    err = capsys.readouterr().err
    assert "--backend" in err and "'python'" in err and "'c'" in err


def test_with_backend_c_gives_the_four_c_fmus_and_an_explicit_swap_wins(c_default, tmp_path):
    nominal, swaps = with_backend("c")
    assert Path(nominal.path) == default_nominal_path()  # explicit, so it is checked
    assert {c: s.fmu for c, s in swaps.items()} == c_default
    assert {c: p.name for c, p in c_default.items()} == \
        {c: f"{C_NAMES[c]}.fmu" for c in COMPONENT_FMUS}
    mine = ComponentSwap("cmg", tmp_path / "Other.fmu", {"a": "b"})
    _, swaps = with_backend("c", None, {"cmg": mine})
    assert swaps["cmg"] is mine and swaps["plant"].fmu == c_default["plant"]
    assert with_backend("python", None, {"cmg": mine}) == (None, {"cmg": mine})
    with pytest.raises(ValueError, match="backend: must be one of"):
        with_backend("C")


def test_c_fmus_are_reused_while_their_sources_are_unchanged_and_rebuilt_when_not(
        tmp_path, monkeypatch):
    fmu = build_backend_c(dest=tmp_path, components=["environment"])["environment"]
    stamp = fmu.stat().st_mtime_ns
    assert build_backend_c(dest=tmp_path, components=["environment"])["environment"] == fmu
    assert fmu.stat().st_mtime_ns == stamp  # reused
    sha = file_sha256(fmu)
    with open(fmu, "ab") as f:  # a binary that is not the one we built: never used
        f.write(b"stale")
    build_backend_c(dest=tmp_path, components=["environment"])
    assert file_sha256(fmu) == sha  # rebuilt (the build is reproducible)
    stamp = fmu.stat().st_mtime_ns
    build_backend_c(dest=tmp_path, components=["environment"], rebuild=True)
    assert fmu.stat().st_mtime_ns != stamp  # zpm run --rebuild --backend c
    stamp = fmu.stat().st_mtime_ns
    real = c_fmu.sources_digest()
    monkeypatch.setattr(c_fmu, "sources_digest", lambda: real[::-1])  # a source changed
    build_backend_c(dest=tmp_path, components=["environment"])
    assert fmu.stat().st_mtime_ns != stamp


def _metrics(out: Path) -> dict:
    return json.loads((out / "metrics.json").read_text())


def test_zpm_run_4_1_with_the_c_fmus_equals_the_python_fmus(tmp_path, c_default):
    """Measured 2026-12-16: within 1.3e-11 relative (omega_error of traditional tracking)."""
    assert main(["run", "4.1", "--out", str(tmp_path / "py")]) == 0
    assert main(["run", "4.1", "--backend", "c", "--out", str(tmp_path / "c")]) == 0
    py, c = _metrics(tmp_path / "py"), _metrics(tmp_path / "c")
    assert (py["backend"], c["backend"]) == ("python", "c")
    assert py["components"] == {}
    assert {k: v["sha256"] for k, v in c["components"].items()} == \
        {k: file_sha256(p) for k, p in c_default.items()}
    assert c["nominal"] == py["nominal"]
    assert set(c["metrics"]) == set(py["metrics"]) == {"traditional", "ltac", "rtac"}
    for s in py["metrics"]:
        _close(c["metrics"][s], py["metrics"][s], s)


def test_a_scenario_with_its_own_nominal_gets_a_c_guidance_for_it(tmp_path, c_default,
                                                                  capsys):
    """flyback flies src/zpm_models/data/flyback_v1.npz: the C guidance built for it carries
    its table (beside the default's); the default C guidance is refused for it, by name."""
    sc = load_scenario("flyback")
    _, swaps = with_backend("c", sc.nominal())
    fmu = swaps["guidance"].fmu
    assert fmu != c_default["guidance"] and "flyback_v1" in fmu.parent.name
    assert carried_nominal_file(fmu, sc.nominal_file) == "flyback_v1.npz"
    assert carried_nominal_file(fmu, default_nominal_path()) == default_nominal_path().name
    with pytest.raises(ValueError, match=r"guidance: .* carries the nominal\(s\)"):
        carried_nominal_file(c_default["guidance"], sc.nominal_file)
    assert main(["run", "flyback", "--strategy", "rtac", "--out", str(tmp_path / "py")]) == 0
    assert main(["run", "flyback", "--strategy", "rtac", "--backend", "c",
                 "--out", str(tmp_path / "c")]) == 0
    py, c = _metrics(tmp_path / "py"), _metrics(tmp_path / "c")
    assert c["components"]["guidance"]["sha256"] == file_sha256(fmu)
    _close(c["metrics"]["rtac"], py["metrics"]["rtac"], "flyback rtac")
    capsys.readouterr()
    assert main(["run", "flyback", "--strategy", "rtac", "--fmu",
                 f"guidance={c_default['guidance']}", "--out", str(tmp_path / "x")]) == 2
    assert "carries the nominal(s) ['nominal_v1.npz'], not flyback_v1.npz" in \
        capsys.readouterr().err


def test_campaign_options_hold_the_c_fmus_by_content_and_an_explicit_fmu_wins(c_default):
    sc = load_scenario("table5")
    py = _shipped_options(sc, {}, [], "cosim", "python")
    c = _shipped_options(sc, {}, [], "cosim", "c")
    assert py == {}  # the Python FMUs and their own nominal: the campaigns of before
    assert c["nominal_file"] == shipping.ship(default_nominal_path())
    assert {k: v["fmu"] for k, v in c["components"].items()} == \
        {k: shipping.ship(p) for k, p in c_default.items()}
    dgcmg = Path("build/fmus/ZpmDgcmg.fmu")
    if not dgcmg.is_file():
        from cosim.fmu_build import build_all

        dgcmg = build_all(names=["zpm_dgcmg"])["zpm_dgcmg"]
    mixed = _shipped_options(sc, {}, [("cmg", dgcmg)], "cosim", "c")
    assert mixed["components"]["cmg"]["fmu"] == shipping.ship(dgcmg)
    assert mixed["components"]["plant"] == c["components"]["plant"]
    with pytest.raises(ValueError, match="--backend c: engine 'truth' runs no FMUs"):
        _shipped_options(sc, {}, [], "truth", "c")


def test_zpm_mc_table5_with_the_c_fmus_equals_the_python_fmus_per_sample(tmp_path, capsys,
                                                                         c_default):
    """Two Table 5 samples x 3 strategies through the CLI, each with its own inertia known
    to the controller (J_ctrl_B = J_true): the campaign records the C FMUs' content, is not
    the Python FMUs' campaign (which does not resume it) and equals the Python FMUs per
    sample within 1e-9 (measured 2026-12-16 on all 300 Table 5 runs: within 8e-11)."""
    sc = load_scenario("table5")
    cases = [sc.sample_case("rtac", i)[0] for i in range(2)]
    J0 = np.asarray(sc.mission.inertia_B)
    assert all(np.allclose(c.J_ctrl, c.J_true) and not np.allclose(c.J_ctrl, J0)
               for c in cases)
    assert not np.allclose(cases[0].J_ctrl, cases[1].J_ctrl)
    db = tmp_path / "t5.db"
    common = ["--samples", "2", "--workers", "1", "--db", str(db), "--no-progress"]
    assert main(["mc", "table5", "--backend", "c", *common]) == 0
    capsys.readouterr()
    assert main(["mc", "table5", *common, "--resume"]) == 2  # not the C campaign's
    assert "holds no campaign 'table5'" in capsys.readouterr().err
    with ResultStore(db) as store:
        (camp,) = store.campaigns()
        rows = {(r.strategy, r.index): r for r in store.samples(camp.id, "ok")}
    assert set(rows) == {(s, i) for s in ("traditional", "ltac", "rtac") for i in range(2)}
    with CosimRunner() as python_fmus:
        for (strategy, i), r in sorted(rows.items()):
            assert all(f"/{c}=sha256:{file_sha256(p)}" in r.nominal_version
                       for c, p in c_default.items())
            case = sc.sample_case(strategy, i)[0]
            _close(r.metrics, python_fmus.run(case, record=[]).metrics.as_dict(),
                   f"{strategy} {i}")


def test_the_c_guidance_flies_each_samples_own_inertia(c_default):
    """The Table 5 per-sample J_ctrl_B reaches the C guidance (the test above finds it equal
    to the Python one per sample): with the mission's inertia instead, the terminal CMG
    momentum moves far beyond the C-vs-Python tolerance."""
    sc = load_scenario("table5")
    case = sc.sample_case("rtac", 0)[0]
    nominal_case = dataclasses.replace(case, inertia_ctrl_B=np.asarray(sc.mission.inertia_B))
    with CosimRunner(backend="c") as run_c:
        own_c = run_c.run(case, record=[]).metrics.as_dict()
        mission_c = run_c.run(nominal_case, record=[]).metrics.as_dict()
    assert abs(mission_c["h_cmg_error"] - own_c["h_cmg_error"]) > \
        1e3 * REL * own_c["h_cmg_error"]


@pytest.mark.slow
def test_the_whole_reproduction_with_the_c_fmus_gives_the_example_report(tmp_path, capsys):
    """``zpm reproduce --backend c`` (909 maneuvers) against docs/example-report, written
    with the Python FMUs: every row of Tables 2-5 the same, and every sample of
    samples.csv within 1e-6 relative, 99 % of them within 1e-9. Measured 2026-12-16: 899 of
    900 within 4.4e-10; table4 rtac sample 38 within 5.8e-8 (its CMG momentum rides the
    envelope 2e-8 Nms inside h_max and one step's envelope flag at t = 741 s flips on
    round-off between the two)."""
    import csv

    out = tmp_path / "repro"
    assert main(["reproduce", "--backend", "c", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    with capsys.disabled():  # the measured breakdown, with -s
        print(text[text.index("\nreproduction ("):])
    example = Path(__file__).resolve().parents[1] / "docs" / "example-report"

    def rows(path: Path) -> list[str]:
        return [ln for ln in path.read_text().splitlines()
                if ln.startswith(("| Traditional", "| Robust"))]

    assert rows(out / "report" / "report.md") == rows(example / "report.md")
    with (example / "samples.csv").open() as f:
        ref = {(r["scenario"], r["strategy"], int(r["sample_index"])): r
               for r in csv.DictReader(f)}
    worst = []
    with ResultStore(out / "campaigns.db") as store:
        for camp in store.campaigns():
            for r in store.samples(camp.id, "ok"):
                want = ref.pop((camp.scenario, r.strategy, r.index))
                worst.append(max(abs(r.metrics[k] / float(want[k]) - 1) for k in METRICS))
    assert not ref, f"samples missing: {sorted(ref)[:5]}"
    assert max(worst) < 1e-6, max(worst)
    assert sum(w < REL for w in worst) >= 0.99 * len(worst)


def test_a_missing_explicit_fmu_with_backend_c_is_refused_by_name(c_default, tmp_path,
                                                                 capsys):
    assert main(["run", "4.1", "--backend", "c", "--fmu",
                 f"guidance={tmp_path / 'none.fmu'}", "--out", str(tmp_path / "o")]) == 2
    assert "guidance (" in (err := capsys.readouterr().err) and "no such FMU file" in err
