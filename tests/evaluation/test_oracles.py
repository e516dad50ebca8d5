"""The event oracles (hazard onset, visible cue, any manoeuvre) as baselines of a score dump, and the dump
fields they read: carried from the clips' events by play_dataset and save_scores."""

import numpy as np
import pytest

from drive.data.synthetic import SceneConfig, generate_clip
from drive.env import EnvConfig
from drive.env.defaults import default_observer
from drive.evaluation.dumps import save_scores
from drive.evaluation.protocols import evaluate
from drive.evaluation.report import BASELINES, applies, baseline_scores, evaluate_dump, load_dump
from drive.inference.episodes import play_dataset
from drive.seeding import derive_rng


def played(events: bool = True) -> dict:
    """Two positives (toa 6 and 7, hazard onsets 2 and 5, cues 3 and 5) and two negatives (one with a near
    miss at step 1), 2 steps per second."""
    scores = [np.full(8, 0.5), np.full(9, 0.5), np.full(8, 0.5), np.full(6, 0.5)]
    out = {"scores": scores, "labels": np.array([1, 1, 0, 0]), "toas": np.array([6, 7, -1, -1]),
           "fps": np.full(4, 2.0), "video_ids": ["a", "b", "c", "d"],
           "fixations": [np.zeros((len(s), 2)) for s in scores],
           "gt_fixations": [np.zeros((len(s), 2)) for s in scores],
           "gt_fixation_mask": [np.zeros(len(s), bool) for s in scores], "risk": [None] * 4}
    if events:
        out.update(onsets=[2, 5, -1, -1], cues=[3, 5, -1, -1], near_miss_onsets=[4, -1, 1, -1])
    return out


@pytest.fixture
def dump(tmp_path):
    save_scores(tmp_path / "scores.npz", played())
    return load_dump(tmp_path / "scores.npz")


def test_the_dump_carries_the_event_steps(tmp_path, dump):
    assert dump["onsets"].tolist() == [2, 5, -1, -1] and dump["cues"].tolist() == [3, 5, -1, -1]
    assert dump["near_miss_onsets"].tolist() == [4, -1, 1, -1]
    assert "risk" not in dump
    partly = played()
    partly["cues"] = [3, 5, None, -1]  # one clip whose dataset records no events: no cues in the dump
    save_scores(tmp_path / "partly.npz", partly)
    assert "cues" not in load_dump(tmp_path / "partly.npz") and "onsets" in load_dump(tmp_path / "partly.npz")
    save_scores(tmp_path / "none.npz", played(events=False))
    assert not {"onsets", "cues", "near_miss_onsets"} & set(load_dump(tmp_path / "none.npz"))


def test_the_onset_and_cue_oracles_are_step_functions(dump):
    onset = baseline_scores("onset_oracle", dump)
    assert [s.tolist() for s in onset] == [[0, 0, 1, 1, 1, 1, 1, 1], [0] * 5 + [1] * 4, [0] * 8, [0] * 6]
    cue = baseline_scores("cue_oracle", dump)
    assert [s.tolist() for s in cue] == [[0, 0, 0, 1, 1, 1, 1, 1], [0] * 5 + [1] * 4, [0] * 8, [0] * 6]
    manoeuvre = baseline_scores("manoeuvre_oracle", dump)  # the first onset of either kind
    assert [s.tolist() for s in manoeuvre] == [[0, 0, 1, 1, 1, 1, 1, 1], [0] * 5 + [1] * 4, [0] + [1] * 7, [0] * 6]


def test_the_onset_oracle_separates_the_classes_under_corrected(dump):
    results = evaluate_dump(dump, ["corrected"], list(BASELINES))
    assert {"onset_oracle", "cue_oracle", "manoeuvre_oracle"} <= set(results) and "oracle" not in results
    assert results["onset_oracle"]["corrected"]["auc_video"] == 1.0
    direct = evaluate(baseline_scores("onset_oracle", dump), dump["labels"], dump["toas"], dump["fps"])
    assert direct["auc_video"] == 1.0
    assert results["cue_oracle"]["corrected"]["auc_video"] == 1.0
    assert results["manoeuvre_oracle"]["corrected"]["auc_video"] < 1.0  # the near miss fools it
    # The onset oracle alarms 2 s (4 steps) and 1 s (2 steps) before the accidents at every threshold.
    assert results["onset_oracle"]["corrected"]["mtta"] == pytest.approx(1.5)


def test_event_oracles_do_not_apply_to_a_dump_without_events(tmp_path):
    save_scores(tmp_path / "plain.npz", played(events=False))
    plain = load_dump(tmp_path / "plain.npz")
    assert not any(applies(name, plain) for name in ("onset_oracle", "cue_oracle", "manoeuvre_oracle", "oracle"))
    assert set(evaluate_dump(plain, ["corrected"], list(BASELINES))) == {"model", "random", "all_positive",
                                                                         "all_negative"}
    with pytest.raises(ValueError, match="onsets"):
        baseline_scores("onset_oracle", plain)
    with pytest.raises(ValueError, match="near_miss_onsets"):
        baseline_scores("manoeuvre_oracle", {"lengths": [3], "onsets": [1]})


def test_play_dataset_collects_the_clips_event_steps():
    cfg = SceneConfig(size=(48, 112), observers=1)
    clips = [generate_clip(cfg, derive_rng(i, "oracle", label), 12, 4.0, label, 10 if label else None)
             for i, label in enumerate((1, 0, 1))]
    clips[1].meta["near_miss_onset"] = 3

    def policy(obs, hidden):
        return np.zeros((len(obs), 3), np.float32), hidden

    config = EnvConfig()
    out = play_dataset(policy, lambda n: None, clips, default_observer(config), config, batch_size=2)
    assert out["onsets"] == [clips[0].meta["onset"], -1, clips[2].meta["onset"]]
    assert out["cues"] == [-1 if c.meta["cue"] is None else c.meta["cue"] for c in clips]
    assert out["near_miss_onsets"][1] == 3
    assert all(0 <= o < 10 for o in (out["onsets"][0], out["onsets"][2]))
    del clips[1].meta["cue"]  # a clip without recorded events
    again = play_dataset(policy, lambda n: None, clips, default_observer(config), config, batch_size=3)
    assert again["cues"][1] is None and again["onsets"][1] == -1
