"""drive-predict streams a video: the same scores and fixations as the whole clip played through DashCamEnv,
fixations on the picture (not the letterbox padding), an overlay written frame by frame, memory that does not
grow with the video, a warning when the video's frame rate does not fit the agent's, and clear errors."""

import json
import logging
import re
import subprocess
import sys
import tracemalloc

import cv2
import numpy as np
import pytest

from drive.agent import AgentConfig
from drive.cli.predict import main as predict_main
from drive.data import Clip, DataConfig, Letterbox
from drive.data.errors import DatasetError
from drive.data.transforms import LetterboxGeometry
from drive.data.video import VideoStreamWriter, count_frames, iter_frames, read_video, video_size, write_video
from drive.env import DashCamEnv
from drive.inference.predict import (
    load_run,
    load_video_clip,
    plan_sampling,
    play_stream,
    predict,
    render_step,
)
from drive.pretraining.saliency import SaliencyModelConfig
from drive.training.env_learner import LoopConfig, TrainConfig
from drive.training.registry import train

# The tiny run is trained on 48x112 frames at 5 steps per second (the tiny preset with frame_interval 2).
FRAME_SIZE, STEP_FPS = (48, 112), 5.0


@pytest.fixture(scope="module")
def checkpoint(tiny_root, tiny_saliency, tmp_path_factory):
    """An agent checkpoint of a tiny drive-train run (a few seconds), shared by every test of this module."""
    run = tmp_path_factory.mktemp("predict-run")
    cfg = TrainConfig(
        data=DataConfig(root=str(tiny_root), frame_interval=2, synthetic_preset=None),
        saliency=SaliencyModelConfig(checkpoint=str(tiny_saliency)),
        agent=AgentConfig(batch_size=16, updates_per_step=1, replay_size=1000),
        train=LoopConfig(epochs=1, env_batch=2, start_steps=16, eval_batch=4, max_train_clips=2),
    )
    train(cfg, run)
    path = run / "checkpoints" / "best.pt"
    payload = load_run(path)[0]
    assert tuple(payload["frame_size"]) == FRAME_SIZE and payload["step_fps"] == STEP_FPS
    return path


def noise_video(path, frames: int, size: tuple[int, int], fps: float, seed: int = 0):
    """Smoothed random frames (so saliency varies over the picture), written as MJPG."""
    rng = np.random.default_rng(seed)
    video = rng.integers(0, 255, (frames, *size, 3), dtype=np.uint8)
    video = np.stack([cv2.GaussianBlur(f, (5, 5), 0) for f in video])
    write_video(path, video, fps, codec="MJPG")
    return path


def whole_clip_reference(video, checkpoint, render: bool = False):
    """Rows (and rendered frames) of the whole clip played through DashCamEnv: every frame decoded, letterboxed
    and given the content box the dataset readers set."""
    payload, env_cfg, observer, agent = load_run(checkpoint)
    frame_size = tuple(payload["frame_size"])
    source_fps = read_video(video, [0])[1]
    interval = max(1, round(source_fps / payload["step_fps"]))
    frames = read_video(video, range(0, count_frames(video), interval))[0]
    geometry = LetterboxGeometry.of(frames.shape[1:3], frame_size)
    t = len(frames)
    clip = Clip(video_id="ref", frames=Letterbox(frame_size).frames(frames), fps=source_fps / interval, label=0,
                toa=None, fixations=np.zeros((t, 2), np.float32), fixation_mask=np.zeros(t, bool),
                meta={"content_box": (*geometry.offset, *geometry.content_size)})
    env = DashCamEnv([clip], observer, env_cfg, render_mode="rgb_array")
    obs, _ = env.reset(options={"clip_index": 0})
    hidden = agent.initial_hidden(1)
    rows, images = [], []
    for _ in range(t):
        if render:
            images.append(env.render())
        out = agent.act(obs[None], hidden, deterministic=True)
        action, hidden = out[0], out[-1]
        obs, _, _, _, info = env.step(action[0])
        rows.append({"step": info["step"], "time": info["time"], "score": info["score"],
                     "fixation_x": float(info["fixation"][0]), "fixation_y": float(info["fixation"][1])})
    return rows, images, clip.meta["content_box"]


def test_streaming_equals_the_whole_clip_through_the_env(checkpoint, tmp_path, caplog):
    # A tall 120x80 video: pillarboxed into 48x112 (picture in columns 40..71); 25 fps -> every 5th frame, 5
    # steps/s; 200 frames -> 40 steps, more than two bottom-up batches of 16.
    video = noise_video(tmp_path / "tall.avi", 200, (120, 80), 25.0)
    with caplog.at_level(logging.WARNING):
        result = predict(video, checkpoint, tmp_path / "out")
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING]  # 5 steps/s: what it was trained at
    expected, _, box = whole_clip_reference(video, checkpoint)
    assert box == (0, 40, 48, 32) and result["content_box"] == box
    assert len(result["steps"]) == 40
    assert result["steps"] == expected  # bit-equal: same decoding, batches and steps
    xs = np.array([r["fixation_x"] for r in result["steps"]])
    assert xs.min() >= 40 and xs.max() <= 71  # on the picture, never in the padding
    written = json.loads((tmp_path / "out" / "predictions.json").read_text())
    assert written["steps"] == expected and written["content_box"] == [0, 40, 48, 32]
    assert (tmp_path / "out" / "predictions.csv").read_text().count("\n") == 41


def test_whole_clip_loader_carries_the_content_box(tmp_path):
    video = noise_video(tmp_path / "wide.avi", 10, (30, 140), 5.0)
    clip = load_video_clip(video, FRAME_SIZE, STEP_FPS)
    rows = 30 * 112 // 140  # 24 rows of picture, 12 of padding above and below
    assert clip.meta["content_box"] == (12, 0, rows, 112) and clip.frames.shape == (10, *FRAME_SIZE, 3)
    assert clip.frames[:, :12].max() == 0 and clip.frames[:, -12:].max() == 0


def test_stream_frames_render_as_the_env_does(checkpoint, tmp_path):
    video = noise_video(tmp_path / "v.avi", 20, (60, 150), 5.0, seed=1)
    rows, images, box = whole_clip_reference(video, checkpoint, render=True)
    payload, _, observer, agent = load_run(checkpoint, cache=False)
    clip = load_video_clip(video, payload["frame_size"], payload["step_fps"])
    steps = list(play_stream(iter(clip.frames), observer, agent, box, clip.fps))
    assert [s.row for s in steps] == rows
    for step, image in zip(steps, images, strict=True):
        np.testing.assert_array_equal(render_step(step.frame, step.fused, step.looked_at), image)


def test_overlay_is_streamed_with_one_frame_per_step(checkpoint, tmp_path):
    video = noise_video(tmp_path / "v.avi", 35, (90, 160), 10.0, seed=2)  # 10 fps -> every 2nd frame: 18 steps
    result = predict(video, checkpoint, tmp_path / "out", overlay=True)
    overlay = tmp_path / "out" / "overlay.mp4"
    assert len(result["steps"]) == 18 and count_frames(overlay) == 18
    assert video_size(overlay) == FRAME_SIZE
    assert not list((tmp_path / "out").glob(".*partial*"))  # the temporary file was renamed into place
    assert cv2.VideoCapture(str(overlay)).get(cv2.CAP_PROP_FPS) == pytest.approx(5.0)


def test_peak_memory_does_not_grow_with_the_video(checkpoint, tmp_path):
    # Frames decoded at 240x320 (230 kB each): holding a video's frames, or its overlay frames, grows with it.
    # One call first, so that lazy imports and first-call allocations are not counted in the short run.
    predict(noise_video(tmp_path / "warm.avi", 5, (240, 320), 5.0), checkpoint, tmp_path / "warm", overlay=True)
    peaks = []
    for n in (30, 150):
        video = noise_video(tmp_path / f"v{n}.avi", n, (240, 320), 5.0, seed=n)
        tracemalloc.start()
        try:
            predict(video, checkpoint, tmp_path / f"out{n}", overlay=True)
            peaks.append(tracemalloc.get_traced_memory()[1])
        finally:
            tracemalloc.stop()
    assert peaks[1] - peaks[0] < 2 * 2**20, peaks  # the whole clip would add 120 * 230 kB = 27 MB


@pytest.mark.parametrize("source_fps, interval, warns", [
    (25.0, 5, False),  # 5 steps/s
    (27.0, 5, False),  # 5.4: within 10%
    (30.0, 6, False),
    (12.0, 2, True),  # 6 steps/s: 20% off
    (8.0, 2, True),  # 4
    (3.0, 1, True),  # slower than the trained step rate
    (5.0, 1, False),
])
def test_frame_rate_warning_threshold(source_fps, interval, warns):
    sampling = plan_sampling(source_fps, STEP_FPS)
    assert sampling.interval == interval
    message = sampling.warning("v.mp4")
    assert (message is not None) == warns
    if warns:
        assert f"{source_fps / interval:.2f} steps per second" in message and "trained at 5 steps" in message


def test_frame_rate_warning_is_logged(checkpoint, tmp_path, caplog):
    video = noise_video(tmp_path / "slow.avi", 6, (48, 112), 3.0)
    with caplog.at_level(logging.WARNING):
        result = predict(video, checkpoint, tmp_path / "out")
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warnings) == 1 and "3.00 steps per second" in warnings[0] and str(video) in warnings[0]
    assert result["warnings"] == warnings and len(result["steps"]) == 6


def test_cli_prints_the_frame_rate_warning(checkpoint, tmp_path):
    video = noise_video(tmp_path / "fast.avi", 12, (48, 112), 12.0)
    done = subprocess.run([sys.executable, "-m", "drive.cli.predict", str(video), "--checkpoint", str(checkpoint),
                           "--out", str(tmp_path / "out")], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "WARNING" in done.stderr and "6.00 steps per second" in done.stderr
    assert "6 steps at 6.00 per second" in done.stdout


def test_bad_videos_give_a_clear_error_naming_the_file(checkpoint, tmp_path, capsys):
    empty = tmp_path / "empty.avi"
    empty.write_bytes(b"")
    garbage = tmp_path / "garbage.mp4"
    garbage.write_bytes(b"not a video at all" * 100)
    headers_only = tmp_path / "no_frames.avi"
    writer = cv2.VideoWriter(str(headers_only), cv2.VideoWriter_fourcc(*"MJPG"), 5.0, (112, 48))
    writer.release()
    for bad in (tmp_path / "missing.mp4", empty, garbage, headers_only):
        with pytest.raises(DatasetError, match=re.escape(str(bad))):
            predict(bad, checkpoint, tmp_path / "out", overlay=True)
        assert predict_main([str(bad), "--checkpoint", str(checkpoint), "--out", str(tmp_path / "out"),
                             "--overlay"]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"error: {bad}: ") and "Traceback" not in err
    assert not (tmp_path / "out").exists() or not list((tmp_path / "out").iterdir())


def test_iter_frames_decodes_the_sampled_frames_one_at_a_time(tmp_path):
    video = noise_video(tmp_path / "v.avi", 11, (24, 40), 10.0)
    for interval in (1, 3, 11, 20):
        streamed = list(iter_frames(video, interval))
        expected = read_video(video, range(0, 11, interval))[0]
        assert len(streamed) == len(expected)
        np.testing.assert_array_equal(np.stack(streamed), expected)


def test_stream_writer_renames_into_place_or_leaves_nothing(tmp_path):
    frames = np.random.default_rng(0).integers(0, 255, (7, 32, 48, 3), dtype=np.uint8)
    path = tmp_path / "sub" / "out.avi"
    with VideoStreamWriter(path, 5.0) as writer:
        for frame in frames:
            writer.write(frame)
            assert writer.tmp.name.startswith(".out.") and writer.tmp.name.endswith(".partial.avi")
            assert writer.tmp.is_file() and not path.exists()
    assert count_frames(path) == 7 and video_size(path) == (32, 48)
    assert not list(path.parent.glob(".*partial*"))
    with pytest.raises(RuntimeError), VideoStreamWriter(tmp_path / "failed.avi", 5.0) as writer:
        writer.write(frames[0])
        raise RuntimeError("stopped half-way")
    assert not list(tmp_path.glob("*failed*")) and not list(tmp_path.glob(".*failed*"))
    writer = VideoStreamWriter(tmp_path / "wrong.avi", 5.0)
    writer.write(frames[0])
    with pytest.raises(ValueError, match="frame 1"):
        writer.write(frames[0, :16])
    writer.abort()
    with pytest.raises(ValueError, match="no frame"):
        VideoStreamWriter(tmp_path / "none.avi", 5.0).close()
    assert list(tmp_path.iterdir()) == [tmp_path / "sub"]


@pytest.mark.slow
def test_five_minute_1080p_video_stays_under_600_mb(checkpoint, tmp_path):
    """300 s at 6 fps = 1800 frames of 1080x1920, every frame a step, with the overlay."""
    from drive.benchmarks.memory import peak_rss_mb, write_pattern_video

    video = tmp_path / "long.avi"
    write_pattern_video(video, 1800, (1080, 1920), 6.0)
    peak_mb, _, stderr = peak_rss_mb([sys.executable, "-m", "drive.cli.predict", str(video), "--checkpoint",
                                      str(checkpoint), "--out", str(tmp_path / "out"), "--overlay"], timeout=1800)
    print(f"drive-predict peak RSS on 1800 frames of 1080x1920 with --overlay: {peak_mb:.0f} MB")
    assert peak_mb < 600
    assert count_frames(tmp_path / "out" / "overlay.mp4") == 1800
    assert len(json.loads((tmp_path / "out" / "predictions.json").read_text())["steps"]) == 1800
    assert "6.00 steps per second" in stderr  # 6 fps gives every frame: 20% faster than trained


def test_the_default_folder_is_one_per_video_path_and_nothing_is_replaced_unasked(checkpoint, tmp_path,
                                                                                   monkeypatch, capsys):
    """DADA-2000's categories each have a 001.avi: two of them get two folders; a second run into one folder is
    refused unless --overwrite, which also removes the earlier run's overlay when it writes none."""
    monkeypatch.chdir(tmp_path)
    a = noise_video(tmp_path / "1" / "001.avi", 6, FRAME_SIZE, STEP_FPS, seed=1)
    b = noise_video(tmp_path / "2" / "001.avi", 6, FRAME_SIZE, STEP_FPS, seed=2)
    assert predict_main([str(a), "--checkpoint", str(checkpoint), "--overlay"]) == 0
    assert predict_main([str(b), "--checkpoint", str(checkpoint)]) == 0
    folders = sorted((tmp_path / "predictions").iterdir())
    assert len(folders) == 2 and all(f.name.startswith("001-") for f in folders)
    videos = {json.loads((f / "predictions.json").read_text())["video"]: f for f in folders}
    assert set(videos) == {str(a), str(b)} and (videos[str(a)] / "overlay.mp4").is_file()
    capsys.readouterr()
    before = (videos[str(a)] / "predictions.csv").read_text()
    assert predict_main([str(b), "--checkpoint", str(checkpoint), "--out", str(videos[str(a)])]) == 2
    err = capsys.readouterr().err
    assert "already holds predictions.csv, predictions.json, overlay.mp4; pass --overwrite" in err
    assert (videos[str(a)] / "predictions.csv").read_text() == before  # nothing replaced
    assert predict_main([str(b), "--checkpoint", str(checkpoint), "--out", str(videos[str(a)]), "--overwrite"]) == 0
    assert json.loads((videos[str(a)] / "predictions.json").read_text())["video"] == str(b)
    assert not (videos[str(a)] / "overlay.mp4").exists()  # not video a's overlay beside video b's numbers


def test_a_truncated_video_is_predicted_with_a_warning(checkpoint, tmp_path):
    video = noise_video(tmp_path / "whole.avi", 40, FRAME_SIZE, STEP_FPS)
    cut = tmp_path / "cut.avi"
    cut.write_bytes(video.read_bytes()[: video.stat().st_size // 3])
    result = predict(cut, checkpoint, tmp_path / "out")
    assert 0 < len(result["steps"]) < 40
    warning, = [w for w in result["warnings"] if "truncated" in w]
    assert warning.startswith(f"{cut}: the container declares 40 frames (40 steps) but only {len(result['steps'])}")
    assert json.loads((tmp_path / "out" / "predictions.json").read_text())["warnings"] == result["warnings"]
    assert not [w for w in predict(video, checkpoint, tmp_path / "whole")["warnings"] if "truncated" in w]
