"""The output folder: whole files or none, the reason of a failed write, readings.json last, one run at
a time (:mod:`etendue.addon.outputs`). The kernel-level faults (a file size limit, signals) are in
tests/test_cli_outputs.py; here the writers fail on purpose."""

import errno
import json

import numpy as np
import pytest

from etendue.addon.outputs import OutputFolder


def _failing_writer(path):
    """Writes half a file, then fails as a full disk does."""
    path.write_bytes(b"half of it")
    raise OSError(errno.ENOSPC, "No space left on device")


def test_a_failed_write_keeps_the_previous_file_and_names_the_reason(tmp_path):
    """The previous version of the file stays whole, no temporary file is left, the error names the
    file and the reason; a file written before the failure stays listed."""
    (tmp_path / "map.exr").write_bytes(b"previous run")
    with OutputFolder(tmp_path) as out:
        out.write_text("first.txt", "kept")
        with pytest.raises(OSError) as caught:
            out.write("map.exr", _failing_writer)
        assert str(caught.value) == f"cannot write {tmp_path / 'map.exr'}: No space left on device"
        assert out.files == ["first.txt"]
    assert (tmp_path / "map.exr").read_bytes() == b"previous run"
    assert sorted(p.name for p in tmp_path.iterdir()) == [".etendue.lock", "first.txt", "map.exr"]


def test_a_writer_error_without_reason_gets_the_operating_systems(tmp_path, monkeypatch):
    """A writer that fails with an empty message (OpenImageIO on a full disk) gets the reason of a probe
    write to its temporary file: here the probe is made to fail as the disk would, with EDQUOT."""
    import builtins

    real_open = builtins.open

    def quota_exceeded(file, mode="r", *args, **kwargs):
        if "a" in mode and ".part" in str(file):
            raise OSError(errno.EDQUOT, "Disk quota exceeded")
        return real_open(file, mode, *args, **kwargs)

    def silent_failure(path):
        path.write_bytes(b"truncated")
        raise OSError("")

    with OutputFolder(tmp_path) as out:
        monkeypatch.setattr(builtins, "open", quota_exceeded)
        with pytest.raises(OSError, match="picture.exr: Disk quota exceeded$"):
            out.write("picture.exr", silent_failure)
        monkeypatch.undo()
    assert not (tmp_path / "picture.exr").exists()


def test_readings_json_names_exactly_this_runs_files_and_the_old_one_goes_first(tmp_path, read_exr):
    """A previous run's readings.json is removed when this run replaces its first file; the new one,
    written last, lists this run's files in order (not the stale file beside them)."""
    (tmp_path / "readings.json").write_text(json.dumps({"files": ["old.exr"]}))
    (tmp_path / "old.exr").write_bytes(b"old")
    with OutputFolder(tmp_path) as out:
        assert (tmp_path / "readings.json").exists()  # nothing replaced yet: still consistent
        out.write_exr("power.exr", {"power": np.arange(6.0).reshape(2, 3)})
        assert not (tmp_path / "readings.json").exists()
        out.write_text("notes.txt", "x")
        out.finish({"observers": []})
    assert json.loads((tmp_path / "readings.json").read_text()) == {"observers": [],
                                                                    "files": ["power.exr", "notes.txt"]}
    assert np.array_equal(read_exr(tmp_path / "power.exr")["power"], np.arange(6.0).reshape(2, 3))


def test_one_run_per_folder_and_a_killed_runs_leftovers_go(tmp_path):
    """While a folder is open a second OutputFolder on it is refused naming the holder's process; once
    closed it opens again and removes temporary files a killed run left, and nothing else."""
    import os

    first = OutputFolder(tmp_path)
    with pytest.raises(OSError, match=f"another Étendue run \\(process {os.getpid()}\\)"):
        OutputFolder(tmp_path)
    first.close()
    (tmp_path / ".demo.exr.4242-0123abcd.part.exr").write_bytes(b"killed mid-write")
    (tmp_path / ".hidden-but-not-ours").write_bytes(b"user file")
    with OutputFolder(tmp_path):
        names = sorted(p.name for p in tmp_path.iterdir())
    assert names == [".etendue.lock", ".hidden-but-not-ours"]


def test_staged_files_are_adopted_whole(tmp_path):
    """A multi-file writer writes into a staging folder; adopted files move into place, the stage goes."""
    with OutputFolder(tmp_path) as out:
        with out.staging() as stage:
            (stage / "table.csv").write_text("a,b\n")
            assert out.adopt(stage / "table.csv") == tmp_path / "table.csv"
        assert out.files == ["table.csv"]
    assert sorted(p.name for p in tmp_path.iterdir()) == [".etendue.lock", "table.csv"]


def test_stale_files_of_this_runs_observers_go_and_nothing_else(tmp_path):
    """A reused folder: an earlier run's plots of observers this run names but did not write (one that
    failed, one not run) are removed before readings.json; the plot this run wrote stays (its new bytes),
    and files not named by this run (another observer's plot, the user's notes) are left alone."""
    for name in ("Fibre_spectrum.png", "Failed_spectrum.png", "NotRun_power.exr", "Other_spectrum.png", "notes.txt"):
        (tmp_path / name).write_bytes(b"earlier run")
    with OutputFolder(tmp_path) as out:
        out.write("Fibre_spectrum.png", lambda p: p.write_bytes(b"this run"))
        removed = out.remove_stale(["Fibre_spectrum.png", "Failed_spectrum.png", "Failed_power.png",
                                    "NotRun_power.exr", "NotRun_spectrum.png"])
        out.finish({"observers": []})
    assert removed == ["Failed_spectrum.png", "NotRun_power.exr"]
    assert sorted(p.name for p in tmp_path.iterdir()) == [".etendue.lock", "Fibre_spectrum.png", "Other_spectrum.png",
                                                          "notes.txt", "readings.json"]
    assert (tmp_path / "Fibre_spectrum.png").read_bytes() == b"this run"
    assert (tmp_path / "Other_spectrum.png").read_bytes() == (tmp_path / "notes.txt").read_bytes() == b"earlier run"
    assert json.loads((tmp_path / "readings.json").read_text())["files"] == ["Fibre_spectrum.png"]
