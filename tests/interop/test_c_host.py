"""A non-Python FMI host loads and steps our FMUs: a small C program (fmi2_host.c, compiled
with gcc against fmpy's FMI 2.0 headers) run with the settings of ``zpm env`` prints the
same numbers, to the last bit, as the same FMU driven through fmpy in this process."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description

from cosim.cli import main
from cosim.commands.env import host_environment

H = 0.5
NSTEPS = 40

# what the C host sets during initialization, and what it reads back
CASES = {
    "zpm_cmg": ({"u_cmd_B": [120.0, -80.0, 45.0], "omega_BI_B": [2e-4, -1.1e-3, 3e-5],
                 "h0_cmg_B": [-500.0, 3000.0, -5000.0]},
                ["h_cmg_B", "h_cmg_dot_B", "h_cmg_dot_mean_B", "h_cmg_norm"]),
    "zpm_environment": ({"sigma_BO": [0.2, -0.1, 0.35], "omega_BI_B": [1e-3, -2e-3, 5e-4],
                         "v_d_B": [1.5, 1.5, 1.5]},
                        ["tau_env_B", "tau_aero_B", "tau_dist_B", "tau_env_dot_B"]),
}


def _names(md, names):
    vr = {v.name: v.valueReference for v in md.modelVariables}
    out = []
    for n in names:
        out += [n] if n in vr else [f"{n}[{i}]" for i in (1, 2, 3)]
    return out, [vr[n] for n in out]


def _host_args(fmu: Path, unzip: Path, values: dict, outputs: list[str]) -> list[str]:
    md = read_model_description(str(fmu))
    args = [str(unzip / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"),
            md.guid, (unzip / "resources").as_uri(), repr(H), str(NSTEPS)]
    pairs = []
    for name, x in values.items():
        _, vrs = _names(md, [name])
        pairs += [(vr, float(v)) for vr, v in zip(vrs, np.atleast_1d(x), strict=True)]
    args.append(str(len(pairs)))
    for vr, v in pairs:
        args += [str(vr), repr(v)]
    _, out_vrs = _names(md, outputs)
    return args + [str(len(out_vrs))] + [str(v) for v in out_vrs]


def _clean_env(**extra: str) -> dict[str, str]:
    """A bare environment: system paths first (whatever python3 they hold), no Python
    variables of this process."""
    return {"PATH": "/usr/bin:/bin", "HOME": os.environ.get("HOME", "/tmp"), **extra}


def _run(exe: Path, args: list[str], env: dict[str, str]) -> subprocess.CompletedProcess:
    return subprocess.run([str(exe), *args], env=env, capture_output=True, text=True,
                          timeout=120, check=False)


def _parse(stdout: str) -> np.ndarray:
    return np.array([[float(x) for x in line.split()] for line in stdout.strip().splitlines()])


@pytest.mark.parametrize("name", list(CASES))
def test_c_host_with_zpm_env_settings_matches_fmpy_bit_for_bit(host, ref_fmus, make_instance,
                                                               tmp_path, name):
    values, outputs = CASES[name]
    fmu = ref_fmus[name]
    unzip = Path(extract(str(fmu), unzipdir=str(tmp_path / "host_unzip")))
    env = host_environment()
    assert env.problems == []
    proc = _run(host, _host_args(fmu, unzip, values, outputs), _clean_env(**env))
    assert proc.returncode == 0, proc.stderr[-3000:]
    got = _parse(proc.stdout)
    cols, _ = _names(read_model_description(str(fmu)), outputs)
    assert got.shape == (NSTEPS + 1, 1 + len(cols))
    # the same sequence through fmpy, in this process
    inst = make_instance(fmu).init(**values)
    ref = [[0.0] + [float(inst.get(c)) for c in cols]]
    for k in range(NSTEPS):
        inst.fmu.doStep(k * H, H)
        ref.append([(k + 1) * H] + [float(inst.get(c)) for c in cols])
    ref = np.array(ref)
    assert np.array_equal(got, ref), np.abs(got - ref).max()
    # the outputs moved over the run (time-dependent environment, integrated CMG state)
    assert np.mean(ref[-1, 1:] != ref[0, 1:]) > 0.7


def test_without_libpython_preloaded_the_binary_does_not_load(host, ref_fmus, tmp_path):
    """PythonFMU's binary is not linked against libpython: dlopen(RTLD_NOW) fails on the
    first Python symbol unless the host provides libpython (LD_PRELOAD)."""
    values, outputs = CASES["zpm_cmg"]
    fmu = ref_fmus["zpm_cmg"]
    unzip = Path(extract(str(fmu), unzipdir=str(tmp_path / "u")))
    env = dict(host_environment())
    env.pop("LD_PRELOAD")
    proc = _run(host, _host_args(fmu, unzip, values, outputs), _clean_env(**env))
    assert proc.returncode == 2
    assert "undefined symbol" in proc.stderr and "Py" in proc.stderr, proc.stderr


def test_the_c_fmu_needs_no_python_settings(host, c_env_fmu, ref_fmus, tmp_path):
    """ZpmEnvironmentC in the C host with a bare environment gives the numbers the Python
    ZpmEnvironment gives in the same host with the zpm env settings."""
    values, outputs = CASES["zpm_environment"]
    out = {}
    for key, fmu, env in (("c", c_env_fmu, _clean_env()),
                          ("py", ref_fmus["zpm_environment"], _clean_env(**host_environment()))):
        unzip = Path(extract(str(fmu), unzipdir=str(tmp_path / key)))
        proc = _run(host, _host_args(fmu, unzip, values, outputs), env)
        assert proc.returncode == 0, proc.stderr[-3000:]
        out[key] = _parse(proc.stdout)
    np.testing.assert_allclose(out["c"], out["py"], rtol=1e-12, atol=1e-15)


def test_zpm_env_prints_exports_and_json(capsys):
    assert main(["env"]) == 0
    text = capsys.readouterr().out
    lines = [x for x in text.splitlines() if x.startswith("export ")]
    names = [x.split()[1].split("=")[0] for x in lines]
    assert names == ["LD_PRELOAD", "PYTHONHOME", "PYTHONPATH", "PYTHONNOUSERSITE"]
    assert main(["env", "--json", "--check"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["problems"] == []
    env = data["env"]
    assert Path(env["LD_PRELOAD"]).is_file() and "libpython3" in env["LD_PRELOAD"]
    assert (Path(env["PYTHONHOME"]) / "lib").is_dir()
    assert any((Path(p) / "numpy").is_dir() for p in env["PYTHONPATH"].split(os.pathsep))
