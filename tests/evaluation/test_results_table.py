"""scripts/make_results_table.py on a fabricated sweep (known scores, so known cells) and the sweep summaries."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from drive.evaluation.sweeps import configuration, interval, runs_by_configuration
from drive.training.episodes import save_scores

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "make_results_table.py"


def script():
    spec = importlib.util.spec_from_file_location("make_results_table", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def fake_run(folder: Path, overrides: list[str], separable: bool, seed: int, ids=("a", "b", "c", "d")) -> None:
    """A finished run: overrides, results.json with a 2-epoch history, and a test dump of 4 clips (toa 6)."""
    (folder / ".hydra").mkdir(parents=True)
    (folder / ".hydra" / "overrides.yaml").write_text("".join(f"- {o}\n" for o in overrides))
    rng = np.random.default_rng(seed)
    rise = np.linspace(0.1, 0.9, 8)
    if separable:  # accidents rise towards the crash, normal clips stay low: video AUC 1 whatever the seed
        scores = [rise + 0.01 * rng.random(8), rise, np.full(8, 0.05), 0.05 + 0.01 * rng.random(8)]
    else:  # inverted: normal clips score higher than accidents, video AUC 0
        scores = [np.full(8, 0.05), np.full(8, 0.06), rise, rise + 0.01 * rng.random(8)]
    risk = [np.array([9, 8, 6, 4, 3, 2, 1, 0.0])] * 2 + [np.full(8, np.inf)] * 2
    played = {"scores": scores, "labels": np.array([1, 1, 0, 0]), "toas": np.array([6, 6, -1, -1]),
              "fps": np.full(4, 2.0), "video_ids": list(ids), "fixations": [np.zeros((8, 2))] * 4,
              "gt_fixations": [np.zeros((8, 2))] * 4, "gt_fixation_mask": [np.ones(8, bool)] * 4, "risk": risk}
    save_scores(folder / "test_scores.npz", played)
    history = [{"epoch": e, "val": {"auc_video": 0.5 + 0.2 * e * separable, "mtta": 0.5 * e}} for e in (1, 2)]
    summary = {"test": {"auc_video": float(separable)}, "val": history[-1]["val"], "history": history,
               "code_version": "0.1.0+test", "wall_seconds": 60.0,
               "machine": {"cpu": "Test CPU", "cores": 2, "torch_threads": 1, "torch": "2.x", "python": "3.11",
                           "gpu": None}}
    (folder / "results.json").write_text(json.dumps(summary))


def fake_sweep(root: Path) -> Path:
    job = 0
    for seed in range(3):
        for experiment, separable in (("drive", True), ("ablation_sl", False)):
            fake_run(root / str(job), [f"seed={seed}", f"experiment={experiment}", "train.epochs=2"], separable, seed)
            job += 1
    return root


def test_interval_is_students_t_over_seeds():
    stats = interval([1.0, 2.0, 3.0])
    assert stats["mean"] == 2.0 and stats["std"] == pytest.approx(1.0)
    assert stats["half_width"] == pytest.approx(4.302653 / np.sqrt(3), rel=1e-6)  # t(0.975, 2) = 4.3027
    single = interval([0.7])
    assert single["n"] == 1 and np.isnan(single["half_width"])
    with pytest.raises(ValueError):
        interval([])


def test_runs_are_grouped_by_overrides_without_the_seed(tmp_path):
    sweep = fake_sweep(tmp_path / "sweep")
    groups = runs_by_configuration(sweep)
    assert sorted(groups) == ["experiment=ablation_sl,train.epochs=2", "experiment=drive,train.epochs=2"]
    assert all(len(runs) == 3 for runs in groups.values())
    assert configuration(sweep / "0") == "experiment=drive,train.epochs=2"


def test_results_table_from_a_sweep(tmp_path):
    sweep = fake_sweep(tmp_path / "sweep")
    out, speed = tmp_path / "docs" / "results.md", tmp_path / "speed.json"
    vision = {"model": "light", "frame_size": [8, 16], "batch": 2, "step_over_forward": 1.25, "peak_rss_mb": 400.0}
    sections = {"idle": {"peak_rss_mb": 300.0}, "vision/synthetic": vision}
    speed.write_text(json.dumps({"device": "cpu", "cpu": "Test CPU", "threads": 2, "torch": "x", "quick": False,
                                 "gpu": None, "sections": sections}))
    assert script().main([str(sweep), "--out", str(out), "--speed", str(speed), "--note", "A note."]) == 0
    text = out.read_text()
    assert "| env step / saliency forward | 1.25 |" in text and "No GPU was available" in text
    assert "\nA note.\n" in text
    rows = {line.split(" | ")[0].lstrip("| "): line for line in text.splitlines() if line.startswith("| ")}
    drive, sl = rows["DRIVE: sac_rae, dynamic fusion"], rows["sl (supervised losses only)"]
    assert drive.startswith("| DRIVE: sac_rae, dynamic fusion | 3 | 1.000 ± 0.000 |")
    assert sl.startswith("| sl (supervised losses only) | 3 | 0.000 ± 0.000 |")
    assert rows["bound: oracle"].split(" | ")[1:3] == ["1", "1.000"]  # deterministic: one value, no interval
    assert rows["bound: random"].split(" | ")[1] == "3"
    assert "Every run: `train.epochs=2`." in text  # shared overrides are stated once, not in each row
    assert "DRIVE ≥ 0.90: **1.000 ± 0.000** — met" in text
    assert "Test CPU, 2 cores, 1 torch threads per run, CPU only" in text and "6 runs, 1.0 min each" in text
    assert (out.parent / "results_curves.png").stat().st_size > 10_000


def test_runs_on_different_test_splits_are_refused(tmp_path):
    sweep = fake_sweep(tmp_path / "sweep")
    (sweep / "5" / "results.json").unlink()
    fake_run(sweep / "odd", ["seed=9", "experiment=drive", "train.epochs=2"], True, 9, ids=("e", "f", "g", "h"))
    with pytest.raises(SystemExit, match="another test split"):
        script().main([str(sweep), "--out", str(tmp_path / "results.md")])
