"""A bottom-up cache folder that cannot be written (a shared, prebuilt cache on a read-only mount) still serves
its entries; a miss is computed and kept in memory, with one warning, instead of stopping the run."""

from __future__ import annotations

import errno
import logging
import os

import torch

from drive.vision.attention import BottomUpCache


def value(seed: int):
    generator = torch.Generator().manual_seed(seed)
    return torch.rand(3, 1, 4, 5, generator=generator), torch.rand(3, 2, 4, 5, generator=generator)


def test_a_read_only_folder_serves_its_entries_and_keeps_misses_in_memory(tmp_path, monkeypatch, caplog):
    BottomUpCache(0.0, tmp_path).put("built", value(0))  # what drive-cache build wrote before
    cache = BottomUpCache(1.0, tmp_path)
    refused = OSError(errno.EROFS, "Read-only file system")

    def read_only(*args, **kwargs):
        raise refused

    monkeypatch.setattr(os, "replace", read_only)
    with caplog.at_level(logging.WARNING, logger="drive.vision"):
        cache.put("new", value(1))
        cache.put("newer", value(2))
    assert cache.read_only and len([r for r in caplog.records if "cannot be written" in r.message]) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["built.pt"]  # no half-written entry left
    assert torch.equal(cache.get("built")[1], value(0)[1]) and torch.equal(cache.get("new")[0], value(1)[0])
    assert cache.hits == 2 and cache.misses == 0


def test_a_folder_below_a_file_is_not_fatal_either(tmp_path):
    (tmp_path / "file").write_text("x")
    cache = BottomUpCache(1.0, tmp_path / "file" / "cache")
    cache.put("a", value(0))
    assert cache.read_only and torch.equal(cache.get("a")[0], value(0)[0])
