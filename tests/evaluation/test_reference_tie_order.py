"""``dsa2016`` and ``ustring2020`` with their default ``argsort="introsort"`` against the transcribed references run
under NumPy with its SIMD sorts switched off, i.e. with the classic introsort that NumPy 1.16 used.

The transcriptions are those of ``test_dsa2016_reference`` and ``test_ustring2020_reference``; one subprocess runs
both on every dump below (inputs and results through ``.npz`` files). The dumps are tie-heavy, and on most of them
the tie order of the sort changes the numbers (see ``test_the_dumps_tell_the_tie_orders_apart``).
"""

import numpy as np
import pytest

from drive.evaluation.protocols import evaluate
from tests.evaluation.classic_numpy import load_arrays, run_with_classic_numpy, save_arrays
from tests.evaluation.test_dsa2016_reference import DSA_DUMPS, assert_dsa_matches, dsa_dump
from tests.evaluation.test_ustring2020_reference import DUMPS, assert_ustring_matches, random_dump, reference_toas

USTRING_DUMPS = [*DUMPS, {"seed": 10}, {"seed": 11, "constant_every": 4}, {"seed": 14, "decimals": 3}]
FPS = 20.0

_SCRIPT = """
from tests.evaluation.classic_numpy import load_arrays, save_arrays
from tests.evaluation.test_dsa2016_reference import transcribed_dsa_evaluation
from tests.evaluation.test_ustring2020_reference import transcribed_evaluation

dsa = load_arrays(f"{work}/dsa_in.npz")
out = []
for k in range(0, len(dsa), 2):
    scores, labels = dsa[k], dsa[k + 1]
    ap, mtta, tta_r80, times, recalls = transcribed_dsa_evaluation(scores, labels.reshape(-1, 1), scores.shape[1])
    out += [np.array([ap, mtta, tta_r80]), times, recalls]
save_arrays(f"{work}/dsa_out.npz", out)

ustring = load_arrays(f"{work}/ustring_in.npz")
out = []
for k in range(0, len(ustring), 3):
    out.append(np.array(transcribed_evaluation(ustring[k], ustring[k + 1], ustring[k + 2], FPS)))
save_arrays(f"{work}/ustring_out.npz", out)
"""


def dsa_inputs():
    return [dsa_dump(**dump) for dump in DSA_DUMPS]


def ustring_inputs():
    return [random_dump(**dump) for dump in USTRING_DUMPS]


@pytest.fixture(scope="module")
def classic_references(tmp_path_factory):
    """The transcribed references' results on every dump under NumPy without SIMD sorts: (dsa, ustring)."""
    work = tmp_path_factory.mktemp("classic")
    save_arrays(work / "dsa_in.npz", [a for scores, labels in dsa_inputs() for a in (scores, labels)])
    save_arrays(work / "ustring_in.npz", [a for scores, labels, toa in ustring_inputs()
                                          for a in (scores, labels, reference_toas(scores, labels, toa))])
    run_with_classic_numpy(f"FPS = {FPS!r}\n" + _SCRIPT, work)
    dsa = load_arrays(work / "dsa_out.npz")
    dsa_results = [(*dsa[k], dsa[k + 1], dsa[k + 2]) for k in range(0, len(dsa), 3)]
    return dsa_results, [tuple(r) for r in load_arrays(work / "ustring_out.npz")]


def test_dsa2016_default_equals_the_reference_under_classic_numpy(classic_references):
    dsa_results, _ = classic_references
    assert len(dsa_results) == len(DSA_DUMPS)
    for dump, (scores, labels), reference in zip(DSA_DUMPS, dsa_inputs(), dsa_results, strict=True):
        t = scores.shape[1]
        result = evaluate(scores, labels, np.where(labels == 1, t, -1), FPS, protocol="dsa2016", n_frames=t)
        assert_dsa_matches(result, reference, f"dsa2016 {dump}")


def test_ustring2020_default_equals_the_reference_under_classic_numpy(classic_references):
    _, ustring_results = classic_references
    assert len(ustring_results) == len(USTRING_DUMPS)
    for dump, (scores, labels, toa), reference in zip(USTRING_DUMPS, ustring_inputs(), ustring_results, strict=True):
        result = evaluate(scores, labels, toa, FPS, protocol="ustring2020")
        assert_ustring_matches(result, reference, f"ustring2020 {dump}")


def test_the_dumps_tell_the_tie_orders_apart(monkeypatch):
    # The classic order against a stable one (what dsa2016 used before): most dumps give other numbers, so the
    # comparisons above check the tie order and not only the grouping. (Against this machine's np.argsort the
    # difference depends on its SIMD sort, so it is not asserted.)
    from drive.evaluation.protocols import common

    def run_all():
        dsa = [evaluate(scores, labels, np.where(labels == 1, scores.shape[1], -1), FPS, protocol="dsa2016",
                        n_frames=scores.shape[1]) for scores, labels in dsa_inputs()]
        ustring = [evaluate(scores, labels, toa, FPS, protocol="ustring2020") for scores, labels, toa in
                   ustring_inputs()]
        return dsa, ustring

    classic = run_all()
    monkeypatch.setattr(common, "classic_argsort", lambda values: np.argsort(values, kind="stable"))
    stable = run_all()
    keys = ("ap", "mtta", "tta_r80", "p_at_r80")
    differ = [sum(any(a[k] != b[k] for k in keys if k in a) for a, b in zip(c, s, strict=True))
              for c, s in zip(classic, stable, strict=True)]
    assert differ[0] >= len(DSA_DUMPS) // 2 and differ[1] >= 3, differ
