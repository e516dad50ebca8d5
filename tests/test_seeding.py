import random

import numpy as np
import pytest
import torch

from drive.seeding import derive_rng, seed_everything


def test_seed_everything_makes_every_stream_repeat():
    draws = []
    for _ in range(2):
        rng = seed_everything(0)
        draws.append((random.random(), np.random.rand(), torch.rand(1).item(), rng.random()))  # noqa: NPY002
    assert draws[0] == draws[1]
    seed_everything(1)
    assert torch.rand(1).item() != draws[0][2]


def test_seed_everything_rejects_negative_seeds():
    with pytest.raises(ValueError, match="seed must be >= 0"):
        seed_everything(-1)


def test_derived_streams_depend_only_on_seed_and_keys():
    a = derive_rng(7, "dada_small", "training", 1, 3).random(4)
    assert np.array_equal(a, derive_rng(7, "dada_small", "training", 1, 3).random(4))
    assert not np.array_equal(a, derive_rng(7, "dada_small", "training", 1, 4).random(4))
    assert not np.array_equal(a, derive_rng(8, "dada_small", "training", 1, 3).random(4))
    assert not np.array_equal(a, derive_rng(7, "dad", "training", 1, 3).random(4))
