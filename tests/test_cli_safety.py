"""The command line loses no data: inputs and earlier outputs survive everything.

Every output is checked against every input before any work (exit 2, a
one-line message, nothing written); outputs are written to temporaries and
moved into place together, so an error, a full disk (``ENOSPC`` injected) or
``kill -9`` in the middle of a write leaves earlier outputs byte-identical,
and the next run removes what a killed run left behind.
"""

import errno
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from sklearn_mls._cli import main
from sklearn_mls.datasets import (
    make_street_objects,
    make_street_scene,
    read_las,
    write_las,
)

ROOT = Path(__file__).parents[1]
CLASSES = ["car", "tree", "pole"]
PREDICT_FAST = ["--features", "shape"]


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    root = tmp_path_factory.mktemp("safety")
    X, y = make_street_objects(4, classes=CLASSES, sensor="lynx", random_state=0)
    folder = root / "objects"
    rows = ["file,label"]
    for i, (seg, label) in enumerate(zip(X, y)):
        (folder / label).mkdir(parents=True, exist_ok=True)
        np.savetxt(folder / label / f"{label}{i}.xyz", seg[:, :3], fmt="%.4f")
        rows.append(f"{label}/{label}{i}.xyz,{label}")
    labels = root / "labels.csv"
    labels.write_text("\n".join(rows) + "\n")
    scene = make_street_scene(length=8.0, random_state=3)
    scan = root / "scene.las"
    write_las(scan, scene.points, classification=scene.labels)
    model = root / "model.skmls"
    argv = ["train", str(folder), "-o", str(model), *PREDICT_FAST, "-q"]
    assert main(argv) == 0
    return {"root": root, "folder": folder, "labels": labels, "scan": scan,
            "model": model}  # fmt: skip


def _snapshot(folder):
    """Every file under ``folder`` (relative path -> bytes)."""
    folder = Path(folder)
    return {
        str(p.relative_to(folder)): p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def _partials(folder):
    return sorted(p.name for p in Path(folder).rglob("*") if ".mls-partial-" in p.name)


def _predict(files, out, *extra):
    argv = ["predict", str(files["scan"]), "--model", str(files["model"])]
    return main(argv + ["-o", str(out), "-q", *extra])


@pytest.fixture
def work(files, tmp_path):
    """A folder with a copy of the scan and of the model, and earlier outputs
    of ``predict`` (``out.las`` and ``out_objects.csv``) that differ from what
    a run with the default options writes."""
    scan, model = tmp_path / "scan.las", tmp_path / "model.skmls"
    scan.write_bytes(files["scan"].read_bytes())
    model.write_bytes(files["model"].read_bytes())
    local = dict(files, scan=scan, model=model, root=tmp_path)
    assert _predict(local, tmp_path / "out.las", "--min-points", "200") == 0
    return local


# ------------------------------------------------------------ refusals
@pytest.mark.parametrize("stream", ["off", "on"])
def test_predict_refuses_every_output_that_is_an_input(work, capsys, stream):
    root, scan, model = work["root"], work["scan"], work["model"]
    hard = root / "hardlink.las"
    os.link(scan, hard)
    before = _snapshot(root)
    base = ["predict", str(scan), "--model", str(model), "-q", "--stream", stream]
    cases = [
        (["-o", str(scan)], "-o"),
        (["-o", str(hard)], "-o"),  # another name of the scan
        (["-o", str(root / "." / "scan.las")], "-o"),
        (["-o", str(root / "new.las"), "--csv", str(scan)], "--csv"),
        (["-o", str(root / "new.las"), "--csv", str(model)], "--csv"),
        (["-o", str(root / "new.las"), "--csv", str(root / "new.las")], "same path"),
    ]
    for extra, what in cases:
        assert main(base + extra) == 2, extra
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and what in err, err
        assert "refusing to overwrite an input" in err or "same path" in err
        assert _snapshot(root) == before  # byte-identical, nothing new


def test_segment_refuses_an_output_that_is_or_holds_the_scan(work, capsys):
    root, scan = work["root"], work["scan"]
    before = _snapshot(root)
    for stream in ("off", "on"):
        for out in (scan, root, root / ".."):
            argv = ["segment", str(scan), "-o", str(out), "-q", "--stream", stream]
            assert main(argv) == 2
            err = capsys.readouterr().err.strip()
            assert len(err.splitlines()) == 1 and "the input SCAN" in err, err
    assert _snapshot(root) == before


def test_segment_never_replaces_a_folder_with_foreign_files(work, capsys):
    root = work["root"]
    out = root / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    before = _snapshot(root)
    assert main(["segment", str(work["scan"]), "-o", str(out), "-q"]) == 2
    assert "notes.txt" in capsys.readouterr().err
    assert _snapshot(root) == before


def test_train_refuses_every_output_that_is_an_input(work, capsys):
    root, folder = work["root"], work["folder"]
    before_root, before_data = _snapshot(root), _snapshot(folder)
    labels = root / "labels.csv"
    labels.write_bytes(work["labels"].read_bytes())
    cases = [
        (["train", str(work["scan"]), "-o", str(work["scan"])], "input DATA"),
        (["train", str(folder), "-o", str(folder / "m.skmls")], "inside the input"),
        (["train", str(folder), "-o", str(folder)], "input DATA"),
        (
            ["train", str(folder), "--labels", str(labels), "-o", str(labels)],
            "input --labels",
        ),
    ]
    for argv, what in cases:
        assert main(argv + PREDICT_FAST + ["-q"]) == 2, argv
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and what in err, err
    assert _snapshot(folder) == before_data
    assert _snapshot(root) == dict(before_root, **{"labels.csv": labels.read_bytes()})


def test_evaluate_refuses_every_output_that_is_an_input(work, capsys):
    root, folder, scan = work["root"], work["folder"], work["scan"]
    before, before_data = _snapshot(root), _snapshot(folder)
    cases = [
        (["evaluate", str(scan), "-o", str(scan)], "input DATA"),
        (["evaluate", str(folder), "-o", str(folder / "r.md")], "inside the input"),
        (
            ["evaluate", str(folder), "--source", str(scan), "-o", str(scan)],
            "input --source",
        ),
        (
            ["evaluate", str(folder), "--labels", str(scan), "-o", str(scan)],
            "input --labels",
        ),
    ]
    for argv, what in cases:
        assert main(argv + PREDICT_FAST + ["-q"]) == 2, argv
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and what in err, err
    assert _snapshot(root) == before and _snapshot(folder) == before_data


def test_simulate_objects_never_replaces_a_folder_with_foreign_files(tmp_path):
    out = tmp_path / "objects"
    argv = ["simulate", "objects", "-o", str(out), "--n-per-class", "1"]
    assert main(argv + ["--classes", "car,tree", "-q"]) == 0
    first = _snapshot(out)
    assert sorted(first) == ["car/car_0000.xyz", "tree/tree_0000.xyz"]
    # an earlier simulate output is replaced whole ...
    assert main(argv + ["--classes", "car", "-q"]) == 0
    assert sorted(_snapshot(out)) == ["car/car_0000.xyz"]
    # ... a folder with anything else is refused
    (out / "car" / "my_scan.las").write_bytes(b"precious")
    before = _snapshot(tmp_path)
    assert main(argv + ["--classes", "car", "-q"]) == 2
    assert _snapshot(tmp_path) == before


def test_file_outputs_never_replace_a_file_of_another_kind(work, capsys):
    """A scan output may replace a scan sklearn-mls wrote (``out.las`` of an
    earlier predict), not another program's (a survey named by mistake);
    a model output only a model file. Exit 2, one line, nothing changed."""
    import laspy

    root = work["root"]
    survey = root / "survey.las"
    las = laspy.LasData(laspy.LasHeader(point_format=6, version="1.4"))
    las.x = las.y = las.z = np.arange(5.0)
    las.header.generating_software = "TerraScan"
    las.write(survey)
    notes = root / "notes.mls"
    notes.write_text("my notes")
    before = _snapshot(root)
    cases = [
        (["predict", str(work["scan"]), "--model", str(work["model"]),
          "-o", str(survey), "-q"], "TerraScan"),
        (["simulate", "scene", "-o", str(survey), "--length", "4", "-q"], "TerraScan"),
        (["train", str(work["folder"]), "-o", str(notes), *PREDICT_FAST, "-q"],
         "not a model file"),
        (["train", str(work["folder"]), "-o", str(survey), *PREDICT_FAST, "-q"],
         "not a model file"),
    ]  # fmt: skip
    for argv, what in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and what in err and "refusing" in err, err
        assert _snapshot(root) == before
    # the package's own earlier outputs are replaced
    assert _predict(work, root / "out.las") == 0
    assert (root / "out.las").read_bytes() != before["out.las"]
    argv = ["train", str(work["folder"]), "-o", str(work["model"]), *PREDICT_FAST]
    assert main(argv + ["-q"]) == 0


# ------------------------------------------------- folders and failures
def test_predict_csv_into_a_missing_folder(work, capsys):
    root = work["root"]
    csv_path = root / "tables" / "deep" / "objects.csv"
    assert _predict(work, root / "new.las", "--csv", str(csv_path)) == 0
    assert (root / "new.las").is_file() and csv_path.read_text().startswith("id,")
    # a folder that cannot be made is refused before any work
    (root / "afile").write_text("x")
    before = _snapshot(root)
    bad = root / "afile" / "objects.csv"
    assert _predict(work, root / "other.las", "--csv", str(bad)) == 2
    err = capsys.readouterr().err
    assert f"--csv {bad}: {root / 'afile'} is a file, not a folder" in err
    assert _snapshot(root) == before and not _partials(root)


@pytest.mark.parametrize("stream", ["off", "on"])
def test_segment_of_an_unreadable_scan_leaves_no_folder(tmp_path, capsys, stream):
    bad = tmp_path / "bad.las"
    bad.write_bytes(b"LASF" + b"\0" * 50)
    out = tmp_path / "new" / "out"
    argv = ["segment", str(bad), "-o", str(out), "-q", "--stream", stream]
    assert main(argv) == 2
    assert capsys.readouterr().err.strip().count("\n") == 0
    assert sorted(os.listdir(tmp_path)) == ["bad.las"]


def _enospc(*args, **kwargs):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


@pytest.mark.parametrize("stream", ["off", "on"])
def test_predict_full_disk_keeps_earlier_outputs(work, capsys, monkeypatch, stream):
    from sklearn_mls._cli import predict

    root = work["root"]
    before = _snapshot(root)
    real_csv = predict.write_objects_csv

    def half_csv(path, *args):
        real_csv(path, *args)  # the LAS and most of the CSV are written ...
        _enospc()  # ... then the disk is full

    monkeypatch.setattr(predict, "write_objects_csv", half_csv)
    assert _predict(work, root / "out.las", "--stream", stream) == 2
    assert "No space left on device" in capsys.readouterr().err
    assert _snapshot(root) == before and not _partials(root)


def test_predict_full_disk_in_the_las_writer(work, capsys, monkeypatch):
    from sklearn_mls.datasets import _las_pieces

    root = work["root"]
    before = _snapshot(root)
    real = _las_pieces.LasPieces.add

    def add(self, piece):  # the streamed output is written in pieces
        real(self, piece)
        if Path(self.plan.path).parent == root:  # the final output's temporary
            _enospc()

    monkeypatch.setattr(_las_pieces.LasPieces, "add", add)
    argv = ["--stream", "on", "--chunk-size", "50000"]
    assert _predict(work, root / "out.las", *argv) == 2
    assert "No space left on device" in capsys.readouterr().err
    assert _snapshot(root) == before and not _partials(root)


def test_train_full_disk_keeps_the_earlier_model(work, capsys, monkeypatch):
    from sklearn_mls import _persist

    root = work["root"]
    before = _snapshot(root)

    def half_save(model, path, **kwargs):
        Path(path).write_bytes(b"half a model")
        _enospc()

    monkeypatch.setattr(_persist, "save_model", half_save)
    argv = ["train", str(work["folder"]), "-o", str(work["model"]), "-q"]
    assert main(argv + PREDICT_FAST) == 2
    assert "No space left on device" in capsys.readouterr().err
    assert _snapshot(root) == before and not _partials(root)


def test_segment_full_disk_keeps_the_earlier_folder(work, capsys, monkeypatch):
    from sklearn_mls._cli import segment

    root, out = work["root"], work["root"] / "seg"
    assert main(["segment", str(work["scan"]), "-o", str(out), "-q"]) == 0
    assert sorted(os.listdir(out)) == ["scan_segmented.las", "segments.npz",
                                       "summary.json"]  # fmt: skip
    before = _snapshot(root)
    monkeypatch.setattr(segment, "_write", _enospc)
    assert main(["segment", str(work["scan"]), "-o", str(out), "-q"]) == 2
    assert "No space left on device" in capsys.readouterr().err
    assert _snapshot(root) == before and not _partials(root)


# ---------------------------------------------------------------- kill -9
_SLOW_WRITER = """
import os, sys, time
from pathlib import Path
from sklearn_mls.datasets import _io
real = _io.LasWriter.write
def write(self, *args, **kwargs):
    real(self, *args, **kwargs)
    if os.environ["MLS_MATCH"] in str(self.path):
        self._writer.close()  # the partial file has its bytes on disk
        Path(os.environ["MLS_MARK"]).touch()
        time.sleep(120)
_io.LasWriter.write = write
from sklearn_mls.datasets import _las_pieces
real_add = _las_pieces.LasPieces.add
def add(self, piece):  # the out-of-core output is written in pieces
    real_add(self, piece)
    if os.environ["MLS_MATCH"] in str(self.plan.path):
        self._fh.flush()
        Path(os.environ["MLS_MARK"]).touch()
        time.sleep(120)
_las_pieces.LasPieces.add = add
from sklearn_mls._cli import main
sys.exit(main(sys.argv[1:]))
"""


def _kill_mid_write(argv, match, tmp_path):
    """Run the CLI in a subprocess and ``kill -9`` it inside the write of the
    LAS/LAZ whose path contains ``match``, after a first chunk is on disk."""
    mark = tmp_path / "writing"
    env = dict(os.environ, MLS_MATCH=match, MLS_MARK=str(mark))
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    proc = subprocess.Popen(
        [sys.executable, "-c", _SLOW_WRITER, *argv],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    try:
        deadline = time.monotonic() + 120
        while not mark.exists():
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "the write never started"
            time.sleep(0.05)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.kill()
        proc.wait()  # reaped: its pid is no longer alive
        proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL


def test_kill_during_predict_keeps_earlier_outputs(work, tmp_path_factory):
    root = work["root"]
    before = _snapshot(root)
    argv = ["predict", str(work["scan"]), "--model", str(work["model"]), "-q"]
    argv += ["-o", str(root / "out.las"), "--stream", "on", "--chunk-size", "50000"]
    _kill_mid_write(argv, ".out.las.mls-partial-", tmp_path_factory.mktemp("mark"))
    # the killed run left its temporaries (a partial LAS, its work folder) ...
    left = [p.name for p in root.iterdir() if ".mls-partial-" in p.name]
    assert len(left) == 2, left
    partial = next(root.glob(".out.las.mls-partial-*.las"))
    assert partial.stat().st_size > 0
    assert next(root.glob(".work.mls-partial-*")).is_dir()
    # ... and no final file was touched, no partial final file exists
    after = {k: v for k, v in _snapshot(root).items() if ".mls-partial-" not in k}
    assert after == before
    # the next run cleans the stale temporaries and writes complete outputs
    assert _predict(work, root / "out.las") == 0
    assert not _partials(root)
    now = _snapshot(root)
    assert sorted(now) == sorted(before) and now["out.las"] != before["out.las"]
    res = read_las(root / "out.las", attributes=["classification", "segment_id"])
    assert len(res.points) == len(read_las(work["scan"]).points)


def test_kill_during_segment_keeps_the_earlier_folder(work, tmp_path_factory):
    root, out = work["root"], work["root"] / "seg"
    argv = ["segment", str(work["scan"]), "-o", str(out), "-q"]
    assert main(argv) == 0
    before = _snapshot(root)
    _kill_mid_write(argv, ".seg.mls-partial-", tmp_path_factory.mktemp("mark"))
    # the killed run's folder is a temporary beside the earlier one
    left = [p for p in root.iterdir() if ".mls-partial-" in p.name]
    assert len(left) == 1 and left[0].name.startswith(".seg.mls-partial-"), left
    assert (left[0] / "segments.npz").is_file()  # written before the scan copy
    after = {k: v for k, v in _snapshot(root).items() if ".mls-partial-" not in k}
    assert after == before
    assert main(argv) == 0
    assert not _partials(root)
    assert _snapshot(root).keys() == before.keys()


# ------------------------------------------------ pipes, devices, odd names
def test_pipes_are_refused_as_inputs_and_never_replaced_as_outputs(work, capsys):
    root = work["root"]
    fifo = root / "pipe"
    os.mkfifo(fifo)
    for argv in (
        ["info", str(fifo)],
        ["predict", str(work["scan"]), "--model", str(fifo), "-o", "x.las"],
        ["segment", str(fifo), "-o", str(root / "seg")],
        ["train", str(fifo), "-o", str(root / "m.skmls")],
    ):
        assert main([*argv, "-q"] if argv[0] != "info" else argv) == 2  # no block
        assert "is not a regular file" in capsys.readouterr().err
    # as an output: refused before the work, the pipe stays a pipe
    assert _predict(work, root / "new.las", "--csv", str(fifo)) == 2
    assert "--csv" in capsys.readouterr().err
    assert fifo.is_fifo() and not (root / "new.las").exists()


def test_the_current_folder_is_no_output_name(work, capsys, monkeypatch):
    here = work["root"] / "here"
    here.mkdir()
    monkeypatch.chdir(here)
    before = _snapshot(work["root"])
    assert main(["segment", str(work["scan"]), "-o", ".", "-q"]) == 2
    assert "name a new folder, not '.'" in capsys.readouterr().err
    assert main(["simulate", "objects", "--n-per-class", "2", "-o", "./", "-q"]) == 2
    assert "not '.'" in capsys.readouterr().err
    assert _snapshot(work["root"]) == before


def test_laz_without_a_codec_is_refused_before_the_work(work, capsys, monkeypatch):
    import importlib.util

    import laspy

    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda n, *a: None if n == "lazrs" else real(n, *a)
    )
    monkeypatch.setattr(laspy.LazBackend, "detect_available", staticmethod(lambda: ()))
    root = work["root"]
    for argv in (
        ["simulate", "scene", "--length", "5", "-o", str(root / "s.laz")],
        ["predict", str(work["scan"]), "--model", str(work["model"]),
         "-o", str(root / "p.laz")],
    ):  # fmt: skip
        assert main([*argv, "-q"]) == 2
        err = capsys.readouterr().err
        assert "needs lazrs: pip install 'sklearn-mls[laz]'" in err
        assert err.count("\n") == 1
    assert not list(root.glob("*.laz"))


def test_write_errors_name_the_option_and_the_users_path(tmp_path):
    from sklearn_mls._cli._files import _output_error
    from sklearn_mls.utils._atomic import partial_name

    out = tmp_path / "m.skmls"
    exc = OSError(errno.EACCES, "Permission denied", str(partial_name(out)))
    assert (
        _output_error(exc, {"-o": out}) == f"cannot write -o {out}: Permission denied"
    )
    exc = OSError(errno.ENOSPC, "No space left on device")
    assert _output_error(exc, {"-o": out}) == (
        f"cannot write -o {out}: No space left on device"
    )


def test_save_model_into_a_temporary_makes_no_second_one(tmp_path, monkeypatch):
    from sklearn.dummy import DummyClassifier

    from sklearn_mls import load_model, save_model
    from sklearn_mls.utils import _atomic

    tmp = _atomic.partial_name(tmp_path / "m.skmls")
    made = []
    real = _atomic.partial_name
    monkeypatch.setattr(_atomic, "partial_name", lambda p: made.append(p) or real(p))
    save_model(DummyClassifier().fit([[0], [1]], [0, 1]), tmp)
    assert made == [] and load_model(tmp)[0].classes_.tolist() == [0, 1]


def test_write_errors_inside_a_folder_output_name_the_folder(tmp_path):
    from sklearn_mls._cli._files import _output_error
    from sklearn_mls.utils._atomic import partial_name

    seg = tmp_path / "seg"
    name = partial_name(seg) / "segment_0001.las"
    exc = OSError(errno.ENOSPC, "No space left on device", str(name))
    assert _output_error(exc, {"-o": seg}) == (
        f"cannot write -o {seg}: No space left on device"
    )


def test_a_closed_pipe_leaves_the_callers_descriptors_alone(work, monkeypatch):
    from sklearn_mls._cli import info

    def closed(args):
        raise BrokenPipeError

    monkeypatch.setattr(info, "run", closed)
    before = os.fstat(1).st_ino, sorted(os.listdir("/proc/self/fd"))
    assert main(["info", str(work["model"])]) == 141
    assert (os.fstat(1).st_ino, sorted(os.listdir("/proc/self/fd"))) == before


def test_a_quiet_segment_run_leaves_no_thread_behind(work, tmp_path):
    import threading

    before = {t.name for t in threading.enumerate()}
    out = tmp_path / "seg"
    assert main(["segment", str(work["scan"]), "-o", str(out), "-q"]) == 0
    assert {t.name for t in threading.enumerate()} <= before
