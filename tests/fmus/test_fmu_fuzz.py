"""Fuzz every zpm FMU through fmpy (issue 15): random values (NaN, +-inf, huge, tiny,
ordinary), random value references and random call orders.

What must hold whatever the sequence:
* never fmi2Fatal (PythonFMU would free the instance: a crash for the host);
* a call that returns OK never leaves a non-finite Real output behind (no silent NaN);
* every call returns within a bounded time (the sub-step bound of one doStep).
Refusals (fmi2Discard / fmi2Error with a logged message) are the expected answer to bad
input and are allowed.
"""

from __future__ import annotations

import math
import time
from typing import Any

import pytest
from fmpy.fmi1 import FMICallException
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

FMUS = ["zpm_plant", "zpm_environment", "zpm_cmg", "zpm_dgcmg", "zpm_guidance"]
FATAL = 4
CALL_BOUND_S = 20.0  # a doStep may run up to MAX_SUBSTEPS sub-steps, never unbounded

# Real values a hostile host may send, ordinary ones included so that steps also succeed.
REALS = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 1e155, 5e-324, 0.0]),
    st.floats(-1e3, 1e3, allow_nan=False),
    st.floats(allow_nan=True, allow_infinity=True),
)
STEPS = st.one_of(st.sampled_from([0.0, -1.0, math.nan, math.inf, 1e12, 1e-300]),
                  st.floats(0.01, 5.0))
VRS = st.one_of(st.integers(0, 400), st.sampled_from([2**32 - 1, 2**31, 10**6]))

OPS = st.lists(st.one_of(
    st.tuples(st.just("set_input"), st.integers(0, 10**6), REALS),
    st.tuples(st.just("set_parameter"), st.integers(0, 10**6), REALS),
    st.tuples(st.just("get_vr"), VRS, st.sampled_from(["Real", "Integer", "Boolean"])),
    st.tuples(st.just("set_vr"), VRS, REALS),
    st.tuples(st.just("step"), STEPS, st.just(None)),
    st.tuples(st.just("state"), st.just(0), st.just(None)),
    st.tuples(st.just("reset"), st.just(0), st.just(None)),
), min_size=1, max_size=12)


def _status(call: Any, *args: Any) -> int:
    """Run one FMI call, returning its status (fmpy raises above fmi2Warning)."""
    tic = time.monotonic()
    try:
        call(*args)
        status = 0
    except FMICallException as exc:
        status = exc.status
    assert time.monotonic() - tic < CALL_BOUND_S, f"{call.__name__}{args!r} took too long"
    assert status != FATAL, f"{call.__name__}{args!r} returned fmi2Fatal"
    return status


class _Fuzzed:
    """One instance of an FMU, re-initialised for every example."""

    def __init__(self, inst: Any) -> None:
        self.inst = inst
        md = inst.md
        self.inputs = [v for v in md.modelVariables
                       if v.causality == "input" and v.type == "Real"]
        self.params = [v for v in md.modelVariables
                       if v.causality == "parameter" and v.type == "Real"]
        self.outputs = [v.valueReference for v in md.modelVariables
                        if v.causality == "output" and v.type == "Real"]
        self.t = 0.0

    def restart(self) -> None:
        f = self.inst.fmu
        _status(f.reset)
        _status(f.setupExperiment, None, 0.0)
        _status(f.enterInitializationMode)
        _status(f.exitInitializationMode)
        self.t = 0.0

    def outputs_finite(self, what: str) -> None:
        values = self.inst.fmu.getReal(self.outputs)
        bad = [v for v in values if not math.isfinite(v)]
        assert not bad, f"{what} returned OK but left non-finite outputs {bad[:3]}"

    def run(self, op: str, a: Any, b: Any) -> None:
        f = self.inst.fmu
        if op == "set_input" and self.inputs:
            vr = self.inputs[a % len(self.inputs)].valueReference
            logged = len(self.inst.errors())
            if _status(f.setReal, [vr], [b]) == 0 and not math.isfinite(b):
                # PythonFMU cannot return fmi2Error from a setter: the value must not be
                # stored and the refusal must be logged (the next doStep discards)
                assert math.isfinite(f.getReal([vr])[0]), f"non-finite {b!r} stored in {vr}"
                assert len(self.inst.errors()) > logged, f"{b!r} for {vr} taken silently"
        elif op == "set_parameter" and self.params:
            # after initialisation a parameter must be refused, never taken silently
            vr = self.params[a % len(self.params)].valueReference
            _status(f.setReal, [vr], [b])
        elif op == "get_vr":
            get = {"Real": f.getReal, "Integer": f.getInteger, "Boolean": f.getBoolean}[b]
            _status(get, [a])
        elif op == "set_vr":
            _status(f.setReal, [a], [b])
        elif op == "step":
            status = _status(f.doStep, self.t, a)
            event(f"doStep status {status}")
            if status == 0:
                self.outputs_finite(f"doStep({self.t!r}, {a!r})")
                self.t += a
        elif op == "state":
            state = f.getFMUstate()
            blob = f.serializeFMUstate(state)
            restored = f.deSerializeFMUstate(blob)
            _status(f.setFMUstate, restored)
            f.freeFMUstate(restored)
            f.freeFMUstate(state)
        elif op == "reset":
            self.restart()


@pytest.fixture(params=FMUS)
def fuzzed(request: pytest.FixtureRequest, make_slave: Any) -> _Fuzzed:
    """One instance per FMU, shared by all examples of the test (each restarts it)."""
    return _Fuzzed(make_slave(request.param, "fuzz"))


@settings(max_examples=60, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(ops=OPS)
def test_no_crash_no_hang_no_silent_nan(fuzzed: _Fuzzed, ops: list[tuple[str, Any, Any]]
                                        ) -> None:
    fuzzed.restart()
    for op, a, b in ops:
        fuzzed.run(op, a, b)
