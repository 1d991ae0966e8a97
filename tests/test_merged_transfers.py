"""The master's merged transfers (cosim/stepping.py): fewer FMI reads, the same values."""

import ctypes

import numpy as np
import pytest

from cosim import stepping
from cosim.master import Master
from cosim.scenario import load_scenario
from cosim.wiring import Transfer
from cosim.zpm_system import zpm_system

SC = load_scenario("4.1")
RECORD = ["plant.sigma_BO", "plant.omega_BI_B", "cmg.h_cmg_B", "guidance.u_cmd_dot_B",
          "environment.tau_env_B"]


@pytest.fixture(scope="module")
def fmu_dir(built_fmus):
    return built_fmus["zpm_plant"].parent


def _run(nominal, fmu_dir, backend, merge=True, stop=300.0):
    system = zpm_system(SC.case("rtac"), nominal, fmu_dir=fmu_dir, step_size=1.0)
    unmerged = stepping._merged
    with pytest.MonkeyPatch.context() as mp:
        if not merge:  # the plain sequence: one read per transfer
            mp.setattr(stepping, "_merged",
                       lambda w, trs: [op for tr in trs for op in unmerged(w, [tr])])
        with Master(system, backend=backend) as m:
            m.initialize()
            res = m.run(stop_time=stop, record=RECORD, record_every=1)
    return {r: res.vector(*r.split(".")) for r in RECORD}


@pytest.mark.parametrize("backend", ["fmi", "python"])
def test_merged_reads_give_bit_identical_runs(nominal, fmu_dir, backend):
    merged = _run(nominal, fmu_dir, backend)
    plain = _run(nominal, fmu_dir, backend, merge=False)
    for r in RECORD:
        assert np.array_equal(merged[r], plain[r]), r


def test_one_read_per_source_until_its_inputs_change(nominal, fmu_dir):
    """The resolve phase of the ZPM system reads plant, environment, cmg, then guidance:
    plant is not read again after its inputs were set (its model description declares that
    none of its outputs depends on them), cmg not for the cmg -> guidance transfer (nothing
    was set into cmg). Each of the four targets gets one set with the inputs of all its
    sources."""
    system = zpm_system(SC.case("rtac"), nominal, fmu_dir=fmu_dir, step_size=1.0)
    with Master(system, backend="python") as m:
        m.initialize()
        w = m.wiring
        trs = [tr for n in w.resolve_order for tr in w.point if tr.target == n]
        ops = stepping._merged(w, trs)
        reads = [op[0].name for op in ops if type(op) is stepping._Get]
        assert len(trs) == 7
        assert reads == ["plant", "environment", "cmg", "guidance"]
        sets = [op for op in ops if type(op) not in (stepping._Get, stepping._Copy)]
        assert [op[1].name for op in sets] == w.resolve_order
        assert {op[1].name: op[0] for op in sets}["plant"] == "environment, cmg"
        assert sum(op[5] for op in sets) == sum(len(tr.dst_vrs) for tr in trs)


def test_scattered_or_repeated_references_get_their_own_read(nominal, fmu_dir):
    """A transfer whose values are not one run of the merged buffer (here a repeated
    source reference) is read on its own, into its place of the target's one set, and the
    later of two values for the same input wins as with one set per transfer."""
    system = zpm_system(SC.case("rtac"), nominal, fmu_dir=fmu_dir, step_size=1.0)
    with Master(system, backend="python") as m:
        m.initialize()
        w = m.wiring
        plant, env = m.comps["plant"], m.comps["environment"]
        s_vr = plant.variables["sigma_BO[1]"].valueReference
        s3_vr = plant.variables["sigma_BO[3]"].valueReference
        dst = [env.variables[f"sigma_BO[{k}]"].valueReference for k in (1, 2, 3)]
        trs = [Transfer("plant", "environment", [s_vr, s3_vr], dst[:2], "Real"),
               Transfer("plant", "environment", [s3_vr, s_vr, s_vr], dst, "Real")]
        ops = stepping._merged(w, trs)
        assert sum(type(op) is stepping._Get for op in ops) == 2
        stepping._move(ops, 0.0)
        sig = plant.slave.getReal([s_vr, s3_vr])
        got = env.slave.getReal(dst)
        assert got == [sig[1], sig[0], sig[0]]
        assert ctypes.sizeof(ops[-1][-1]) == 5 * ctypes.sizeof(ctypes.c_double)  # one set
