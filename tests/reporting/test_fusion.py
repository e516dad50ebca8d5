"""``drive-report fusion``: on a tiny trained run, each setting's numbers are those of a direct play of the split
under that fusion (and the run's own setting gives its test's numbers); static rho = 0 and rho = 1 see different
fused maps; the table names the figure it writes; an existing output is kept without --overwrite; what is no
drive-train run, a missing checkpoint and a split without attention maps are one ``error:`` line each."""

import argparse
import dataclasses
import json

import numpy as np
import pytest
import torch

from drive.agent import AgentConfig
from drive.cli import report as cli
from drive.data import DataConfig, open_split
from drive.data.synthetic import generate_dataset
from drive.data.synthetic.pipeline import load_preset
from drive.env import EnvConfig, make_observer
from drive.evaluation.dumps import load_dump, played_dump
from drive.evaluation.explanation import explanation_metrics
from drive.evaluation.protocols import evaluate
from drive.inference.episodes import play_dataset
from drive.pretraining.saliency import SaliencyModelConfig
from drive.reporting import fusion
from drive.training.env_learner import LoopConfig, TrainConfig
from drive.training.registry import train
from drive.vision.saliency.config import build_model

SETTINGS = ["--rho", "0,1", "--margins", "0.5,1"]  # the run's own setting (dynamic, margin 0.5) among them


@pytest.fixture(scope="module")
def tiny_run(tiny_root, tiny_saliency, tmp_path_factory):
    """DRIVE's agent trained one epoch on two clips (dynamic fusion, margin 0.5: the defaults)."""
    cfg = TrainConfig(data=DataConfig(root=str(tiny_root), frame_interval=3, synthetic_preset=None),
                      saliency=SaliencyModelConfig(checkpoint=str(tiny_saliency)),
                      agent=AgentConfig(batch_size=8, updates_per_step=1, replay_size=1000),
                      train=LoopConfig(epochs=1, env_batch=2, start_steps=8, eval_batch=4, max_train_clips=2))
    run = tmp_path_factory.mktemp("fused")
    train(cfg, run)
    return run


@pytest.fixture(scope="module")
def analysed(tiny_run, tmp_path_factory):
    """``drive-report fusion RUN`` with two settings of each mode: (markdown path, its JSON, stdout)."""
    out = tmp_path_factory.mktemp("fusion_out") / "fusion.md"
    assert fusion.main([str(tiny_run), *SETTINGS, "--out", str(out)]) == 0
    return out, json.loads(out.with_suffix(".json").read_text())


def setting(result, mode, value):
    key = fusion.MODES[mode]
    (found,) = [s for s in result["settings"] if s["fusion"] == mode and s[key] == value]
    return found


def direct_play(run, fusion_name, value):
    """The test split played by hand under one fusion setting of the run's env, and scored as its test is."""
    cfg, _, _, payload = fusion.load_run(run)
    agent = fusion.restore_agent(cfg, payload)
    env_cfg = dataclasses.replace(cfg.env, fusion=fusion_name, **{fusion.MODES[fusion_name]: value})
    observer = make_observer(build_model(SaliencyModelConfig(checkpoint=payload["saliency_checkpoint"])), env_cfg)

    def policy(obs, hidden):
        return agent.act(obs, hidden, deterministic=True)[:2]

    played = play_dataset(policy, agent.initial_hidden, open_split(cfg.data, cfg.data.test_split), observer,
                          env_cfg, cfg.train.eval_batch)
    metrics = evaluate(played["scores"], played["labels"], played["toas"], played["fps"], protocol="corrected")
    return metrics | explanation_metrics(played_dump(played))


def test_each_setting_reports_what_playing_under_it_gives(analysed, tiny_run):
    _, result = analysed
    assert [(s["fusion"], s[fusion.MODES[s["fusion"]]]) for s in result["settings"]] == [
        ("static", 0.0), ("static", 1.0), ("dynamic", 0.5), ("dynamic", 1.0)]
    assert (result["split"], result["clips"], result["protocol"], result["checkpoint"]) == ("test", 4, "corrected",
                                                                                          "best.pt")
    assert [s["trained"] for s in result["settings"]] == [False, False, True, False]
    for mode, value in (("static", 1.0), ("dynamic", 1.0)):  # played after the first: bottom-up maps from the cache
        direct = direct_play(tiny_run, mode, value)
        reported = setting(result, mode, value)["metrics"]
        for key, *_ in fusion.METRICS:
            assert reported[key] == pytest.approx(direct[key], rel=1e-12, abs=1e-12), (mode, value, key)
    # the run's own setting on the whole test split is its test: the same numbers as its results.json
    test = json.loads((tiny_run / "results.json").read_text())["test"]
    own = setting(result, "dynamic", 0.5)["metrics"]
    for key in ("auc_video", "tta_fpr10", "explain_sim", "explain_cc", "explain_kld", "explain_nss"):
        assert own[key] == pytest.approx(test[key], rel=1e-12, abs=1e-12), key


def test_rho_zero_and_one_fuse_different_maps(analysed):
    _, result = analysed
    bottom_up, top_down = (setting(result, "static", v)["metrics"] for v in (0.0, 1.0))
    for key in ("explain_sim", "explain_cc", "explain_kld"):
        assert bottom_up[key] is not None and top_down[key] is not None
    assert bottom_up["explain_saliency_frames"] == top_down["explain_saliency_frames"] > 0
    assert bottom_up["explain_cc"] != top_down["explain_cc"] and bottom_up["explain_sim"] != top_down["explain_sim"]
    assert all(s["seconds"] > 0 for s in result["settings"]) and result["steps_per_setting"] > 0


def test_the_table_names_the_figure_it_writes(analysed):
    out, result = analysed
    png = out.with_suffix(".png")
    assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and result["figure"] == png.name
    text = out.read_text()
    assert f"]({png.name})" in text
    assert "| dynamic * | 0.5 |" in text and "| static | 1 |" in text
    assert "video AUC" in text and "TTA@FPR10" in text and "NSS" in text


def test_an_existing_out_is_kept_without_overwrite(tiny_run, tmp_path, capsys):
    out = tmp_path / "kept.md"
    out.write_text("earlier")
    argv = [str(tiny_run), "--rho", "0", "--margins", "0", "--max-clips", "2", "--out", str(out)]
    assert fusion.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "kept.md" in err and "--overwrite" in err and err.count("\n") == 1
    assert out.read_text() == "earlier" and not out.with_suffix(".json").exists()
    assert fusion.main([*argv, "--overwrite"]) == 0
    result = json.loads(out.with_suffix(".json").read_text())
    assert result["clips"] == 2 and [(s["fusion"], s["trained"]) for s in result["settings"]] == [
        ("static", False), ("dynamic", False), ("dynamic", True)]  # the run's own margin, 0.5, added
    static, dynamic = setting(result, "static", 0.0)["metrics"], setting(result, "dynamic", 0.0)["metrics"]
    assert static == dynamic  # rho = min(score, 0) = 0 at every step: static fusion at rho = 0, bottom-up only
    assert out.read_text().startswith("# Fusion analysis")


def refusal(argv, capsys, entry=fusion.main) -> str:
    assert entry([str(a) for a in argv]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and err.startswith("error: ") and "Traceback" not in err
    return err.strip()


def test_what_it_cannot_read_is_one_error_line(tiny_run, tmp_path, capsys):
    other = tmp_path / "baseline_run"
    other.mkdir()
    (other / "run.json").write_text(json.dumps({"kind": "baseline", "launches": []}))
    assert refusal([other], capsys) == (f"error: {other} is a drive-train-baseline run: fusion reads drive-train "
                                        "runs (an agent acting on the fused state)")
    assert not (other / "fusion.md").exists()
    empty = tmp_path / "empty"
    empty.mkdir()
    assert "fusion reads drive-train runs" in refusal([empty], capsys)
    assert refusal([tmp_path / "gone"], capsys) == f"error: {tmp_path / 'gone'}: no such run folder"
    said = refusal([tiny_run, "--checkpoint", "agent_epoch_009.pt", "--out", tmp_path / "x.md"], capsys)
    assert said.startswith(f"error: {tiny_run / 'checkpoints' / 'agent_epoch_009.pt'}: no such checkpoint")


def test_a_split_without_attention_maps_is_refused(tiny_run, tmp_path, capsys):
    generate_dataset(load_preset("tiny", formats=["dad"]), tmp_path / "data")
    payload = torch.load(tiny_run / "checkpoints" / "best.pt", map_location="cpu", weights_only=False)
    payload["config"]["data"] |= {"root": str(tmp_path / "data" / "dad"), "format": "dad", "test_split": "testing"}
    run = tmp_path / "on_dad"
    (run / "checkpoints").mkdir(parents=True)
    (run / "run.json").write_text((tiny_run / "run.json").read_text())
    torch.save(payload, run / "checkpoints" / "best.pt")
    said = refusal([run, "--out", tmp_path / "dad.md"], capsys)
    assert said.startswith(f"error: {tmp_path / 'data' / 'dad'} (dad): its testing split has no attention maps")
    assert not (tmp_path / "dad.md").exists()


def test_clips_of_one_class_are_refused_before_any_is_played(tiny_run, tmp_path, capsys):
    said = refusal([tiny_run, "--max-clips", "1", "--out", tmp_path / "one.md"], capsys)
    assert said.endswith("(--max-clips 1) are all accidents; the metrics need both classes: play more clips")
    assert not (tmp_path / "one.md").exists()


def test_drive_report_fusion_is_the_way_in(tmp_path, capsys):
    gone = tmp_path / "gone"
    assert refusal(["fusion", gone], capsys, entry=cli.main) == f"error: {gone}: no such run folder"


def test_values_are_parsed_and_checked():
    assert fusion.parse_values("0,0.5,1", "--rho") == [0.0, 0.5, 1.0] and fusion.parse_values("", "--rho") == []
    with pytest.raises(argparse.ArgumentTypeError, match="lie in"):
        fusion.parse_values("0,2", "--rho")
    assert fusion.GRID == (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
    env = EnvConfig(fusion="dynamic", rho=0.97, fusion_margin=0.5)
    assert fusion.setting_env(env, "static", 0.3) == dataclasses.replace(env, fusion="static", rho=0.3)
    assert fusion.setting_env(env, "dynamic", 1.0) == dataclasses.replace(env, fusion_margin=1.0)
    assert fusion.trained_setting(env) == ("dynamic", 0.5)


def test_writing_into_the_run_waits_for_no_one_and_takes_its_lock(tiny_run, capsys):
    """The default output goes into RUN: refused, nothing written, while another process holds RUN (its training
    still running, a resume); written, with RUN's lock held meanwhile and given back, once it is free."""
    import os
    import socket
    import subprocess
    import sys

    from drive.runs.run_folder import LOCK

    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        holder = {"pid": sleeper.pid, "host": socket.gethostname(), "app": "drive-train", "start": "now"}
        (tiny_run / LOCK).write_text(json.dumps(holder))
        argv = [str(tiny_run), "--rho", "0", "--margins", "", "--max-clips", "2"]
        said = refusal(argv, capsys)
        assert str(sleeper.pid) in said and "in use" in said
        assert not (tiny_run / "fusion.md").exists() and json.loads((tiny_run / LOCK).read_text()) == holder
    finally:
        sleeper.kill()
        sleeper.wait()
        (tiny_run / LOCK).unlink()
    assert fusion.main([*argv, "--overwrite"]) == 0
    assert (tiny_run / "fusion.md").is_file() and not (tiny_run / LOCK).exists()
    for name in ("fusion.md", "fusion.json", "fusion.png"):
        os.unlink(tiny_run / name)  # the module's other tests see the run as trained


# ------------------------------------------------------------------------------------- scripts/peak_coverage.py


def test_the_best_candidate_is_the_one_nearest_the_box_by_hand():
    from drive.env.fixation import looked_frames
    from drive.evaluation.explanation import box_distance

    from ..evaluation.builders import script

    module = script("peak_coverage")
    candidates = np.array([[[0, 0], [10, 10], [30, 30]],   # step 0 looks at frame 1: its box holds (30, 30)
                           [[0, 0], [12, 0], [50, 50]],    # step 1, frame 2: (12, 0) is 2 px from the box
                           [[5, 5], [6, 6], [7, 7]]], float)  # step 2, frame 2 again (the last frame)
    # frame 2's box: x in [0, 10], y in [10, 20]
    boxes = np.array([[np.nan] * 4, [25, 25, 35, 35], [0, 10, 10, 20]], float)
    np.testing.assert_allclose(module.best_candidates(candidates, boxes), [[30, 30], [0, 0], [7, 7]])
    # step 1: (0, 0) is 10 px above the box, (12, 0) sqrt(2^2 + 10^2): the first; step 2: (7, 7), 3 px, nearest
    np.testing.assert_allclose(box_distance(candidates[1], boxes[2]), [10, np.hypot(2, 10), np.hypot(40, 30)])
    no_box = np.full((3, 4), np.nan)
    np.testing.assert_allclose(module.best_candidates(candidates, no_box), candidates[:, 0])
    np.testing.assert_array_equal(looked_frames(4), [1, 2, 3, 3])


def test_peak_coverage_on_a_run_reproduces_the_road_ahead_and_bounds_every_rank(tiny_run, capsys):
    from drive.env.fixation import road_ahead

    from ..evaluation.builders import script

    module = script("peak_coverage")
    result = module.coverage(tiny_run, peaks=2)
    assert list(result) == ["road ahead", "peak 1", "peak 2", "best of road ahead + top 2 (privileged)"]
    dump = load_dump(tiny_run / "test_scores.npz")
    ahead = [np.broadcast_to(road_ahead((0.0, 0.0, float(h), float(w))), f.shape)
             for f, (h, w) in zip(dump["fixations"], dump["frame_size"], strict=True)]
    assert result["road ahead"] == explanation_metrics({**dump, "fixations": ahead})  # the run's own metrics code
    key = "explain_hazard_hit_rate"
    assert key in result["road ahead"]
    best = result["best of road ahead + top 2 (privileged)"][key]
    assert all(best >= rows[key] for rows in result.values())
    assert module.main([str(tiny_run), "--peaks", "2"]) == 0
    assert "| peak 2 |" in capsys.readouterr().out


def test_peak_coverage_refuses_what_is_no_run(tmp_path, capsys):
    from ..evaluation.builders import script

    assert script("peak_coverage").main([str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "Traceback" not in err
