"""Campaigns with a replaced component (issue 18): ``zpm mc --fmu`` ships the FMU to the
workers by its bytes (also through a remote dask scheduler), records its content hash with
every result, equals the Python-API swap, and never mixes two FMUs in one campaign; a
campaign's identity holds the content hash of its nominal, not its path."""

from __future__ import annotations

import hashlib
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cosim.campaign import shipping
from cosim.campaign.cosim_engine import CosimCampaignRunner
from cosim.campaign.engine import CampaignError, CampaignSpec, _check_nominal
from cosim.campaign.store import ResultStore
from cosim.cli import main
from cosim.commands.mc import _shipped_options
from cosim.master import Master
from cosim.scenario import load_scenario
from cosim.zpm_system import case_parameters, zpm_system
from zpm_models.metrics import terminal_metrics
from zpm_models.nominal import default_nominal_path, load_default_nominal

DASK = str(Path(sys.executable).with_name("dask"))

# Table 3's dispersion on the first 300 s (tests/campaign/test_truth_runner.py): ~1 s a run.
SHORT = """\
name = "short3"
title = "Small dispersion, first 300 s"
strategies = ["rtac"]

[mission]
tf = 300.0

[dispersion]
samples = 1
seed = 3
attitude_error_deg = 0.5
omega_error_n = 0.005
h_cmg_error = 100.0
"""


@pytest.fixture
def remote_cluster(tmp_path: Path):
    """``dask scheduler`` and one ``dask worker`` on loopback; the worker's temporary folder
    (where shipped files land) is its own."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    worker_tmp = tmp_path / "worker_tmp"
    worker_tmp.mkdir()
    env = {**os.environ, "TMPDIR": str(worker_tmp)}
    log = open(tmp_path / "cluster.log", "w")  # noqa: SIM115
    procs = [subprocess.Popen([DASK, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard", "--no-show"], stdout=log,
                              stderr=subprocess.STDOUT)]
    try:
        deadline = time.monotonic() + 60
        while socket.socket().connect_ex(("127.0.0.1", port)) != 0:
            assert time.monotonic() < deadline, "scheduler did not start"
            time.sleep(0.2)
        procs.append(subprocess.Popen(
            [DASK, "worker", f"tcp://127.0.0.1:{port}", "--nworkers", "1", "--nthreads", "1",
             "--host", "127.0.0.1", "--no-dashboard"], env=env, stdout=log,
            stderr=subprocess.STDOUT))
        yield f"tcp://127.0.0.1:{port}", worker_tmp
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
        log.close()


def _python_api_metrics(fmu_dir: Path, scenario: Path, fmu_files: dict[str, Path]) -> dict:
    nom = load_default_nominal()
    case = load_scenario(scenario).sample_case("rtac", 0)[0]
    system = zpm_system(case, nom, fmu_dir=fmu_dir, step_size=1.0)
    with Master(system, fmu_files=fmu_files) as m:
        m.initialize(start_time=case.mission.t0,
                     parameters=case_parameters(case, nom, max_internal_step=1.0))
        m.run(stop_time=case.mission.tf, step_size=1.0)
        s, w, h = (np.asarray(m.get(c, n)) for c, n in (
            ("plant", "sigma_BO"), ("plant", "omega_BI_B"), ("cmg", "h_cmg_B")))
    return terminal_metrics(s, w, h, case.J_true, nom.sample(case.mission.tf),
                            case.mission.inertia_B).as_dict()


@pytest.mark.slow
def test_a_swapped_cmg_travels_by_content_to_a_remote_worker(
        ref_fmus, fmu_dir, tmp_path, remote_cluster, capsys):
    address, worker_tmp = remote_cluster
    scenario = tmp_path / "short3.toml"
    scenario.write_text(SHORT)
    dg = tmp_path / "vendor" / "Dgcmg.fmu"  # a path the worker is never told
    dg.parent.mkdir()
    shutil.copy(ref_fmus["zpm_dgcmg"], dg)
    digest = hashlib.sha256(dg.read_bytes()).hexdigest()
    db = tmp_path / "r.db"
    rc = main(["mc", str(scenario), "--fmu", f"cmg={dg}", "--engine-option",
               f"fmu_dir={fmu_dir}", "--scheduler", address, "--db", str(db),
               "--no-progress", "--connect-timeout", "60"])
    assert rc == 0, capsys.readouterr().err
    with ResultStore(db) as store:
        (info,) = store.campaigns()
        (row,) = store.samples(info.id)
    assert row.status == "ok", row.error
    assert row.nominal_version.endswith(f"/cmg=sha256:{digest}")
    assert info.engine_options["components"]["cmg"]["fmu"] == f"sha256:{digest}.fmu"
    assert str(dg) not in str(info.engine_options)
    # the worker ran the copy it received, in its own cache
    assert (worker_tmp / f"zpm-shipped-{os.getuid()}" / f"{digest}.fmu").is_file()
    assert row.metrics == _python_api_metrics(fmu_dir, scenario, {"cmg": dg})


def test_one_campaign_never_mixes_two_fmus(ref_fmus, fmu_dir, tmp_path):
    """The FMU's content hash is part of every result's nominal_version: results of
    another CMG FMU are refused in the campaign like those of another nominal."""
    versions = []
    for fmu in (ref_fmus["zpm_dgcmg"], ref_fmus["zpm_cmg"]):
        r = CosimCampaignRunner(fmu_dir=str(fmu_dir), components={
            "cmg": {"fmu": shipping.ship(fmu)}})
        r.setup()
        versions.append(r.nominal_version)
        r.close()
    a, b = versions
    assert a != b and a.split("/cmg=")[0] == b.split("/cmg=")[0]
    assert b.endswith(hashlib.sha256(ref_fmus["zpm_cmg"].read_bytes()).hexdigest())
    spec = CampaignSpec.from_scenario("table3", samples=1)
    with ResultStore(tmp_path / "r.db") as store, pytest.raises(
            CampaignError, match="replaced FMU changed"):
        _check_nominal({"status": "ok", "nominal_version": b}, {a}, spec, store)


def test_campaign_identity_is_the_nominal_content_not_its_path(tmp_path):
    """The same scenario and nominal in two folders (a moved checkout): the same engine
    options, so ``--resume`` finds the campaign; another nominal is another campaign."""
    options = []
    for folder in ("a", "b"):
        d = tmp_path / folder
        d.mkdir()
        shutil.copy(default_nominal_path(), d / "nom.npz")
        (d / "t3.toml").write_text('nominal_file = "nom.npz"\n'
                                   + Path(load_scenario("table3").source).read_text())
        sc = load_scenario(d / "t3.toml")
        options.append(_shipped_options(sc, {}, [], "cosim"))
    assert options[0] == options[1]
    ref = options[0]["nominal_file"]
    assert shipping.is_ref(ref) and str(tmp_path) not in ref
    assert shipping.local_path(ref).read_bytes() == default_nominal_path().read_bytes()
    with ResultStore(tmp_path / "r.db") as store:
        kw = dict(scenario="table3", scenario_source="x", scenario_text="", title="t",
                  seed=0, samples=1, engine="cosim", strategies=("rtac",),
                  code_version="test", resume=False, lease_token=store.new_token())
        info = store.open_campaign(engine_options=options[0], **kw)
        assert store.find_campaign("table3", 0, "cosim", options[1]).id == info.id


def test_mc_refuses_a_replacement_before_any_worker_starts(ref_fmus, tmp_path, capsys,
                                                          monkeypatch, fmu_dir):
    monkeypatch.setattr("cosim.run.ensure_fmus", lambda *a, **k: fmu_dir)
    db = tmp_path / "r.db"
    rc = main(["mc", "table3", "--samples", "1", "--fmu",
               f"cmg={ref_fmus['zpm_environment']}", "--db", str(db), "--no-progress"])
    assert rc == 2
    err = capsys.readouterr().err
    assert "missing variable h_cmg_B[1]" in err and "extra variable sigma_BO[1] (input" in err
    assert not db.exists() or ResultStore(db).campaigns() == []
    assert main(["mc", "table3", "--engine", "truth", "--fmu",
                 f"cmg={ref_fmus['zpm_dgcmg']}", "--db", str(db)]) == 2
