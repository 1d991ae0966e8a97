"""The C FMUs need no Python: the C host of tests/interop (fmi2_host.c, fixture ``host``)
runs each with a bare environment (no libpython preloaded, no PYTHON* variables) to the
numbers of the Python FMU; and ``fmpy compile`` rebuilds each from the sources its
modelDescription lists."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description

H, NSTEPS = 0.5, 40
# what the host sets during initialization (Reals), and what it reads back
CASES = {
    "zpm_plant": ({"h_cmg_dot_B": [5.0, -3.0, 2.0], "tau_env_B": [0.3, -0.1, 0.2]},
                  ["sigma_BO", "omega_BI_B", "H_I"]),
    "zpm_environment": ({"sigma_BO": [0.2, -0.1, 0.35], "omega_BI_B": [1e-3, -2e-3, 5e-4],
                         "v_d_B": [1.5, 1.5, 1.5]},
                        ["tau_env_B", "tau_aero_B", "tau_dist_B", "tau_env_dot_B"]),
    "zpm_cmg": ({"u_cmd_B": [120.0, -80.0, 45.0], "omega_BI_B": [2e-4, -1.1e-3, 3e-5],
                 "h0_cmg_B": [-500.0, 3000.0, -5000.0]},
                ["h_cmg_B", "h_cmg_dot_B", "h_cmg_dot_mean_B", "h_cmg_norm"]),
    "zpm_guidance": ({"sigma_BO": [0.1, 0.05, -0.2], "omega_BI_B": [1e-4, -1.2e-3, 2e-4]},
                     ["u_cmd_B", "u_cmd_dot_B", "sigma_hat_BO", "h_cmg_nominal_B"]),
    "zpm_dgcmg": ({"u_cmd_B": [120.0, -80.0, 45.0], "omega_BI_B": [2e-4, -1.1e-3, 3e-5],
                   "h0_cmg_B": [-500.0, 3000.0, -5000.0]},
                  ["h_cmg_B", "h_cmg_dot_B", "singularity_measure", "outer_gimbal_angle[1]",
                   "inner_gimbal_angle[4]", "inner_gimbal_rate[2]"]),
}


def _columns(md, names: list[str]) -> tuple[list[str], list[int]]:
    vr = {v.name: v.valueReference for v in md.modelVariables}
    cols = [c for n in names for c in ([n] if n in vr else [f"{n}[{i}]" for i in (1, 2, 3)])]
    return cols, [vr[c] for c in cols]


def _run_host(host: Path, fmu: Path, unzip: Path, name: str, **env: str) -> np.ndarray:
    values, outputs = CASES[name]
    md = read_model_description(str(fmu))
    args = [str(unzip / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"),
            md.guid, (unzip / "resources").as_uri(), repr(H), str(NSTEPS)]
    pairs = [(vr, float(x)) for n, v in values.items()
             for vr, x in zip(_columns(md, [n])[1], np.atleast_1d(v), strict=True)]
    args += [str(len(pairs)), *(s for vr, x in pairs for s in (str(vr), repr(x)))]
    out_vrs = _columns(md, outputs)[1]
    args += [str(len(out_vrs)), *map(str, out_vrs)]
    bare = {"PATH": "/usr/bin:/bin", "HOME": os.environ.get("HOME", "/tmp"), **env}
    proc = subprocess.run([str(host), *args], env=bare, capture_output=True, text=True,
                          timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return np.array([[float(x) for x in line.split()] for line in proc.stdout.splitlines()])


def _run_fmpy(make_instance, fmu: Path, name: str) -> np.ndarray:
    values, outputs = CASES[name]
    inst = make_instance(fmu).init(**values)
    cols, _ = _columns(inst.md, outputs)
    rows = [[0.0] + [float(inst.get(c)) for c in cols]]
    for k in range(NSTEPS):
        inst.fmu.doStep(k * H, H)
        rows.append([(k + 1) * H] + [float(inst.get(c)) for c in cols])
    return np.array(rows)


def _assert_close(a: np.ndarray, b: np.ndarray) -> None:
    assert a.shape == b.shape == (NSTEPS + 1, b.shape[1])
    for j in range(1, b.shape[1]):
        scale = max(np.abs(b[:, j]).max(), 1e-300)
        assert np.abs(a[:, j] - b[:, j]).max() <= 1e-9 * scale, j


@pytest.mark.parametrize("name", list(CASES))
def test_the_c_host_runs_each_c_fmu_without_python(host, c_fmus, built_fmus, make_instance,
                                                   tmp_path, name):
    """No libpython (nor libm) in the binary's dependencies and none in the host's
    environment; the numbers are those of the same binary through fmpy to the bit, and the
    Python FMU's to 1e-9 relative."""
    fmu = c_fmus[name]
    unzip = Path(extract(str(fmu), unzipdir=str(tmp_path / "u")))
    so = next((unzip / "binaries" / "linux64").glob("*.so"))
    assert b"libpython" not in so.read_bytes()
    assert not set(_undefined(so)) & LIBM  # nor libm: fmus/_cshell/zpm_libm.h
    got = _run_host(host, fmu, unzip, name)
    assert np.array_equal(got, _run_fmpy(make_instance, fmu, name))
    ref = _run_fmpy(make_instance, built_fmus[name], name)
    _assert_close(got, ref)
    assert np.mean(ref[-1, 1:] != ref[0, 1:]) > 0.5  # the outputs moved over the run


def _compile_from_sources(fmu: Path, tmp: Path) -> Path:
    """``fmpy compile`` (its CMake project, the <SourceFiles> of the modelDescription) of
    the FMU with its binary removed."""
    bindir = Path(sys.executable).parent  # fmpy and cmake of this environment
    if shutil.which("cmake", path=f"{bindir}{os.pathsep}{os.environ.get('PATH', '')}") is None:
        pytest.skip("cmake not found: fmpy compile cannot run")
    out = tmp / fmu.name
    with zipfile.ZipFile(fmu) as zi, zipfile.ZipFile(out, "w") as zo:
        for item in zi.infolist():
            if not item.filename.startswith("binaries/"):
                zo.writestr(item, zi.read(item))
    env = {**os.environ, "PATH": f"{bindir}{os.pathsep}{os.environ.get('PATH', '')}"}
    proc = subprocess.run([str(bindir / "fmpy"), "compile", str(out)], env=env, cwd=tmp,
                          capture_output=True, text=True, timeout=600, check=False)
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-3000:]
    with zipfile.ZipFile(out) as zf:
        assert any(n.startswith("binaries/linux64/") for n in zf.namelist())
    return out


@pytest.mark.parametrize("name", ["zpm_guidance"])
def test_fmpy_compile_from_the_listed_sources_gives_the_same_fmu(host, c_fmus, make_instance,
                                                                 tmp_path, name):
    """The guidance (generated code, shell, resource): rebuilt by ``fmpy compile``'s CMake
    project, it validates and runs through fmpy and in the bare C host (nothing preloaded)
    to within 1e-9 of the shipped binary (another compiler setting may change the last
    bits). That project links no libm (FMI 2.0 cannot ask for it, CATIA-Systems/FMPy#165)
    and the host does not load it: the FMU's code calls the math functions through the
    pointers of fmus/_cshell/zpm_libm.h, so the rebuilt binary has no undefined libm
    symbol."""
    from fmpy.validation import validate_fmu

    rebuilt = _compile_from_sources(c_fmus[name], tmp_path)
    assert validate_fmu(str(rebuilt)) == []
    shipped = _run_fmpy(make_instance, c_fmus[name], name)
    _assert_close(_run_fmpy(make_instance, rebuilt, name), shipped)
    unzip = Path(extract(str(rebuilt), unzipdir=str(tmp_path / "run")))
    so = next((unzip / "binaries" / "linux64").glob("*.so"))
    assert not set(_undefined(so)) & LIBM, set(_undefined(so)) & LIBM
    _assert_close(_run_host(host, rebuilt, unzip, name), shipped)


def _undefined(so: Path) -> list[str]:
    """The undefined symbols of ``so`` (``nm -uD``), without their versions."""
    if shutil.which("nm") is None:
        pytest.skip("nm not found")
    out = subprocess.run(["nm", "-uD", str(so)], capture_output=True, text=True, check=True)
    return [line.split()[-1].split("@")[0] for line in out.stdout.splitlines() if line.strip()]


# what glibc keeps in libm.so.6 and the generated code or the shell would call
LIBM = {"sin", "cos", "sincos", "exp", "sqrt", "fmod", "fmin", "fmax", "ceil", "fabs",
        "atan2", "acos", "pow", "log"}


@pytest.mark.slow
@pytest.mark.parametrize("name", ["zpm_plant", "zpm_environment", "zpm_cmg",
                                  "zpm_dgcmg"])
def test_fmpy_compile_rebuilds_the_other_c_fmus(host, c_fmus, make_instance, tmp_path, name):
    test_fmpy_compile_from_the_listed_sources_gives_the_same_fmu(host, c_fmus, make_instance,
                                                                 tmp_path, name)
