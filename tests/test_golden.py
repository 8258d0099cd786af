"""The paper profile's results stay bit-identical across refactors and speed-ups.

tests/golden/paper_profile.json was written by tests/golden/make_golden.py
before the layout and schema changes; a change that is meant to alter results
regenerates it and says why in its commit.
"""

import json
import math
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


def test_sweep_variant_rows_hold_to_1e9_relative():
    """Two sweep variants' rows (both on-line estimators) against tests/golden/sweep_variant.json, written
    before the sweep path's speed-ups. Those reorder the estimators' arithmetic, so: 1e-9 relative."""
    import make_sweep_golden

    stored = json.loads((GOLDEN / "sweep_variant.json").read_text())
    now = make_sweep_golden.variant_rows()
    assert sorted(now) == sorted(stored)
    for key, want in stored.items():
        assert sorted(now[key]) == sorted(want), key
        for column, value in want.items():
            assert math.isclose(now[key][column], value, rel_tol=1e-9, abs_tol=0.0), (key, column,
                                                                                      now[key][column], value)
