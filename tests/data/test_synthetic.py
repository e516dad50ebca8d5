"""The synthetic generator: deterministic, plausible, and written in layouts the readers load back exactly."""

import subprocess
import sys

import numpy as np
import pytest

from drive.data import open_dataset
from drive.data.synthetic import SceneConfig, generate_clip, generate_dataset
from drive.data.synthetic.attention import attention
from drive.data.synthetic.generator import dad_clip, dada_video
from drive.data.synthetic.pipeline import load_preset
from drive.data.synthetic.render import render
from drive.data.synthetic.scene import HAZARD_KINDS, in_contact, simulate, time_to_collision
from drive.seeding import derive_rng

SMALL = SceneConfig(size=(48, 112), observers=2)
FPS, FRAMES, TOA = 10.0, 40, 30


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    """Peak signal-to-noise ratio in dB of two uint8 arrays (lossy codecs keep these frames above ~27 dB)."""
    mse = np.mean((a.astype(float) - b.astype(float)) ** 2)
    return float(10 * np.log10(255**2 / max(mse, 1e-12)))


def clip(seed: int, label: int, cfg=SMALL):
    return generate_clip(cfg, derive_rng(seed, "test", label), FRAMES, FPS, label, TOA if label else None)


def test_same_seed_gives_identical_arrays_and_another_seed_does_not():
    a, b, c = clip(3, 1), clip(3, 1), clip(4, 1)
    for name in ("frames", "fixations", "fixation_mask", "saliency", "risk"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert a.frames.tobytes() == b.frames.tobytes()
    assert not np.array_equal(a.frames, c.frames)


def test_clip_fields_have_the_documented_types_and_ranges():
    c = clip(0, 1)
    h, w = SMALL.size
    assert c.frames.shape == (FRAMES, h, w, 3) and c.frames.dtype == np.uint8
    assert c.saliency.shape == (FRAMES, h, w) and 0 <= c.saliency.min() and c.saliency.max() <= 1
    assert c.toa == TOA and c.label == 1 and c.fps == FPS
    ok = c.fixation_mask
    assert ok.mean() > 0.8
    assert (c.fixations[ok, 0] >= 0).all() and (c.fixations[ok, 0] <= w).all()
    assert (c.fixations[~ok] == 0).all()


@pytest.fixture(scope="module")
def scenes():
    """40 positive and 40 negative worlds (simulation only: fast)."""
    cfg = SceneConfig()
    out = {1: [], 0: []}
    for seed in range(40):
        for label in (1, 0):
            out[label].append(simulate(derive_rng(seed, "scene", label), cfg, 90, 30.0, label, 70 if label else None))
    return out


def test_the_hazard_reaches_the_ego_only_in_positives(scenes):
    for scene in scenes[1]:
        contact = in_contact(scene)
        assert contact[scene.toa], "a positive collides at toa"
        assert not contact[: scene.onset].any(), "nothing touches the ego before the hazard turns dangerous"
    for scene in scenes[0]:
        assert not in_contact(scene).any(), "negatives never collide"


def test_risk_counts_down_to_the_collision_in_positives(scenes):
    for scene in scenes[1]:
        risk = time_to_collision(scene)
        assert (risk[scene.toa:] == 0).all()
        # Constant-velocity extrapolation sees some manoeuvres (a crossing pedestrian) late, but every
        # collision course is visible in the last half second and the countdown does not jump back up.
        last = risk[scene.toa - 15: scene.toa]
        assert np.isfinite(last).all() and np.all(np.diff(last) <= 0.2)
    for scene in scenes[0]:
        assert (time_to_collision(scene) > 0).all()


def test_negatives_contain_near_misses_and_approaching_traffic(scenes):
    """A large approaching road user is no giveaway: negatives have near misses (finite risk for a while) and
    oncoming vehicles; near misses and hazards share the same manoeuvres."""
    near = [s for s in scenes[0] if s.style["near_miss_kind"]]
    assert len(near) >= 20
    assert sum(np.isfinite(time_to_collision(s)).any() for s in near) >= 10
    assert sum(any(u.role == "oncoming" for u in s.users) for s in scenes[0]) >= 15
    assert {s.style["hazard_kind"] for s in scenes[1]} == set(HAZARD_KINDS)
    assert {s.style["near_miss_kind"] for s in near} == set(HAZARD_KINDS)


def test_fixations_follow_the_hazard_once_it_is_dangerous():
    cfg = SceneConfig(size=(96, 224), fixation_dropout=0.0)
    distances = []
    for seed in range(8):
        rng = derive_rng(seed, "gaze")
        scene = simulate(rng, cfg, 90, 30.0, 1, 75)
        _, boxes, visible = render(scene, cfg.size, 0.0, rng)
        fix, mask, saliency, _ = attention(scene, boxes, visible, cfg.size, 1, cfg.fixation_jitter, 0.0,
                                           cfg.saliency_sigma, rng)
        box = boxes[60:75, scene.hazard]
        centre = np.stack([(box[:, 0] + box[:, 2]) / 2, (box[:, 1] + box[:, 3]) / 2], 1)
        centre = np.clip(centre, 0, [cfg.size[1], cfg.size[0]])
        distances.append(np.linalg.norm(fix[60:75] - centre, axis=1).mean() / cfg.size[1])
        peak = np.array(np.unravel_index(saliency[70].argmax(), saliency[70].shape))[::-1]
        assert np.linalg.norm(peak - fix[70]) <= 2, "the saliency map peaks at the fixation"
    assert np.median(distances) < 0.12


def test_positive_frames_show_a_crash_cue_after_toa():
    c = clip(5, 1)
    flash = c.frames[TOA].astype(float).mean() - c.frames[TOA - 1].astype(float).mean()
    assert flash > 40  # the frame of the collision flashes white


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    cfg = load_preset("tiny")
    out = tmp_path_factory.mktemp("tiny")
    generate_dataset(cfg, out)
    return cfg, out


def test_round_trip_dada_small(tiny):
    cfg, out = tiny
    ds = open_dataset(out / "dada_small", "dada_small", "training", data_aug=True)
    jobs = [(cfg, "training", 1, i) for i in range(3)] + [(cfg, "training", 0, i) for i in range(3, 6)]
    expected = [dada_video(*job) for job in jobs]
    rows = [row for _, _, r in expected for row in r]
    assert len(ds) == len(rows)
    by_id = {c.video_id: c for _, c, _ in expected}
    for clip, (video_id, label, start, end, toa) in zip(ds, rows, strict=True):
        source = by_id[video_id]
        assert (clip.video_id, clip.label) == (video_id, label)
        assert clip.toa == (None if label == 0 else toa - start)
        window = slice(start, end + 1)
        np.testing.assert_array_equal(clip.fixations, source.fixations[window])
        np.testing.assert_array_equal(clip.fixation_mask, source.fixation_mask[window])
        np.testing.assert_allclose(clip.risk, source.risk[window], atol=1e-4)
        assert psnr(clip.frames, source.frames[window]) > 27
        assert np.abs(clip.saliency - source.saliency[window]).mean() < 0.03


def test_round_trip_dada2000(tiny):
    cfg, out = tiny
    ds = open_dataset(out / "dada2000", "dada2000", "testing")
    expected = {c.video_id: c for c in (dada_video(cfg, "testing", label, i)[1]
                                        for label, i in ((1, 8), (1, 9), (0, 10), (0, 11)))}
    assert sorted(c.video_id for c in ds) == sorted(expected)
    for clip in ds:
        source = expected[clip.video_id]
        assert (clip.label, clip.toa, clip.fps) == (source.label, source.toa, source.fps)
        np.testing.assert_array_equal(clip.fixations, source.fixations)
        np.testing.assert_array_equal(clip.frames, source.frames)  # PNG is lossless


def test_round_trip_dad(tiny):
    cfg, out = tiny
    ds = open_dataset(out / "dad", "dad", "testing")
    expected = [dad_clip(cfg, "testing", 1, 4)[2], dad_clip(cfg, "testing", 0, 5)[2]]
    assert [c.label for c in ds] == [1, 0]
    for clip, source in zip(ds, expected, strict=True):
        assert clip.toa == source.toa and clip.num_frames == 100 and clip.fps == 20.0
        assert psnr(clip.frames, source.frames) > 27
        np.testing.assert_allclose(clip.risk, source.risk, atol=1e-4)


def test_presets_load_and_a_mistyped_key_is_an_error():
    for name in ("tiny", "small", "bench"):
        cfg = load_preset(name)
        assert cfg.name == name and len(cfg.scene.size) == 2
    assert load_preset("bench").dada_small.splits["training"].positives >= 100
    with pytest.raises(Exception, match="nosie"):
        load_preset("tiny", **{"scene.nosie": 1})
    with pytest.raises(ValueError, match="unknown synthetic preset"):
        load_preset("huge")


def test_drive_synth_cli_writes_and_validates(tmp_path):
    out = tmp_path / "cli"
    command = [sys.executable, "-m", "drive.cli.synth", "synth=tiny", f"out={out}",
               "synth.formats=[dad]", "synth.dad.splits.training.positives=1", f"hydra.run.dir={tmp_path}/h"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "check:      clean" in done.stdout
    assert len(list((out / "dad" / "videos" / "training" / "positive").glob("*.mp4"))) == 1
    typo = subprocess.run(command[:-1] + ["synth.scene.nosie=0", f"hydra.run.dir={tmp_path}/h2"],
                          capture_output=True, text=True, timeout=120)
    assert typo.returncode != 0 and "nosie" in typo.stderr
