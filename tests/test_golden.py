"""The paper profile's results stay bit-identical across refactors and speed-ups.

tests/golden/paper_profile.json was written by tests/golden/make_golden.py
before the layout and schema changes; a change that is meant to alter results
regenerates it and says why in its commit.
"""

import json
import sys
from pathlib import Path

GOLDEN = Path(__file__).parent / "golden"
sys.path.insert(0, str(GOLDEN))

import make_golden  # noqa: E402


def test_paper_profile_results_are_bit_identical():
    stored = json.loads((GOLDEN / "paper_profile.json").read_text())
    now = json.loads(json.dumps(make_golden.fingerprint(), sort_keys=True))
    assert now["identification"] == stored["identification"]
    for name, want in stored["tracking"].items():
        assert now["tracking"][name] == want, name
