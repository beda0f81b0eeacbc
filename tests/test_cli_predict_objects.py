"""``sklearn-mls predict`` on a folder of object files, and its open-set rules.

Objects from the simulator are written one per file in class sub-folders; a
model trained on them predicts the folder into ``file,class,probability,rule``
rows, with ``--min-probability`` sending unsure objects to ``unknown``.
"""

import csv

import numpy as np
import pytest

from sklearn_mls._cli import main
from sklearn_mls.datasets import make_street_objects

CLASSES = ["car", "tree", "pole"]


@pytest.fixture(scope="module")
def objects(tmp_path_factory):
    root = tmp_path_factory.mktemp("objects")
    X, y = make_street_objects(6, classes=CLASSES, sensor="lynx", random_state=0)
    folder = root / "objects"
    for i, (seg, label) in enumerate(zip(X, y)):
        (folder / label).mkdir(parents=True, exist_ok=True)
        np.savetxt(folder / label / f"{label}{i}.xyz", seg[:, :3], fmt="%.4f")
    model = root / "model.mls"
    args = ["train", str(folder), "-o", str(model), "--features", "shape", "-q"]
    assert main(args) == 0
    return folder, model


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_predict_folder_writes_one_row_per_file(objects, tmp_path):
    folder, model = objects
    out = tmp_path / "predictions.csv"
    assert main(["predict", str(folder), "--model", str(model), "-o", str(out)]) == 0
    rows = _rows(out)
    files = sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*.xyz"))
    assert sorted(r["file"] for r in rows) == files
    assert list(rows[0]) == ["file", "class", "probability", "rule"]
    # training objects are recognised; the folder name is their class
    right = [r["class"] == r["file"].split("/")[0] for r in rows]
    assert np.mean(right) >= 0.9
    assert all(0 <= float(r["probability"]) <= 1 for r in rows)
    assert {r["rule"] for r in rows} == {"classifier"}


def test_min_probability_sends_unsure_objects_to_unknown(objects, tmp_path):
    folder, model = objects
    out = tmp_path / "p.csv"
    args = ["predict", str(folder), "--model", str(model), "-o", str(out), "-q"]
    assert main(args) == 0
    plain = {r["file"]: r for r in _rows(out)}
    assert main([*args, "--min-probability", "0.95"]) == 0
    strict = _rows(out)
    assert any(r["class"] == "unknown" for r in strict)
    for r in strict:
        before = plain[r["file"]]
        assert r["probability"] == before["probability"]
        if float(r["probability"]) < 0.95:
            assert (r["class"], r["rule"]) == ("unknown", "min_probability")
        else:
            assert (r["class"], r["rule"]) == (before["class"], "classifier")


@pytest.mark.parametrize(
    "extra, match",
    [
        (["-o", "{tmp}/p.las"], "gives a .csv"),
        (["-o", "{folder}/car/p.csv"], "inside the input"),
        (["-o", "{tmp}/p.csv", "--min-probability", "1.5"], "--min-probability"),
        (["-o", "{tmp}/p.csv", "--csv", "{tmp}/x.csv"], "--csv: for a scan INPUT"),
        (["-o", "{tmp}/p.csv", "--stream", "on"], "--stream: for a scan INPUT"),
        (
            [
                "-o",
                "{tmp}/p.csv",
                "--scheduler",
                "tcp://1.2.3.4:1",
                "--preset",
                "mobile",
            ],
            "--preset --scheduler: for a scan INPUT",
        ),
    ],
)
def test_predict_folder_refusals(objects, tmp_path, capsys, extra, match):
    folder, model = objects
    extra = [e.format(tmp=tmp_path, folder=folder) for e in extra]
    before = sorted(p.name for p in folder.rglob("*"))
    assert main(["predict", str(folder), "--model", str(model), *extra]) == 2
    assert match in capsys.readouterr().err
    assert sorted(p.name for p in folder.rglob("*")) == before


def test_predict_empty_folder_is_an_error(objects, tmp_path, capsys):
    _, model = objects
    empty = tmp_path / "empty"
    empty.mkdir()
    out = tmp_path / "p.csv"
    assert main(["predict", str(empty), "--model", str(model), "-o", str(out)]) == 2
    assert "no object files" in capsys.readouterr().err
    assert not out.exists()


def test_predict_folder_of_links_names_the_links(objects, tmp_path):
    # a test split made of links to files kept elsewhere: each row names
    # the link as it lies in the folder, not the file it points to
    folder, model = objects
    split = tmp_path / "split"
    files = sorted(folder.rglob("*.xyz"))[::2]
    for f in files:
        (split / f.parent.name).mkdir(parents=True, exist_ok=True)
        (split / f.parent.name / f.name).symlink_to(f)
    out = tmp_path / "p.csv"
    assert main(["predict", str(split), "--model", str(model), "-o", str(out)]) == 0
    names = sorted(r["file"] for r in _rows(out))
    assert names == sorted(f"{f.parent.name}/{f.name}" for f in files)
    assert all(p.is_symlink() for p in split.rglob("*.xyz"))


def test_predict_folder_keeps_file_names_that_are_not_utf8(objects, tmp_path):
    # a name made of bytes that are not UTF-8 (a Latin-1 "é") is written
    # back byte for byte, not a crash
    import os

    folder, model = objects
    split = tmp_path / "latin1"
    (split / "car").mkdir(parents=True)
    src = next((folder / "car").glob("*.xyz"))
    name = os.fsencode(split / "car") + b"/caf\xe9.xyz"
    with open(name, "wb") as fh:
        fh.write(src.read_bytes())
    out = tmp_path / "p.csv"
    assert main(["predict", str(split), "--model", str(model), "-o", str(out)]) == 0
    assert b"car/caf\xe9.xyz," in out.read_bytes()
