"""The master reads a source again within a phase exactly when an input set into it since
its last read is one that a value it reads depends on (ModelStructure/Outputs)."""

import numpy as np
import pytest

from cosim import stepping
from cosim.master import Master
from cosim.scenario import load_scenario
from cosim.wiring import Transfer
from cosim.zpm_system import zpm_system

SC = load_scenario("4.1")


@pytest.fixture(scope="module")
def master(nominal, built_fmus):
    system = zpm_system(SC.case("rtac"), nominal, fmu_dir=built_fmus["zpm_plant"].parent,
                        step_size=1.0)
    with Master(system, backend="python") as m:
        m.initialize()
        yield m


def _vrs(comp, name):
    return [comp.variables[f"{name}[{k}]"].valueReference for k in (1, 2, 3)]


def test_dependencies_are_read_from_the_model_description(master):
    env = master.comps["environment"]
    deps = stepping.direct_dependencies(env.md)
    sigma, omega = set(_vrs(env, "sigma_BO")), set(_vrs(env, "omega_BI_B"))
    assert all(deps[v] == sigma for v in _vrs(env, "tau_env_B"))
    assert all(deps[v] == sigma | omega for v in _vrs(env, "tau_env_dot_B"))
    assert all(deps[v] == frozenset() for v in _vrs(env, "tau_dist_B"))


@pytest.mark.parametrize(("output", "reads"), [
    ("tau_env_dot_B", ["environment", "plant", "environment"]),  # depends on sigma_BO
    ("tau_dist_B", ["environment", "plant"]),  # depends on no input
])
def test_a_source_is_read_again_only_for_outputs_that_depend_on_what_was_set(
        master, output, reads):
    w = master.wiring
    plant, env = master.comps["plant"], master.comps["environment"]
    trs = [Transfer("environment", "plant", _vrs(env, output), _vrs(plant, "tau_env_B"),
                    "Real"),
           Transfer("plant", "environment", _vrs(plant, "sigma_BO"), _vrs(env, "sigma_BO"),
                    "Real"),
           Transfer("environment", "plant", _vrs(env, output), _vrs(plant, "tau_env_dot_B"),
                    "Real")]
    ops = stepping._merged(w, trs)
    assert [op[0].name for op in ops if type(op) is stepping._Get] == reads
    # the values are those of one get and one set per transfer, in order
    sigma = np.array(plant.slave.getReal(_vrs(plant, "sigma_BO")))
    env.slave.setReal(_vrs(env, "sigma_BO"), list(sigma + 0.05))  # stale input
    stepping._move(ops, master.time)
    assert plant.slave.getReal(_vrs(plant, "tau_env_dot_B")) == env.slave.getReal(
        _vrs(env, output))
    assert np.array_equal(env.slave.getReal(_vrs(env, "sigma_BO")), sigma)
