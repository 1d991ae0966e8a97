"""``zpm run`` killed by SIGINT or SIGTERM: it removes the master's FMU folder and exits with
the shell's code for the signal (128 + signum), instead of leaving a few MB in the
temporary directory (SIGTERM) or carrying on with the next strategy (SIGINT in an FMU)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest


def _wait_for(predicate, proc, timeout=120.0):
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if predicate():
            return
        if proc.poll() is not None:
            pytest.fail(f"zpm run ended early ({proc.returncode}): {proc.stderr.read()}")
        time.sleep(0.05)
    pytest.fail("zpm run did not start co-simulating in time")


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_during_zpm_run_cleans_up_and_exits_with_its_code(tmp_path, sig, code):
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    out = tmp_path / "out"
    env = {**os.environ, "TMPDIR": str(tmp)}
    proc = subprocess.Popen([sys.executable, "-m", "cosim.cli", "run", "4.1", "--out",
                             str(out), "--record-every", "100"], env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        # the master extracts the FMUs at its first run; the first CSV comes after one
        # whole maneuver: signal it between, inside the co-simulation of the second
        _wait_for(lambda: any(tmp.glob("zpm-master-*")), proc)
        _wait_for(lambda: (out / "traditional.csv").exists(), proc)
        time.sleep(0.3)
        assert proc.poll() is None, "the run finished before the signal"
        proc.send_signal(sig)
        _, stderr = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == code, stderr
    assert "interrupted by" in stderr
    assert "failed" not in stderr  # the signal is not mistaken for an FMU failure
    assert list(tmp.iterdir()) == []  # no zpm-master-* (nor anything else) left
    assert sorted(p.name for p in out.iterdir()) == ["traditional.csv"]  # no partial files
