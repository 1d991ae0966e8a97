"""Swapping components from the command line alone (issue 18): ``zpm run --fmu``, a
scenario's ``[components]`` table with renames and extra parameters, ``zpm export-ssp --fmu``
and ``zpm run X.ssp``; the results equal those of the Python-API swap, and a replacement
that cannot be connected is refused before the run with every problem listed.

Section 4.1, RTAC, 6000 s at h = 1.5 s (2/3 of the cost of the default step; every comparison
is between runs at the same step)."""

from __future__ import annotations

import csv
import hashlib
import json
import shutil
import sys
import tomllib
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest

from cosim.cli import main
from cosim.components import COMPONENTS, check_swaps
from cosim.fmu_build import FMUS_DIR, build_fmu, load_spec
from cosim.master import Master
from cosim.run import RECORD
from cosim.scenario import load_scenario
from cosim.ssp import NS
from cosim.zpm_system import COMPONENT_FMUS, case_parameters, zpm_system
from zpm_models.guidance import Strategy
from zpm_models.nominal import load_default_nominal

H = 1.5
SOURCE = Path(__file__).parent / "third_party_cmg"
sys.path.insert(0, str(SOURCE))
from third_party_cmg_names import THEIRS  # noqa: E402


@pytest.fixture(autouse=True)
def fmus_here(fmu_dir, monkeypatch):
    """``zpm`` uses the session's freshly built FMUs (no build into the repository)."""
    monkeypatch.setattr("cosim.run.ensure_fmus", lambda *a, **k: fmu_dir)


@pytest.fixture(scope="module")
def third_party_cmg(tmp_path_factory) -> Path:
    """ThirdPartyCmg built with PythonFMU from tests/interop/third_party_cmg (ZpmCmg's
    code under other variable names)."""
    work = tmp_path_factory.mktemp("third_party")
    folder = work / "fmus" / "third_party_cmg"
    shutil.copytree(SOURCE, folder, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(FMUS_DIR / "_common", work / "fmus" / "_common")
    shutil.copy(FMUS_DIR / "zpm_cmg" / "zpm_cmg.py", folder / "third_party_cmg_base.py")
    ours = tomllib.loads((FMUS_DIR / "zpm_cmg" / "fmu.toml").read_text())["fmu"]["models"]
    toml = folder / "fmu.toml"
    toml.write_text(toml.read_text().replace("models = []", f"models = {json.dumps(ours)}"))
    return build_fmu(load_spec(folder), work / "out")


def _zpm(*argv: str) -> int:
    return main([str(a) for a in argv])


def _series(path: Path) -> dict[str, np.ndarray]:
    with open(path) as f:
        rows = list(csv.reader(f))
    data = np.array(rows[1:], dtype=float)
    return {name: data[:, k] for k, name in enumerate(rows[0])}


def _python_api(fmu_dir: Path, fmu_files: dict[str, Path], extra: dict | None = None
                ) -> dict[str, np.ndarray]:
    """The Python-API swap: the master on our system with ``fmu_files`` (as
    test_swap_closed_loop.py does), recorded as ``zpm run`` records."""
    nom = load_default_nominal()
    case = load_scenario("4.1").case(Strategy.RTAC)
    system = zpm_system(case, nom, fmu_dir=fmu_dir, step_size=H)
    params = case_parameters(case, nom, max_internal_step=H)
    for comp, values in (extra or {}).items():
        params[comp] = {**params[comp], **values}
    with Master(system, fmu_files=fmu_files) as m:
        m.initialize(start_time=case.mission.t0, parameters=params)
        res = m.run(stop_time=case.mission.tf, step_size=H, record=RECORD,
                    record_every=round(10 / H))
    return {"time": res.time, **res.data}


def _cli(out: Path, *args: str) -> dict[str, np.ndarray]:
    assert _zpm("run", *args, "--strategy", "rtac", "--step", H, "--out", out) == 0
    return _series(out / "rtac.csv")


def _assert_same(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    assert set(a) == set(b)
    for col, x in b.items():
        np.testing.assert_array_equal(a[col], x, err_msg=col)


@pytest.fixture(scope="module")
def reference(fmu_dir, tmp_path_factory) -> dict[str, np.ndarray]:
    """``zpm run 4.1`` with our four FMUs."""
    return _cli(tmp_path_factory.mktemp("ref"), "4.1")


@pytest.fixture(scope="module")
def dgcmg_api(ref_fmus, fmu_dir) -> dict[str, np.ndarray]:
    """The Python-API swap of ZpmDgcmg for ZpmCmg."""
    return _python_api(fmu_dir, {"cmg": ref_fmus["zpm_dgcmg"]})


def test_components_are_those_of_the_system():
    assert tuple(COMPONENT_FMUS) == COMPONENTS


def test_double_gimbal_array_from_the_command_line_equals_the_python_api_swap(
        ref_fmus, tmp_path, reference, dgcmg_api):
    dg = ref_fmus["zpm_dgcmg"]
    got = _cli(tmp_path, "4.1", "--fmu", f"cmg={dg}")
    _assert_same(got, dgcmg_api)
    # another CMG model: a different run, near the momentum-level one (docs/interop.md)
    dh = np.abs(got["cmg.h_cmg_B[1]"] - reference["cmg.h_cmg_B[1]"]).max()
    assert 0.0 < dh < 0.05
    meta = json.loads((tmp_path / "metrics.json").read_text())
    assert meta["components"]["cmg"]["sha256"] == hashlib.sha256(dg.read_bytes()).hexdigest()


def test_c_environment_from_the_command_line_equals_the_python_api_swap(
        c_env_fmu, fmu_dir, tmp_path, reference):
    got = _cli(tmp_path, "4.1", "--fmu", f"environment={c_env_fmu}")
    _assert_same(got, _python_api(fmu_dir, {"environment": c_env_fmu}))
    for col, x in reference.items():  # the C environment: the same run to rounding
        np.testing.assert_allclose(got[col], x, rtol=1e-9, atol=1e-9 * max(1, abs(x).max()))


def _scenario(tmp_path: Path, components: str) -> Path:
    text = (Path(load_scenario("4.1").source).read_text().replace('name = "4.1"', 'name = "sw"')
            + components)
    path = tmp_path / "sw.toml"
    path.write_text(text)
    return path


def test_third_party_names_connected_through_renames_give_our_run_to_the_last_bit(
        third_party_cmg, fmu_dir, tmp_path, reference):
    renames = "\n".join(f'"{theirs}" = "{ours}"' for ours, theirs in THEIRS.items())
    sc = _scenario(tmp_path, f'\n[components.cmg]\nfmu = "{third_party_cmg}"\n'
                             f"[components.cmg.renames]\n{renames}\n")
    _assert_same(_cli(tmp_path / "out", sc), reference)
    # exported, the SSD names the FMU's variables by its own names: other masters need no
    # renames, and ours runs it as is to the same run
    ssp = tmp_path / "tp.ssp"
    assert _zpm("export-ssp", sc, "--strategy", "rtac", "--step", H, "--out", ssp) == 0
    with zipfile.ZipFile(ssp) as z:
        ssd = z.read("SystemStructure.ssd").decode()
    assert 'endConnector="torque_demand[1]"' in ssd and 'endConnector="u_cmd_B[1]"' not in ssd
    assert _zpm("run", ssp, "--out", tmp_path / "ssp") == 0
    got = _series(tmp_path / "ssp" / "tp.csv")
    assert {c for c in reference if c.startswith("plant.")} <= set(got)
    for col in got:
        np.testing.assert_array_equal(got[col], reference[col], err_msg=col)
    # without the renames nothing of it connects: every variable is named
    sc2 = _scenario(tmp_path, f'\n[components.cmg]\nfmu = "{third_party_cmg}"\n')
    problems = check_swaps(load_scenario(sc2).components, fmu_dir)
    assert any("missing variable u_cmd_B[1]" in p for p in problems)
    assert any("extra variable torque_demand[1] (input" in p for p in problems)


def test_extra_parameters_stay_at_start_unless_the_scenario_sets_them(
        ref_fmus, fmu_dir, tmp_path, dgcmg_api):
    """ZpmDgcmg's gimbal-rate limit (0.1 rad/s by default) set to 0.01 rad/s in the
    scenario: the run is the Python-API run with that value, and the limit is active."""
    dg = ref_fmus["zpm_dgcmg"]
    sc = _scenario(tmp_path, f'\n[components.cmg]\nfmu = "{dg}"\n'
                             "[components.cmg.parameters]\ngimbal_rate_max = 0.01\n")
    got = _cli(tmp_path / "out", sc)
    _assert_same(got, _python_api(fmu_dir, {"cmg": dg}, {"cmg": {"gimbal_rate_max": 0.01}}))
    assert np.abs(got["cmg.h_cmg_B[1]"] - dgcmg_api["cmg.h_cmg_B[1]"]).max() > 1.0
    sc_bad = _scenario(tmp_path, f'\n[components.cmg]\nfmu = "{dg}"\n'
                                 "[components.cmg.parameters]\nh_max = 1.0\nwheel = 2\n")
    problems = check_swaps(load_scenario(sc_bad).components, fmu_dir)
    assert any("parameters.h_max is set by the case" in p for p in problems)
    assert any("has no parameter wheel" in p for p in problems)


def _edit_xml(src: Path, dst: Path, member: str, edit) -> Path:
    """A copy of the zip archive ``src`` (an FMU, an SSP) with ``edit(root)`` applied to
    its XML ``member``."""
    with zipfile.ZipFile(src) as z:
        members = {n: z.read(n) for n in z.namelist()}
    root = ET.fromstring(members[member])
    edit(root)
    members[member] = ET.tostring(root, xml_declaration=True, encoding="UTF-8")
    with zipfile.ZipFile(dst, "w") as z:
        for n, data in members.items():
            z.writestr(n, data)
    return dst


def _broken_cmg(source: Path, out: Path) -> Path:
    """ZpmCmg's FMU with four defects in its model description: ``envelope_active`` renamed
    (missing), ``u_cmd_B[1]`` in N.m.s (wrong unit), a new input ``solar_flux`` (extra
    input), ``h_cmg_B[1]`` depending directly on ``u_cmd_B[1]`` (feedthrough that closes
    guidance -> cmg -> guidance)."""

    def edit(md: ET.Element) -> None:
        mv = md.find("ModelVariables")
        index = {v.get("name"): k + 1 for k, v in enumerate(mv)}
        for v in list(mv):
            if v.get("name") == "envelope_active":
                v.set("name", "on_envelope")
            if v.get("name") == "u_cmd_B[1]":
                v.find("Real").set("unit", "N.m.s")
        extra = ET.SubElement(mv, "ScalarVariable", name="solar_flux", valueReference="9999",
                              causality="input", variability="continuous")
        ET.SubElement(extra, "Real", start="0.0")
        for u in md.find("ModelStructure/Outputs"):
            if int(u.get("index")) == index["h_cmg_B[1]"]:
                u.set("dependencies", str(index["u_cmd_B[1]"]))
                u.set("dependenciesKind", "dependent")

    return _edit_xml(source, out, "modelDescription.xml", edit)


def test_a_replacement_that_cannot_be_connected_is_refused_before_the_run_listing_all(
        ref_fmus, tmp_path, capsys):
    broken = _broken_cmg(ref_fmus["zpm_cmg"], tmp_path / "Broken.fmu")
    out = tmp_path / "out"
    rc = _zpm("run", "4.1", "--strategy", "rtac", "--fmu", f"cmg={broken}", "--out", out)
    err = capsys.readouterr().err
    assert rc == 2
    for text in ("missing variable envelope_active", "unit of u_cmd_B[1]: N.m.s, expected N.m",
                 "extra variable solar_flux (input", "dependencies of h_cmg_B[1]: depends "
                 "directly on u_cmd_B[1]", "algebraic loop closed by direct feedthrough: "):
        assert text in err, text
    assert "cmg.u_cmd_B[1] -> cmg.h_cmg_B[1]" in err and \
        "cmg.h_cmg_B[1] -> guidance.h_cmg_B[1]" in err
    assert not (out / "rtac.csv").exists()  # nothing ran
    # the same defects from export-ssp: refused before anything is written
    ssp = tmp_path / "x.ssp"
    assert _zpm("export-ssp", "4.1", "--fmu", f"cmg={broken}", "--out", ssp) == 2
    assert not ssp.exists()
    assert _zpm("run", "4.1", "--fmu", "cmg=/no/such.fmu") == 2
    assert "no such FMU file" in capsys.readouterr().err
    assert _zpm("run", "4.1", "--fmu", "wheel=x.fmu") == 2


def test_exported_ssp_with_a_swap_runs_as_the_scenario(ref_fmus, tmp_path, dgcmg_api):
    """``zpm export-ssp --fmu`` then ``zpm run X.ssp``: the Python-API swap's run (which
    ``zpm run --fmu`` equals, above), with its terminal errors."""
    dg = ref_fmus["zpm_dgcmg"]
    ssp = tmp_path / "dg.ssp"
    assert _zpm("export-ssp", "4.1", "--strategy", "rtac", "--step", H, "--fmu", f"cmg={dg}",
                "--out", ssp) == 0
    assert _zpm("run", ssp, "--out", tmp_path / "ssp") == 0
    _assert_same(_series(tmp_path / "ssp" / "dg.csv"), dgcmg_api)
    meta = json.loads((tmp_path / "ssp" / "metrics.json").read_text())
    assert meta["warnings"] == [] and meta["step_size"] == H
    assert 0 < meta["metrics"]["h_cmg_error"] < 5 and meta["metrics"]["attitude_error_deg"] < 0.01


def test_an_edited_ssp_without_our_rate_connections_runs_as_is_at_plain_order(
        tmp_path, capsys):
    """The exported 4.1 system edited as another tool would write it: 600 s, an initial
    attitude binding changed, every rate and after-step connection removed. It runs as is:
    the binding is honoured, the run says it is at the plain order, and its error against
    our coupling halves with the step (first order)."""
    ssp = tmp_path / "rtac.ssp"
    assert _zpm("export-ssp", "4.1", "--strategy", "rtac", "--out", ssp) == 0
    def bindings(root: ET.Element) -> None:
        root.find("ssd:DefaultExperiment", NS).set("stopTime", "600.0")
        for p in root.iter(f"{{{NS['ssv']}}}Parameter"):
            if p.get("name") == "sigma0_BO[3]":
                p.find("ssv:Real", NS).set("value", "0.01")

    def edit(root: ET.Element) -> None:
        bindings(root)
        conns = root.find("ssd:System/ssd:Connections", NS)
        for c in list(conns):
            if "_dot" in c.get("endConnector") or c.find("ssd:Annotations", NS) is not None:
                conns.remove(c)

    edited = _edit_xml(ssp, tmp_path / "edited.ssp", "SystemStructure.ssd", edit)
    full = _edit_xml(ssp, tmp_path / "full.ssp", "SystemStructure.ssd", bindings)
    runs = {}
    for name, path, step in (("full", full, 0.25), ("plain1", edited, 1.0),
                             ("plain05", edited, 0.5)):
        capsys.readouterr()
        assert _zpm("run", path, "--step", step, "--record-every", 1, "--out",
                    tmp_path / name) == 0
        meta = json.loads((tmp_path / name / "metrics.json").read_text())
        runs[name] = _series(tmp_path / name / f"{path.stem}.csv"), meta["warnings"]
        assert "plain (first) order" in capsys.readouterr().err.replace("\n", " ") or \
            name == "full"
    assert runs["full"][1] == []
    series, notes = runs["plain1"]
    assert "plain (first) order" in notes[0]
    assert "plant.tau_env_dot_B[1]" in notes[-1] and "cmg.u_cmd_dot_B[3]" in notes[-1]
    assert series["time"][-1] == 600.0
    ref = runs["full"][0]
    assert series["plant.sigma_BO[3]"][0] == 0.01 == ref["plant.sigma_BO[3]"][0]

    def err_h(s):
        return max(abs(s[f"cmg.h_cmg_B[{i}]"][-1] - ref[f"cmg.h_cmg_B[{i}]"][-1])
                   for i in (1, 2, 3))

    e1, e05 = err_h(runs["plain1"][0]), err_h(runs["plain05"][0])
    assert e1 > 1e-3 and 1.6 < e1 / e05 < 2.6, (e1, e05)


def test_the_wiring_refuses_a_connection_between_two_units(fmu_dir):
    """Units are never converted: a connection (or a rename) that joins an output to an
    input of another unit is an error naming it."""
    from cosim.ssp import Connection, SSPError

    system = zpm_system(load_scenario("4.1").case("rtac"), load_default_nominal(),
                        fmu_dir=fmu_dir)
    system.connections = [c for c in system.connections
                          if (c.end_element, c.end_connector) != ("plant", "tau_env_B[1]")]
    system.connections.append(Connection("cmg", "h_cmg_B[1]", "plant", "tau_env_B[1]"))
    with pytest.raises(SSPError, match=r"cmg.h_cmg_B\[1\] -> plant.tau_env_B\[1\]: unit "
                                       r"mismatch N.m.s -> N.m"):
        Master(system)
