"""drive-eval on a score dump: protocols, baselines (the oracle from the risk signal), table and plots."""

import json

import numpy as np
import pytest

from drive.cli.evaluate import main as eval_main
from drive.evaluation.dumps import save_scores
from drive.evaluation.protocols import evaluate
from drive.evaluation.report import baseline_scores, load_dump


def played():
    """Four clips: two positives (toa 4 and 5), two negatives; clip 3 is shorter."""
    scores = [np.array([0.1, 0.2, 0.6, 0.8, 0.9, 0.9]), np.array([0.1, 0.1, 0.2, 0.3, 0.7, 0.9, 0.9]),
              np.array([0.2, 0.3, 0.1, 0.2, 0.1, 0.2]), np.array([0.1, 0.4, 0.3, 0.2])]
    risk = [np.array([9, 3, 2, 1, 0, 0.0]), np.array([np.inf, np.inf, 4, 2, 1, 0, 0]),
            np.full(6, np.inf), np.full(4, np.inf)]
    return {"scores": scores, "labels": np.array([1, 1, 0, 0]), "toas": np.array([4, 5, -1, -1]),
            "fps": np.array([2.0, 2.0, 2.0, 2.0]), "video_ids": ["a", "b", "c", "d"],
            "fixations": [np.zeros((len(s), 2)) for s in scores],
            "gt_fixations": [np.ones((len(s), 2)) for s in scores],
            "gt_fixation_mask": [np.ones(len(s), bool) for s in scores], "risk": risk}


def test_dump_round_trip_and_eval_cli(tmp_path, capsys):
    data = played()
    save_scores(tmp_path / "test_scores.npz", data)
    dump = load_dump(tmp_path / "test_scores.npz")
    assert [len(s) for s in dump["scores"]] == [6, 7, 6, 4]
    np.testing.assert_allclose(dump["scores"][1], data["scores"][1], rtol=1e-6)  # stored as float32
    assert eval_main([str(tmp_path / "test_scores.npz"), "--protocols", "corrected", "drive2021",
                      "--out", str(tmp_path / "eval")]) == 0
    results = json.loads((tmp_path / "eval" / "metrics.json").read_text())
    assert set(results) == {"model", "random", "all_positive", "all_negative", "oracle"}
    direct = evaluate(data["scores"], data["labels"], data["toas"], data["fps"], protocol="corrected")
    assert results["model"]["corrected"]["auc_video"] == pytest.approx(direct["auc_video"])
    assert results["model"]["corrected"]["fixation_distance"] == pytest.approx(np.sqrt(2))
    assert results["oracle"]["corrected"]["auc_video"] == 1.0  # the risk separates the classes perfectly
    assert results["all_negative"]["corrected"]["r05"] == 0.0
    for name in ("metrics.md", "curves.png", "scores.png"):
        assert (tmp_path / "eval" / name).stat().st_size > 0
    assert "| auc_video |" in capsys.readouterr().out


def test_baselines():
    dump = {"lengths": np.array([3, 5])}
    assert [len(s) for s in baseline_scores("random", dump)] == [3, 5]
    assert np.array_equal(baseline_scores("all_positive", dump)[1], np.ones(5))
    np.testing.assert_allclose(baseline_scores("oracle", {"lengths": [2], "risk": [np.array([0.0, np.inf])]})[0],
                               [1.0, 0.0])
    with pytest.raises(ValueError, match="risk"):
        baseline_scores("oracle", dump)
    with pytest.raises(ValueError, match="unknown baseline"):
        baseline_scores("coin", dump)


def test_a_file_that_is_not_a_dump(tmp_path):
    np.savez(tmp_path / "x.npz", a=np.zeros(3))
    with pytest.raises(ValueError, match="not a score dump"):
        load_dump(tmp_path / "x.npz")


def test_drive_eval_replaces_nothing_unasked_and_checks_the_folder_first(tmp_path, capsys):
    save_scores(tmp_path / "test_scores.npz", played())
    out = tmp_path / "mine"
    out.mkdir()
    (out / "metrics.json").write_text("mine")
    assert eval_main([str(tmp_path / "test_scores.npz"), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"--out {out} already holds metrics.json; pass --overwrite" in err
    assert (out / "metrics.json").read_text() == "mine" and sorted(p.name for p in out.iterdir()) == ["metrics.json"]
    assert eval_main([str(tmp_path / "test_scores.npz"), "--out", str(out), "--overwrite"]) == 0
    assert "model" in json.loads((out / "metrics.json").read_text())
    (tmp_path / "a_file").write_text("x")
    assert eval_main([str(tmp_path / "test_scores.npz"), "--out", str(tmp_path / "a_file")]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err


@pytest.mark.parametrize("damage", ["truncated", "empty", "crc"])
def test_a_damaged_dump_is_named(tmp_path, capsys, damage):
    import zipfile

    path = tmp_path / "test_scores.npz"
    save_scores(path, played())
    raw = bytearray(path.read_bytes())
    if damage == "truncated":
        raw = raw[: len(raw) // 2]
    elif damage == "empty":
        raw = bytearray()
    else:  # one byte of a member's data flipped: only its CRC says so
        info = zipfile.ZipFile(path).getinfo("scores.npy")
        raw[info.header_offset + 30 + len(info.filename) + len(info.extra) + 100] ^= 255
    path.write_bytes(bytes(raw))
    with pytest.raises(ValueError, match=f"{path}: not a readable score dump"):
        load_dump(path)
    assert eval_main([str(path), "--out", str(tmp_path / "eval")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {path}: not a readable score dump") and "Traceback" not in err


def test_drive_eval_scores_negatives_on_matched_windows_when_asked(tmp_path):
    save_scores(tmp_path / "test_scores.npz", played())
    assert eval_main([str(tmp_path / "test_scores.npz"), "--protocols", "corrected", "--baselines", "random",
                      "--negatives", "matched", "--out", str(tmp_path / "eval")]) == 0
    results = json.loads((tmp_path / "eval" / "metrics.json").read_text())
    for system in ("model", "random"):
        assert results[system]["corrected"]["negatives"] == "matched" and "auc_clock" in results[system]["corrected"]
    data = played()
    direct = evaluate(data["scores"], data["labels"], data["toas"], data["fps"], protocol="corrected",
                      negatives="matched")
    assert results["model"]["corrected"]["auc_video"] == pytest.approx(direct["auc_video"])


def test_drive_eval_notes_a_recall_above_one_under_its_table(tmp_path, capsys):
    # Equal lengths (ustring2020 scales time by T / fps). The all-negative baseline scores 0 everywhere and the
    # oracle scores exp(-inf) = 0 on the negatives: their smallest score is exactly 0, so under ustring2020 the
    # first threshold is 0, every negative is a TP there and recall is 2 (2 positives, 2 negatives). The model's
    # and the random scores are above 0; dsa2016 skips a threshold of 0, so its table has no note.
    data = played()
    data["scores"] = [np.resize(s, 6) for s in data["scores"]]
    data["risk"] = [np.resize(r, 6) for r in data["risk"]]
    for key in ("fixations", "gt_fixations", "gt_fixation_mask"):
        data[key] = [np.resize(f, (6, *np.shape(f)[1:])) for f in data[key]]
    save_scores(tmp_path / "test_scores.npz", data)
    assert eval_main([str(tmp_path / "test_scores.npz"), "--protocols", "ustring2020", "dsa2016",
                      "--out", str(tmp_path / "eval")]) == 0
    printed = capsys.readouterr().out
    results = json.loads((tmp_path / "eval" / "metrics.json").read_text())
    assert results["all_negative"]["ustring2020"]["ap"] == 2.0  # P 1 at R 2, the only point
    assert [s for s in results if results[s]["ustring2020"]["n_negative_tps"] > 0] == ["all_negative", "oracle"]
    ustring_table, dsa_table = printed.split("### `dsa2016`")
    note = "Recall exceeds 1 for all_negative, oracle: the smallest score is exactly 0"
    assert note in ustring_table and "Recall exceeds 1" not in dsa_table
    assert ustring_table.index("| ap |") < ustring_table.index(note)  # under the table
    assert note in (tmp_path / "eval" / "metrics.md").read_text()
