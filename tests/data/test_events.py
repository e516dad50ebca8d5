"""Synthetic event frames (hazard onset, visible cue, near miss) and kinematics: how they are defined, written,
read back as step indices, and validated; and that adding them changed no generated frame."""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import numpy as np
import pytest

from drive.data import DatasetError, open_dataset
from drive.data.base import EVENT_NAMES, KINEMATICS_COLUMNS, KINEMATICS_WIDTH, ClipRecord
from drive.data.synthetic import SceneConfig, generate_clip, generate_dataset
from drive.data.synthetic.generator import dad_clip, dada_video
from drive.data.synthetic.pipeline import load_preset
from drive.data.synthetic.render import MIN_VISIBLE_PIXELS, render, visible_mask, visible_pixels
from drive.data.synthetic.scene import TTC_HORIZON, RoadUser, Scene, simulate
from drive.data.validate import validate
from drive.seeding import derive_rng

SCENE = SceneConfig(size=(48, 112), observers=2)
COLUMN = {name: i for i, name in enumerate(KINEMATICS_COLUMNS)}


def _digest(clip, h) -> None:
    for name in ("frames", "saliency", "fixations", "fixation_mask", "risk"):
        h.update(np.ascontiguousarray(getattr(clip, name)).tobytes())
    h.update(np.ascontiguousarray(clip.meta["focus"]).tobytes())


def test_events_and_kinematics_leave_the_generated_clips_byte_identical():
    """The hashes were taken with the generator as it was before events and kinematics existed: they draw no
    random numbers, so every frame, map, fixation and risk value of the presets stays the same."""
    cfg = load_preset("tiny")
    h = hashlib.sha256()
    for split, label, index in (("training", 1, 0), ("training", 0, 3), ("testing", 1, 8)):
        _, clip, rows = dada_video(cfg, split, label, index)
        _digest(clip, h)
        h.update(repr(rows).encode())
    _digest(dad_clip(cfg, "training", 1, 0)[2], h)
    assert h.hexdigest() == "c361b2ddef735dcc41dada67a8869841dee0eec88735adefe30aa8710ff91f4c"
    h = hashlib.sha256()
    _digest(dada_video(load_preset("small"), "training", 1, 0)[1], h)
    assert h.hexdigest() == "25a55c1698a13fbfdf20dfa4ac40f0f8ada438426f6178e135ea11a3281a989d"


# ------------------------------------------------------------------------------------------------ definitions


def _box_scene(zs: list[float], frames: int = 1) -> Scene:
    users = [RoadUser("car", "traffic", 1.8, 1.5, np.zeros(3), "rear", np.zeros(frames), np.full(frames, z),
                      np.zeros(frames, bool)) for z in zs]
    return Scene(10.0, np.full(frames, 10.0), np.zeros(frames), users, 0, None, None, None, {})


def test_visible_pixels_count_box_pixels_in_the_frame_not_covered_by_nearer_users():
    scene = _box_scene([30.0, 10.0, 20.0])
    # (u0, v0, u1, v1): user 0 (far) 10x10 at columns 0..9; user 1 (near) covers its right half; user 2 lies
    # half outside the frame (only columns 95..99 of rows 0..3 show); pixel centres at integers, [u0, u1).
    boxes = np.array([[[0.0, 0.0, 10.0, 10.0], [5.0, -3.0, 12.5, 10.0], [94.2, -2.0, 105.0, 3.5]]], np.float32)
    drawn = np.ones((1, 3), bool)
    pixels = visible_pixels(scene, boxes, drawn, (20, 100))
    assert pixels.tolist() == [[50, 8 * 10, 5 * 4]]
    assert pixels.dtype == np.int32
    drawn[0, 1] = False  # a user the renderer does not draw neither shows nor hides anything
    assert visible_pixels(scene, boxes, drawn, (20, 100)).tolist() == [[100, 0, 20]]
    assert visible_mask(np.array([[MIN_VISIBLE_PIXELS - 1, MIN_VISIBLE_PIXELS]])).tolist() == [[False, True]]


def _world(seed: int, label: int, frames: int = 90, fps: float = 30.0, cfg: SceneConfig | None = None):
    cfg = cfg or SceneConfig(hazard_lead_time=(2.0, 5.0), size=(48, 112))
    toa = 75 if label else None
    scene = simulate(derive_rng(seed, "events", label), cfg, frames, fps, label, toa)
    _, boxes, drawn = render(scene, tuple(cfg.size), 0.0, derive_rng(seed, "render"))
    return scene, visible_mask(visible_pixels(scene, boxes, drawn, tuple(cfg.size)))


def test_the_cue_is_the_first_frame_from_the_onset_on_where_the_road_user_is_visible():
    later = 0
    for seed in range(12):
        for label in (1, 0):
            scene, visible = _world(seed, label)
            clip = generate_clip(SceneConfig(hazard_lead_time=(2.0, 5.0), size=(48, 112), observers=1),
                                 derive_rng(seed, "events", label), 90, 30.0, label, 75 if label else None)
            for user, onset, cue in ((scene.hazard, "onset", "cue"),
                                     (scene.near_miss, "near_miss_onset", "near_miss_cue")):
                start, seen = clip.meta[onset], clip.meta[cue]
                if user is None:
                    assert start is None and seen is None
                    continue
                assert start is not None
                if seen is None:
                    assert not visible[start:, user].any()
                else:
                    assert start <= seen and visible[seen, user] and not visible[start:seen, user].any()
                    later += seen > start
    assert later > 0, "some road users come into view only after their manoeuvre starts"


def test_the_near_miss_onset_is_the_first_frame_of_its_manoeuvre():
    checked = 0
    for seed in range(40):
        scene, _ = _world(seed, 0)
        if scene.near_miss is None:
            assert scene.style["near_miss_kind"] is None and scene.near_miss_onset is None
            continue
        user, onset = scene.users[scene.near_miss], scene.near_miss_onset
        assert user.role == "near_miss" and onset is not None
        if scene.style["near_miss_kind"] == "braking":  # its brake lights come on with the manoeuvre
            assert user.brake[onset] and not user.brake[:onset].any()
        elif onset > 0:  # before the manoeuvre it keeps its lane (or its place on the sidewalk)
            assert np.ptp(user.x[:onset]) < 1e-9 and abs(user.x[min(onset + 3, len(user.x) - 1)] - user.x[0]) > 1e-6
        checked += 1
    assert checked > 20


def test_kinematics_rank_the_road_users_nearest_to_a_collision_first():
    clip = generate_clip(SCENE, derive_rng(1, "kinematics"), 60, 10.0, 1, 45)
    k = clip.meta["kinematics"]
    assert k.shape == (60, KINEMATICS_WIDTH) and k.dtype == np.float32 and KINEMATICS_WIDTH == 33
    np.testing.assert_allclose(k[:, COLUMN["ego_speed"]][:45], k[0, 0])
    risk = clip.risk
    np.testing.assert_allclose(k[:, COLUMN["user0_ttc"]], np.minimum(risk, TTC_HORIZON), rtol=1e-6)
    np.testing.assert_array_equal(k[:, COLUMN["user0_on_course"]], np.isfinite(risk))
    ttcs = k[:, [COLUMN[f"user{j}_ttc"] for j in range(4)]]
    on = k[:, [COLUMN[f"user{j}_on_course"] for j in range(4)]].astype(bool)
    for row_ttc, row_on in zip(ttcs, on, strict=True):
        assert (np.diff(row_on.astype(int)) <= 0).all()  # users on course come first ...
        assert (np.diff(row_ttc[row_on]) >= 0).all()  # ... soonest first
    visible = k[:, [COLUMN[f"user{j}_visible"] for j in range(4)]]
    assert visible.sum(axis=1).max() <= 4 and set(np.unique(visible)) <= {0.0, 1.0}
    shown = visible_mask(clip.meta["visible_pixels"]).sum(axis=1)
    assert (visible.sum(axis=1) <= shown).all()


def test_kinematics_pad_missing_road_users_with_zeros():
    lone = SceneConfig(size=(48, 112), observers=1, vehicles=(0, 0), pedestrians=False, oncoming_rate=0.0,
                       near_miss_rate=0.0)
    clip = generate_clip(lone, derive_rng(2, "lone"), 20, 10.0, 0)
    users = int(clip.meta["kinematics"][0, COLUMN["user0_present"]])  # a lead vehicle, or nobody
    assert users in (0, 1)
    np.testing.assert_array_equal(clip.meta["kinematics"][:, 1 + 8 * users:], 0.0)


def test_a_negative_has_no_hazard_events():
    clip = generate_clip(SCENE, derive_rng(0, "negative"), 30, 10.0, 0)
    assert clip.meta["onset"] is None and clip.meta["cue"] is None


# ------------------------------------------------------------------------------------------------ files


def test_sampled_event_is_the_first_sampled_frame_at_or_after_the_event():
    record = ClipRecord("1/001", 1, 3, 32, 20, "list:1")  # samples 3, 8, 13, 18, 23, 28 at interval 5
    assert [record.sampled_event(f, 5) for f in (-1, 0, 3, 4, 8, 9, 28, 29)] == [None, 0, 0, 1, 1, 2, 5, None]
    assert record.sampled_toa(5) == 3  # the accident: the last sampled frame at or before it
    assert record.sampled_event(20, 1) == 17


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> tuple:
    cfg = load_preset("tiny", formats="[dada_small,dad,dada2000]")
    out = tmp_path_factory.mktemp("events")
    generate_dataset(cfg, out)
    return cfg, out


@pytest.fixture
def copy(tiny, tmp_path):
    def copy_layout(layout: str) -> Path:
        return Path(shutil.copytree(tiny[1] / layout, tmp_path / layout))

    return copy_layout


def test_events_and_kinematics_files_hold_the_clips_values(tiny):
    cfg, out = tiny
    _, clip, _ = dada_video(cfg, "training", 1, 0)
    text = (out / "dada_small" / "training" / "events" / "3" / "001_events.txt").read_text()
    assert text == "".join(f"{name} {-1 if clip.meta[name] is None else clip.meta[name]}\n" for name in EVENT_NAMES)
    assert text.splitlines()[0] == f"onset {clip.meta['onset']}" and clip.meta["onset"] >= 0
    stored = np.load(out / "dada_small" / "training" / "kinematics" / "3" / "001_kinematics.npy")
    assert stored.dtype == np.float32 and stored.shape == (clip.num_frames, KINEMATICS_WIDTH)
    np.testing.assert_array_equal(stored, clip.meta["kinematics"])
    negative = (out / "dad" / "events" / "training" / "negative" / "000003.txt").read_text().splitlines()
    assert negative[:2] == ["onset -1", "cue -1"]
    assert (out / "dada2000" / "3" / "001" / "events.txt").read_text() == text
    for layout in ("dada_small", "dad", "dada2000"):
        assert validate(out / layout, layout) == []


def test_readers_load_events_as_steps_and_kinematics_sampled_like_the_frames(tiny):
    cfg, out = tiny
    ds = open_dataset(out / "dada_small", "dada_small", "training", frame_interval=5, data_aug=True)
    sources = {c.video_id: c for c in (dada_video(cfg, "training", label, i)[1]
                                       for label, i in [(1, 0), (1, 1), (1, 2), (0, 3), (0, 4), (0, 5)])}
    starts = set()
    for clip in ds:
        source, start = sources[clip.video_id], clip.meta["start"]
        starts.add(start)
        for name in EVENT_NAMES:
            frame = source.meta[name]
            assert clip.meta["event_frames"][name] == (-1 if frame is None else frame)
            expected = None if frame is None else max(0, -((start - frame) // 5))
            if expected is not None and start + 5 * expected > clip.meta["end"]:
                expected = None
            assert clip.meta[name] == expected, (clip.video_id, start, name)
        np.testing.assert_array_equal(clip.meta["kinematics"], source.meta["kinematics"][clip.frame_indices])
        assert clip.meta["kinematics"].shape == (clip.num_frames, KINEMATICS_WIDTH)
        if clip.label:
            assert clip.meta["onset"] < clip.toa and clip.meta["cue"] >= clip.meta["onset"]
        else:
            assert clip.meta["onset"] is None and clip.meta["cue"] is None
    assert starts == {0, 3}  # both temporal crops were read
    dad = open_dataset(out / "dad", "dad", "testing", frame_interval=2)
    source = dad_clip(cfg, "testing", 1, 4)[2]
    assert dad[0].meta["onset"] == -(-source.meta["onset"] // 2)
    assert dad[0].meta["kinematics"].shape == (50, KINEMATICS_WIDTH)
    d2k = open_dataset(out / "dada2000", "dada2000", "all")
    assert all(c.meta["kinematics"].shape == (c.num_frames, KINEMATICS_WIDTH) for c in d2k)
    assert [c.meta["onset"] is None for c in d2k] == [c.label == 0 for c in d2k]


def test_a_dataset_without_events_has_no_event_keys(copy):
    root = copy("dad")
    shutil.rmtree(root / "events")
    shutil.rmtree(root / "kinematics")
    clip = open_dataset(root, "dad", "training")[0]
    assert not {"onset", "cue", "near_miss_onset", "kinematics"} & set(clip.meta)
    assert validate(root, "dad") == []


def _rows(path: Path) -> list[str]:
    return path.read_text().splitlines()


def _write(path: Path, rows: list[str]) -> None:
    path.write_text("".join(r + "\n" for r in rows))


def test_bad_events_are_named_with_file_and_line(copy):
    root = copy("dada_small")
    positive = root / "training" / "events" / "3" / "001_events.txt"  # toa 24 of 33 frames
    _write(positive, ["onset 30", "cue 7.5", "near_miss_onset 99", "near_miss_cue 1", "colour 3", "onset 2"])
    negative = root / "training" / "events" / "0" / "004_events.txt"
    _write(negative, ["onset 4", "cue 3", "near_miss_onset -1", "near_miss_cue 5"])
    missing = root / "testing" / "events" / "2" / "010_events.txt"
    _write(missing, _rows(missing)[:2] + ["near_miss_onset -2"])
    problems = validate(root, "dada_small")
    assert problems == [
        f"{positive}:2: the frame of 'cue' must be an integer (-1 for none), got '7.5'",
        f"{positive}:5: unknown event 'colour'; expected one of onset, cue, near_miss_onset, near_miss_cue",
        f"{positive}:6: event 'onset' given twice (first on line 1)",
        f"{positive}:3: near_miss_onset frame 99 beyond the video's 33 frames",
        f"{positive}:4: near_miss_cue 1 comes before near_miss_onset 99",
        f"{positive}:1: a positive's onset must be a frame before its accident frame 24, got 30",
        f"{negative}:2: cue 3 comes before onset 4",
        f"{negative}:4: near_miss_cue 5 but near_miss_onset is -1 (no cue without an onset)",
        f"{negative}:1: a negative has no hazard: its onset must be -1, got 4",
        f"{missing}:3: the frame of 'near_miss_onset' must be a 0-based frame index or -1 for none, got -2",
    ]
    _write(missing, _rows(missing)[:2])
    assert f"{missing}: missing event(s) near_miss_onset, near_miss_cue (every file names onset, cue, " \
           "near_miss_onset, near_miss_cue)" in validate(root, "dada_small")
    with pytest.raises(DatasetError, match=r"001_events\.txt:2: the frame of 'cue' must be an integer"):
        open_dataset(root, "dada_small", "training")[0]


def test_bad_kinematics_files_are_named(copy):
    root = copy("dad")
    short = root / "kinematics" / "training" / "positive" / "000001.npy"
    np.save(short, np.load(short)[:-1])
    wide = root / "kinematics" / "training" / "negative" / "000003.npy"
    np.save(wide, np.zeros((100, 5), np.float32))
    broken = root / "kinematics" / "testing" / "positive" / "000005.npy"
    values = np.load(broken)
    values[7, 3] = np.nan
    np.save(broken, values)
    text = root / "kinematics" / "testing" / "negative" / "000006.npy"
    text.write_text("not an array")
    problems = validate(root, "dad")
    assert problems[:3] == [
        f"{short}: has 99 rows, the video 100 frames (one row per frame)",
        f"{wide}: expected a (frames, 33) float32 array, got (100, 5) float32",
        f"{broken}: row 7 (frame 7) holds NaN or inf values",
    ]
    assert len(problems) == 4 and problems[3].startswith(f"{text}: not a readable .npy array")
    with pytest.raises(DatasetError, match="row 7"):
        open_dataset(root, "dad", "testing")[0]


def test_dataset_ids_of_the_tiny_preset_are_what_the_file_tests_assume(tiny):
    """The damage tests above name files by id: a positive 3/001 with toa 24 in a 33-frame video, negatives."""
    cfg, out = tiny
    assert (out / "dada_small" / "training" / "training.txt").read_text().splitlines()[0] == "3/001 1 0 29 24"
    assert (out / "dada_small" / "testing" / "events" / "2" / "010_events.txt").is_file()
    assert (out / "dada_small" / "training" / "events" / "0" / "004_events.txt").is_file()
