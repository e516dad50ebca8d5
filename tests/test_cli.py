"""The command-line entry points, end to end on the tiny preset."""

import json

from drive.cli.data import main as data_main
from drive.cli.demo import main as demo_main


def test_demo_generates_validates_trains_and_evaluates(tmp_path, capsys):
    out, run = tmp_path / "demo", tmp_path / "run"
    assert demo_main(["--preset", "tiny", "--out", str(out), "--run-dir", str(run), "--workers", "1"]) == 0
    text = capsys.readouterr().out
    assert text.count("check:      clean") == 3  # dada_small, dada2000, dad
    assert "dada_small/training (as read, every 5 frames)" in text
    assert "| metric | validation | test |" in text and "| auc_video |" in text
    assert "experiment=drive_plus" in text  # the benchmark's best combination
    results = json.loads((run / "results.json").read_text())
    assert results["test"]["n_videos"] == 4 and results["history"][-1]["updates"] > 0
    meta = json.loads((out / "synth.json").read_text())
    assert meta["summary"]["layouts"]["dad"]["training"] == {"positives": 2, "negatives": 2, "frames": 400,
                                                            "list_rows": None}
    # a second demo into the same run folder is refused, naming it, and the first run's results stay
    before = (run / "results.json").read_bytes()
    assert demo_main(["--preset", "tiny", "--out", str(out), "--run-dir", str(run), "--workers", "1"]) == 2
    assert f"the run folder {run} is not empty" in capsys.readouterr().err
    assert (run / "results.json").read_bytes() == before
    # --experiment takes a preset the demo can run on its own data, and names the choices otherwise
    for name, said in (("nope", "'nope' is not a preset of configs/experiment/"),
                       ("../train", "'../train' is not a preset of configs/experiment/"),
                       ("sac_ae_mlnet", "sac_ae_mlnet sets data, saliency, which the demo keeps its own")):
        assert demo_main(["--preset", "tiny", "--out", str(tmp_path / "other"), "--experiment", name]) == 2
        err = capsys.readouterr().err
        assert said in err and "drive_plus" in err and "Traceback" not in err
    assert not (tmp_path / "other").exists()  # refused before anything was generated
    assert data_main(["summary", str(out / "dad"), "--split", "testing"]) == 0
    summary = capsys.readouterr().out
    assert "clips              2" in summary and "toa_seconds        [4.5, 4.5, 4.5]" in summary
    assert data_main(["validate", str(out / "dada2000")]) == 0


def test_the_demo_applies_every_preset_it_runs_as_drive_train_composes_it():
    """A preset that extends another (``drive_plus_dense``: ``- drive_plus``, then its own keys) included: the
    demo's agent and env settings equal those of ``drive-train experiment=<name>``."""
    import dataclasses

    from hydra import compose, initialize_config_dir

    import drive.cli.train  # noqa: F401  (registers train's schema)
    from drive.cli._hydra import CONFIGS, to_schema
    from drive.cli.demo import demo_experiments, with_experiment
    from drive.training.env_learner import TrainConfig

    runnable = sorted(name for name, extra in demo_experiments().items() if not extra)
    assert {"drive", "drive_plus", "drive_plus_dense", "drive_plus_info"} <= set(runnable)
    with initialize_config_dir(config_dir=CONFIGS, version_base=None):
        for name in runnable:
            node = compose("train", overrides=[f"experiment={name}"])
            composed = to_schema(TrainConfig, {k: v for k, v in node.items() if k != "hydra"})
            mine = with_experiment(TrainConfig(), name)
            assert dataclasses.asdict(mine.agent) == dataclasses.asdict(composed.agent), name
            assert dataclasses.asdict(mine.env) == dataclasses.asdict(composed.env), name
    dense = with_experiment(TrainConfig(), "drive_plus_dense")
    assert dense.env.fixation_supervision == "dense" and dense.agent.critic_encoder_grad == 0.0  # its own, its parent's
