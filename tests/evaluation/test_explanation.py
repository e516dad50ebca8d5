"""The explanation metrics (drive.evaluation.explanation), each on values worked by hand; what a played split
records for them, its score dump, and the same numbers from the dump as from the run."""

import math

import numpy as np
import pytest

from drive.evaluation.dumps import DumpError, dump_arrays, load_dump, played_dump, save_scores
from drive.evaluation.explanation import (
    KEYS,
    box_mass,
    describe,
    explanation_metrics,
    box_distance,
    fovea_hits,
    step_saliency,
    target_user,
)
from drive.evaluation.protocols import evaluate
from drive.evaluation.saliency import cc, kld, nss, sim

NAN = np.nan


def _dump(lengths, labels, toas, fps=2.0, **extra):
    """A loaded dump's fields for clips of ``lengths`` steps: constant scores, no fixations unless given."""
    n = len(lengths)
    out = {"lengths": np.array(lengths), "labels": np.array(labels), "toas": np.array(toas),
           "fps": np.full(n, fps), "scores": [np.full(t, 0.5, np.float32) for t in lengths]}
    out.update(extra)
    return out


BOX = [10.0, 10.0, 20.0, 20.0]


def _target_dump():
    """Two positives (toa 4, hazard onset 1: frames 1, 2, 3 measured) and a negative with a near miss (onset 2,
    4 steps: frames 2 and 3), fovea radius 1 px, the target's box (10, 10)-(20, 20) in every frame.

    Positive 0: frame 1 fixated at (15, 15) inside; frame 2 at (21.5, 15), 1.5 px right of the box: a miss;
    frame 3 at (20.5, 20.5), 0.71 px from the corner: a hit. Hit rate 2/3; hits 1, 0, 1 never stay 2 frames:
    lead 0 s. Positive 1: frame 1 at (20.9, 20.9), 1.27 px from the corner (inside the square grown by 1 px,
    outside the rounded one): a miss; frames 2, 3 inside: rate 2/3, stays from frame 2: lead (4 - 2) / 2 = 1 s.
    The negative: frames 2 and 3 inside: rate 1, lead (4 - 2) / 2 = 1 s (against the clip's end)."""
    boxes = [np.tile(BOX, (t, 1)).astype(np.float32) for t in (5, 5, 4)]
    fixations = [np.array([[15, 15], [21.5, 15], [20.5, 20.5], [0, 0], [0, 0]], np.float32),  # step t: frame t+1
                 np.array([[20.9, 20.9], [12, 12], [19, 19], [0, 0], [0, 0]], np.float32),
                 np.array([[0, 0], [15, 15], [15, 15], [0, 0]], np.float32)]
    # mass: positive 0 sees its box at frames 1, 2 (mass .2, .4; share .1) and not at frame 3 (NaN);
    # positive 1 at frames 1..3 (mass .3 each, share .2); frame 0 and frame 4 lie outside the window
    mass = [np.array([.9, .2, .4, NAN, .9]), np.array([.9, .3, .3, .3, .9]), np.array([.9, .9, .5, .5])]
    share = [np.array([.5, .1, .1, NAN, .5]), np.array([.5, .2, .2, .2, .5]), np.array([.5, .5, .25, .25])]
    return _dump([5, 5, 4], [1, 1, 0], [4, 4, -1], fixations=fixations, target_boxes=boxes, target_mass=mass,
                 target_share=share, target_roles=np.array([1, 1, 2]), fovea_radius=np.ones(3, np.float32),
                 onsets=np.array([1, 1, -1]), near_miss_onsets=np.array([-1, -1, 2]))


def test_box_distance_by_hand():
    np.testing.assert_allclose(box_distance([[0, 0], [5, 5], [12, 13]], [3, 4, 9, 9]), [5, 0, 5])
    assert np.isnan(box_distance([0, 0], [np.nan] * 4))


def test_fovea_hits_by_hand():
    dump = _target_dump()
    hits = fovea_hits(dump["fixations"][0], dump["target_boxes"][0], 1.0)
    assert hits.tolist() == [False, True, False, True, False]  # frame 0 has no fixation; frame 4: (0, 0), far
    assert fovea_hits(dump["fixations"][1], dump["target_boxes"][1], 1.0)[1:4].tolist() == [False, True, True]
    hidden = dump["target_boxes"][0].copy()
    hidden[1] = NAN  # the target not visible at frame 1: a miss
    assert not fovea_hits(dump["fixations"][0], hidden, 1.0)[1]


def test_hit_rate_first_hit_lead_and_attention_mass_by_hand():
    out = explanation_metrics(_target_dump())
    assert out["explain_hazard_hit_rate"] == pytest.approx(2 / 3)  # (2/3 + 2/3) / 2
    assert out["explain_hazard_first_hit_lead"] == pytest.approx(0.5)  # (0 s + 1 s) / 2
    assert out["explain_hazard_clips"] == 2 and out["explain_near_miss_clips"] == 1
    assert out["explain_near_miss_hit_rate"] == pytest.approx(1.0)
    assert out["explain_near_miss_first_hit_lead"] == pytest.approx(1.0)
    # mass per clip over the window's visible frames: (.2 + .4) / 2 = .3 and .3; shares .1 and .2
    assert out["explain_hazard_attention_mass"] == pytest.approx(0.3)
    assert out["explain_hazard_box_share"] == pytest.approx(0.15)
    assert out["explain_hazard_attention_ratio"] == pytest.approx(2.0)
    assert out["explain_near_miss_attention_mass"] == pytest.approx(0.5)
    assert out["explain_near_miss_attention_ratio"] == pytest.approx(2.0)
    assert set(out) <= set(KEYS)


def test_a_window_without_frames_and_clips_without_target_are_left_out():
    dump = _target_dump()
    dump["onsets"] = np.array([4, 1, -1])  # positive 0: onset at the accident, no frame to measure
    dump["target_roles"] = np.array([1, 1, 0])  # the negative has no near miss
    out = explanation_metrics(dump)
    assert out["explain_hazard_clips"] == 1 and out["explain_hazard_hit_rate"] == pytest.approx(2 / 3)
    assert out["explain_hazard_first_hit_lead"] == pytest.approx(1.0)
    assert not any(k.startswith("explain_near_miss") for k in out)


def test_box_mass_by_hand():
    # a 2x4 map over a 4x8 frame: map pixel centres at x = 1, 3, 5, 7 and y = 1, 3
    attention = np.array([[1.0, 2, 3, 4], [0, 0, 0, 2]])
    mass, share = box_mass(attention, (2, 0, 6, 2), (4, 8))  # centres x = 3, 5 and y = 1: pixels 2 and 3
    assert mass == pytest.approx(5 / 12) and share == pytest.approx(2 / 8)
    assert box_mass(attention, (0, 0, 0.5, 0.5), (4, 8)) == (0.0, 0.0)  # a box covering no pixel centre
    assert math.isnan(box_mass(np.zeros((2, 4)), (0, 0, 8, 4), (4, 8))[0])


def test_step_saliency_is_drives_sim_cc_and_kl_and_nss_at_the_fixation():
    pred = np.array([[0.0, 1, 2], [3, 4, 5]])
    gt = np.array([[0.0, 0, 1], [0, 2, 4]])
    out = step_saliency(pred, gt, np.array([2.0, 1.0]))
    assert out["sim"] == pytest.approx(sim(pred, gt)) and out["cc"] == pytest.approx(cc(pred, gt))
    assert out["kld"] == pytest.approx(kld(pred, gt, minimum_value=1e-6))
    # NSS at pixel (row 1, column 2): (5 - 2.5) / std(0..5, ddof=1) = 2.5 / sqrt(3.5)
    assert out["nss"] == pytest.approx(2.5 / math.sqrt(3.5))
    assert out["nss"] == pytest.approx(nss(pred, np.array([[0, 0, 0], [0, 0, 1]])))
    same = step_saliency(gt, gt)
    assert same["sim"] == pytest.approx(1.0) and same["cc"] == pytest.approx(1.0) and math.isnan(same["nss"])
    assert all(math.isnan(v) for v in step_saliency(pred, np.zeros((2, 3))).values())  # no ground-truth map


def test_fixation_distances_normalised_and_in_pixels_and_saliency_means():
    # frames 10 x 20 (H, W); clip 0: errors (4, 0) and (0, 3) px on its 2 valid steps; clip 1: (2, 0), 1 valid
    fixations = [np.array([[4, 0], [0, 3], [9, 9]], np.float32), np.array([[2, 0], [5, 5]], np.float32)]
    gt = [np.zeros((3, 2), np.float32), np.zeros((2, 2), np.float32)]
    mask = [np.array([True, True, False]), np.array([True, False])]
    dump = _dump([3, 2], [1, 0], [2, -1], fixations=fixations, gt_fixations=gt, gt_fixation_mask=mask,
                 frame_size=np.array([[10, 20], [10, 20]]),
                 saliency_sim=[np.array([.2, NAN, .4]), np.array([.6, NAN])],
                 saliency_cc=[np.full(3, .5), np.full(2, NAN)],
                 saliency_kld=[np.array([1.0, 2, 3]), np.array([NAN, NAN])],
                 saliency_nss=[np.array([NAN, 1.0, NAN]), np.full(2, NAN)])
    out = explanation_metrics(dump)
    assert out["explain_fixation_distance_px"] == pytest.approx(((4 + 3) / 2 + 2) / 2)
    assert out["explain_fixation_distance"] == pytest.approx(((4 / 20 + 3 / 10) / 2 + 2 / 20) / 2)
    assert out["explain_fixation_videos"] == 2
    protocol = evaluate(dump["scores"], dump["labels"], dump["toas"], dump["fps"], fixations=fixations,
                        gt_fixations=gt, gt_fixation_mask=mask)
    assert out["explain_fixation_distance_px"] == pytest.approx(protocol["fixation_distance"])  # the same number
    assert out["explain_cc"] == pytest.approx(0.5)  # frames 0..3 have a map: one of the four is defined
    assert out["explain_sim"] == pytest.approx(0.4) and out["explain_kld"] == pytest.approx(2.0)
    assert out["explain_nss"] == pytest.approx(1.0) and out["explain_saliency_frames"] == 4
    # real data: no boxes, no maps: the target and map metrics are absent, the distances still computed
    del dump["saliency_sim"]
    real = explanation_metrics(dump)
    assert "explain_fixation_distance" in real and not any(k.startswith(("explain_hazard", "explain_sim"))
                                                           for k in real)


def test_target_user_follows_the_simulators_order():
    from drive.data.synthetic.config import SceneConfig
    from drive.data.synthetic.scene import simulate
    from drive.seeding import derive_rng

    boxes = np.zeros((3, 5, 6), np.float32)
    both = {"boxes": boxes, "event_frames": {"onset": 4, "near_miss_onset": 2}}
    assert target_user(both, 1) == (4, 1)
    assert target_user({"boxes": boxes, "event_frames": {"onset": -1, "near_miss_onset": 2}}, 0) == (4, 2)
    assert target_user({"boxes": boxes, "event_frames": {"onset": -1, "near_miss_onset": -1}}, 0) == (None, 0)
    assert target_user(both, 0) == (3, 2)  # a negative row cut from a video with a hazard
    assert target_user({"content_box": (0, 0, 4, 4)}, 1) == (None, 0)  # real data: no boxes
    cfg = SceneConfig(size=(48, 112))
    for seed in range(12):  # the generator adds the near miss after every other road user, then the hazard
        label = seed % 2
        scene = simulate(derive_rng(seed, "roles"), cfg, 30, 10.0, label, 24 if label else None)
        users = len(scene.users)
        if label:
            assert scene.hazard == users - 1 and scene.users[-1].role == "hazard"
        if scene.near_miss is not None:
            assert scene.near_miss == users - 1 - label and scene.users[scene.near_miss].role == "near_miss"
        assert [u.role for u in scene.users].count("near_miss") == (scene.near_miss is not None)


def test_describe_defines_every_metric():
    text = describe()
    for key in ("explain_fixation_distance", "explain_fixation_distance_px", "explain_sim", "explain_nss",
                "*_hit_rate", "*_first_hit_lead", "*_attention_mass", "*_box_share", "*_attention_ratio"):
        assert f"``{key}``" in text
    assert "absent" in text and "foveation_sigma" in text


def test_a_played_split_records_them_and_its_dump_recomputes_the_runs_numbers(tiny_root, tmp_path):
    from drive.data import DataConfig, open_split
    from drive.env import EnvConfig
    from drive.env.defaults import default_observer
    from drive.training.env_learner import LoopConfig, TrainConfig, score_policy

    cfg = TrainConfig(data=DataConfig(root=str(tiny_root), frame_interval=3, synthetic_preset=None),
                      env=EnvConfig(), train=LoopConfig(eval_batch=4))
    rng = np.random.default_rng(0)

    def policy(obs, hidden):
        return rng.uniform(-1, 1, (len(obs), 3)).astype(np.float32), hidden

    dataset = open_split(cfg.data, "testing")
    metrics, played = score_policy(policy, lambda n: None, dataset, default_observer(cfg.env), cfg)
    assert {"explain_fixation_distance", "explain_fixation_distance_px", "explain_sim", "explain_cc",
            "explain_kld", "explain_nss", "explain_hazard_hit_rate", "explain_hazard_first_hit_lead",
            "explain_hazard_attention_mass"} <= set(metrics)
    assert metrics["explain_fixation_distance_px"] == pytest.approx(metrics["fixation_distance"])
    assert metrics["explain_saliency_frames"] == sum(len(s) for s in played["scores"])  # every frame has a map
    radius = min(dataset[0].size) / 6  # the foveation's default width
    assert played["fovea_radius"][0] == pytest.approx(radius)
    save_scores(tmp_path / "test_scores.npz", played)
    dump = load_dump(tmp_path / "test_scores.npz")
    assert explanation_metrics(dump) == {k: v for k, v in metrics.items() if k.startswith("explain_")}
    assert explanation_metrics(played_dump(played)) == explanation_metrics(dump)
    assert dump["target_roles"].tolist() == [1 if label else 0 for label in dump["labels"]]  # tiny: no near miss

    # a dump written before these fields still loads; only what it holds is computed
    old = {k: v for k, v in dump_arrays(played).items() if not k.startswith(("saliency_", "target_", "frame_",
                                                                             "fovea_"))}
    np.savez(tmp_path / "old.npz", **old)
    assert set(explanation_metrics(load_dump(tmp_path / "old.npz"))) == {"explain_fixation_distance_px",
                                                                         "explain_fixation_videos"}
    # and a damaged one is refused with the field named
    np.savez(tmp_path / "bad.npz", **{**old, "target_mass": np.zeros((2, 3))})
    with pytest.raises(DumpError, match="target_mass has shape"):
        load_dump(tmp_path / "bad.npz")


def test_clips_without_boxes_or_maps_leave_those_metrics_out(tiny_root, tmp_path):
    import dataclasses

    from drive.data import DataConfig, open_split
    from drive.env import EnvConfig
    from drive.env.defaults import default_observer
    from drive.inference.episodes import play_dataset

    split = open_split(DataConfig(root=str(tiny_root), frame_interval=3, synthetic_preset=None), "testing")
    real = [dataclasses.replace(c, meta={k: v for k, v in c.meta.items() if k != "boxes"}) for c in split]

    def policy(obs, hidden):
        return np.zeros((len(obs), 3), np.float32), hidden

    config = EnvConfig()
    played = play_dataset(policy, lambda n: None, real, default_observer(config), config, batch_size=4)
    save_scores(tmp_path / "real.npz", played)
    dump = load_dump(tmp_path / "real.npz")
    assert "target_roles" not in dump and "saliency_sim" in dump  # real data with maps (DADA-2000)
    out = explanation_metrics(dump)
    assert "explain_sim" in out and not any(k.startswith(("explain_hazard", "explain_near_miss")) for k in out)
    unmapped = [dataclasses.replace(c, saliency=None) for c in real]  # DAD: no maps either
    played = play_dataset(policy, lambda n: None, unmapped, default_observer(config), config, batch_size=4)
    out = explanation_metrics(played_dump(played))
    assert "explain_fixation_distance" in out and "explain_sim" not in out and "explain_hazard_clips" not in out
