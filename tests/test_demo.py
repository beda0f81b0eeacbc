"""Tests of ``sklearn-mls demo`` (simulate, default features and classifier, report)."""

import csv
import io

import numpy as np
import pytest
from sklearn.metrics import f1_score

from sklearn_mls._cli import main
from sklearn_mls._cli._demo_impl import DEMO_CLASSES, run_demo, simulate_thesis_classes


def test_simulate_thesis_classes_merges_vehicles():
    X, y = simulate_thesis_classes({"vehicle": 7, "tree": 2}, random_state=0)
    assert len(X) == 9
    assert sorted(set(y)) == ["tree", "vehicle"]
    assert int(np.sum(y == "vehicle")) == 7


def test_run_demo_tiny_end_to_end(tmp_path):
    out = tmp_path / "report.md"
    log = io.StringIO()
    rep = run_demo(n_per_class=3, random_state=0, output=out, stream=log)
    text = log.getvalue()
    # stage lines with timings, in order
    stages = [line for line in text.splitlines() if line.startswith("[")]
    assert [s[:5] for s in stages] == ["[1/4]", "[2/4]", "[3/4]", "[4/4]"]
    assert "SegmentFeatures" in stages[1]
    assert text.count("done in") == 4
    # the per-class report, pooled over 3 folds (n_per_class=3 -> 3 folds)
    pooled = rep.report
    assert pooled.labels.tolist() == list(DEMO_CLASSES)
    assert pooled.support.tolist() == [3] * 5
    assert len(rep.fold_reports) == 3
    _, y_true = simulate_thesis_classes(dict.fromkeys(DEMO_CLASSES, 3), random_state=0)
    assert set(rep.y_pred) <= set(DEMO_CLASSES)
    macro = f1_score(y_true, rep.y_pred, average="macro", labels=list(DEMO_CLASSES))
    weighted = f1_score(y_true, rep.y_pred, average="weighted")
    assert pooled.macro_f1 == pytest.approx(macro)
    assert pooled.weighted_f1 == pytest.approx(weighted)
    for cls in DEMO_CLASSES:
        assert cls in text
    assert f"macro F1 = {pooled.macro_f1:.3f}" in text
    assert f"weighted F1 = {pooled.weighted_f1:.3f}" in text
    # the markdown report file
    md = out.read_text()
    assert md.startswith("# sklearn-mls demo")
    assert "| macro avg" in md and "| weighted avg" in md
    for cls in DEMO_CLASSES:
        assert f"| {cls}" in md
    assert "## Per fold" in md and "## Confusion matrix" in md
    assert f"{pooled.macro_f1:.3f}" in md


def test_cli_errors(tmp_path, capsys):
    assert main(["demo", "--n-per-class", "1"]) == 2
    assert "at least 2" in capsys.readouterr().err
    bad = tmp_path / "missing" / "r.csv"
    assert main(["demo", "--n-per-class", "3", "-o", str(bad)]) == 2
    assert "does not exist" in capsys.readouterr().err
    # an existing folder as -o: refused before any work, the folder kept
    (tmp_path / "keep").mkdir()
    (tmp_path / "keep" / "mine.txt").write_text("mine")
    assert main(["demo", "--n-per-class", "3", "-o", str(tmp_path / "keep")]) == 2
    assert "is a folder" in capsys.readouterr().err
    assert (tmp_path / "keep" / "mine.txt").read_text() == "mine"
    # another program's scan as -o: refused before any work, the scan kept
    import laspy

    survey = tmp_path / "survey.las"
    las = laspy.LasData(laspy.LasHeader(point_format=6, version="1.4"))
    las.x = las.y = las.z = np.arange(3.0)
    las.header.generating_software = "TerraScan"
    las.write(survey)
    before = survey.read_bytes()
    assert main(["demo", "--n-per-class", "3", "-o", str(survey)]) == 2
    assert "TerraScan" in capsys.readouterr().err
    assert survey.read_bytes() == before
    with pytest.raises(SystemExit):  # argparse: exit 2, one line
        main(["demo", "--n-jobs", "0"])
    assert "--n-jobs: must be an integer >= 1, or -1" in capsys.readouterr().err


@pytest.mark.slow
def test_cli_demo_writes_csv(tmp_path, capsys):
    out = tmp_path / "report.csv"
    assert (
        main(["demo", "--n-per-class", "4", "--random-state", "1", "-o", str(out)]) == 0
    )
    stdout = capsys.readouterr().out
    assert "demo finished in" in stdout
    rows = list(csv.reader(out.open()))
    assert rows[0] == ["class", "precision", "recall", "f1", "support", "correct"]
    names = [r[0] for r in rows[1:]]
    assert names[:5] == list(DEMO_CLASSES)
    assert names[5:] == ["macro avg", "weighted avg", "accuracy"]
    f1 = [float(r[3]) for r in rows[1:6]]
    assert float(rows[6][3]) == pytest.approx(np.mean(f1), abs=1e-3)
