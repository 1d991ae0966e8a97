"""zpm_models.atomic: a write that fails leaves the old file and no temporary file; a write
that succeeds replaces the file with the umask's permissions."""

import os
import stat

import numpy as np
import pytest

from zpm_models.atomic import atomic_path, atomic_write_bytes, atomic_write_text


def _mode(p):
    return stat.S_IMODE(p.stat().st_mode)


@pytest.mark.parametrize("error", [RuntimeError("disk full"), KeyboardInterrupt()])
def test_a_write_that_fails_midway_keeps_the_old_file_and_leaves_no_temporary(tmp_path, error):
    target = tmp_path / "table.csv"
    atomic_write_text(target, "old\n")
    with pytest.raises(type(error)), atomic_path(target) as tmp:
        tmp.write_text("new, half writ")
        raise error
    assert target.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["table.csv"]


@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_the_new_file_gets_the_permissions_of_the_umask(tmp_path, umask):
    old = os.umask(umask)
    try:
        p = atomic_write_bytes(tmp_path / "a.bin", b"\x00\x01")
        with atomic_path(tmp_path / "b.csv") as tmp:
            np.savetxt(tmp, np.eye(2))
        plain = tmp_path / "plain"
        plain.write_text("x")  # what open() gives, the reference
    finally:
        os.umask(old)
    assert _mode(p) == _mode(tmp_path / "b.csv") == _mode(plain) == 0o666 & ~umask
    assert p.read_bytes() == b"\x00\x01"
    assert np.array_equal(np.loadtxt(tmp_path / "b.csv"), np.eye(2))


def test_a_successful_write_replaces_the_file_and_leaves_only_it(tmp_path):
    target = tmp_path / "m.json"
    atomic_write_text(target, "1")
    atomic_write_text(target, "2")
    assert target.read_text() == "2"
    assert [p.name for p in tmp_path.iterdir()] == ["m.json"]


def test_a_missing_folder_is_an_error_naming_it(tmp_path):
    with pytest.raises(FileNotFoundError, match="nowhere"):
        atomic_write_text(tmp_path / "nowhere" / "x.txt", "x")
