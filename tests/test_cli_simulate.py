"""``sklearn-mls simulate`` writes scans and object folders the other commands read."""

import numpy as np
import pytest

from sklearn_mls._cli import main
from sklearn_mls.datasets import load_object_folder, read_las


def test_simulate_scene_writes_classified_las(tmp_path, capsys):
    out = tmp_path / "street.laz"
    assert main(["simulate", "scene", "-o", str(out), "--length", "15", "-q"]) == 0
    scan = read_las(out, attributes=["classification", "segment_id"])
    codes = scan.attributes["classification"]
    seg = scan.attributes["segment_id"]
    assert len(scan.points) > 10_000
    assert (codes == 2).any() or (codes == 11).any(), "ground/road classes missing"
    assert (seg >= 0).any() and (seg == -1).any()
    assert "points" in capsys.readouterr().out
    # the pulses' intensity and time are written too (they were all 0)
    pulses = read_las(out, attributes=["intensity", "gps_time"]).attributes
    assert pulses["intensity"].min() > 0 and np.ptp(pulses["gps_time"]) > 0


def test_simulate_objects_folder_is_loadable(tmp_path):
    out = tmp_path / "objects"
    args = ["simulate", "objects", "-o", str(out), "--n-per-class", "2"]
    args += ["--classes", "car,pole", "--format", "npy", "-q"]
    assert main(args) == 0
    X, y = load_object_folder(out, return_X_y=True)
    assert len(X) == 4 and sorted(np.unique(y)) == ["car", "pole"]


@pytest.mark.parametrize(
    "args, match",
    [
        (["scene", "-o", "x.txt"], "las or .laz"),
        (["objects", "-o", "o", "--classes", "unicorn"], "unicorn"),
        (["objects", "-o", "o", "--n-per-class", "0"], "at least 1"),
        (
            ["objects", "-o", "o", "--classes", "car", "--n-other", "3"],
            "--n-other: the classes (car) have no 'other'",
        ),
        (
            ["objects", "-o", "o", "--classes", "car,other", "--no-clutter"],
            "without --no-clutter",
        ),
    ],  # fmt: skip
)
def test_simulate_user_errors(tmp_path, capsys, monkeypatch, args, match):
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", *args, "-q"]) == 2
    assert match in capsys.readouterr().err


def test_options_of_the_other_mode_are_refused(tmp_path, capsys):
    # a scene has no classes or per-class counts; objects have no length:
    # such options would be ignored, so they are refused by name
    scene = ["simulate", "scene", "-o", str(tmp_path / "s.laz"), "--length", "5"]
    assert main([*scene, "--classes", "bogus", "--n-per-class", "3"]) == 2
    assert "--n-per-class --classes: for 'simulate objects' only" in (
        capsys.readouterr().err
    )
    objects = ["simulate", "objects", "-o", str(tmp_path / "o"), "--length", "5"]
    assert main(objects) == 2
    assert "--length: for 'simulate scene' only" in capsys.readouterr().err
    assert not (tmp_path / "s.laz").exists() and not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "argv, option",
    [
        (
            ["predict", "x.las", "--model", "m", "-o", "y.las", "--bucket-size", "0"],
            "--bucket-size",
        ),
        (
            ["predict", "x.las", "--model", "m", "-o", "y.las", "--bucket-size", "nan"],
            "--bucket-size",
        ),
        (
            ["train", "x", "-o", "y", "--features", "voxnet", "--epochs", "0"],
            "--epochs",
        ),
        (
            ["predict", "x.las", "--model", "m", "-o", "y.las", "--scheduler", " "],
            "--scheduler",
        ),
    ],
)
def test_bad_numbers_are_argument_errors(argv, option, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert f"argument {option}: must be" in err or f"argument {option}: needs" in err


def test_scene_object_count_without_pandas(tmp_path, capsys, monkeypatch):
    import sys

    argv = ["simulate", "scene", "--length", "12", "--random-state", "1"]
    assert main([*argv, "-o", str(tmp_path / "a.las")]) == 0
    with_pandas = capsys.readouterr().out.strip().splitlines()[-1]
    monkeypatch.setitem(sys.modules, "pandas", None)  # import pandas fails
    assert main([*argv, "-o", str(tmp_path / "b.las")]) == 0
    without = capsys.readouterr().out.strip().splitlines()[-1]
    assert without.replace("b.las", "a.las") == with_pandas
