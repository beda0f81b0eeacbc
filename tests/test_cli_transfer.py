"""``sklearn-mls train SOURCE --target TARGET`` and ``evaluate ... --target``.

Source objects come from the simulated Lynx scanner, target objects from the
simulated HDL-64E; the target brings a class the source lacks (``other``),
so the model must predict the union of both label sets.
"""

import numpy as np
import pytest

from sklearn_mls import _persist
from sklearn_mls._cli import main
from sklearn_mls.datasets import make_street_objects, make_street_scene, write_las

SOURCE = ["car", "tree", "pole"]
TARGET = ["car", "tree", "pole", "other"]


def _write(folder, X, y):
    for i, (seg, label) in enumerate(zip(X, y)):
        (folder / label).mkdir(parents=True, exist_ok=True)
        np.savetxt(folder / label / f"{label}{i}.xyz", seg[:, :3], fmt="%.4f")


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    root = tmp_path_factory.mktemp("transfer")
    Xs, ys = make_street_objects(8, classes=SOURCE, sensor="lynx", random_state=0)
    Xt, yt = make_street_objects(3, classes=TARGET, sensor="hdl64e", random_state=1)
    Xu, _ = make_street_objects(3, classes=SOURCE, sensor="hdl64e", random_state=2)
    _write(root / "source", Xs, ys)
    _write(root / "target", Xt, yt)
    (root / "unlabelled").mkdir()
    for i, seg in enumerate(Xu):
        np.savetxt(root / "unlabelled" / f"u{i}.xyz", seg[:, :3], fmt="%.4f")
    return root


def test_train_target_auto_records_the_choice(folders, tmp_path, capsys):
    out = tmp_path / "transfer.mls"
    args = ["train", str(folders / "source"), "--target", str(folders / "target")]
    assert main([*args, "-o", str(out), "-q"]) == 0
    assert "transfer (" in capsys.readouterr().out
    model, header = _persist.load_model(out)
    meta = header["metadata"]
    candidates = meta["transfer_candidates"]
    assert any(c.startswith("target_only") for c in candidates)
    assert any(c.startswith("pooled") for c in candidates)
    # the candidate the others must clearly beat is marked, and so are those
    # the choice could not fall on
    assert sum(c.endswith("(reference)") for c in candidates) == 1
    chosen = meta["transfer_method"]
    assert not any(
        c.startswith(chosen + ":") and c.endswith("(not eligible)") for c in candidates
    )
    assert meta["transfer_method"].split()[0] == model[-1].best_method_
    # the union of the label sets: "other" only the target has
    assert sorted(model[-1].classes_) == sorted(TARGET)
    X, y = make_street_objects(2, classes=TARGET, sensor="hdl64e", random_state=9)
    assert set(model.predict(X)) <= set(TARGET)
    # info shows the method and the candidates
    assert main(["info", str(out)]) == 0
    shown = capsys.readouterr().out
    assert "transfer_method" in shown and "transfer_candidates" in shown


def test_train_target_with_unlabelled_self_training(folders, tmp_path):
    out = tmp_path / "self.mls"
    args = [
        "train",
        str(folders / "source"),
        "--target",
        str(folders / "target"),
        "--unlabelled",
        str(folders / "unlabelled"),
        "--method",
        "self-training",
        "-o",
        str(out),
        "-q",
    ]
    assert main(args) == 0
    model, header = _persist.load_model(out)
    assert model[-1].best_method_ == "self_training"
    assert model[-1].n_unlabeled_samples_ == 9
    assert header["metadata"]["unlabelled"] == str(folders / "unlabelled")


def test_train_unlabelled_scan_is_segmented(folders, tmp_path):
    scene = make_street_scene(length=20.0, random_state=3)
    scan = tmp_path / "scene.laz"
    write_las(scan, scene.points)
    out = tmp_path / "scan.mls"
    args = ["train", str(folders / "source"), "--target", str(folders / "target")]
    args += ["--unlabelled", str(scan), "--method", "pooled", "-o", str(out), "-q"]
    assert main(args) == 0
    model, _ = _persist.load_model(out)
    assert model[-1].best_method_ == "pooled"
    assert model[-1].n_unlabeled_samples_ >= 3


@pytest.mark.parametrize(
    "extra, match",
    [
        (["--method", "pooled"], "need --target"),
        (["--unlabelled", "x"], "need --target"),
        (["--target", "{root}/missing"], "no such file or folder"),
        (["--target", "{root}/target", "-o", "{root}/target/m.mls"], "input"),
        # options the transfer model does not use (they were ignored)
        (["--target", "{root}/target", "--classifier", "et"], "--classifier: not used"),
        (["--target", "{root}/target", "--no-open-set"], "--no-open-set: not used"),
        (
            [
                "--target",
                "{root}/target",
                "--classifier",
                "two-step",
                "--groups",
                "a=car,tree",
            ],
            "--classifier --groups: not used",
        ),
        (["--target", "{root}/target", "--method", "self-training"], "--unlabelled"),
        (["--groups", "a=car,tree"], "--groups: for --classifier two-step only"),
    ],  # fmt: skip
)
def test_train_transfer_refusals(folders, tmp_path, capsys, extra, match):
    extra = [e.format(root=folders) for e in extra]
    args = ["train", str(folders / "source")]
    if "-o" not in extra:
        extra = [*extra, "-o", str(tmp_path / "m.mls")]
    assert main([*args, *extra, "-q"]) == 2
    assert match in capsys.readouterr().err
    assert not (tmp_path / "m.mls").exists()


def test_evaluate_source_target_scores_the_target_only(folders, capsys):
    args = ["evaluate", str(folders / "source"), "--target", str(folders / "target")]
    assert main([*args, "--method", "pooled", "--n-splits", "3", "-q"]) == 0
    out = capsys.readouterr().out
    assert "transfer method pooled" in out and "3 target folds" in out
    # the per-class table is the target's: "other" (target only) is scored
    assert "other" in out
    both = [*args, "--source", str(folders / "source")]
    assert main(both) == 2
    assert "not both" in capsys.readouterr().err


def test_transfer_voxnet_features_take_epochs_and_device():
    """--epochs and --device reach VoxNet in a transfer model too (it always
    trained 8 epochs on the CPU)."""
    from sklearn_mls.pipeline import make_transfer_classifier

    model = make_transfer_classifier("pooled", "voxnet", epochs=3)
    net = next(s for _, s in model.steps if hasattr(s, "max_epochs"))
    assert net.max_epochs == 3
    import torch

    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match="no CUDA"):
            make_transfer_classifier("pooled", "voxnet", device="cuda:7")


def test_evaluate_scores_the_model_train_fits_and_shows_every_prediction(
    folders, capsys
):
    """evaluate --method tradaboost cross-validates what train fits (200
    rounds, not 50); --n-estimators and --method need a transfer run; the
    confusion matrix has a row and a column for every predicted label."""
    args = ["evaluate", str(folders / "source"), "--target", str(folders / "target")]
    assert main([*args, "--method", "tradaboost", "--n-splits", "2", "-q",
                 "--features", "shape"]) == 0  # fmt: skip
    out = capsys.readouterr().out
    assert "multiclass TrAdaBoost (200 rounds)" in out
    assert main([*args, "--method", "pooled", "--n-estimators", "5", "-q"]) == 2
    assert "--n-estimators: for --method tradaboost only" in capsys.readouterr().err
    plain = ["evaluate", str(folders / "target"), "--n-estimators", "5", "-q"]
    assert main(plain) == 2
    assert "for a transfer evaluation only" in capsys.readouterr().err


def test_evaluate_transfer_groups_a_target_copy_of_a_source_segment(
    folders, tmp_path, capsys
):
    import shutil

    target = tmp_path / "target"
    shutil.copytree(folders / "target", target)
    src = next((folders / "source" / "car").glob("*.xyz"))
    shutil.copy(src, target / "car" / "copied_from_source.xyz")
    args = ["evaluate", str(folders / "source"), "--target", str(target)]
    argv = [*args, "--method", "pooled", "--n-splits", "3", "--features", "shape"]
    assert main(argv) == 0
    out, err = capsys.readouterr()
    assert "identical segments are never on both sides of a fold" in out + err
    assert "(identical segments grouped: 1 extra copies)" in out
