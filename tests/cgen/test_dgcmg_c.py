"""ZpmDgcmgC, the double-gimbal CMG array generated from zpm_models.dgcmg, against ZpmDgcmg
(the Python FMU) through the FMI API: gimbal angles and every output step by step near a
singular configuration, on the momentum envelope and at the gimbal-rate limit, the initial
gimbal angles, and a start momentum beyond the array (state save/restore: test_c_fmus.py)."""

from __future__ import annotations

import numpy as np
import pytest
from cgen_compare import unit_scales
from fmpy.fmi1 import FMICallException

from zpm_models.dgcmg import DGCMGArray
from zpm_models.mission import paper_mission

M = paper_mission()
FMI2_ERROR = 3
GIMBAL = [f"{k}_gimbal_{q}[{i}]" for q in ("angle", "rate") for k in ("outer", "inner")
          for i in range(1, 5)]


def _pair(c_fmus, make_instance, make_slave, **values):
    c = make_instance(c_fmus["zpm_dgcmg"], "c").init(**values)
    py = make_slave("zpm_dgcmg", "py").init(**values)
    assert c.errors() == [] and py.errors() == []
    return c, py


def _same(c, py, where: str) -> dict[str, float]:
    """Every output of ``c`` equals ``py``'s within 1e-9 of the largest output of its unit
    (``u_B`` is ``h_dot + omega x h`` of two terms of the size of ``h_cmg_dot_B``: where it
    cancels to round-off only that scale is meaningful); returns the outputs."""
    a, b = c.outputs(), py.outputs()
    assert set(a) == set(b)
    scale = unit_scales(py.md, b)
    for k, x in b.items():
        if isinstance(x, bool | np.bool_):
            assert bool(a[k]) == bool(x), f"{k} {where}"
        else:
            tol = 1e-9 * max(scale[k], 1e-300)
            assert abs(float(a[k]) - float(x)) <= tol, f"{k} {where}: {a[k]} vs {x}"
    return b


def _drive(c, py, u_cmd, steps: int, h: float, **inputs) -> list[dict[str, float]]:
    seen = []
    for k in range(steps):
        for inst in (c, py):
            inst.set("u_cmd_B", np.asarray(u_cmd) * (1.0 + 0.1 * k))
            inst.set("u_cmd_dot_B", 0.1 * np.asarray(u_cmd) / h)
            for name, x in inputs.items():
                inst.set(name, x)
            inst.step(h)
        seen.append(_same(c, py, f"after step {k + 1}"))
    return seen


def test_near_saturation_steps_equal_the_python_fmu(c_fmus, make_instance, make_slave):
    """0.1 percent inside the saturation singularity along e (m < 0.5), a command along e:
    the C array loses the same part of it (torque error > 50 percent) step by step."""
    e = np.array([0.0, 0.6, 0.8])
    c, py = _pair(c_fmus, make_instance, make_slave, h0_cmg_B=0.999 * M.cmg.h_max * e,
                  omega_BI_B=[0.0, 0.0, 0.0], extrapolation_order=2)
    out = _same(c, py, "at initialization")
    assert out["singularity_measure"] < 0.5
    seen = _drive(c, py, 100.0 * e, 6, 0.25)
    err = np.array([[s[f"torque_error_B[{i}]"] for i in (1, 2, 3)] for s in seen])
    assert np.linalg.norm(err, axis=1).min() > 50.0


def test_on_the_envelope_and_at_the_gimbal_rate_limit(c_fmus, make_instance, make_slave):
    """An envelope h_max = 10000 Nms inside the array's 4 h_wheel, 10 Nms inside it, pushed
    outward; then a gimbal-rate limit of 0.005 rad/s with a large command: the Eq. 5 and
    gimbal-rate flags, gimbal angles and rates are the Python FMU's at every step."""
    e = np.array([0.48, -0.6, 0.64])
    c, py = _pair(c_fmus, make_instance, make_slave, h_max=1e4, h0_cmg_B=9990.0 * e,
                  omega_BI_B=[1e-4, -2e-4, 5e-5], max_internal_step=0.1)
    seen = _drive(c, py, 150.0 * e + [20.0, 10.0, 0.0], 5, 0.5)
    assert any(s["envelope_active"] for s in seen)
    c, py = _pair(c_fmus, make_instance, make_slave, gimbal_rate_max=0.005)
    seen = _drive(c, py, [200.0, -100.0, 80.0], 4, 0.5, omega_BI_B=[2e-4, -1.1e-3, 5e-5])
    assert all(s["gimbal_rate_active"] for s in seen)
    assert max(abs(seen[-1][g]) for g in GIMBAL[8:]) == pytest.approx(0.005, rel=1e-12)


def test_initial_angles_are_the_newton_solution(c_fmus, make_instance):
    """The unrolled Newton iterations of the C initialization realise h0_cmg_B (to the
    1e-12 h_wheel tolerance) and give DGCMGArray.gimbal_angles_for's angles."""
    h0 = np.array([-500.0, 3000.0, -5000.0])
    c = make_instance(c_fmus["zpm_dgcmg"]).init(h0_cmg_B=h0)
    arr = DGCMGArray()
    d = np.array([c.get(g) for g in GIMBAL[:8]])
    np.testing.assert_allclose(d, arr.gimbal_angles_for(h0), rtol=0, atol=1e-12)
    assert np.abs(arr.momentum_B(d) - h0).max() <= 1e-12 * arr.h_wheel


def test_bad_start_momentum_refused_as_the_python_fmu(c_fmus, make_instance, make_slave):
    """|h0_cmg_B| above 4 h_wheel: both refuse (the C FMU at exitInitializationMode with
    fmi2Error, naming h0_cmg_B and the bound; PythonFMU logs it and discards every step)."""
    c = make_instance(c_fmus["zpm_dgcmg"])
    with pytest.raises(FMICallException) as exc:
        c.init(h_wheel=1000.0)
    assert exc.value.status == FMI2_ERROR
    assert any(m.startswith("h0_cmg_B = [") and "min(h_max, 4 h_wheel)" in m
               for m in c.errors()), c.errors()
    py = make_slave("zpm_dgcmg").init(h_wheel=1000.0)
    assert any("h0_cmg_B" in m and "4 h_wheel" in m for m in py.errors())
    with pytest.raises(FMICallException):
        c.fmu.doStep(0.0, 0.5)
