"""drive-cache build: shards together write exactly the entries one job writes, damaged entries are found and
recomputed, and the environment reads the folder."""

import logging
import subprocess
import sys

import pytest
import torch

from drive.data import DataConfig, open_split
from drive.env import EnvConfig, make_observer
from drive.precompute.cache import CacheBuildConfig, build_cache, check_cache_build
from drive.pretraining.saliency import SaliencyModelConfig, build_model
from drive.runs.preflight import PreflightError
from drive.vision.attention import frames_key

from ..torchrun import ROOT, torchrun, torchrun_env


def config(root, checkpoint, directory, **overrides) -> CacheBuildConfig:
    cfg = CacheBuildConfig(data=DataConfig(root=str(root), frame_interval=3, synthetic_preset=None),
                           saliency=SaliencyModelConfig(checkpoint=checkpoint),
                           env=EnvConfig(cache_dir=str(directory)), device="cpu")
    for key, value in overrides.items():
        setattr(cfg, key, value)
    return cfg


def entries(directory) -> dict:
    return {p.name: torch.load(p, weights_only=True) for p in sorted(directory.glob("*.pt"))}


def assert_same_entries(a, b):
    assert a.keys() == b.keys() and a
    for name in a:
        assert torch.equal(a[name]["bottom_up"], b[name]["bottom_up"]), name
        assert torch.equal(a[name]["features"], b[name]["features"]), name
        assert a[name]["crc32"] == b[name]["crc32"]


def test_two_shards_write_what_one_job_writes_and_damage_is_recomputed(tiny_root, tiny_saliency, tmp_path, caplog):
    one = build_cache(config(tiny_root, tiny_saliency, tmp_path / "one"))
    assert one["this_shard"] == {"clips": 12, "computed": 12, "kept": 0, "damaged": 0}  # 6 + 2 + 4 clips
    halves = [build_cache(config(tiny_root, tiny_saliency, tmp_path / "two", shard=i, num_shards=2))
              for i in (0, 1)]
    assert [h["this_shard"]["computed"] for h in halves] == [6, 6]
    reference = entries(tmp_path / "one")
    assert_same_entries(entries(tmp_path / "two"), reference)
    assert not list((tmp_path / "two").glob(".*partial"))  # written atomically
    # a half-written entry and one whose numbers changed under an intact file
    names = sorted(reference)
    cut, altered = tmp_path / "one" / names[0], tmp_path / "one" / names[1]
    cut.write_bytes(cut.read_bytes()[:1000])
    payload = torch.load(altered, weights_only=True)
    payload["features"][0, 0, 0, 0] += 1.0
    torch.save(payload, altered)
    with caplog.at_level(logging.WARNING, logger="drive.vision"):
        again = build_cache(config(tiny_root, tiny_saliency, tmp_path / "one"))
    assert again["this_shard"] == {"clips": 12, "computed": 2, "kept": 10, "damaged": 2}
    assert f"{names[0]} is unreadable" in caplog.text
    assert f"{names[1]} is damaged: its tensors do not match their checksums" in caplog.text
    assert_same_entries(entries(tmp_path / "one"), reference)
    # the environment reads the folder: hits, and the maps it would compute
    env = EnvConfig(cache_dir=str(tmp_path / "one"), cache_memory_mb=0)
    observer = make_observer(build_model(SaliencyModelConfig(checkpoint=tiny_saliency)), env)
    frames = open_split(config(tiny_root, tiny_saliency, tmp_path).data, "testing", maps=False)[0].frames
    maps, features = observer.bottom_up(frames)
    assert (observer.cache.hits, observer.cache.misses) == (1, 0)
    assert f"{frames_key(frames, observer.fingerprint)}.pt" in reference
    fresh = make_observer(build_model(SaliencyModelConfig(checkpoint=tiny_saliency)),
                          EnvConfig(cache_memory_mb=0)).bottom_up(frames)
    assert torch.equal(maps, fresh[0]) and torch.equal(features, fresh[1])


def test_faults_are_reported_before_any_compute(tiny_root, tiny_saliency, tmp_path, monkeypatch):
    with pytest.raises(PreflightError) as err:
        check_cache_build(config(tiny_root, None, "", shard=1))
    text = str(err.value)
    assert "saliency.checkpoint is not set" in text and "env.cache_dir is not set" in text
    assert "shard and num_shards go together" in text
    with pytest.raises(PreflightError, match="need 0 <= shard < num_shards"):
        check_cache_build(config(tiny_root, tiny_saliency, tmp_path, shard=2, num_shards=2))
    with pytest.raises(PreflightError, match="13 shards but the splits training, validation, testing hold 12"):
        check_cache_build(config(tiny_root, tiny_saliency, tmp_path, shard=0, num_shards=13))
    with pytest.raises(PreflightError, match="the ranks are the shards"):
        check_cache_build(config(tiny_root, tiny_saliency, tmp_path, shard=0, num_shards=2), world_size=2)
    (tmp_path / "a_file").write_text("x")
    with pytest.raises(PreflightError, match="env.cache_dir=.*a_file is a file"):
        check_cache_build(config(tiny_root, tiny_saliency, tmp_path / "a_file"))
    monkeypatch.setattr("drive.fileio.os.access", lambda path, mode: False)  # a read-only mount, as it reports it
    with pytest.raises(PreflightError, match="env.cache_dir .* cannot be written: .* is read-only; drive-cache "
                                             "build writes its entries there"):
        check_cache_build(config(tiny_root, tiny_saliency, tmp_path / "ro"))


def test_the_command_line_builds_a_shard(tiny_root, tiny_saliency, tmp_path):
    args = [f"data.root={tiny_root}", "data.frame_interval=3", "data.synthetic_preset=null", "splits=[validation]",
            f"saliency.checkpoint={tiny_saliency}", f"env.cache_dir={tmp_path / 'cache'}", "device=cpu",
            "shard=1", "num_shards=2", f"hydra.run.dir={tmp_path / 'run'}"]
    done = subprocess.run([sys.executable, "-m", "drive.cli.cache", "build", *args], env=torchrun_env(), cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "1 clips, 1 computed (0 damaged entries rewritten), 0 already there (shard 1 of 2)" in done.stdout
    assert len(list((tmp_path / "cache").glob("*.pt"))) == 1 and (tmp_path / "run" / "cache.json").is_file()



def test_the_command_line_wants_its_sub_command(monkeypatch, capsys):
    from drive.cli.cache import main

    monkeypatch.setattr(sys, "argv", ["drive-cache", "shard=0"])
    with pytest.raises(SystemExit) as exit_:
        main()
    assert exit_.value.code == 2 and "usage: drive-cache build" in capsys.readouterr().err


@pytest.mark.slow
def test_torchrun_processes_are_the_shards(tiny_root, tiny_saliency, tmp_path):
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # as each torchrun process: the last bits of a convolution depend on the threads
    try:
        build_cache(config(tiny_root, tiny_saliency, tmp_path / "one"))
    finally:
        torch.set_num_threads(threads)
    done = torchrun("drive.cli.cache", ["build", f"data.root={tiny_root}", "data.frame_interval=3",
                                        "data.synthetic_preset=null", f"saliency.checkpoint={tiny_saliency}",
                                        f"env.cache_dir={tmp_path / 'two'}", "device=cpu",
                                        f"hydra.run.dir={tmp_path / 'run'}"])
    assert "12 clips, 12 computed" in done.stdout and "every process" in done.stdout
    assert_same_entries(entries(tmp_path / "two"), entries(tmp_path / "one"))
