"""Visualisation conventions on a synthetic clip whose hazard position is known: colour order, alignment of
frames and fixations, pixel coordinates; and the figures from a recorded episode."""

import numpy as np
import pytest

from drive.data.synthetic import SceneConfig, generate_clip
from drive.env import EnvConfig, default_observer
from drive.inference.attention_record import record_attention
from drive.seeding import derive_rng
from drive.visualization import (
    attention_grid,
    fixation_trajectory,
    intervention_plot,
    overlay,
    score_curve,
    write_overlay_video,
)
from drive.visualization.figures import heat


def test_overlay_keeps_rgb_order_and_draws_points_at_x_y():
    frame = np.zeros((40, 80, 3), np.uint8)
    frame[..., 0] = 200  # pure red in RGB
    out = overlay(frame, None, fixation=(60.0, 10.0))
    assert (out[30, 5] == (200, 0, 0)).all()  # untouched pixels stay red: no BGR swap
    ring = np.argwhere((out == 255).all(axis=2))
    assert abs(ring[:, 1].mean() - 60) < 1.5 and abs(ring[:, 0].mean() - 10) < 1.5  # column x, row y
    hot = heat(np.array([[1.0]]), (4, 4))
    assert hot[0, 0, 0] > hot[0, 0, 2]  # the hottest jet colour is red in RGB, not blue


def test_recorded_fixations_line_up_with_the_known_hazard():
    cfg = SceneConfig(size=(48, 112), fixation_dropout=0.0, observers=1)
    clip = generate_clip(cfg, derive_rng(3, "viz"), 24, 6.0, 1, 20, video_id="viz/0")
    observer = default_observer(EnvConfig(), "cpu")
    gt = clip.fixations

    def oracle(obs, t):  # look where the driver will look next (the "recurrent state" counts the steps)
        x, y = gt[min(t + 1, len(gt) - 1)]
        return np.array([[1.0, x / 56 - 1, 1 - y / 24]], np.float32), t + 1

    def start(n):
        return 0

    record = record_attention(oracle, start, [clip], 0, observer, EnvConfig())
    assert record["frames"].shape == clip.frames.shape and (record["frames"] == clip.frames).all()
    assert np.isnan(record["fixation"][0]).all()  # no fixation before the first action
    # the fixation shown at frame t is the one chosen at t - 1, i.e. the ground truth of frame t
    np.testing.assert_allclose(record["fixation"][1:], gt[1:], atol=0.6)
    assert record["score"].shape == (24,) and np.isfinite(record["top_down"][1:]).all()
    masked = record_attention(oracle, start, [clip], 0, observer, EnvConfig(), mask_radius=6.0)
    x, y = (int(v) for v in np.round(record["fixation"][5]))
    assert (masked["frames"][5][y, x] == 0).all() and not (record["frames"][5][y, x] == 0).all()


@pytest.fixture
def record():
    rng = np.random.default_rng(0)
    t = 6
    return {"frames": rng.integers(0, 255, (t, 24, 40, 3), dtype=np.uint8), "bottom_up": rng.random((t, 3, 5)),
            "top_down": rng.random((t, 3, 5)), "fused": rng.random((t, 3, 5)),
            "foveated": rng.integers(0, 255, (t, 24, 40, 3), dtype=np.uint8), "rho": rng.random(t),
            "fixation": rng.random((t, 2)) * 20, "gt_fixation": rng.random((t, 2)) * 20, "gt_mask": np.ones(t, bool),
            "score": rng.random(t), "label": 1, "toa": 4, "fps": 2.0, "video_id": "x"}


def test_figures_and_video_are_produced(record, tmp_path):
    for figure in (attention_grid(record, [1, 3]), fixation_trajectory(record), score_curve(record),
                   intervention_plot(record, record)):
        figure.savefig(tmp_path / "f.png")
        assert (tmp_path / "f.png").stat().st_size > 1000
    path = write_overlay_video(record, tmp_path / "o.mp4")
    assert path.stat().st_size > 0
