"""The master's recording: every ``record_every`` steps and always at the stop time, even
when the stop time is not a multiple of ``record_every`` steps (the single runs' final
state and metrics.json are read from that last row)."""

from __future__ import annotations

import numpy as np
import pytest

from cosim.master import Master
from cosim.scenario import load_scenario
from cosim.zpm_system import zpm_system


@pytest.mark.parametrize(("stop", "every"), [(23.0, 5), (24.0, 7), (20.0, 4)])
def test_rows_every_k_steps_and_at_the_stop_time(nominal, built_fmus, stop, every):
    system = zpm_system(load_scenario("4.1").case("rtac"), nominal,
                        fmu_dir=built_fmus["zpm_plant"].parent, step_size=1.0)
    with Master(system) as m:
        m.initialize()
        res = m.run(stop_time=stop, record=["cmg.h_cmg_B"], record_every=every)
        final = np.asarray(m.get("cmg", "h_cmg_B"))
    expected = sorted({*np.arange(0.0, stop, every), stop})
    np.testing.assert_array_equal(res.time, expected)
    np.testing.assert_array_equal(res.vector("cmg", "h_cmg_B")[-1], final)
    # the CMG moved over the run: the last row is not the first one repeated
    assert np.linalg.norm(final - res.vector("cmg", "h_cmg_B")[0]) > 1e-3
