"""A new launch's default folder (``outputs/<app>/<time>``, one-second steps) is its own: the process makes it,
and a second launch in the same second, or a folder already there, gets ``<time>-1``, ``<time>-2``, ... Every
app's default run folder is made this way; a folder given with ``hydra.run.dir=`` is left to the run lock."""

from __future__ import annotations

import multiprocessing
from pathlib import Path

import pytest
import yaml

from drive.cli._hydra import CONFIGS, _fresh_dir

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
    context = multiprocessing.get_context("fork")
    for trial in range(20):
        base = str(tmp_path / f"trial{trial}" / "2026-12-25_10-00-00")
        barrier, results = context.Barrier(2), context.Queue()
        procs = [context.Process(target=_make, args=(barrier, results, base)) for _ in range(2)]
        for proc in procs:
            proc.start()
        made = sorted(results.get(timeout=120) for _ in procs)
        for proc in procs:
            proc.join()
        assert made == [base, f"{base}-1"], (trial, made)


def _run_dirs() -> dict[str, str]:
    dirs = {}
    for path in sorted(Path(CONFIGS).glob("*.yaml")):
        run = ((yaml.safe_load(path.read_text()) or {}).get("hydra") or {}).get("run") or {}
        if "dir" in run:
            dirs[path.name] = str(run["dir"])
    return dirs


@pytest.mark.parametrize("name", sorted(n for n, d in _run_dirs().items() if "${now:" in d))
def test_every_apps_timestamped_run_folder_is_made_fresh(name):
    run_dir = _run_dirs()[name]
    assert "drive.fresh_dir:" in run_dir or "drive.run_dir:" in run_dir, (name, run_dir)
