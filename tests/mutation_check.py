"""Mutation check: one-line changes that the default suite must catch (issue 19).

Each :class:`Mutation` names a file, an exact piece of today's text, what replaces it, why the
change matters and the default-suite tests expected to fail on it. The command

    .venv/bin/python tests/mutation_check.py [--list] [--json PATH] [--no-baseline]
                                             [--instead 'PYTEST ARGS'] [-v] [ID ...]

copies the tree (the files git knows of, as they are on disk, without .venv or build/) into a
temporary folder, runs the expected tests there once unmutated (the baseline: they must
pass, else a failure would prove nothing), then for each mutation applies it to a fresh copy
and runs its expected tests, with ``PYTHONPATH`` the copy's ``src`` and root, so the copy's
``zpm_models`` and ``cosim`` are imported instead of the editable install's (checked before
any test runs). The FMUs the tests use are built by the session fixtures
(tests/conftest.py: ``build_all`` / ``build_c`` into pytest's temporary folder) from the
copy's ``fmus/`` and ``src/zpm_models`` (``cosim.layout.ROOT`` is the copy), so a mutation in
an FMU script or in a kernel an FMU bundles or a C FMU is generated from is what runs. The
real tree is never written; each copy is removed at the end, also on Ctrl-C or SIGTERM.
``--instead`` runs other tests on each mutated copy (which tests catch a mutation).

A mutation is *caught* when at least one of its expected tests fails. Exit status: 0 if every
mutation was caught, 1 if one was not, 2 on a table or harness error.
"""

from __future__ import annotations

import argparse
import ast
import datetime
import json
import os
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
COMMAND = ".venv/bin/python tests/mutation_check.py --json docs/measured/mutations.json"


class MutationError(RuntimeError):
    """The table does not fit the tree, or the harness could not run a mutation."""


@dataclass(frozen=True)
class Mutation:
    """One change of one place of the code, and the tests that must catch it."""

    id: str
    file: str  # relative to the repository
    old: str  # exact text of today's tree; must occur exactly once in ``file``
    new: str
    why: str
    tests: tuple[str, ...]  # default-suite node ids (``path::function`` or ``[param]``)


_CLOSED = "tests/test_closed_loop_limits.py"
_C_LIMITS = "tests/cgen/test_c_limits.py"
MUTATIONS: tuple[Mutation, ...] = (
    Mutation(
        "b4-printed", "src/zpm_models/guidance.py",
        "B4 = 2.0 * CdtR @ C - CtR @ W @ C + CtR @ C_dot\n",
        "B4 = 2.0 * CdtR @ C - CtR @ W @ C + CtR @ C_dot.T\n",
        "Eq. 20's B4 as printed (C^T R Cd^T, docs/conventions.md: a misprint)",
        ("tests/test_guidance_matrices.py::test_B1_to_B4_give_the_derivatives_of_delta_sigma",)),
    Mutation(
        "fmu-rate-1.05", "fmus/zpm_cmg/zpm_cmg.py",
        "return limit_h_dot(sub(u, cross(w, x)), x, P[18], P[19], sat)[0]",
        "return limit_h_dot(sub(u, cross(w, x)), x, P[18], 1.05 * P[19], sat)[0]",
        "the ZpmCmg FMU's RK4 stages limit |h_dot| at 1.05 hdot_max (Eq. 6)",
        ("tests/fmus/test_fmu_cmg_rate_limit.py::"
         "test_command_beyond_the_limit_moves_h_at_exactly_hdot_max",
         f"{_CLOSED}::test_rate_limit_at_every_communication_point")),
    Mutation(
        "kernel-rate-1.05", "src/zpm_models/cmg.py",
        "rate_active = gt(rate, hdot_max)\n",
        "rate_active = gt(rate, 1.05 * hdot_max)\n",
        "Eq. 6 starts at 1.05 hdot_max in the one kernel (Python and C FMUs, truth model)",
        ("tests/test_cmg_limits.py::test_just_above_the_limit_is_clipped_to_hdot_max",
         "tests/fmus/test_fmu_cmg_rate_limit.py::"
         "test_command_beyond_the_limit_moves_h_at_exactly_hdot_max",
         f"{_C_LIMITS}::test_c_cmg_moves_h_at_exactly_hdot_max_beyond_the_limit")),
    Mutation(
        "master-t-accumulated", "cosim/stepping.py",
        "        t = t0 + k * h\n",
        "        t = t0 if k == 0 else t + h\n",
        "the master's communication points accumulated (t += h) instead of t0 + k h",
        (f"{_CLOSED}::test_communication_points_are_t0_plus_k_h",)),
    Mutation(
        "truth-no-envelope-flip", "src/zpm_models/truth.py",
        "                    loop.envelope = not loop.envelope\n",
        "                    pass\n",
        "the truth model never enters (or leaves) the envelope mode at its event",
        (f"{_CLOSED}::test_case_reaches_both_limits_and_the_shadow_set",
         f"{_CLOSED}::test_momentum_never_leaves_the_envelope_and_shadow_set_is_kept")),
    Mutation(
        "truth-no-shadow-switch", "src/zpm_models/truth.py",
        "                    x[0:3] = shadow(x[0:3])\n",
        "                    pass\n",
        "the truth model's MRP is never switched to its shadow set",
        (f"{_CLOSED}::test_momentum_never_leaves_the_envelope_and_shadow_set_is_kept",)),
    Mutation(
        "metric-nominal-inertia", "src/zpm_models/metrics.py",
        "H_nom = terminal_momentum_O(nominal_tf, J_true, J_nominal)\n",
        "H_nom = nominal_tf.H_O\n",
        "the total-momentum error compared with the nominal H~ of the planned inertia",
        ("tests/test_metrics.py::test_the_nominal_motion_with_the_actual_inertia_has_zero_error",
         )),
    Mutation(
        "truth-rate-1.05", "src/zpm_models/truth.py",
        "self.hdot_max = m.cmg.hdot_max\n",
        "self.hdot_max = 1.05 * m.cmg.hdot_max\n",
        "the truth model's rate limit (Eq. 6) at 1.05 hdot_max",
        (f"{_CLOSED}::test_truth_model_moves_no_faster_than_the_rate_limit",)),
    Mutation(
        "rtac-coupling-sign", "src/zpm_models/guidance.py",
        "return np.array([[1.0, 0.0, -k_r1], [0.0, 1.0, 0.0], [k_r2, 0.0, 1.0]])",
        "return np.array([[1.0, 0.0, k_r1], [0.0, 1.0, 0.0], [k_r2, 0.0, 1.0]])",
        "Eq. 18's coupling R with the sign of its -k_r1 entry flipped",
        ("tests/test_truth.py::test_rtac_eliminates_the_error_as_in_table2",
         "tests/test_sections.py::test_table2_against_the_paper")),
    Mutation(
        "ltac-sign", "src/zpm_models/guidance.py",
        "    k = -k_a\n",
        "    k = k_a\n",
        "Eq. 17-18's adjustment delta_sigma = -k_a C^T R dH with the sign flipped",
        ("tests/test_guidance.py::test_ltac_lyapunov_decrease_eq16",
         "tests/test_truth.py::test_ltac_reduces_the_error_as_in_table2")),
    Mutation(
        "shadow-threshold", "src/zpm_models/mrp.py",
        "    switched = gt(ss, 1.0)\n",
        "    switched = gt(ss, 1.2)\n",
        "the plant's MRP switched to its shadow set only beyond |sigma|^2 = 1.2 (Python and C)",
        ("tests/fmus/test_fmu_plant.py::test_shadow_set_switching_keeps_the_attitude",
         f"{_CLOSED}::test_momentum_never_leaves_the_envelope_and_shadow_set_is_kept",
         f"{_C_LIMITS}::test_c_plant_keeps_the_short_set_through_a_half_turn")),
    Mutation(
        "gravity-gradient-2n2", "src/zpm_models/environment.py",
        "    g = 3.0 * n**2\n    return g",
        "    g = 2.0 * n**2\n    return g",
        "the gravity-gradient torque 3 n^2 z x (J z) with 2 n^2",
        ("tests/test_environment.py::test_gravity_gradient_closed_form_tilt_about_x",)),
    Mutation(
        "aero-sign", "src/zpm_models/environment.py",
        "    k = -p.q * norm3(b1, b2, b3)\n",
        "    k = p.q * norm3(b1, b2, b3)\n",
        "the drag force (and so the aerodynamic torque) along the wind instead of against it",
        ("tests/test_environment.py::test_aero_torque_is_rcp_cross_drag_and_scales_with_density",
         )),
    Mutation(
        "kernel-envelope-1.01", "src/zpm_models/cmg.py",
        "sat = ge(hn, h_max) if on_envelope is None else on_envelope\n",
        "sat = ge(hn, 1.01 * h_max) if on_envelope is None else on_envelope\n",
        "the kernel's envelope test (Eq. 5) at 1.01 h_max (the FMUs' outputs, the truth model)",
        ("tests/test_cmg.py::test_envelope_passes_only_inward_part",
         "tests/fmus/test_fmu_cmg.py::test_outward_command_on_the_envelope_is_removed",
         f"{_CLOSED}::test_case_reaches_both_limits_and_the_shadow_set",
         f"{_C_LIMITS}::test_c_cmg_on_the_envelope_removes_outward_and_passes_inward")),
    Mutation(
        "c-cmg-rate-1.05", "cosim/cgen/models.py",
        "return list(limit_h_dot(sub(uc, cross(wc, xt)), xt, hmax, hdmax, sat)[0])",
        "return list(limit_h_dot(sub(uc, cross(wc, xt)), xt, hmax, 1.05 * hdmax, sat)[0])",
        "the C ZpmCmg's RK4 stages limit |h_dot| at 1.05 hdot_max (Eq. 6)",
        (f"{_C_LIMITS}::test_c_cmg_moves_h_at_exactly_hdot_max_beyond_the_limit",
         "tests/cgen/test_closed_loop.py::test_the_c_fmus_give_the_python_closed_loop")),
    Mutation(
        "c-plant-no-shadow", "cosim/cgen/models.py",
        "sub_x = [*short_set_kernel(tuple(y[0:3]))[0], *y[3:6], s.x[6], *Ji_upper]",
        "sub_x = [*y[0:3], *y[3:6], s.x[6], *Ji_upper]",
        "the C ZpmPlant never switches its MRP to the shadow set",
        (f"{_C_LIMITS}::test_c_plant_keeps_the_short_set_through_a_half_turn",)),
    Mutation(
        "kernel-rate-0.99", "src/zpm_models/cmg.py",
        "rate_active = gt(rate, hdot_max)\n",
        "rate_active = gt(rate, 0.99 * hdot_max)\n",
        "Eq. 6 acting from 0.99 hdot_max: a command just below the limit is raised to it",
        ("tests/test_cmg_limits.py::test_at_or_below_the_limit_passes_through",
         "tests/fmus/test_fmu_cmg_rate_limit.py::test_command_below_the_limit_passes_through",
         f"{_C_LIMITS}::test_c_cmg_passes_a_command_below_the_limit")),
    Mutation(
        "envelope-radius-1.01", "src/zpm_models/cmg.py",
        "    return h_max * (1.0 - ENVELOPE_TOL)\n",
        "    return 1.01 * h_max\n",
        "the CMG FMUs' sub-steps (ZpmCmg, ZpmDgcmg and the generated C ZpmCmg, all through "
        "envelope_radius) see the envelope only at 1.01 h_max (then h is projected)",
        ("tests/fmus/test_fmu_cmg.py::test_sliding_on_the_envelope_follows_the_closed_form",
         f"{_C_LIMITS}::test_c_cmg_slides_on_the_envelope_as_the_closed_form")),
)


# ---------------------------------------------------------------------- the table itself
def _node_functions(path: Path) -> dict[str, bool]:
    """Test function (``name`` or ``Class::name``) -> whether it runs in the default suite
    (not marked slow, nor its module), read with ``ast`` (collecting is too slow)."""
    tree = ast.parse(path.read_text(), filename=str(path))

    def slow(decorators: list[ast.expr]) -> bool:
        return any("mark.slow" in ast.unparse(d) for d in decorators)

    module_slow = any(isinstance(n, ast.Assign) and any(
        isinstance(t, ast.Name) and t.id == "pytestmark" for t in n.targets)
        and "mark.slow" in ast.unparse(n.value) for n in tree.body)
    out: dict[str, bool] = {}
    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and node.name.startswith("test"):
            out[node.name] = not (module_slow or slow(node.decorator_list))
        elif isinstance(node, ast.ClassDef) and node.name.startswith("Test"):
            for f in node.body:
                if isinstance(f, ast.FunctionDef) and f.name.startswith("test"):
                    out[f"{node.name}::{f.name}"] = not (
                        module_slow or slow(node.decorator_list) or slow(f.decorator_list))
    return out


def table_problems(root: Path = ROOT, mutations: Sequence[Mutation] = MUTATIONS) -> list[str]:
    """What does not fit today's tree: an old text that does not occur exactly once, a new
    text equal to the old, an expected test that does not exist or is not a default test,
    a duplicated id."""
    problems = []
    ids = [m.id for m in mutations]
    problems += [f"id {i!r} used twice" for i in sorted({i for i in ids if ids.count(i) > 1})]
    for m in mutations:
        path = root / m.file
        if not path.is_file():
            problems.append(f"{m.id}: {m.file} not found")
            continue
        n = path.read_text().count(m.old)
        if n != 1:
            problems.append(f"{m.id}: the old text occurs {n} times in {m.file}, not once")
        if m.new == m.old:
            problems.append(f"{m.id}: the new text is the old one")
        if not m.tests:
            problems.append(f"{m.id}: no test expected to catch it")
        for node in m.tests:
            file, _, func = node.partition("::")
            func = func.split("[")[0]
            tpath = root / file
            if not tpath.is_file():
                problems.append(f"{m.id}: {file} not found")
                continue
            found = _node_functions(tpath)
            if func not in found:
                problems.append(f"{m.id}: no test {func} in {file}")
            elif not found[func]:
                problems.append(f"{m.id}: {node} is marked slow (not a default test)")
    return problems


def apply(m: Mutation, root: Path) -> None:
    """Write mutation ``m`` into the tree at ``root`` (a scratch copy)."""
    if root.resolve() == ROOT:
        raise MutationError(f"{m.id}: refusing to mutate the real tree {ROOT}")
    path = root / m.file
    text = path.read_text()
    n = text.count(m.old)
    if n != 1:
        raise MutationError(f"mutation {m.id}: the old text occurs {n} times in {m.file}, "
                            "not once")
    path.write_text(text.replace(m.old, m.new))


# ---------------------------------------------------------------------- scratch copies
def _tree_files(root: Path = ROOT) -> list[str]:
    """The files git knows of (tracked, or untracked and not ignored) that exist on disk."""
    out = subprocess.run(["git", "ls-files", "-z", "--cached", "--others",
                          "--exclude-standard"], cwd=root, capture_output=True, check=True)
    names = [n for n in out.stdout.decode().split("\0") if n]
    return [n for n in names if (root / n).is_file()]


@contextmanager
def scratch_copy(root: Path = ROOT) -> Iterator[Path]:
    """A temporary copy of the tree, removed on exit (also on Ctrl-C or SIGTERM)."""
    tmp = Path(tempfile.mkdtemp(prefix="zpm_mutation_"))
    try:
        dest = tmp / "tree"
        for name in _tree_files(root):
            target = dest / name
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(root / name, target)
        yield dest
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _env(copy: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = os.pathsep.join([str(copy / "src"), str(copy)])
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    return env


def _check_imports_from(copy: Path) -> None:
    """The copy's packages are the ones imported there (not the editable install's)."""
    code = ("import cosim.layout, zpm_models, json; "
            "print(json.dumps([zpm_models.__file__, str(cosim.layout.ROOT)]))")
    out = subprocess.run([sys.executable, "-c", code], cwd=copy, env=_env(copy),
                         capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise MutationError(f"cannot import the copy's packages:\n{out.stderr}")
    models, layout_root = json.loads(out.stdout.strip().splitlines()[-1])
    real = copy.resolve()
    if not (Path(models).resolve().is_relative_to(real) and Path(layout_root).resolve() == real):
        raise MutationError(f"the copy {copy} imports zpm_models from {models} and cosim "
                            f"from {layout_root}: the mutation would not run")


@dataclass
class Outcome:
    """What running some tests in one copy gave."""

    passed: list[str]
    failed: list[str]  # failures and errors
    errored: list[str]  # those of ``failed`` that raised outside the test (a fixture)
    seconds: float
    returncode: int
    output: str


def run_tests(copy: Path, tests: Sequence[str]) -> Outcome:
    """Run ``tests`` (node ids) with pytest in ``copy``; failures read from its JUnit XML."""
    junit = copy / "_junit.xml"
    cmd = [sys.executable, "-m", "pytest", "-q", "-rfE", "-p", "no:cacheprovider",
           f"--junitxml={junit}", "-o", "junit_family=xunit1", *tests]
    t0 = time.monotonic()
    proc = subprocess.run(cmd, cwd=copy, env=_env(copy), capture_output=True, text=True,
                          check=False)
    seconds = time.monotonic() - t0
    passed, failed, errored = [], [], []
    if junit.is_file():
        for case in ET.parse(junit).getroot().iter("testcase"):
            file = case.get("file") or ""
            name = f"{file}::{case.get('name')}"
            bad = any(c.tag in ("failure", "error") for c in case)
            skipped = any(c.tag == "skipped" for c in case)
            if bad:
                failed.append(name)
            if any(c.tag == "error" for c in case):
                errored.append(name)
            elif not skipped:
                passed.append(name)
        junit.unlink()
    return Outcome(passed, failed, errored, seconds, proc.returncode,
                   proc.stdout + proc.stderr)


@dataclass
class Result:
    """One mutation's verdict."""

    mutation: Mutation
    caught: bool
    caught_by: list[str]
    seconds: float
    summary: list[str]  # pytest's FAILED / ERROR lines
    errored: list[str]  # of caught_by, those that failed in a fixture

    def as_dict(self) -> dict[str, Any]:
        return {"id": self.mutation.id, "file": self.mutation.file, "caught": self.caught,
                "caught_by": functions(self.caught_by), "failed": len(self.caught_by),
                "in_fixture": len(self.errored),
                "expected": list(self.mutation.tests), "seconds": round(self.seconds, 1)}


def check(m: Mutation, root: Path = ROOT, instead: Sequence[str] = ()) -> Result:
    """Apply ``m`` to a fresh copy of ``root`` and run its expected tests there (or the
    pytest arguments ``instead``, to find which tests catch it)."""
    with scratch_copy(root) as copy:
        apply(m, copy)
        _check_imports_from(copy)
        out = run_tests(copy, list(instead) or m.tests)
    if out.returncode not in (0, 1) or not (out.passed or out.failed):
        raise MutationError(f"mutation {m.id}: pytest exited {out.returncode} without "
                            f"running its tests:\n{out.output[-3000:]}")
    summary = [ln for ln in out.output.splitlines() if ln.startswith(("FAILED", "ERROR"))]
    return Result(m, bool(out.failed), sorted(out.failed), out.seconds, summary,
                  sorted(out.errored))


def functions(nodes: Sequence[str]) -> list[str]:
    """The test functions (``path::name``, parameters dropped) of some node ids, sorted."""
    return sorted({n.split("[")[0] for n in nodes})


def baseline(mutations: Sequence[Mutation], root: Path = ROOT) -> Outcome:
    """The expected tests of ``mutations`` on an unmutated copy: every one must pass."""
    tests = sorted({t for m in mutations for t in m.tests})
    with scratch_copy(root) as copy:
        _check_imports_from(copy)
        out = run_tests(copy, tests)
    if out.returncode != 0 or out.failed:
        raise MutationError(f"baseline: the unmutated tree fails {out.failed or '(pytest)'}"
                            f":\n{out.output[-3000:]}")
    return out


def _short(node: str) -> str:
    return node.rpartition("::")[2]


MARKDOWN_HEADER = "| mutation | file | caught by (failing test functions) | s |"


def markdown(data: dict[str, Any]) -> str:
    """The table of docs/testing.md from a results file (:data:`COMMAND` writes it)."""
    lines = [MARKDOWN_HEADER, "|---|---|---|---:|"]
    for r in data["mutations"]:
        by = ", ".join(f"`{_short(t)}`" for t in r["caught_by"]) or "**NOT CAUGHT**"
        if r["in_fixture"]:
            by += f" ({r['in_fixture']} of {r['failed']} in a fixture)"
        lines.append(f"| `{r['id']}` | `{r['file']}` | {by} | {r['seconds']:.0f} |")
    return "\n".join(lines) + "\n"


def _terminate(signum: int, frame: Any) -> None:  # SIGTERM: unwind so the copies are removed
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("ids", nargs="*", help="mutations to check (default: all)")
    p.add_argument("--list", action="store_true", help="print the table and exit")
    p.add_argument("--json", type=Path, help="write the results to this JSON file")
    p.add_argument("--no-baseline", action="store_true",
                   help="skip the unmutated run of the expected tests")
    p.add_argument("--instead", metavar="ARGS", default="",
                   help="run these pytest arguments (one string, e.g. 'tests/cgen') instead "
                   "of each mutation's expected tests; no baseline, no --json")
    p.add_argument("-v", "--verbose", action="store_true",
                   help="print pytest's line for each failing test")
    a = p.parse_args(argv)
    problems = table_problems()
    if problems:
        print("mutation table does not fit the tree:\n  " + "\n  ".join(problems))
        return 2
    by_id = {m.id: m for m in MUTATIONS}
    unknown = [i for i in a.ids if i not in by_id]
    if unknown:
        print(f"unknown mutation(s) {unknown}; known: {sorted(by_id)}")
        return 2
    chosen = [by_id[i] for i in a.ids] if a.ids else list(MUTATIONS)
    if a.list:
        for m in chosen:
            print(f"{m.id}  {m.file}\n    {m.why}\n    - {m.old.strip()}\n    + "
                  f"{m.new.strip()}\n    tests: {', '.join(m.tests)}")
        return 0
    signal.signal(signal.SIGTERM, _terminate)
    signal.signal(signal.SIGINT, signal.default_int_handler)  # also when started in background
    results: list[Result] = []
    try:
        if not (a.no_baseline or a.instead):
            b = baseline(chosen)
            print(f"baseline: {len(b.passed)} tests pass unmutated ({b.seconds:.0f} s)",
                  flush=True)
        for m in chosen:
            r = check(m, instead=shlex.split(a.instead))
            results.append(r)
            verdict = "caught" if r.caught else "NOT CAUGHT"
            print(f"{m.id:28s} {verdict:10s} {r.seconds:6.1f} s  "
                  f"{', '.join(_short(t) for t in functions(r.caught_by)) or '-'}",
                  flush=True)
            for line in r.summary if a.verbose else ():
                print(f"    {line[:200]}")
    except MutationError as exc:
        print(f"error: {exc}")
        return 2
    except KeyboardInterrupt:
        print("interrupted: scratch copies removed")
        return 130
    if a.json and not a.instead:
        data = {"command": COMMAND, "baseline": not a.no_baseline,
                "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d"),
                "mutations": [r.as_dict() for r in results]}
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps(data, indent=1) + "\n")
        print("\n" + markdown(data), end="")
    missed = [r.mutation.id for r in results if not r.caught]
    print(f"{len(results) - len(missed)} of {len(results)} caught"
          + (f"; NOT CAUGHT: {', '.join(missed)}" if missed else ""))
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
