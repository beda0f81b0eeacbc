"""Safe output files: temporaries beside the final path, moved in when complete."""

import errno
import os
import subprocess
import sys

import pytest

from sklearn_mls.utils._atomic import (
    OutputGroup,
    SameFileError,
    check_outputs,
    partial_name,
    remove_stale_partials,
)


def _dead_pid():
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()  # reaped: no such process any more
    return proc.pid


def test_commit_moves_every_output_into_place(tmp_path):
    (tmp_path / "a.txt").write_text("old a")
    with OutputGroup() as out:
        ta = out.path(tmp_path / "a.txt")
        tb = out.path(tmp_path / "sub" / "b.txt")
        assert ta.parent == tmp_path and ta.name.startswith(".a.txt.mls-partial-")
        assert tb.parent == tmp_path / "sub"  # missing folder created up front
        ta.write_text("new a")
        tb.write_text("new b")
        # nothing is at the final paths before the group ends
        assert (tmp_path / "a.txt").read_text() == "old a"
        assert not (tmp_path / "sub" / "b.txt").exists()
    assert (tmp_path / "a.txt").read_text() == "new a"
    assert (tmp_path / "sub" / "b.txt").read_text() == "new b"
    assert sorted(os.listdir(tmp_path)) == ["a.txt", "sub"]
    assert os.listdir(tmp_path / "sub") == ["b.txt"]


def test_error_keeps_earlier_files_and_removes_temporaries(tmp_path):
    (tmp_path / "a.las").write_bytes(b"earlier")
    with pytest.raises(OSError, match="No space"), OutputGroup() as out:
        out.path(tmp_path / "a.las").write_bytes(b"half")
        out.path(tmp_path / "new" / "deeper" / "b.csv").write_text("x")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    assert (tmp_path / "a.las").read_bytes() == b"earlier"
    # the folders the group made for its outputs are gone again
    assert os.listdir(tmp_path) == ["a.las"]


def test_partial_name_keeps_the_suffix(tmp_path):
    p = partial_name(tmp_path / "scan.laz")
    assert p.suffix == ".laz" and p.parent == tmp_path
    assert p.name.startswith(f".scan.laz.mls-partial-{os.getpid()}-")
    assert partial_name(tmp_path / "scan.laz") != p


def test_folder_output_replaces_an_earlier_folder_whole(tmp_path):
    final = tmp_path / "out"
    final.mkdir()
    (final / "old.txt").write_text("old")
    with OutputGroup() as out:
        tmp = out.path(final, folder=True)
        assert tmp.is_dir()
        (tmp / "new.txt").write_text("new")
        assert (final / "old.txt").exists()
    assert os.listdir(final) == ["new.txt"]
    assert os.listdir(tmp_path) == ["out"]


def test_scratch_folder_is_removed_either_way(tmp_path):
    with OutputGroup() as out:
        work = out.scratch(tmp_path)
        (work / "spill.bin").write_bytes(b"1")
        assert work.name.startswith(".work.mls-partial-")
    assert os.listdir(tmp_path) == []
    with pytest.raises(RuntimeError), OutputGroup() as out:
        out.scratch(tmp_path)
        raise RuntimeError
    assert os.listdir(tmp_path) == []


def test_stale_partials_of_dead_processes_are_removed(tmp_path):
    dead, alive = _dead_pid(), os.getpid()
    stale_file = tmp_path / f".out.las.mls-partial-{dead}-abcd1234.las"
    stale_dir = tmp_path / f".seg.mls-partial-{dead}-00ff"
    live = tmp_path / f".out.las.mls-partial-{alive}-abcd1234.las"
    other = tmp_path / ".hidden"
    stale_file.write_bytes(b"half")
    stale_dir.mkdir()
    (stale_dir / "x").write_text("x")
    live.write_bytes(b"in progress")
    other.write_text("mine")
    removed = remove_stale_partials(tmp_path)
    assert sorted(removed) == sorted([stale_file, stale_dir])
    assert sorted(os.listdir(tmp_path)) == sorted([live.name, ".hidden"])
    # a new group cleans its folder too
    stale_file.write_bytes(b"half")
    with OutputGroup() as out:
        out.path(tmp_path / "out.las").write_bytes(b"whole")
    assert not stale_file.exists() and live.exists()


def test_check_outputs_refuses_inputs(tmp_path):
    scan = tmp_path / "scan.las"
    scan.write_bytes(b"scan")
    data = tmp_path / "data"
    data.mkdir()
    hard = tmp_path / "hard.las"
    os.link(scan, hard)
    soft = tmp_path / "soft.las"
    soft.symlink_to(scan)
    inputs = {"SCAN": scan, "DATA": data}
    check_outputs({"-o": tmp_path / "out.las", "--csv": None}, inputs)
    for out, match in [
        (scan, "is the input SCAN"),
        (tmp_path / "." / "scan.las", "is the input SCAN"),
        (hard, "is the input SCAN"),
        (soft, "is the input SCAN"),
        (data / "model.skmls", "inside the input DATA"),
        (tmp_path, "is a folder holding the input SCAN"),
    ]:
        with pytest.raises(SameFileError, match=match):
            check_outputs({"-o": out}, inputs)
    with pytest.raises(SameFileError, match="-o and --csv are the same path"):
        check_outputs({"-o": tmp_path / "x", "--csv": tmp_path / "x"})
    assert scan.read_bytes() == b"scan"


def test_group_refuses_an_input_before_writing(tmp_path):
    scan = tmp_path / "scan.las"
    scan.write_bytes(b"scan")
    with pytest.raises(SameFileError), OutputGroup({"SCAN": scan}) as out:
        out.path(scan)
    with pytest.raises(SameFileError), OutputGroup() as out:
        out.path(tmp_path / "a")
        out.path(tmp_path / "a")
    assert os.listdir(tmp_path) == ["scan.las"]


def test_a_folder_moved_aside_by_a_killed_run_comes_back(tmp_path):
    dead = _dead_pid()
    # killed between moving the earlier folder aside and moving the new in
    aside = tmp_path / f".seg.mls-aside-{dead}-0a1b2c3d"
    aside.mkdir()
    (aside / "summary.json").write_text("earlier")
    new = tmp_path / f".seg.mls-partial-{dead}-0a1b2c3d"
    new.mkdir()
    assert remove_stale_partials(tmp_path) == [new]
    assert os.listdir(tmp_path) == ["seg"]
    assert (tmp_path / "seg" / "summary.json").read_text() == "earlier"
    # killed after the new folder was in: the earlier one is removed
    aside.mkdir()
    (aside / "summary.json").write_text("earlier")
    assert remove_stale_partials(tmp_path) == [aside]
    assert os.listdir(tmp_path) == ["seg"]
