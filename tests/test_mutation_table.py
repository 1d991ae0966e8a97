"""The mutation table of tests/mutation_check.py fits today's tree (issue 19): each old text
occurs exactly once in its file, each expected test exists and is a default test, the
recorded run (docs/measured/mutations.json) is of this table and caught every mutation, and
docs/testing.md prints that run with its command beside it. A refactor that moves a line
makes this fail instead of letting the table rot. The slow test runs the check itself."""

from __future__ import annotations

import json
import re

import mutation_check as mc
import pytest

RESULTS = mc.ROOT / "docs" / "measured" / "mutations.json"
DOC = mc.ROOT / "docs" / "testing.md"


def test_every_mutation_fits_todays_tree():
    assert mc.table_problems() == []
    assert len(mc.MUTATIONS) >= 8  # issue 19's six (five with two), and the truth rate


def _tree(tmp_path, code: str, tests: str):
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "m.py").write_text(code)
    (tmp_path / "tests").mkdir()
    (tmp_path / "tests" / "test_m.py").write_text(tests)
    return tmp_path


TESTS = ("import pytest\n\ndef test_a():\n    pass\n\n@pytest.mark.slow\ndef test_slow():\n"
         "    pass\n\nclass TestC:\n    def test_b(self):\n        pass\n")


@pytest.mark.parametrize(("old", "new", "test", "problem"), [
    ("x = 1\n", "x = 2\n", "tests/test_m.py::test_a", None),
    ("x = 1\n", "x = 2\n", "tests/test_m.py::TestC::test_b", None),
    ("x = 1\n", "x = 2\n", "tests/test_m.py::test_a[p-1]", None),
    ("x = 3\n", "x = 2\n", "tests/test_m.py::test_a", "occurs 0 times"),
    ("y = 1\n", "y = 2\n", "tests/test_m.py::test_a", "occurs 2 times"),
    ("x = 1\n", "x = 1\n", "tests/test_m.py::test_a", "the new text is the old one"),
    ("x = 1\n", "x = 2\n", "tests/test_m.py::test_gone", "no test test_gone"),
    ("x = 1\n", "x = 2\n", "tests/test_other.py::test_a", "test_other.py not found"),
    ("x = 1\n", "x = 2\n", "tests/test_m.py::test_slow", "marked slow"),
])
def test_the_table_check_names_what_does_not_fit(tmp_path, old, new, test, problem):
    root = _tree(tmp_path, "x = 1\ny = 1\ny = 1\n", TESTS)
    found = mc.table_problems(root, [mc.Mutation("m1", "pkg/m.py", old, new, "", (test,))])
    if problem is None:
        assert found == []
    else:
        assert len(found) == 1 and problem in found[0] and found[0].startswith("m1:"), found


def test_a_module_marked_slow_has_no_default_test(tmp_path):
    root = _tree(tmp_path, "x = 1\n", "import pytest\n\npytestmark = pytest.mark.slow\n\n"
                 "def test_a():\n    pass\n")
    found = mc.table_problems(root, [mc.Mutation("m1", "pkg/m.py", "x = 1", "x = 2", "",
                                                 ("tests/test_m.py::test_a",))])
    assert len(found) == 1 and "marked slow" in found[0]


def test_apply_writes_only_a_copy_and_needs_the_text_once(tmp_path):
    m = mc.MUTATIONS[0]
    with pytest.raises(mc.MutationError, match="real tree"):
        mc.apply(m, mc.ROOT)
    target = tmp_path / m.file
    target.parent.mkdir(parents=True)
    target.write_text(f"a\n{m.old}b\n")
    mc.apply(m, tmp_path)
    assert target.read_text() == f"a\n{m.new}b\n"
    with pytest.raises(mc.MutationError, match=f"mutation {m.id}: the old text occurs 0"):
        mc.apply(m, tmp_path)


def test_the_scratch_copy_holds_the_tree_and_is_removed_also_on_an_error():
    with pytest.raises(KeyboardInterrupt), mc.scratch_copy() as copy:
        kept = copy
        assert (copy / "tests" / "mutation_check.py").read_text() == \
            (mc.ROOT / "tests" / "mutation_check.py").read_text()
        assert (copy / "src" / "zpm_models" / "cmg.py").is_file()
        assert not (copy / ".venv").exists() and not (copy / ".git").exists()
        raise KeyboardInterrupt
    assert not kept.exists() and not kept.parent.exists()


def _results() -> dict:
    assert RESULTS.is_file(), f"run {mc.COMMAND}"
    return json.loads(RESULTS.read_text())


def test_the_recorded_run_is_of_this_table_and_caught_everything():
    data = _results()
    assert data["command"] == mc.COMMAND and data["baseline"] is True
    rows = {r["id"]: r for r in data["mutations"]}
    assert list(rows) == [m.id for m in mc.MUTATIONS], f"table changed: run {mc.COMMAND}"
    for m in mc.MUTATIONS:
        r = rows[m.id]
        assert (r["file"], r["expected"]) == (m.file, list(m.tests)), \
            f"{m.id} changed since the recorded run: run {mc.COMMAND}"
        assert r["caught"] and r["caught_by"], f"{m.id} was not caught"
        assert set(r["caught_by"]) <= {t.split("[")[0] for t in m.tests}


def test_testing_md_prints_the_recorded_run_with_its_command_beside_it():
    text = DOC.read_text()
    table = mc.markdown(_results())
    assert table in text, f"docs/testing.md: paste the table {mc.COMMAND} prints"
    blocks = re.split(r"\n\s*\n", text)
    k = next(i for i, b in enumerate(blocks) if mc.MARKDOWN_HEADER in b)
    near = " ".join(blocks[max(0, k - 2):k + 2])
    assert f"`{mc.COMMAND}`" in near


@pytest.mark.slow
def test_every_mutation_is_caught_by_its_tests(tmp_path, capsys):
    """The check itself: baseline, then each mutation in its own copy (about 8 min)."""
    out = tmp_path / "mutations.json"
    code = mc.main(["--json", str(out)])
    printed = capsys.readouterr().out
    assert code == 0, printed
    data = json.loads(out.read_text())
    assert [r["id"] for r in data["mutations"]] == [m.id for m in mc.MUTATIONS]
    assert all(r["caught"] for r in data["mutations"]), printed
