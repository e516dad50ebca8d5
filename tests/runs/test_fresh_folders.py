"""A new launch's default folder (``outputs/<app>/<time>``, one-second steps) is its own: the process makes it,
and a second launch in the same second, or a folder already there, gets ``<time>-1``, ``<time>-2``, ... Every
app's default run folder is made this way; a folder given with ``hydra.run.dir=`` is left to the run lock."""

from __future__ import annotations

import pickle
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from drive.cli._hydra import CONFIGS, _fresh_dir
from ..torchrun import ROOT, torchrun_env
from .racing import released_together

fresh = _fresh_dir.__wrapped__  # the uncached function: one call per launch


def test_the_first_free_name_is_made_and_nothing_there_is_reused(tmp_path):
    base = tmp_path / "outputs" / "train" / "2026-12-25_10-00-00"
    assert fresh(str(base)) == str(base) and base.is_dir()
    assert fresh(str(base)) == f"{base}-1"
    (tmp_path / "outputs" / "train" / "2026-12-25_10-00-00-2").mkdir()  # empty, but not this launch's
    assert fresh(str(base)) == f"{base}-3"
    assert sorted(p.name for p in base.parent.iterdir()) == [
        "2026-12-25_10-00-00", "2026-12-25_10-00-00-1", "2026-12-25_10-00-00-2", "2026-12-25_10-00-00-3"]


def test_under_torchrun_only_rank_0_makes_the_folder(tmp_path, monkeypatch):
    monkeypatch.setenv("RANK", "1")
    assert fresh(str(tmp_path / "run")) == str(tmp_path / "run") and not (tmp_path / "run").exists()


def _make(barrier, results, path):
    barrier.wait()
    results.put(fresh(path))


def test_two_launches_in_the_same_second_get_two_folders(tmp_path):
    for trial in range(20):
        base = str(tmp_path / f"trial{trial}" / "2026-12-25_10-00-00")
        made = released_together(_make, [(base,), (base,)])
        assert made == [base, f"{base}-1"], (trial, made)


def _dirs(mode: str) -> dict[str, str]:
    """Each app config's ``hydra.<mode>.dir`` (``mode``: run or sweep), by config file, where it sets one."""
    dirs = {}
    for path in sorted(Path(CONFIGS).glob("*.yaml")):
        node = ((yaml.safe_load(path.read_text()) or {}).get("hydra") or {}).get(mode) or {}
        if "dir" in node:
            dirs[path.name] = str(node["dir"])
    return dirs


def _run_dirs() -> dict[str, str]:
    return _dirs("run")


@pytest.mark.parametrize("name", sorted(n for n, d in _run_dirs().items() if "${now:" in d))
def test_every_apps_timestamped_run_folder_is_made_fresh(name):
    run_dir = _run_dirs()[name]
    assert "drive.fresh_dir:" in run_dir or "drive.run_dir:" in run_dir, (name, run_dir)


def _sweep_dirs() -> dict[str, str]:
    return _dirs("sweep")


@pytest.mark.parametrize("name", sorted(n for n, d in _sweep_dirs().items() if "${now:" in d))
def test_every_apps_timestamped_sweep_folder_is_made_fresh(name):
    assert _sweep_dirs()[name].startswith("${drive.fresh_dir:multirun/"), (name, _sweep_dirs()[name])


@pytest.mark.parametrize("name", ["synth.yaml", "features.yaml"])
def test_the_apps_without_a_preset_sweep_folder_get_their_own(name):
    assert _sweep_dirs()[name] == f"${{drive.fresh_dir:multirun/{name[:-5]}/${{now:%Y-%m-%d_%H-%M-%S}}}}"


LOAD_AND_READ = ("import pickle, sys; import drive.cli._hydra; "
                 "print(pickle.loads(sys.stdin.buffer.read()).hydra.sweep.dir)")


def test_a_job_in_another_process_reads_the_sweep_folder_its_launcher_made(tmp_path):
    """What Hydra does for a sweep: the launcher resolves the sweep folder once, copies the resolver cache into
    each job's config, and a parallel (joblib) or cluster (submitit) launcher pickles that config to a worker."""
    from omegaconf import OmegaConf

    node = {"hydra": {"sweep": {"dir": f"${{drive.fresh_dir:{tmp_path / 'sweep'}}}"}}}
    launcher, job = OmegaConf.create(node), OmegaConf.create({**node, "seed": 1})
    assert launcher.hydra.sweep.dir == str(tmp_path / "sweep")
    OmegaConf.copy_cache(from_config=launcher, to_config=job)
    done = subprocess.run([sys.executable, "-c", LOAD_AND_READ], input=pickle.dumps(job), capture_output=True,
                          env=torchrun_env(), cwd=ROOT, timeout=120)
    assert done.returncode == 0, done.stderr.decode()[-2000:]
    assert done.stdout.decode().strip() == str(tmp_path / "sweep")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sweep"]  # the worker made no sweep-1


def _synth(cwd: Path, *args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "drive.cli.synth", *args, "synth=tiny"], cwd=cwd,
                            env=torchrun_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_two_sweeps_started_together_run_in_two_folders_and_a_single_run_makes_none(tmp_path):
    given = "hydra.sweep.dir=${drive.fresh_dir:multirun/synth/together}"  # the default's resolver, one name
    procs = [_synth(tmp_path, "-m", f"out={tmp_path}/a{i},{tmp_path}/b{i}", given) for i in (1, 2)]
    for proc in procs:
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err[-2000:]
    sweeps = tmp_path / "multirun" / "synth"
    assert sorted(p.name for p in sweeps.iterdir()) == ["together", "together-1"]
    outs = set()
    for sweep in sweeps.iterdir():
        assert sorted(p.name for p in sweep.iterdir()) == ["0", "1", "multirun.yaml"]
        record = yaml.safe_load((sweep / "multirun.yaml").read_text())
        outs.add(next(o for o in record["hydra"]["overrides"]["task"] if o.startswith("out=")))
        for job in ("0", "1"):
            assert (sweep / job / ".hydra" / "overrides.yaml").is_file() and (sweep / job / "synth.log").is_file()
    assert outs == {f"out={tmp_path}/a1,{tmp_path}/b1", f"out={tmp_path}/a2,{tmp_path}/b2"}  # each its own record
    single = _synth(tmp_path, f"out={tmp_path}/c")
    _, err = single.communicate(timeout=300)
    assert single.returncode == 0, err[-2000:]
    assert sorted(p.name for p in sweeps.iterdir()) == ["together", "together-1"]  # no sweep folder for a run
    assert len(list((tmp_path / "outputs" / "synth").iterdir())) == 1
