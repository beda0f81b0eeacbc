"""End-to-end tests of ``sklearn-mls train / predict / evaluate``.

A small street scene from the simulator is written as LAZ; models are trained
on simulated objects written as files in class sub-folders and on the
labelled scene itself; ``predict`` writes a classified LAZ and the per-object
CSV, which are checked point by point and row by row.
"""

import csv
import shlex
from pathlib import Path

import numpy as np
import pytest

from sklearn_mls import _persist
from sklearn_mls._cli import main
from sklearn_mls.datasets import (
    carried_dimensions,
    linear_unit,
    make_street_objects,
    make_street_scene,
    read_las,
    write_las,
)

DATA = Path(__file__).parents[1].parent / "shared" / "data"
AUTZEN = DATA / "las" / "autzen_trim.laz"
CLASSES = ["car", "tree", "pole", "pedestrian", "traffic_sign"]
# what predict may answer: a trained class, or "unknown" from the open-set rule
ANSWERS = {*CLASSES, "unknown"}


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    root = tmp_path_factory.mktemp("cli")
    X, y = make_street_objects(5, classes=CLASSES, sensor="lynx", random_state=0)
    folder = root / "objects"
    for i, (seg, label) in enumerate(zip(X, y)):
        (folder / label).mkdir(parents=True, exist_ok=True)
        np.savetxt(folder / label / f"{label}{i}.xyz", seg[:, :3], fmt="%.4f")
    scene = make_street_scene(length=20.0, random_state=3)
    scan = root / "scene.laz"
    write_las(scan, scene.points, classification=scene.labels)
    model = root / "shape_rf.skmls"
    assert (
        main(
            [
                "train",
                str(folder),
                "-o",
                str(model),
                "--features",
                "shape",
                "--classifier",
                "rf",
                "-q",
            ]
        )
        == 0
    )
    return {
        "root": root,
        "folder": folder,
        "scan": scan,
        "scene": scene,
        "model": model,
    }


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_train_writes_model_with_metadata(files):
    model, header = _persist.load_model(files["model"])
    assert sorted(header["classes"]) == sorted(CLASSES)
    meta = header["metadata"]
    assert meta["n_segments"] == 25
    assert meta["features"] == "shape" and meta["classifier"] == "rf"
    assert meta["data"] == str(files["folder"])
    assert meta["class_counts"] == dict.fromkeys(sorted(CLASSES), 5)
    # the words main() parsed, whatever the interpreter's own sys.argv holds
    assert meta["command_line"] == shlex.join(
        ["sklearn-mls", "train", str(files["folder"]), "-o", str(files["model"])]
        + ["--features", "shape", "--classifier", "rf", "-q"]
    )
    assert [s for s in header["steps"]][0] == "globalshapefeatures"
    assert hasattr(model, "predict_proba")


def test_predict_scene_end_to_end(files, tmp_path, capsys):
    out = tmp_path / "classified.laz"
    rc = main(
        [
            "predict",
            str(files["scan"]),
            "--model",
            str(files["model"]),
            "-o",
            str(out),
            "-q",
        ]
    )
    assert rc == 0
    assert "objects" in capsys.readouterr().out
    scene = files["scene"]
    res = read_las(out, attributes=["classification", "segment_id"])
    assert len(res.points) == len(scene.points)
    np.testing.assert_allclose(res.points, scene.points, atol=2e-3)
    cls = res.attributes["classification"]
    seg = res.attributes["segment_id"]
    names = res.class_names
    # every point has a class: ground (2), unclassified (1) or a model class
    point_labels = np.array([names[int(c)] for c in cls])
    assert set(point_labels) <= {"ground", "unclassified", *ANSWERS}
    assert np.all(point_labels[seg < 0] != "car")  # objects only inside segments
    assert set(point_labels[seg >= 0]) <= ANSWERS
    # the ground filter finds most of the simulated ground
    assert np.mean(point_labels[scene.ground] == "ground") > 0.9
    # per-object CSV: one row per segment, consistent with the LAS
    rows = _rows(tmp_path / "classified_objects.csv")
    n_seg = int(seg.max()) + 1
    assert n_seg >= 3 and len(rows) == n_seg
    assert list(rows[0]) == [
        "id",
        "class",
        "probability",
        "rule",
        "centroid_x",
        "centroid_y",
        "centroid_z",
        "size_dx",
        "size_dy",
        "size_dz",
        "n_points",
    ]
    for r in rows:
        i = int(r["id"])
        mask = seg == i
        assert int(r["n_points"]) == mask.sum()
        assert r["class"] in ANSWERS
        assert (r["class"] == "unknown") == (r["rule"] != "classifier")
        assert set(point_labels[mask]) == {r["class"]}
        assert 0 < float(r["probability"]) <= 1
        np.testing.assert_allclose(
            [float(r[f"centroid_{a}"]) for a in "xyz"],
            res.points[mask].mean(0),
            atol=0.01,
        )
        np.testing.assert_allclose(
            [float(r[f"size_d{a}"]) for a in "xyz"],
            np.ptp(res.points[mask], 0),
            atol=0.01,
        )
    # most segments of real objects get a plausible class: cars where cars are
    inst = scene.labels
    car_rows = [r for r in rows if np.mean(inst[seg == int(r["id"])] == "car") > 0.8]
    if car_rows:
        assert np.mean([r["class"] == "car" for r in car_rows]) >= 0.5


def test_predict_stream_equals_in_memory(files, tmp_path):
    """``--stream on`` (out of core) writes the same LAS and CSV as the
    in-memory run; 20 m of street fits one ground tile, so even the ground
    filter's single raster and its tiles agree."""
    outs = {}
    for mode in ("on", "off"):
        out = tmp_path / mode / "classified.laz"
        out.parent.mkdir()
        argv = ["predict", str(files["scan"]), "--model", str(files["model"])]
        argv += ["-o", str(out), "-q", "--stream", mode, "--chunk-size", "40000"]
        assert main(argv + ["--bucket-size", "7"]) == 0
        res = read_las(out, attributes=["classification", "segment_id"])
        outs[mode] = (res, (out.parent / "classified_objects.csv").read_text())
        assert not list(out.parent.glob(".sklearn_mls_*"))
    (a, csv_a), (b, csv_b) = outs["on"], outs["off"]
    np.testing.assert_array_equal(a.points, b.points)
    for k in ("classification", "segment_id"):
        np.testing.assert_array_equal(a.attributes[k], b.attributes[k])
    assert a.class_names == b.class_names
    assert csv_a == csv_b and len(csv_a.splitlines()) > 3
    missing = ["predict", str(tmp_path / "nope.laz"), "--model", str(files["model"])]
    assert main(missing + ["-o", str(tmp_path / "x.laz"), "--stream", "on"]) == 2


@pytest.mark.parametrize("stream", ["off", "on"])
def test_predict_and_segment_keep_the_input_las_layout(
    files, tmp_path, las12_format3, las_records, stream, capsys
):
    """LAS 1.2 format 3 in (RGB, GPS time, CRS record): every dimension and
    record survives; format and version too, unless class codes need more."""
    src_path = tmp_path / "in.las"
    las12_format3(src_path, files["scene"].points)
    src = read_las(src_path, attributes="all")
    carried = carried_dimensions(src.header)
    _, rec_in = las_records(src_path)
    argv = ["-q", "--stream", stream, "--chunk-size", "20000"]

    def check(path, names, layout):
        out = read_las(path, attributes="all")
        assert (out.header["version"], out.header["point_format"]) == layout
        np.testing.assert_allclose(out.points, src.points, atol=1e-9)
        for k in names:
            np.testing.assert_array_equal(out.attributes[k], src.attributes[k], k)
        dims = out.header["dimensions"]
        assert len(dims) == len(set(dims)) and "segment_id" in dims
        assert not {"scan_angle", "scan_angle_rank"} <= set(dims)
        assert set(rec_in) <= set(las_records(path)[1])
        return out

    # segment: classes 1/2 fit format 3, which is kept with every dimension
    assert main(["segment", str(src_path), "-o", str(tmp_path / "seg")] + argv) == 0
    check(tmp_path / "seg" / "in_segmented.las", carried, ("1.2", 3))
    # predict: object codes (car 64, ...) need format >= 6: 7 holds the same
    # fields (scan_angle_rank as scan_angle), and a warning says so
    out = tmp_path / "pred.las"
    argv_p = ["predict", str(src_path), "--model", str(files["model"])]
    capsys.readouterr()
    assert main(argv_p + ["-o", str(out)] + argv) == 0
    err = capsys.readouterr().err
    assert "sklearn-mls predict: warning: " in err and "point format 7" in err
    assert "warnings.warn" not in err  # one line, no source excerpt
    res = check(out, [k for k in carried if k != "scan_angle_rank"], ("1.4", 7))
    np.testing.assert_allclose(
        res.attributes["scan_angle"] * 0.006,
        src.attributes["scan_angle_rank"],
        atol=0.003,
    )


def test_train_from_labelled_scan(files, tmp_path):
    model_path = tmp_path / "from_scan.skmls"
    rc = main(
        [
            "train",
            str(files["scan"]),
            "-o",
            str(model_path),
            "--features",
            "shape",
            "--classifier",
            "rf",
            "--n-jobs",
            "1",
            "--random-state",
            "1",
            "-q",
        ]
    )
    assert rc == 0
    header = _persist.read_model_header(model_path)
    meta = header["metadata"]
    assert meta["data_kind"] == "classified scan"
    assert meta["segmentation_preset"] == "mobile"
    scene_classes = set(files["scene"].labels) - {"road", "curb", "sidewalk", "terrain"}
    assert set(header["classes"]) <= scene_classes
    assert meta["n_segments"] == sum(meta["class_counts"].values()) >= 2
    # and predict with it: the training scan comes back largely as labelled
    out = tmp_path / "again.las"
    assert (
        main(
            [
                "predict",
                str(files["scan"]),
                "--model",
                str(model_path),
                "-o",
                str(out),
                "-q",
            ]
        )
        == 0
    )
    res = read_las(out, attributes=["classification", "segment_id"])
    truth = files["scene"].labels
    inside = res.attributes["segment_id"] >= 0
    pred = np.array([res.class_names[int(c)] for c in res.attributes["classification"]])
    assert np.mean(pred[inside] == truth[inside]) > 0.5


def _flat_with_map(files, tmp_path, classes=("car", "tree", "pole")):
    flat = tmp_path / "flat"
    flat.mkdir()
    lines = ["file,label"]
    for path in sorted(files["folder"].rglob("*.xyz")):
        if path.parent.name in classes:
            (flat / path.name).write_bytes(path.read_bytes())
            lines.append(f"{path.name},{path.parent.name}")
    (tmp_path / "map.csv").write_text("\n".join(lines) + "\n")
    return flat, tmp_path / "map.csv"


def test_train_with_label_map_and_two_step(files, tmp_path, capsys):
    flat, labels = _flat_with_map(files, tmp_path)
    model_path = tmp_path / "two.skmls"
    rc = main(
        [
            "train",
            str(flat),
            "--labels",
            str(labels),
            "-o",
            str(model_path),
            "--features",
            "shape",
            "--classifier",
            "two-step",
            "--groups",
            "vertical=pole,tree",
            "-q",
        ]
    )
    assert rc == 0
    model, header = _persist.load_model(model_path)
    assert header["classes"] == ["car", "pole", "tree"]
    assert model.steps[-1][1].estimator_.groups_ == {"vertical": ["pole", "tree"]}
    bad = [
        "train",
        str(flat),
        "--labels",
        str(labels),
        "-o",
        str(model_path),
        "--features",
        "shape",
        "--classifier",
        "two-step",
        "--groups",
        "g=pole,bus",
    ]
    assert main(bad) == 2
    # a group named twice, or with no name: refused, not merged or dropped
    for groups, match in [
        ("a=car,pole;a=tree", "given twice"),
        ("=car,pole;b=tree", "needs a name"),
    ]:
        assert main([*bad[:-1], groups]) == 2
        assert match in capsys.readouterr().err


def test_train_default_trains_and_predicts(files, tmp_path):
    # the defaults: SegmentFeatures -> scaler -> open-set random forest
    model_path = tmp_path / "default.skmls"
    assert main(["train", str(files["folder"]), "-o", str(model_path), "-q"]) == 0
    model, header = _persist.load_model(model_path)
    assert header["steps"] == [
        "segmentfeatures",
        "standardscaler",
        "opensetclassifier",
    ]
    assert type(model[-1].estimator_).__name__ == "RandomForestClassifier"
    meta = header["metadata"]
    assert meta["features"] == "auto" and meta["classifier"] == "auto"
    assert meta["up_axis"] == "z" and meta["unit"] == 1.0
    assert meta["layout"] == "generic"
    X, y = make_street_objects(5, classes=CLASSES, sensor="lynx", random_state=0)
    proba = model.predict_proba(X)
    np.testing.assert_allclose(proba.sum(axis=1), 1.0)
    # the training objects come back as labelled
    assert np.mean(model.predict(X) == y) >= 0.9
    out = tmp_path / "default.laz"
    rc = main(
        [
            "predict",
            str(files["scan"]),
            "--model",
            str(model_path),
            "-o",
            str(out),
            "-q",
        ]
    )
    assert rc == 0
    assert len(read_las(out).points) == len(files["scene"].points)


def _write_lidarnet_like(root, X, y):
    """Objects in the LiDARNet CSV layout: y up, 0.2 m per unit."""
    head = (
        "origin_x,origin_y,origin_z,relative_x,relative_y,relative_z,object,complexity"
    )
    for i, (seg, label) in enumerate(zip(X, y)):
        xyz = seg[:, :3] / 0.2
        file_xyz = np.c_[xyz[:, 0], xyz[:, 2], -xyz[:, 1]]  # z up -> y up
        rows = np.c_[file_xyz + 100.0, file_xyz - file_xyz.mean(0)]
        (root / label).mkdir(parents=True, exist_ok=True)
        with open(root / label / f"{label}{i}.csv", "w") as fh:
            fh.write(head + "\n")
            for r in rows:
                fh.write(",".join(f"{v:.4f}" for v in r) + f",{label},1\n")


def test_train_object_folder_frame_auto_and_forced(tmp_path, capsys):
    X, y = make_street_objects(
        4, classes=["car", "pole", "tree"], sensor="hdl64e", random_state=2
    )
    root = tmp_path / "lidarnet-like"
    _write_lidarnet_like(root, X, y)
    auto = tmp_path / "auto.skmls"
    args = ["train", str(root), "--features", "shape", "--classifier", "rf", "-q"]
    assert main([*args, "-o", str(auto)]) == 0
    model, header = _persist.load_model(auto)
    meta = header["metadata"]
    assert meta["layout"] == "lidarnet"
    assert meta["up_axis"] == "y" and meta["unit"] == 0.2
    # read back as metres, z up: the model labels the original objects
    assert np.mean(model.predict(X) == y) >= 0.9
    forced = tmp_path / "forced.skmls"
    rc = main([*args, "-o", str(forced), "--up-axis", "z", "--unit", "1"])
    assert rc == 0
    meta = _persist.read_model_header(forced)["metadata"]
    assert meta["up_axis"] == "z" and meta["unit"] == 1.0
    # a z-up metre file among the LiDARNet CSVs: no one frame fits, so the
    # automatic frame is refused (naming both files); a given frame is used
    np.savetxt(root / "tree" / "extra.xyz", X[0][:, :3])
    assert main([*args, "-o", str(tmp_path / "mixed.skmls")]) == 2
    err = capsys.readouterr().err
    assert "mixes object-file frames" in err and "extra.xyz" in err
    assert not (tmp_path / "mixed.skmls").exists()
    given = [*args, "-o", str(tmp_path / "given.skmls"), "--up-axis", "z"]
    assert main([*given, "--unit", "1"]) == 0
    assert main([*args, "-o", str(tmp_path / "x.skmls"), "--unit", "inf"]) == 2
    assert "--unit must be a finite number" in capsys.readouterr().err


def test_labels_map_inside_a_lidarnet_folder(tmp_path):
    """--labels MAP.csv kept inside DATA: the frame is detected from the
    files the map lists (the map itself read as 'an ordinary object file'
    mixed the frames and stopped the command)."""
    X, y = make_street_objects(
        3, classes=["car", "pole"], sensor="hdl64e", random_state=2
    )
    root = tmp_path / "flat"
    _write_lidarnet_like(root, X, y)
    rows = ["file,label"] + [f"{p.parent.name}/{p.name},{p.parent.name}"
                             for p in sorted(root.rglob("*.csv"))]  # fmt: skip
    (root / "labels.csv").write_text("\n".join(rows) + "\n")
    np.savetxt(root / "notes.xyz", X[0][:, :3])  # not in the map: not read
    out = tmp_path / "m.mls"
    argv = ["train", str(root), "--labels", str(root / "labels.csv"), "-o", str(out)]
    assert main([*argv, "--features", "shape", "-q"]) == 0
    meta = _persist.read_model_header(out)["metadata"]
    assert meta["layout"] == "lidarnet" and meta["unit"] == 0.2


def test_evaluate_confusion_has_the_unknown_column(tmp_path, capsys):
    """An object the open-set model calls unknown stays in the confusion
    matrix (its row summed to one less than its support)."""
    X, y = make_street_objects(
        8, classes=["car", "pole", "tree"], sensor="hdl64e", random_state=0
    )
    root = tmp_path / "objs"
    for i, (seg, label) in enumerate(zip(X, y)):
        (root / label).mkdir(parents=True, exist_ok=True)
        np.save(root / label / f"{label}{i}.npy", seg[:, :3])
    np.save(root / "car" / "huge.npy", X[0][:, :3] * 30)  # far from everything
    argv = ["evaluate", str(root), "--features", "shape", "--n-splits", "3", "-q"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    matrix = out.split("confusion matrix")[1].splitlines()
    header = next(line for line in matrix if line.startswith("true"))
    assert header.split()[-1] == "unknown"
    car = next(line for line in matrix if line.startswith("car"))
    assert sum(int(v) for v in car.split()[1:]) == 9  # every car, unknown too


@pytest.mark.slow
def test_train_pfh_bag_of_features(files, tmp_path):
    # the thesis' path (PFH + BoF) from a flat folder plus a file,label map
    flat, labels = _flat_with_map(files, tmp_path)
    model_path = tmp_path / "pfh.skmls"
    rc = main(
        [
            "train",
            str(flat),
            "--labels",
            str(labels),
            "-o",
            str(model_path),
            "--features",
            "pfh",
            "--classifier",
            "svm",
            "--n-words",
            "10",
            "-q",
        ]
    )
    assert rc == 0
    model, header = _persist.load_model(model_path)
    assert header["steps"][:2] == ["pfhextractor", "bagoffeaturesencoder"]
    out = tmp_path / "pfh.laz"
    assert (
        main(
            [
                "predict",
                str(files["scan"]),
                "--model",
                str(model_path),
                "-o",
                str(out),
                "-q",
            ]
        )
        == 0
    )
    rows = _rows(tmp_path / "pfh_objects.csv")
    assert rows and {r["class"] for r in rows} <= {"car", "pole", "tree"}


@pytest.mark.slow
def test_train_voxnet_features(files, tmp_path):
    model_path = tmp_path / "voxnet.skmls"
    rc = main(
        ["train", str(files["folder"]), "-o", str(model_path), "--features", "voxnet",
         "--epochs", "1", "-q"]
    )  # fmt: skip
    assert rc == 0
    model, header = _persist.load_model(model_path)
    assert header["steps"][:2] == ["voxelgridtransformer", "voxnetfeaturizer"]
    out = tmp_path / "vox.las"
    assert (
        main(
            [
                "predict",
                str(files["scan"]),
                "--model",
                str(model_path),
                "-o",
                str(out),
                "-q",
            ]
        )
        == 0
    )


def test_evaluate_reports(files, tmp_path, capsys):
    md = tmp_path / "report.md"
    rc = main(
        [
            "evaluate",
            str(files["folder"]),
            "--features",
            "shape",
            "--n-splits",
            "3",
            "-o",
            str(md),
            "-q",
        ]
    )
    assert rc == 0
    out = capsys.readouterr().out
    assert "macro F1" in out and "fold 2" in out and "confusion matrix" in out
    text = md.read_text()
    assert text.startswith("# sklearn-mls evaluate") and "| fold 0 |" in text.replace(
        "  ", " "
    )
    csv_path = tmp_path / "report.csv"
    assert (
        main(
            [
                "evaluate",
                str(files["folder"]),
                "--features",
                "shape",
                "--n-splits",
                "3",
                "-o",
                str(csv_path),
                "-q",
            ]
        )
        == 0
    )
    rows = _rows(csv_path)
    assert {r["class"] for r in rows} >= set(CLASSES)


def test_evaluate_transfer_scores_target_only(files, tmp_path, capsys):
    src = tmp_path / "source"
    X, y = make_street_objects(6, classes=CLASSES, sensor="hdl64e", random_state=5)
    for i, (seg, label) in enumerate(zip(X, y)):
        (src / label).mkdir(parents=True, exist_ok=True)
        np.save(src / label / f"{label}{i}.npy", seg[:, :3])
    csv_path = tmp_path / "transfer.csv"
    rc = main(
        [
            "evaluate",
            str(files["folder"]),
            "--source",
            str(src),
            "--features",
            "shape",
            "--n-splits",
            "5",
            "--method",
            "tradaboost",
            "--n-estimators",
            "10",
            "-o",
            str(csv_path),
            "-q",
        ]
    )
    assert rc == 0
    out = capsys.readouterr().out
    assert "TrAdaBoost" in out and "5 target folds" in out
    rows = {r["class"]: r for r in _rows(csv_path)}
    # only the 25 target samples are scored (5 per class), never the source
    assert [int(rows[c]["support"]) for c in CLASSES] == [5] * 5


def test_scan_options_refused_when_every_input_is_a_folder(files, tmp_path, capsys):
    # a folder of objects is already cut into objects: segmentation options
    # would be ignored, so they are refused (naming them)
    folder = str(files["folder"])
    out = str(tmp_path / "m.skmls")
    assert main(["train", folder, "-o", out, "--max-distance", "0.7", "-q"]) == 2
    assert "--max-distance: for scan input only" in capsys.readouterr().err
    argv = ["evaluate", folder, "--preset", "mobile", "--min-purity", "0.8"]
    assert main(argv) == 2
    assert "--preset --min-purity: for scan input only" in capsys.readouterr().err
    assert not (tmp_path / "m.skmls").exists()


def test_evaluate_labels_map_data_not_the_source(files, tmp_path, capsys):
    # --labels maps DATA's files; the source keeps its folder labels
    flat, labels = _flat_with_map(files, tmp_path)
    src = tmp_path / "source"
    X, y = make_street_objects(
        4, classes=["car", "tree", "pole"], sensor="lynx", random_state=5
    )
    for i, (seg, label) in enumerate(zip(X, y)):
        (src / label).mkdir(parents=True, exist_ok=True)
        np.save(src / label / f"s{i}.npy", seg[:, :3])
    args = ["evaluate", str(flat), "--labels", str(labels), "--source", str(src)]
    opts = ["--features", "shape", "--method", "pooled", "--n-splits", "2"]
    assert main([*args, *opts, "-q"]) == 0
    out = capsys.readouterr().out
    assert "pooled" in out.lower()


def test_user_errors_exit_2(files, tmp_path, capsys, monkeypatch):
    missing = tmp_path / "nope"
    assert main(["train", str(missing), "-o", str(tmp_path / "m")]) == 2
    assert "no such file or folder" in capsys.readouterr().err
    assert (
        main(
            [
                "predict",
                str(files["scan"]),
                "--model",
                str(missing),
                "-o",
                str(tmp_path / "o.las"),
            ]
        )
        == 2
    )
    assert "no such model file" in capsys.readouterr().err
    folder = tmp_path / "models"
    folder.mkdir()
    for cmd in (["info", str(folder)], ["predict", str(files["scan"]), "--model",
                str(folder), "-o", str(tmp_path / "o.las")]):  # fmt: skip
        assert main(cmd) == 2
        err = capsys.readouterr().err.strip()
        assert "is a folder; name a model file" in err and "Errno" not in err
    assert (
        main(
            [
                "predict",
                str(files["scan"]),
                "--model",
                str(files["model"]),
                "-o",
                str(tmp_path / "o.txt"),
            ]
        )
        == 2
    )
    assert ".las or .laz" in capsys.readouterr().err
    bogus = tmp_path / "bogus.skmls"
    bogus.write_bytes(b"not a model")
    assert (
        main(
            [
                "predict",
                str(files["scan"]),
                "--model",
                str(bogus),
                "-o",
                str(tmp_path / "o.las"),
            ]
        )
        == 2
    )
    assert "not an sklearn_mls model file" in capsys.readouterr().err
    # a model file saved with another scikit-learn minor version is refused
    model, _ = _persist.load_model(files["model"])
    real = _persist._versions
    monkeypatch.setattr(_persist, "_versions", lambda: {**real(), "sklearn": "1.2.0"})
    old = tmp_path / "old.skmls"
    _persist.save_model(model, old)
    monkeypatch.setattr(_persist, "_versions", real)
    assert (
        main(
            [
                "predict",
                str(files["scan"]),
                "--model",
                str(old),
                "-o",
                str(tmp_path / "o.las"),
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert "sklearn 1.2.0" in err and "retrain" in err
    # a single class cannot be trained
    one = tmp_path / "one" / "car"
    one.mkdir(parents=True)
    for p in list((files["folder"] / "car").glob("*.xyz"))[:2]:
        (one / p.name).write_bytes(p.read_bytes())
    assert main(["train", str(one.parent), "-o", str(tmp_path / "m"), "-q"]) == 2
    assert "at least 2" in capsys.readouterr().err
    # a scan without object classes
    plain = tmp_path / "plain.las"
    write_las(plain, files["scene"].points[:5000])
    assert main(["train", str(plain), "-o", str(tmp_path / "m"), "-q"]) == 2
    assert "no object classes" in capsys.readouterr().err


def test_predict_model_loaded_beside_the_scan(files, tmp_path, capsys):
    """predict loads the model while it segments the scan: the same outputs
    in memory and streamed, and a model whose header is sound but whose
    estimator is damaged still stops either with exit 2 and no output."""
    base = ["predict", str(files["scan"]), "--model", str(files["model"])]
    outs = {}
    for mode in ("off", "on"):
        out = tmp_path / f"{mode}.laz"
        assert main([*base, "-o", str(out), "--stream", mode]) == 0
        outs[mode] = (out.read_bytes(), (tmp_path / f"{mode}_objects.csv").read_bytes())
    assert outs["off"] == outs["on"]
    err = capsys.readouterr().err
    assert "(in the background)" in err and "model loaded in" in err
    # the same header, the estimator's bytes garbled: caught in the thread
    raw = files["model"].read_bytes()
    start = len(raw) - sum(
        _persist.read_model_header(files["model"])["payload"].values()
    )
    broken = tmp_path / "broken.skmls"
    broken.write_bytes(raw[:start] + bytes(len(raw) - start))
    out = tmp_path / "broken.laz"
    argv = ["predict", str(files["scan"]), "--model", str(broken), "-o", str(out)]
    for mode in ("off", "on"):
        assert main([*argv, "--stream", mode, "-q"]) == 2
        assert "payload is damaged" in capsys.readouterr().err
        assert not out.exists() and not (tmp_path / "broken_objects.csv").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "broken.skmls", "off.laz", "off_objects.csv", "on.laz", "on_objects.csv",
    ]  # fmt: skip


def test_help_documents_exit_codes(capsys):
    for cmd in ("train", "predict", "evaluate"):
        with pytest.raises(SystemExit) as exc:
            main([cmd, "--help"])
        assert exc.value.code == 0
        out = capsys.readouterr().out
        assert "exit codes" in out and "--n-jobs" in out and "trust" in out
        if cmd != "predict":
            assert "--random-state" in out


def test_linear_unit_from_crs():
    feet = (
        'PROJCS["x",GEOGCS["g",UNIT["degree",0.0174]],'
        'UNIT["foot",0.3048,AUTHORITY["EPSG","9002"]]]'
    )
    assert linear_unit(feet) == pytest.approx(0.3048)
    assert linear_unit('GEOGCS["g",UNIT["degree",0.0174]]') == 1.0
    assert linear_unit(None) == 1.0


@pytest.mark.data
@pytest.mark.skipif(not AUTZEN.exists(), reason=f"{AUTZEN} not present")
def test_predict_autzen_airborne_feet(files, tmp_path):
    out = tmp_path / "autzen.laz"
    rc = main(
        ["predict", str(AUTZEN), "--model", str(files["model"]), "-o", str(out), "-q"]
    )
    assert rc == 0
    src = read_las(AUTZEN, attributes=["classification"])
    res = read_las(out, attributes=["classification", "segment_id"])
    assert len(res.points) == len(src.points) == 110_000
    seg = res.attributes["segment_id"]
    assert seg.max() >= 5  # the airborne preset finds objects (trees, buildings)
    names = np.array(
        [res.class_names[int(c)] for c in res.attributes["classification"]]
    )
    assert set(names[seg >= 0]) <= ANSWERS
    # the ground found agrees with the file's ground labels where it says ground
    file_ground = src.attributes["classification"] == 2
    assert np.mean(names[file_ground] == "ground") > 0.8
    rows = _rows(tmp_path / "autzen_objects.csv")
    assert len(rows) == seg.max() + 1
    # centroids in the file's unit (feet), inside the scan's bounds
    c = np.array([[float(r[f"centroid_{a}"]) for a in "xyz"] for r in rows])
    assert np.all(c >= src.points.min(0) - 1) and np.all(c <= src.points.max(0) + 1)


@pytest.mark.data
@pytest.mark.skipif(not AUTZEN.exists(), reason=f"{AUTZEN} not present")
def test_predict_stream_equals_in_memory_on_autzen(files, tmp_path):
    """Feet (unit from the CRS), the airborne preset, one 718 x 1040 raster."""
    res = {}
    for mode in ("on", "off"):
        out = tmp_path / mode / "autzen.laz"
        out.parent.mkdir()
        argv = ["predict", str(AUTZEN), "--model", str(files["model"]), "-o", str(out)]
        assert main(argv + ["-q", "--stream", mode, "--chunk-size", "30000"]) == 0
        las = read_las(out, attributes=["classification", "segment_id"])
        res[mode] = (las, (out.parent / "autzen_objects.csv").read_text())
    for k in ("classification", "segment_id"):
        np.testing.assert_array_equal(
            res["on"][0].attributes[k], res["off"][0].attributes[k]
        )
    assert res["on"][1] == res["off"][1]


def _segment_summary(argv):
    import json

    rc = main(["segment", *argv, "-q"])
    out = Path(argv[argv.index("-o") + 1])
    summary = json.loads((out / "summary.json").read_text())
    assert rc == (0 if summary["segments"] else 1)  # 1: no segment found
    return summary, np.load(out / "segments.npz")


def test_segment_preset_follows_the_density_like_predict(files, tmp_path):
    """``segment --preset auto`` (the default) takes the dense street scene as
    mobile, with the segmenter's former defaults, and a sparse copy of it as
    airborne; ``--preset`` and ``--max-distance`` override the choice."""
    from sklearn_mls._scene import scan_density

    dense, segs = _segment_summary([str(files["scan"]), "-o", str(tmp_path / "d")])
    assert dense["segmentation_preset"] == "mobile"
    seg = dense["segmenter"]
    assert (seg["max_distance"], seg["min_points"], seg["refine"]) == (0.2, 500, True)
    assert seg["max_extent"] == 30.0 and seg["unit"] == 1.0
    argv = [str(files["scan"]), "-o", str(tmp_path / "m"), "--preset", "mobile"]
    same = _segment_summary(argv)[1]
    for key in ("offsets", "point_index"):
        assert np.array_equal(same[key], segs[key])

    xyz = files["scene"].points[::40]
    assert scan_density(xyz) < 50
    sparse = tmp_path / "sparse.las"
    write_las(sparse, xyz)
    info = _segment_summary([str(sparse), "-o", str(tmp_path / "s")])[0]
    assert info["segmentation_preset"] == "airborne"
    assert info["segmenter"]["max_distance"] == 1.5
    assert info["segmenter"]["refine"] is False
    argv = [str(sparse), "-o", str(tmp_path / "s2"), "--max-distance", "0.7"]
    info = _segment_summary(argv)[0]
    assert info["segmentation_preset"] == "airborne"
    assert info["segmenter"]["max_distance"] == 0.7
    assert info["segmenter"]["min_points"] == 30
    argv = [str(sparse), "-o", str(tmp_path / "s3"), "--preset", "mobile"]
    assert _segment_summary(argv)[0]["segmenter"]["min_points"] == 500


@pytest.mark.data
@pytest.mark.skipif(not AUTZEN.exists(), reason=f"{AUTZEN} not present")
def test_segment_reads_the_unit_of_the_crs_in_memory_and_streamed(tmp_path):
    """``segment --unit auto`` (the default) reads feet from the CRS and
    segments autzen with the airborne preset, in memory and out of core
    alike (the streamed run takes the density from the header)."""
    res = {}
    for mode in ("off", "on"):
        argv = [str(AUTZEN), "-o", str(tmp_path / mode), "--stream", mode]
        res[mode] = _segment_summary(argv + ["--chunk-size", "30000"])
    info = res["off"][0]
    assert info["segmentation_preset"] == res["on"][0]["segmentation_preset"]
    assert info["segmentation_preset"] == "airborne"
    assert info["segmenter"]["unit"] == pytest.approx(0.3048)
    assert info["ground_filter"]["unit"] == pytest.approx(0.3048)
    assert info["segments"] >= 5 and info["segments"] == res["on"][0]["segments"]
    np.testing.assert_array_equal(res["off"][1]["offsets"], res["on"][1]["offsets"])
    forced = _segment_summary([str(AUTZEN), "-o", str(tmp_path / "m"), "--unit", "1"])
    assert forced[0]["segmenter"]["unit"] == 1.0


def test_benchmark_summary_from_result_files(tmp_path, monkeypatch):
    # the single benchmark entry point rebuilds its summary from result JSONs
    import importlib.util
    import json

    path = Path(__file__).parents[1] / "benchmarks" / "run_all.py"
    spec = importlib.util.spec_from_file_location("bench_run_all", path)
    run_all = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(run_all)
    results = tmp_path / "results"
    results.mkdir()
    monkeypatch.setattr(run_all, "RESULTS", results)
    monkeypatch.setattr(run_all, "SUMMARY_JSON", results / "summary.json")
    monkeypatch.setattr(run_all, "SUMMARY_MD", tmp_path / "SUMMARY.md")
    pfh = {
        "machine": {"date": "2026-01-01 00:00:00 UTC", "cpu_count": 2},
        "ratios": {"pfh_k6_vs_open3d_normals_plus_fpfh": 4.5},
        "points_per_s": {"ours_pfh_k6": 1e5, "open3d_normals_plus_fpfh_knn30": 2.2e4},
    }
    (results / "pfh_quick.json").write_text(json.dumps(pfh))
    pfh["ratios"]["pfh_k6_vs_open3d_normals_plus_fpfh"] = 3.0
    (results / "pfh.json").write_text(json.dumps(pfh))  # full mode wins
    (results / "mystery.json").write_text(json.dumps({"a": {"speed_ratio": 2.0}}))
    summary = run_all.build_summary(["pfh", "mystery", "absent"])
    assert summary["missing"] == ["absent"]
    rows = {r["topic"]: r for r in summary["rows"]}
    assert rows["pfh"]["verdict"] == "3.00x **misses**"
    assert rows["pfh"]["source"] == "results/pfh.json"
    assert rows["mystery"]["figure"] == "a.speed_ratio"  # generic extraction
    md = (tmp_path / "SUMMARY.md").read_text()
    assert "| PFH (issue 5) |" in md and "2026-01-01" in md and "absent" in md
    assert json.loads((results / "summary.json").read_text())["rows"]


def test_predict_reads_kitti_bin_and_text_scans_like_las(files, tmp_path, capsys):
    """A KITTI ``.bin`` or an XYZ text scan is classified as its LAS copy is:
    the same points give the same classes and the same object CSV."""
    scene = files["scene"]
    # binary fractions: exact in float32, in text and in a LAS of scale 2**-10
    xyz = np.round(scene.points * 1024) / 1024
    bin_path = tmp_path / "frame.bin"
    np.column_stack([xyz, np.zeros(len(xyz))]).astype(np.float32).tofile(bin_path)
    las_path = tmp_path / "frame.las"
    write_las(las_path, xyz, scale=2.0**-10, offset=(0.0, 0.0, 0.0))
    txt_path = tmp_path / "frame.xyz"
    np.savetxt(txt_path, xyz, fmt="%.9g")
    csvs = {}
    for scan in (las_path, bin_path, txt_path):
        out = tmp_path / f"out_{scan.suffix[1:]}.laz"
        args = ["predict", str(scan), "--model", str(files["model"]), "-o", str(out)]
        assert main([*args, "-q"]) == 0
        res = read_las(out, attributes=["classification", "segment_id"])
        assert len(res.points) == len(xyz)
        np.testing.assert_allclose(res.points, xyz, atol=1e-3)
        csvs[scan.suffix] = _rows(tmp_path / f"out_{scan.suffix[1:]}_objects.csv")
    assert len(csvs[".las"]) >= 3
    assert csvs[".bin"] == csvs[".las"] == csvs[".xyz"]
    # the out-of-core path reads LAS/LAZ only: a clear error, no output
    out = tmp_path / "streamed.laz"
    args = ["predict", str(bin_path), "--model", str(files["model"]), "-o", str(out)]
    assert main([*args, "--stream", "on", "-q"]) == 2
    assert "reads LAS/LAZ only" in capsys.readouterr().err
    assert not out.exists()


def test_segment_reads_a_kitti_bin_like_its_las_copy(files, tmp_path, capsys):
    """``segment`` cuts a KITTI ``.bin`` scan as it cuts the same points in a
    LAS file, and writes its classified copy as LAZ."""
    xyz = np.round(files["scene"].points * 1024) / 1024
    bin_path = tmp_path / "frame.bin"
    np.column_stack([xyz, np.zeros(len(xyz))]).astype(np.float32).tofile(bin_path)
    las_path = tmp_path / "frame.las"
    write_las(las_path, xyz, scale=2.0**-10, offset=(0.0, 0.0, 0.0))
    out = {}
    for scan in (las_path, bin_path):
        folder = tmp_path / f"seg_{scan.suffix[1:]}"
        assert main(["segment", str(scan), "-o", str(folder), "-q"]) == 0
        out[scan.suffix] = np.load(folder / "segments.npz")
    for key in ("offsets", "point_index"):
        assert np.array_equal(out[".bin"][key], out[".las"][key])
    np.testing.assert_allclose(
        out[".bin"]["points"][:, :3], out[".las"]["points"][:, :3], atol=1e-9
    )
    copy = read_las(tmp_path / "seg_bin" / "frame_segmented.laz", attributes="all")
    assert len(copy.points) == len(xyz) and "segment_id" in copy.attributes
    # out of core is LAS/LAZ only: refused before any work
    args = ["segment", str(bin_path), "-o", str(tmp_path / "streamed"), "-q"]
    assert main([*args, "--stream", "on"]) == 2
    assert "reads LAS/LAZ only" in capsys.readouterr().err
    assert not (tmp_path / "streamed").exists()
    (tmp_path / "scan.ply").write_text("ply\n")
    assert main(["segment", str(tmp_path / "scan.ply"), "-o", str(tmp_path / "p")]) == 2
    assert "not a scan format" in capsys.readouterr().err


def test_predict_feature_threads_leave_the_final_estimator():
    # without --n-jobs the feature steps run on every core; the classifier
    # (a forest sums its trees' probabilities in completion order) does not
    from sklearn.ensemble import RandomForestClassifier
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    from sklearn_mls import SegmentFeatures
    from sklearn_mls._cli.predict import _feature_threads

    model = make_pipeline(
        SegmentFeatures(), StandardScaler(), RandomForestClassifier(n_jobs=None)
    )
    _feature_threads(model)
    assert model[0].n_jobs == -1
    assert model[-1].n_jobs is None
    given = make_pipeline(SegmentFeatures(n_jobs=1), RandomForestClassifier())
    _feature_threads(given)
    assert given[0].n_jobs == 1
    _feature_threads(RandomForestClassifier())  # not a pipeline: unchanged


def test_evaluate_keeps_identical_objects_in_one_fold(files, tmp_path, capsys):
    # an object saved twice (another name, points in another order) must not
    # be trained on in one copy and tested on in the other
    import shutil

    folder = tmp_path / "objects"
    shutil.copytree(files["folder"], folder)
    src = sorted((folder / "car").iterdir())[0]
    pts = np.loadtxt(src)
    np.savetxt(folder / "car" / "copy_of_first.xyz", pts[::-1], fmt="%.4f")

    def evaluate(data, report):
        argv = ["evaluate", str(data), "--features", "shape", "--n-splits", "3"]
        assert main([*argv, "-o", str(report)]) == 0
        return capsys.readouterr().err, report.read_text()

    err, text = evaluate(folder, tmp_path / "r.md")
    assert "1 segment repeats another one point for point" in err
    assert "identical segments grouped: 1 extra copies" in text
    # the original folder has no copies: plain stratified folds, no message
    err, text = evaluate(files["folder"], tmp_path / "s.md")
    assert "repeat" not in err and "grouped" not in text
