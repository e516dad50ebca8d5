"""One process at a time in a run folder: the lock (``run.lock``, made with an exclusive create) that every app
takes before Hydra or the app writes there, a new run's launch and ``resume=`` alike. Of two launches at the same
moment exactly one holds the folder; a live holder is named, a dead one's lock is named as stale and
taken over by ``resume=``, never one of another host; the lock goes
when its process exits, also on SIGTERM. The apps that are no training run (drive-cache, drive-features) refuse
a folder holding another run, and a refused sweep leaves the sweep folder's record as it was."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time

import pytest

from drive.runs.preflight import PreflightError
from drive.runs.run_folder import (
    LOCK,
    claim_run_folder,
    hold_run_folder,
    holds_run_folder,
    lock_run_folder,
    release_run_folder,
)

from ..torchrun import ROOT, torchrun_env
from .racing import released_together


def _claim(barrier, results, folder) -> None:
    barrier.wait()
    try:
        claim_run_folder(folder, "agent")
    except PreflightError as err:
        results.put(("refused", str(err)))
    else:
        results.put(("claimed", os.getpid()))


def test_of_two_processes_claiming_one_folder_at_once_exactly_one_holds_it(tmp_path):
    for trial in range(20):
        folder = tmp_path / f"run{trial}"
        outcomes = released_together(_claim, [(folder,), (folder,)])
        (_, winner), (refused, said) = outcomes
        assert [o[0] for o in outcomes] == ["claimed", "refused"], (trial, outcomes)
        assert f"process {winner} on {socket.gethostname()}" in said or "names no holder" in said
        assert json.loads((folder / LOCK).read_text())["pid"] == winner


def _sleeper() -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", "import time; time.sleep(120)"])


def _lock_of(folder, pid: int) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / LOCK).write_text(json.dumps({"pid": pid, "host": socket.gethostname(), "app": "drive-train",
                                           "started": "2026-01-01T00:00:00+00:00"}))


def test_a_live_holder_is_named_a_dead_ones_lock_is_stale_and_removing_it_takes_over(tmp_path):
    folder = tmp_path / "run"
    other = _sleeper()
    try:
        _lock_of(folder, other.pid)
        with pytest.raises(PreflightError) as err:
            claim_run_folder(folder, "agent")
        assert (f"the run folder {folder} is in use by process {other.pid} on {socket.gethostname()} (drive-train, "
                f"since 2026-01-01T00:00:00+00:00), which holds {folder / LOCK}") in str(err.value)
    finally:
        other.kill()
        other.wait()
    with pytest.raises(PreflightError) as err:
        claim_run_folder(folder, "agent")
    stale = f"the run folder {folder} has a stale lock: {folder / LOCK} was left by process {other.pid}"
    assert stale in str(err.value)
    assert f"resume={folder} continues that run and takes the lock over" in str(err.value)
    assert lock_run_folder(folder) is True and holds_run_folder(folder)  # resume= takes a stale lock over
    assert json.loads((folder / LOCK).read_text())["pid"] == os.getpid()
    release_run_folder(folder)
    _lock_of(folder, other.pid)
    assert hold_run_folder(folder, take_stale=True) is True  # the same, under the name the Hydra apps use
    release_run_folder(folder)
    _lock_of(folder, other.pid)
    (folder / f"{LOCK}.takeover").write_text("")  # another resume is taking it over right now
    with pytest.raises(PreflightError, match="has a stale lock"):
        lock_run_folder(folder)
    (folder / f"{LOCK}.takeover").unlink()
    _lock_of(folder, other.pid)
    held = json.loads((folder / LOCK).read_text())
    (folder / LOCK).write_text(json.dumps({**held, "host": "another-host"}))  # another host's: never judged stale
    with pytest.raises(PreflightError, match="is in use by process .* on another-host"):
        lock_run_folder(folder)
    (folder / LOCK).unlink()
    assert claim_run_folder(folder, "agent") is True and holds_run_folder(folder)
    assert hold_run_folder(folder) is False  # this process holds it already
    release_run_folder(folder)
    assert not (folder / LOCK).exists() and not holds_run_folder(folder)
    (folder / LOCK).write_text("")  # an empty lock: a holder still writing it, or damaged
    with pytest.raises(PreflightError, match="exists but names no holder"):
        claim_run_folder(folder, "agent")


HOLD = ("import sys, time; from drive.runs.run_folder import hold_run_folder; hold_run_folder(sys.argv[1]); "
        "print('held', flush=True); time.sleep(float(sys.argv[2]))")


def test_the_lock_goes_when_its_process_exits_and_when_it_is_stopped_with_sigterm(tmp_path):
    for how, wait in (("exit", "0"), ("sigterm", "120")):
        folder = tmp_path / how
        proc = subprocess.Popen([sys.executable, "-c", HOLD, str(folder), wait], env=torchrun_env(), cwd=ROOT,
                                stdout=subprocess.PIPE, text=True)
        assert proc.stdout.readline().strip() == "held"
        if how == "sigterm":
            assert json.loads((folder / LOCK).read_text())["pid"] == proc.pid
            proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=60) == (143 if how == "sigterm" else 0)
        assert not (folder / LOCK).exists(), how


def _app(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *args], env=torchrun_env(), cwd=ROOT, capture_output=True,
                          text=True, timeout=300)


def _files(folder) -> dict:
    return {p.relative_to(folder): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def test_resume_is_refused_while_another_process_runs_the_folder_and_writes_nothing_there(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "run.json").write_text(json.dumps({"app": "drive-train-baseline", "kind": "baseline", "launches": []}))
    (run / "config.json").write_text("{}")
    other = _sleeper()
    try:
        _lock_of(run, other.pid)
        before = _files(run)
        done = _app("drive.cli.train_baseline", f"resume={run}")
    finally:
        other.kill()
        other.wait()
    assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr[-2000:]
    assert f"the run folder {run} is in use by process {other.pid}" in done.stderr
    assert _files(run) == before  # no Hydra record, no log line, the lock left to its holder


def test_the_other_apps_refuse_a_folder_holding_another_run_and_keep_its_record(tmp_path):
    run = tmp_path / "run"
    (run / ".hydra").mkdir(parents=True)
    (run / ".hydra" / "overrides.yaml").write_text("- seed=1\n")
    (run / "results.json").write_text("{}")
    (run / "cache.json").write_text("my notes")
    before = _files(run)
    for args in (["drive.cli.cache", "build", "saliency.checkpoint=absent.pt", f"env.cache_dir={tmp_path / 'c'}"],
                 ["drive.cli.features", f"out={tmp_path / 'f'}"]):
        done = _app(*args, f"hydra.run.dir={run}")
        assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr[-2000:]
        assert f"the run folder {run} is not empty (it holds cache.json, results.json)" in done.stderr
        assert "give it another hydra.run.dir" in done.stderr
        assert _files(run) == before
    assert not (tmp_path / "c").exists() and not (tmp_path / "f").exists()


def test_a_refused_sweep_leaves_the_sweep_record_as_it_was(tmp_path):
    sweep = tmp_path / "sweep"
    (sweep / "0").mkdir(parents=True)
    (sweep / "0" / "results.json").write_text("{}")
    (sweep / "multirun.yaml").write_text("the earlier sweep\n")
    done = _app("drive.cli.cache", "build", "-m", "shard=0", "num_shards=1", "saliency.checkpoint=absent.pt",
                f"env.cache_dir={tmp_path / 'c'}", f"hydra.sweep.dir={sweep}")
    assert done.returncode == 2 and f"the run folder {sweep / '0'} is not empty" in done.stderr, done.stderr[-2000:]
    assert (sweep / "multirun.yaml").read_text() == "the earlier sweep\n"
    assert sorted(p.name for p in sweep.iterdir()) == ["0", "multirun.yaml"]


def test_a_sweep_that_ran_a_job_keeps_the_earlier_record_beside_its_own(tmp_path):
    from drive.cli._hydra import _keep_sweep_record

    record = tmp_path / "multirun.yaml"
    record.write_text("the earlier sweep\n")
    written, started = record.stat().st_mtime, time.time()
    record.write_text("this sweep\n")
    _keep_sweep_record(record, b"the earlier sweep\n", written, started)  # no job wrote anything: put back
    assert record.read_text() == "the earlier sweep\n"
    record.write_text("this sweep\n")
    (tmp_path / "1").mkdir()
    (tmp_path / "1" / "results.json").write_text("{}")  # a job of this sweep ran
    # after ``started`` also where the file system stamps with a coarser clock than time.time() (up to a tick
    # earlier, as ext4's does): the job's file is then not taken for an earlier one
    os.utime(tmp_path / "1" / "results.json", (started + 1, started + 1))
    _keep_sweep_record(record, b"the earlier sweep\n", written, started)
    kept, = tmp_path.glob("multirun.*.yaml")
    assert record.read_text() == "this sweep\n" and kept.read_text() == "the earlier sweep\n"
