"""Ground-truth boxes of the synthetic layouts: written with every video, read into ``Clip.meta["boxes"]`` in the
pixels of the returned frames, validated, and backfilled into datasets written before them byte for byte."""

import hashlib
import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from drive.data import DatasetError, Letterbox, Resize, open_dataset
from drive.data.base import BOX_CLASSES, BOX_WIDTH, load_boxes
from drive.data.synthetic import SceneConfig, generate_clip, generate_dataset
from drive.data.synthetic.generator import (
    OutputRefused,
    _differences,
    clip_boxes,
    dad_clip,
    dada_video,
    write_boxes,
)
from drive.data.synthetic.pipeline import load_preset
from drive.data.synthetic.render import render, scene_geometry, visible_mask, visible_pixels
from drive.data.synthetic.scene import simulate
from drive.data.validate import validate
from drive.seeding import derive_rng

SMALL = SceneConfig(size=(48, 112), observers=2)
CLASS_OF = {name: number for number, name in BOX_CLASSES.items()}

# sha256 of (frames, fixations, saliency, visible pixels) of two clips, taken from the renderer before the camera
# track and the boxes moved into scene_geometry: the refactor must leave every generated array as it was.
PINNED = {1: "388bda40b179221bef14ae3002cec78ded45ba2d3aac1c3d9564d023efd431c2",
          0: "df04d1280258f95173068a48bbb7cd9e1a3f0459ae5bd819f1649921048a4551"}


def pinned_clip(label: int):
    return generate_clip(SMALL, derive_rng(11, "pin", label), 30, 10.0, label, 22 if label else None)


@pytest.mark.parametrize("label", [1, 0])
def test_generated_arrays_are_those_of_the_renderer_before_the_refactor(label):
    clip = pinned_clip(label)
    digest = hashlib.sha256()
    for array in (clip.frames, clip.fixations, clip.saliency, clip.meta["visible_pixels"]):
        digest.update(np.ascontiguousarray(array).tobytes())
    assert digest.hexdigest() == PINNED[label]
    again = pinned_clip(label)
    assert again.frames.tobytes() == clip.frames.tobytes()
    assert again.meta["boxes"].tobytes() == clip.meta["boxes"].tobytes()


def test_boxes_are_the_renderer_boxes_of_the_visible_users_clipped_to_the_frame():
    clip = pinned_clip(1)
    rng = derive_rng(11, "pin", 1)
    scene = simulate(rng, SMALL, 30, 10.0, 1, 22)
    frames, raw, drawn = render(scene, SMALL.size, SMALL.noise, rng)
    np.testing.assert_array_equal(frames, clip.frames)
    visible = visible_mask(visible_pixels(scene, raw, drawn, SMALL.size))
    boxes = clip.meta["boxes"]
    h, w = SMALL.size
    assert boxes.shape == (30, len(scene.users), BOX_WIDTH) and boxes.dtype == np.float32
    assert visible.any() and (~visible).any()
    shown = boxes[visible]
    assert (shown[:, 4] == 1).all()
    assert (shown[:, 0] <= shown[:, 2]).all() and (shown[:, 1] <= shown[:, 3]).all()
    assert (shown[:, [0, 2]] >= 0).all() and (shown[:, [0, 2]] <= w).all()
    assert (shown[:, [1, 3]] >= 0).all() and (shown[:, [1, 3]] <= h).all()
    np.testing.assert_array_equal(boxes[..., :4][visible], np.clip(raw[visible], 0, [w, h, w, h]))
    classes = np.array([CLASS_OF[u.kind] for u in scene.users], np.float32)
    np.testing.assert_array_equal(boxes[..., 5], np.where(visible, classes, 0))
    assert (boxes[~visible] == 0).all()
    # the boxes alone, without rendering: the same bytes, and the same camera track (the shake after toa)
    rng = derive_rng(11, "pin", 1)
    _, alone = clip_boxes(SMALL, rng, 30, 10.0, 1, 22)
    assert alone.tobytes() == boxes.tobytes()
    rng = derive_rng(11, "pin", 1)
    track = scene_geometry(simulate(rng, SMALL, 30, 10.0, 1, 22), SMALL.size, rng)
    assert track.cameras[21].dx == 0 and track.cameras[25].dx != 0


def test_a_visible_box_frames_its_road_user():
    """Without noise, the frame inside a visible car's box differs from the same scene drawn without the car."""
    cfg = SceneConfig(size=(48, 112), noise=0.0, observers=1)
    rng = derive_rng(2, "frame", 0)
    scene = simulate(rng, cfg, 20, 10.0, 0, None)
    state = rng.bit_generator.state
    frames, raw, drawn = render(scene, cfg.size, 0.0, rng)
    boxes = generate_clip(cfg, derive_rng(2, "frame", 0), 20, 10.0, 0).meta["boxes"]
    k, i = (int(v) for v in np.argwhere(boxes[..., 4] > 0)[0])
    scene.users[i].z = np.full_like(scene.users[i].z, 1e4)  # send it beyond the far plane
    rng.bit_generator.state = state
    without = render(scene, cfg.size, 0.0, rng)[0]
    x1, y1, x2, y2 = boxes[k, i, :4]
    bw, bh = raw[k, i, 2] - raw[k, i, 0], raw[k, i, 3] - raw[k, i, 1]
    changed = np.abs(frames[k].astype(int) - without[k].astype(int)).sum(axis=2) > 0
    rows, cols = np.nonzero(changed)
    assert len(rows) >= 16
    # the body fills the box; its shadow reaches 6 % of the height below it and 5 % of the width beside it
    assert rows.min() >= np.floor(y1) - 1 and rows.max() <= np.ceil(y2 + 0.06 * bh) + 1
    assert cols.min() >= np.floor(x1 - 0.05 * bw) - 1 and cols.max() <= np.ceil(x2 + 0.05 * bw) + 1
    inside = changed[int(np.ceil(y1)):int(np.ceil(y2)), int(np.ceil(x1)):int(np.ceil(x2))]
    assert inside.mean() > 0.5, "most of the box shows the road user"


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    cfg = load_preset("tiny")
    out = tmp_path_factory.mktemp("tiny_boxes")
    generate_dataset(cfg, out)
    return cfg, out


def expected_boxes(source: np.ndarray, indices: np.ndarray, transform, size) -> np.ndarray:
    boxes = source[indices].copy()
    if transform is not None:
        shown = boxes[..., 4] > 0
        flat = boxes.reshape(-1, BOX_WIDTH)
        flat[:, 0:2] = transform.points(flat[:, 0:2], size)
        flat[:, 2:4] = transform.points(flat[:, 2:4], size)
        boxes = flat.reshape(boxes.shape)
        boxes[~shown] = 0
    return boxes


@pytest.mark.parametrize("transform", [None, Resize((60, 80)), Letterbox((96, 96))])
def test_readers_return_boxes_in_the_pixels_of_the_returned_frames(tiny, transform):
    cfg, out = tiny
    size = tuple(cfg.scene.size)
    ds = open_dataset(out / "dada_small", "dada_small", "training", frame_interval=2, transform=transform,
                      data_aug=True)
    sources = {c.video_id: c for c in (dada_video(cfg, "training", label, i)[1]
                                       for label, i in ((1, 0), (1, 1), (1, 2), (0, 3), (0, 4), (0, 5)))}
    for clip in ds:
        boxes = clip.meta["boxes"]
        np.testing.assert_array_equal(boxes, expected_boxes(sources[clip.video_id].meta["boxes"],
                                                            clip.frame_indices, transform, size))
        h, w = clip.size
        shown = boxes[..., 4] > 0
        assert (boxes[shown][:, [0, 2]] <= w).all() and (boxes[shown][:, [1, 3]] <= h).all()
        if isinstance(transform, Letterbox):
            top, left, rows, cols = clip.meta["content_box"]
            assert (boxes[shown][:, [1, 3]] >= top).all() and (boxes[shown][:, [1, 3]] < top + rows).all()
    dad = open_dataset(out / "dad", "dad", "testing")
    source = dad_clip(cfg, "testing", 1, 4)[2]
    np.testing.assert_array_equal(dad[0].meta["boxes"], source.meta["boxes"])
    dada2000 = open_dataset(out / "dada2000", "dada2000", "all", frame_interval=3)
    first = dada2000[0]
    assert first.meta["boxes"].shape[0] == first.num_frames


def test_backfill_writes_only_the_missing_boxes_byte_identical_without_touching_the_rest(tiny, tmp_path):
    cfg, out = tiny
    copy = tmp_path / "old"
    shutil.copytree(out, copy)
    boxes = sorted(p for p in copy.rglob("*.npy") if "boxes" in p.name or "boxes" in p.parts)
    originals = {p: p.read_bytes() for p in boxes}
    assert len(boxes) == 12 + 12 + 6  # one per video of dada_small, dada2000 and dad
    for path in boxes[::2]:
        path.unlink()
    others = {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in copy.rglob("*") if p.is_file() and p not in originals}
    written = write_boxes(cfg, copy, workers=1)
    assert sum(written.values()) == len(boxes[::2]) and set(written) == set(cfg.formats)
    assert {p: p.read_bytes() for p in boxes} == originals
    assert {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in others} == others
    assert write_boxes(cfg, copy) == {layout: 0 for layout in cfg.formats}
    assert not list(copy.rglob("*.partial*"))


def test_backfill_refuses_another_config_an_unfinished_dataset_and_a_foreign_folder(tiny, tmp_path):
    cfg, out = tiny
    with pytest.raises(OutputRefused, match=r"written with another config \(seed: 0 -> 5\)"):
        write_boxes(load_preset("tiny", seed=5), out)
    foreign = tmp_path / "foreign"
    (foreign / "dad").mkdir(parents=True)
    with pytest.raises(OutputRefused, match=r"foreign: not empty and holds no synth.json.*boxes_only"):
        write_boxes(cfg, foreign)
    with pytest.raises(OutputRefused, match=r"absent: no such folder"):
        write_boxes(cfg, tmp_path / "absent")
    unfinished = tmp_path / "unfinished"
    unfinished.mkdir()
    (unfinished / "synth.json").write_text(json.dumps({"config": json.loads((out / "synth.json").read_text())["config"],
                                                       "complete": False}))
    with pytest.raises(OutputRefused, match=r"unfinished: its generation did not finish"):
        write_boxes(cfg, unfinished)


def test_a_knob_added_after_a_dataset_was_written_counts_as_the_same_config_only_at_its_default():
    defaults = {"name": "tiny", "new": {"dim": 32}}
    saved = {"name": "bench"}
    assert _differences(saved, {"name": "bench", "new": {"dim": 32}}, defaults) == []
    assert _differences(saved, {"name": "bench", "new": {"dim": 8}}, defaults) == ["new: None -> {'dim': 8}"]


@pytest.mark.parametrize("edit, message", [
    (lambda a: a[:, :, :5], r"expected a \(frames, road users, 6\) float32 array, got \(4, 2, 5\)"),
    (lambda a: a.astype(np.float64), r"expected a .* float32 array, got \(4, 2, 6\) float64"),
    (lambda a: np.where(np.arange(6) == 0, np.nan, a)[:1].repeat(4, 0).astype(np.float32),
     r"frame 0, road user 0: NaN or inf values"),
    (lambda a: _set(a, (2, 1, 0), 50.0), r"frame 2, road user 1: a box needs x1 <= x2 and y1 <= y2"),
    (lambda a: _set(a, (3, 0, 5), 7.0), r"frame 3, road user 0: class id must be one of 1 \(car\)"),
    (lambda a: _set(a, (1, 0, 4), 0.0), r"frame 1, road user 0: a row with score 0 .* must be all zeros"),
    (lambda a: _set(a, (1, 1, 2), 41.0), r"frame 1, road user 1: box outside the 40x24 frame"),
])
def test_a_bad_boxes_file_is_an_error_naming_the_file_and_the_row(tmp_path, edit, message):
    good = np.zeros((4, 2, BOX_WIDTH), np.float32)
    good[:, 0] = (2, 3, 10, 12, 1, 1)
    good[:, 1] = (20, 1, 30, 20, 1, 3)
    path = tmp_path / "boxes" / "000001.npy"
    path.parent.mkdir()
    np.save(path, good)
    assert load_boxes(path, 4, (24, 40)).tobytes() == good.tobytes()
    np.save(path, edit(good.copy()))
    with pytest.raises(DatasetError, match=f"{path}: {message}"):
        load_boxes(path, 4, (24, 40))
    with pytest.raises(DatasetError, match=rf"{path}: has 4 rows but frame 5 needs row 6"):
        np.save(path, good)
        load_boxes(path, 6)


def _set(array: np.ndarray, where: tuple, value: float) -> np.ndarray:
    array[where] = value
    return array


def test_the_reader_and_the_validator_name_a_broken_boxes_file(tiny, tmp_path):
    cfg, out = tiny
    copy = tmp_path / "dad"
    shutil.copytree(out / "dad", copy)
    path = copy / "boxes" / "testing" / "positive" / "000005.npy"
    boxes = np.load(path)
    k, i = (int(v) for v in np.argwhere(boxes[..., 4] > 0)[0])
    boxes[k, i, 0] = boxes[k, i, 2] + 1
    np.save(path, boxes)
    short = copy / "boxes" / "testing" / "negative" / "000006.npy"
    np.save(short, np.load(short)[:50])
    with pytest.raises(DatasetError, match=rf"{path}: frame {k}, road user {i}: a box needs x1 <= x2 .*"
                                           r"\(clip testing/positive/000005 of "):
        open_dataset(copy, "dad", "testing")[0]
    problems = validate(copy, "dad")
    assert any(p.startswith(f"{path}: frame {k}, road user {i}: a box needs x1 <= x2") for p in problems)
    assert f"{copy}/boxes/testing/negative/000006.npy: has 50 rows, the video 100 frames (one row per frame)" \
        in problems
    assert len(problems) == 2


def test_drive_synth_boxes_only_fills_a_dataset_written_without_boxes(tmp_path):
    out = tmp_path / "data"
    cfg = load_preset("tiny", formats=["dad"], **{"dad.splits.testing.positives": 0,
                                                  "dad.splits.testing.negatives": 0})
    generate_dataset(cfg, out)
    for path in (out / "dad" / "boxes").rglob("*.npy"):
        path.unlink()
    command = [sys.executable, "-m", "drive.cli.synth", "synth=tiny", f"out={out}", "boxes_only=true",
               "synth.formats=[dad]", "synth.dad.splits.testing.positives=0", "synth.dad.splits.testing.negatives=0",
               f"hydra.run.dir={tmp_path}/h"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "dad         boxes: wrote 4 missing file(s)" in done.stdout and "check:      clean" in done.stdout
    assert len(list((out / "dad" / "boxes").rglob("*.npy"))) == 4
