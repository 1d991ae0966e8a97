"""Reference experiments of the FMUs whose expected output is a closed form, independent of
the code under test (no zpm_models, no FMU): ``fmus/<folder>/<Model>_<name>.toml`` says what
to run, ``<Model>_<name>_ref.csv`` is what must come out.

``python tests/zpm_reference_experiments.py`` rewrites the CSVs from the closed forms;
tests/test_reference_experiments.py checks that they are current and that the built FMUs,
run through fmpy, reproduce them.
"""

from __future__ import annotations

import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

FMUS = Path(__file__).resolve().parents[1] / "fmus"


@dataclass(frozen=True)
class Experiment:
    folder: str
    model: str
    name: str
    closed_form: Callable[[np.ndarray, dict[str, float]], dict[str, np.ndarray]]

    @property
    def toml(self) -> Path:
        return FMUS / self.folder / f"{self.model}_{self.name}.toml"

    @property
    def csv(self) -> Path:
        return FMUS / self.folder / f"{self.model}_{self.name}_ref.csv"

    def spec(self) -> dict:
        return tomllib.loads(self.toml.read_text())

    def times(self) -> np.ndarray:
        ex = self.spec()["experiment"]
        k = round((ex["stop_time"] - ex["start_time"]) / ex["step_size"])
        return ex["start_time"] + ex["step_size"] * np.arange(k + 1)

    def expected(self, starts: dict[str, float]) -> dict[str, np.ndarray]:
        """The closed form at the communication points; ``starts``: every declared start
        value of the model description, overridden by the experiment's."""
        return self.closed_form(self.times(), {**starts, **self.spec()["start_values"]})


def vec3_of(v: dict[str, float], name: str) -> np.ndarray:
    return np.array([v[f"{name}[{k}]"] for k in (1, 2, 3)], dtype=float)


def _columns(name: str, rows: np.ndarray) -> dict[str, np.ndarray]:
    return {f"{name}[{k + 1}]": rows[:, k] for k in range(3)}


def cmg_limits(t: np.ndarray, v: dict[str, float]) -> dict[str, np.ndarray]:
    """Constant command along h0, omega = 0: Eq. 6 first (|h| grows at hdot_max), then
    Eq. 5 (|h| held at h_max), both along d = h0 / |h0|."""
    h0, u = vec3_of(v, "h0_cmg_B"), vec3_of(v, "u_cmd_B")
    h_max, hdot_max = v["h_max"], v["hdot_max"]
    d = h0 / np.linalg.norm(h0)
    assert np.allclose(u / np.linalg.norm(u), d) and np.linalg.norm(u) > hdot_max
    assert not vec3_of(v, "omega_BI_B").any()
    hn = np.minimum(np.linalg.norm(h0) + hdot_max * (t - t[0]), h_max)
    on_env = hn >= h_max
    rate = np.where(on_env, 0.0, hdot_max)
    h = hn[:, None] * d
    mean = np.vstack([np.zeros(3), np.diff(h, axis=0) / np.diff(t)[:, None]])
    # the inputs are constant (start values), so at t0 too the outputs see the command
    return {"time": t, **_columns("h_cmg_B", h), **_columns("h_cmg_dot_B", rate[:, None] * d),
            **_columns("h_cmg_dot_mean_B", mean), **_columns("u_B", rate[:, None] * d),
            "h_cmg_norm": hn, "envelope_active": on_env.astype(float),
            "rate_active": (~on_env).astype(float)}


def _dcm(s: np.ndarray) -> np.ndarray:
    """[BO] of an MRP (Schaub and Junkins): I + (8 [s]^2 - 4 (1 - s^2) [s]) / (1 + s^2)^2."""
    x = np.array([[0.0, -s[2], s[1]], [s[2], 0.0, -s[0]], [-s[1], s[0], 0.0]])
    q = float(s @ s)
    return np.eye(3) + (8 * x @ x - 4 * (1 - q) * x) / (1 + q) ** 2


def sym3_of(v: dict[str, float], name: str) -> np.ndarray:
    return np.array([[v[f"{name}[{min(i, j)},{max(i, j)}]"] for j in (1, 2, 3)]
                     for i in (1, 2, 3)])


def plant_spin(t: np.ndarray, v: dict[str, float]) -> dict[str, np.ndarray]:
    """Principal-axis spin-up under a constant torque: omega x J omega = 0."""
    J = sym3_of(v, "J_B")
    assert np.count_nonzero(J - np.diag(np.diag(J))) == 0
    assert not vec3_of(v, "sigma0_BO").any() and not vec3_of(v, "h_cmg_B").any()
    w0, tau = vec3_of(v, "omega0_BI_B"), vec3_of(v, "tau_env_B")
    assert w0[0] == w0[1] == tau[0] == tau[1] == 0.0
    J3 = J[2, 2]
    zero = np.zeros_like(t)
    H = J3 * w0[2] + tau[2] * (t - t[0])
    H_rows = np.column_stack([zero, zero, H])
    return {"time": t, **_columns("omega_BI_B", H_rows / J3), **_columns("H_B", H_rows),
            **_columns("H_I", H_rows)}


def plant_torque_free(t: np.ndarray, v: dict[str, float]) -> dict[str, np.ndarray]:
    """No torque: H_I constant at its t0 value (the inertial frame is the orbit frame at
    t0, so H_I(t0) = [BO]^T H_B)."""
    assert not vec3_of(v, "tau_env_B").any()
    J = sym3_of(v, "J_B")
    H_B0 = J @ vec3_of(v, "omega0_BI_B") + vec3_of(v, "h_cmg_B")
    H_I = _dcm(vec3_of(v, "sigma0_BO")).T @ H_B0
    return {"time": t, **_columns("H_I", np.tile(H_I, (t.size, 1)))}


EXPERIMENTS = (
    Experiment("zpm_cmg", "ZpmCmg", "limits", cmg_limits),
    Experiment("zpm_plant", "ZpmPlant", "spin", plant_spin),
    Experiment("zpm_plant", "ZpmPlant", "torque_free", plant_torque_free),
)


def declared_starts(fmu_or_xml: str) -> dict[str, float]:
    """Start values of the model description (the declaration, not a computation)."""
    from fmpy import read_model_description

    md = read_model_description(fmu_or_xml)
    return {v.name: float(v.start) for v in md.modelVariables
            if v.start is not None and v.type in ("Real", "Integer")}


def write_csv(ex: Experiment, starts: dict[str, float]) -> None:
    cols = ex.expected(starts)
    names = list(cols)
    rows = np.column_stack([np.asarray(cols[n], float) for n in names])
    np.savetxt(ex.csv, rows, delimiter=",", fmt="%.17g", header=",".join(names), comments="")


def read_csv(ex: Experiment) -> np.ndarray:
    return np.genfromtxt(ex.csv, delimiter=",", names=True, deletechars="")


if __name__ == "__main__":
    import sys
    import tempfile

    sys.path.insert(0, str(FMUS.parent))
    from cosim.fmu_build import build_all

    with tempfile.TemporaryDirectory() as tmp:
        built = build_all(dest=Path(tmp))
        for ex in EXPERIMENTS:
            write_csv(ex, declared_starts(str(built[ex.folder])))
            print(ex.csv)
