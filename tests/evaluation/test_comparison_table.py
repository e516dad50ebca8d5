"""scripts/comparison_table.py: rows of several seeds under three protocols, on one set of test videos."""

from __future__ import annotations

import numpy as np
import pytest

from drive.evaluation.dumps import save_scores
from drive.evaluation.protocols import evaluate

from .test_results_table import noisy_played
from .test_results_table import script as load_script


def runs(tmp_path, name, shifts):
    paths = []
    for seed, shift in enumerate(shifts):
        path = tmp_path / f"{name}_{seed}"
        path.mkdir()
        save_scores(path / "test_scores.npz", noisy_played(40, seed=3 + seed, shift=shift))
        paths.append(path)
    return paths


def test_the_table_has_every_protocol_and_the_seed_means(tmp_path):
    mod = load_script("comparison_table")
    weak, strong = runs(tmp_path, "weak", [0.0, 0.1]), runs(tmp_path, "strong", [0.6])
    out = tmp_path / "table.md"
    specs = [f"weak={','.join(map(str, weak))}", f"strong={strong[0]}"]
    assert mod.main(specs + ["--resamples", "50", "--ustring-resamples", "5", "--out", str(out)]) == 0
    lines = out.read_text().splitlines()
    assert "(corrected)" in lines[0] and "(ustring2020)" in lines[0] and "(drive2021)" in lines[0]
    cells = {line.split(" | ")[0].strip("| "): line.split(" | ") for line in lines[2:]}
    assert cells["weak"][1] == "2" and cells["strong"][1] == "1"
    played = [noisy_played(40, seed=3 + s, shift=shift) for s, shift in enumerate([0.0, 0.1])]
    mean_ap = np.mean([evaluate(p["scores"], p["labels"], p["toas"], p["fps"], protocol="ustring2020")["ap"]
                       for p in played])
    ap_cell = cells["weak"][5]  # AP (ustring2020): the seeds' mean on the whole test set, then its interval
    assert float(ap_cell.split(" [")[0]) == pytest.approx(mean_ap, abs=5e-4)
    low, high = map(float, ap_cell.split(" [")[1].rstrip("]").split(", "))
    assert low <= high and 0.0 <= low and high <= 1.0


def test_rows_listing_the_same_videos_in_another_order_are_aligned(tmp_path):
    mod = load_script("comparison_table")
    one = runs(tmp_path, "one", [0.3])[0]
    played = noisy_played(40, seed=3, shift=0.3)
    order = np.random.default_rng(0).permutation(len(played["labels"]))
    shuffled = {key: ([value[i] for i in order] if isinstance(value, list) else
                      value[order] if isinstance(value, np.ndarray) and value.ndim and len(value) == len(order)
                      else value) for key, value in played.items()}
    (tmp_path / "shuffled").mkdir()
    save_scores(tmp_path / "shuffled" / "test_scores.npz", shuffled)
    dumps = mod.load_rows({"a": [one], "b": [tmp_path / "shuffled"]})
    text = mod.table(dumps, resamples=20, ustring_resamples=2, seed=0)
    rows = [line.split(" | ")[2:] for line in text.splitlines()[2:]]
    assert rows[0] == rows[1]  # the same clips and scores: every cell equal
    same = mod.differences(dumps, "a", resamples=20, seed=0).splitlines()[2].strip("| ").split(" | ")
    assert same == ["b", "+0.000 [+0.000, +0.000]", "0.000", "+0.00 [+0.00, +0.00]", "0.000"]


def test_the_differences_are_paired_and_name_the_better_row(tmp_path):
    mod = load_script("comparison_table")
    dumps = mod.load_rows({"weak": runs(tmp_path, "weak", [0.0, 0.0]), "strong": runs(tmp_path, "strong", [0.8, 0.8])})
    line = mod.differences(dumps, "weak", resamples=200, seed=0).splitlines()[2].strip("| ").split(" | ")
    auc, low_high = line[1].split(" [")
    low, high = map(float, low_high.rstrip("]").split(", "))
    assert line[0] == "strong" and float(auc) > 0 and 0 < low <= float(auc) <= high and float(line[2]) == 1.0
    with pytest.raises(SystemExit, match="--reference 'nobody' is not a row"):
        mod.differences(dumps, "nobody", resamples=10, seed=0)


def test_rows_on_other_videos_are_refused(tmp_path):
    mod = load_script("comparison_table")
    one = runs(tmp_path, "one", [0.0])
    other = tmp_path / "other"
    other.mkdir()
    played = noisy_played(40, seed=3, shift=0.0)
    played["video_ids"] = [f"x{i}" for i in range(len(played["video_ids"]))]
    save_scores(other / "test_scores.npz", played)
    with pytest.raises(SystemExit, match="other test videos"):
        mod.main([f"a={one[0]}", f"b={other}", "--resamples", "10", "--ustring-resamples", "2"])
    with pytest.raises(SystemExit, match="test_scores.npz is missing"):
        mod.main([f"a={tmp_path / 'nowhere'}"])


def test_the_cost_table_gives_each_rows_epochs_env_steps_and_minutes(tmp_path):
    import json

    mod = load_script("comparison_table")
    a, b = runs(tmp_path, "learner", [0.2, 0.3])
    old = runs(tmp_path, "old", [0.1])[0]
    for path, seconds in ((a, 600.0), (b, 900.0)):
        history = [{"epoch": 1, "env_steps": 48000}, {"epoch": 2, "env_steps": 96000}]
        (path / "results.json").write_text(json.dumps({"history": history, "wall_seconds": seconds}))
    (old / "results.json").write_text(json.dumps({"history": [{"epoch": 1, "updates": 10}], "wall_seconds": 60.0}))
    text = mod.costs({"learner": [a, b], "old": [old]})
    lines = {line.split(" | ")[0].strip("| "): line.strip("| ").split(" | ") for line in text.splitlines()[2:]}
    assert lines["learner"] == ["learner", "2", "2", "96,000", "12.5 (10.0-15.0)"]
    assert lines["old"] == ["old", "1", "1", "not recorded", "1.0"]
    (old / "results.json").write_text("{not json")
    with pytest.raises(SystemExit, match="results.json"):
        mod.costs({"old": [old]})


def test_the_spread_table_shows_a_collapsed_policy(tmp_path):
    mod = load_script("comparison_table")
    played = noisy_played(40, seed=3)
    flat = dict(played, scores=[np.full(len(s), 0.2) for s in played["scores"]])
    alarms = dict(played, scores=[np.where(np.arange(len(s)) == 1, 0.9, 0.1) for s in played["scores"]])
    text = mod.spread({"flat": [flat], "alarms": [alarms, flat]})
    lines = {line.strip("| ").split(" | ")[0]: line.strip("| ").split(" | ") for line in text.splitlines()[2:]}
    assert lines["flat"] == ["flat", "1", "0.0000", "0.00", "0.00", "0.00"]
    steps = np.mean(np.concatenate(alarms["scores"]) >= 0.5) / 2  # the mean over the row's two seeds
    assert lines["alarms"] == ["alarms", "2", f"{0.8 / 2:.4f}", f"{steps:.2f}", "0.50", "0.50"]


def test_sweep_rows_take_the_labels_given_and_refuse_an_unknown_configuration(tmp_path):
    mod = load_script("comparison_table")
    sweep = tmp_path / "sweep"
    for algo in ("td3", "ppo"):
        for seed in (0, 1):
            run = sweep / f"algo={algo},seed={seed}"  # Hydra's override_dirname: commas in the folder name
            (run / ".hydra").mkdir(parents=True)
            (run / ".hydra" / "overrides.yaml").write_text(f"- seed={seed}\n- algo={algo}\n")
            (run / "results.json").write_text("{}")
            save_scores(run / "test_scores.npz", noisy_played(40, seed=3 + seed))
    rows = mod.parse_rows([], sweep, ["algo=td3=TD3"])
    assert sorted(rows) == ["TD3", "algo=ppo"] and len(rows["TD3"]) == 2
    assert all(path.name.startswith("algo=td3,") for path in rows["TD3"])
    with pytest.raises(SystemExit, match="--label 'algo=dqn=DQN'.*algo=ppo, algo=td3"):
        mod.parse_rows([], sweep, ["algo=dqn=DQN"])
