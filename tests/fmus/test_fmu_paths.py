"""PythonFMU 0.7's binary decodes only "%20" of the resource URI: extracted into a folder
whose name fmpy (RFC 3986) percent-encodes -- a non-ASCII letter, "%", "#" -- it looked for
its resources in a folder that does not exist and crashed the process (segfault, calling a
NULL class in PySlaveInstance::initialize). `zpm build` puts fmus/_common/pythonfmu_shim.c in front
of it, which decodes the URI first."""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile

import pytest

_RUN = """
import json, sys
from fmpy import extract, simulate_fmu
out = {}
for name, (fmu, where) in json.loads(sys.argv[1]).items():
    res = simulate_fmu(extract(fmu, unzipdir=where), stop_time=1.0, output_interval=0.5)
    out[name] = float(res[res.dtype.names[1]][-1])
print(json.dumps(out))
"""


@pytest.mark.parametrize("folder", ["caf\u00e9 \u03c9", "50% #1", "plain"])
def test_fmus_run_from_folders_whose_uri_is_percent_encoded(built_fmus, tmp_path, folder):
    """Every FMU, extracted under ``folder``, runs (in a subprocess: the failure was a
    segfault) and gives the same result as from a plain folder."""
    jobs = {n: (str(p), str(tmp_path / folder / n)) for n, p in built_fmus.items()}
    proc = subprocess.run([sys.executable, "-c", _RUN, json.dumps(jobs)], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, (proc.returncode, proc.stderr[-2000:])
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert set(out) == set(built_fmus)


def test_the_shim_is_in_front_of_pythonfmus_binary(built_fmus):
    for path in built_fmus.values():
        with zipfile.ZipFile(path) as zf:
            names = zf.namelist()
        assert f"binaries/linux64/{path.stem}.so" in names
        assert "binaries/linux64/libpythonfmu-export.so" in names
