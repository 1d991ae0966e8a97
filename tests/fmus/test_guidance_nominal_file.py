"""The guidance FMU takes its nominal at instantiation (issue 14): ``nominal_file``."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from zpm_models.nominal import FORMAT_VERSION, content_hash, default_nominal_path


def _rewrite(src, dst, edit_meta=None, edit_arrays=None, rehash=True):
    """Copy the nominal file ``src`` to ``dst`` with its metadata/arrays edited."""
    with np.load(src, allow_pickle=False) as f:
        arrays = {k: f[k] for k in f.files}
    meta = json.loads(str(arrays.pop("metadata_json")))
    if edit_arrays:
        edit_arrays(arrays)
    if rehash:
        meta["content_hash"] = content_hash(arrays)
    if edit_meta:
        edit_meta(meta)
    np.savez(dst, metadata_json=np.array(json.dumps(meta)), **arrays)
    return dst


def _init(make_slave, **values):
    g = make_slave("zpm_guidance")
    g.fmu.setupExperiment(startTime=0.0)
    g.fmu.enterInitializationMode()
    for k, x in values.items():
        g.set(k, x)
    g.fmu.exitInitializationMode()
    return g


def test_absolute_nominal_file_is_flown(make_slave, tmp_path):
    # Same content under another name and place: the command is that of the bundled one.
    copy = tmp_path / "copy.npz"
    shutil.copyfile(default_nominal_path(), copy)
    ref = _init(make_slave)
    other = _init(make_slave, nominal_file=str(copy))
    assert other.errors() == []
    h = np.array([4500.0, 0.0, 0.0]) + ref.get("h_cmg_nominal_B")
    for g in (ref, other):
        g.set("h_cmg_B", h)
    np.testing.assert_array_equal(ref.get("u_cmd_B"), other.get("u_cmd_B"))


@pytest.mark.parametrize("case", ["missing", "version", "corrupt", "orbit_rate"])
def test_bad_nominal_file_is_refused_naming_file_and_reason(make_slave, tmp_path, case):
    src = default_nominal_path()
    path = tmp_path / f"{case}.npz"
    values = {}
    if case == "version":
        _rewrite(src, path, edit_meta=lambda m: m.update(version=FORMAT_VERSION + 1))
        reason = "format version"
    elif case == "corrupt":
        def flip(a):
            a["H_O"] = a["H_O"] + 1.0
        _rewrite(src, path, edit_arrays=flip, rehash=False)
        reason = "content hash"
    elif case == "orbit_rate":
        shutil.copyfile(src, path)
        values["orbit_rate"] = 1.2e-3  # another orbit than the nominal's (1.1461e-3)
        reason = "disagrees with orbit_rate = 0.0011461"
    else:
        reason = "not found"
    g = _init(make_slave, nominal_file=str(path), **values)
    msgs = [m for m in g.errors() if "nominal_file" in m]
    assert msgs and str(path) in msgs[0] and reason in msgs[0], g.errors()
    from fmpy.fmi1 import FMICallException
    with pytest.raises(FMICallException):
        g.fmu.doStep(0.0, 1.0)


def test_nominal_file_rewritten_between_runs_is_read_again(make_slave, tmp_path):
    # The guidance keeps the nominal and controller it built for the previews and resets
    # (speed, issue 16); a file rewritten at the same path must still be read again.
    src = default_nominal_path()
    path, edited = tmp_path / "nominal.npz", tmp_path / "edited.npz"
    shutil.copyfile(src, path)

    def shift(a):
        a["H_O"] = a["H_O"] + 1000.0

    _rewrite(src, edited, edit_arrays=shift)

    def command(g):
        assert g.errors() == []
        g.set("h_cmg_B", g.get("h_cmg_nominal_B"))
        return g.get("u_cmd_B")

    g = _init(make_slave, nominal_file=str(path))
    u_before = command(g)
    _rewrite(src, path, edit_arrays=shift)
    g.fmu.reset()
    g.fmu.setupExperiment(startTime=0.0)
    g.fmu.enterInitializationMode()
    g.set("nominal_file", str(path))
    g.fmu.exitInitializationMode()
    u_after = command(g)
    assert not np.array_equal(u_after, u_before)
    np.testing.assert_array_equal(u_after, command(_init(make_slave, nominal_file=str(edited))))
