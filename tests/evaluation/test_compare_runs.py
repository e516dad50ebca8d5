"""scripts/compare_runs.py: rows on the same test videos, paired differences, positions between floor and ceiling."""

from __future__ import annotations

from pathlib import Path

import pytest

from drive.evaluation.dumps import save_scores

from .test_results_table import noisy_played
from .test_results_table import script as load_script


def script():
    return load_script("compare_runs")


def dumps(tmp_path: Path) -> dict[str, Path]:
    paths = {}
    for name, shift in (("weak", 0.0), ("mid", 0.2), ("strong", 0.6)):
        (tmp_path / name).mkdir()
        save_scores(tmp_path / name / "test_scores.npz", noisy_played(60, seed=3, shift=shift))
        paths[name] = tmp_path / name
    return paths


def test_rows_differences_and_positions(tmp_path):
    mod, paths = script(), dumps(tmp_path)
    rows = mod.load_rows([f"{n}={p}" for n, p in paths.items()], oracles=True)
    assert {"weak", "mid", "strong", "oracle", "random"} <= set(rows)
    text = mod.report(rows, "strong", "weak", "strong", resamples=200, seed=0)
    table = {line.split(" | ")[0].strip("| "): line for line in text.splitlines() if line.startswith("| ")}
    # the position table comes last, so its rows are the ones kept: floor 0, ceiling 1, mid in between
    assert table["weak"].endswith("| 0.00 | 0.00 |") and table["strong"].endswith("| 1.00 | 1.00 |")
    mid_auc = float(table["mid"].split(" | ")[1])
    assert 0.0 < mid_auc < 1.0
    out = tmp_path / "table.md"
    assert mod.main([f"{n}={p}" for n, p in paths.items()] + ["--reference", "strong", "--resamples", "100",
                                                              "--out", str(out)]) == 0
    diff_line = next(line for line in out.read_text().splitlines() if line.startswith("| weak | +"))
    assert float(diff_line.split(" | ")[1].split()[0]) > 0  # strong ahead of weak on video AUC


def test_rows_on_other_videos_are_refused(tmp_path):
    mod, paths = script(), dumps(tmp_path)
    other = noisy_played(60, seed=3)
    other["video_ids"] = [f"w{i:03d}" for i in range(60)]
    save_scores(tmp_path / "other.npz", other)
    with pytest.raises(SystemExit, match="other test videos"):
        mod.load_rows([f"a={paths['weak']}", f"b={tmp_path / 'other.npz'}"], oracles=False)
    with pytest.raises(SystemExit, match="expected NAME=PATH"):
        mod.load_rows([str(paths["weak"])], oracles=False)
    with pytest.raises(SystemExit, match="--floor 'nope' is not one of the rows"):
        mod.report(mod.load_rows([f"a={paths['weak']}"], oracles=False), None, "nope", "a", 10, 0)
    alone = mod.report(mod.load_rows([f"a={paths['weak']}"], oracles=False), None, None, None, 10, 0)
    assert "minus" not in alone and "Position" not in alone and len(alone.splitlines()) == 3
