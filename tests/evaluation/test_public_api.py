"""The public face of drive.evaluation: ``from drive.evaluation import evaluate`` works and is a light import."""

import json
import subprocess
import sys

import drive.evaluation as ev
from drive.evaluation import protocols

HEAVY = ("torch", "cv2", "gymnasium", "matplotlib")


def test_public_names_are_the_protocol_layer():
    assert ev.evaluate is protocols.evaluate
    assert ev.describe is protocols.describe
    assert ev.PROTOCOLS is protocols.PROTOCOLS
    assert ev.PROTOCOL_NAMES == ("corrected", "drive2021", "ustring2020", "dsa2016") == tuple(ev.PROTOCOLS)
    assert set(ev.__all__) == {"evaluate", "describe", "PROTOCOLS", "PROTOCOL_NAMES"}


def test_import_evaluate_is_light():
    # A fresh interpreter: this test process may already hold heavy modules imported by other tests.
    code = (
        "import json, sys\n"
        "from drive.evaluation import evaluate, describe, PROTOCOL_NAMES\n"
        "r = evaluate([[0.1, 0.7, 0.9], [0.2, 0.3, 0.1]], [1, 0], [2, -1], 1.0)\n"
        "assert r['auc_video'] == 1.0 and describe(PROTOCOL_NAMES[0])\n"
        f"print(json.dumps(sorted(m for m in {HEAVY!r} if m in sys.modules)))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120)
    assert json.loads(out.stdout.strip().splitlines()[-1]) == []
