"""The paper profile's results hold across refactors, speed-ups and CPUs.

tests/golden/paper_profile.{json,npz} (tests/golden/make_golden.py) and tests/golden/sweep_variant.json
(make_sweep_golden.py) hold the results; a change that is meant to alter results regenerates them and says
why in its commit.

Across CPUs the last bits differ (MuJoCo, glibc's libm, numpy and OpenBLAS pick their kernels by CPU), so
each part is held to a tolerance measured by ``python bench/golden_spread.py --against-json OLD.json``:
the largest relative difference seen between the two CPUs that wrote goldens (an Intel machine, which
wrote the earlier paper_profile.json and sweep_variant.json, and an AMD EPYC), and on the AMD EPYC with
numpy's dispatch at its x86-64-v2 baseline, OpenBLAS's kernels for Sandybridge, Nehalem and Prescott,
one BLAS thread, and glibc's libm without AVX/AVX2/FMA. Each tolerance is about three times that largest
difference (docs/performance.md, "Results across machines", has the table). Bit-identity before and after a
refactor is a property of one machine: bench/results_identity.py checks it between two commits.
"""

import json
import sys
from pathlib import Path

GOLDEN = Path(__file__).parent / "golden"
sys.path.insert(0, str(GOLDEN))

import compare  # noqa: E402
import make_golden  # noqa: E402
import make_sweep_golden  # noqa: E402

#: delta, its intervals and the held-out fits: 1.9e-10 between the two CPUs (ci95 of delta1), 6.5e-13
#: with OpenBLAS's Prescott kernels.
IDENTIFICATION_RTOL = 6e-10
#: Tracking metrics: bit-identical between the two CPUs; 4.0e-9 (of the 1e-6 floor: the twin's settled
#: e_omega of 6e-11 rad/s on sweep_circle) with libm without FMA.
METRICS_RTOL = 1.2e-8
#: Trace columns, relative to each column's largest magnitude: bit-identical between the two CPUs;
#: 1.1e-12 with libm without FMA.
TRACES_RTOL = 3.3e-12
#: Sweep rows (re-identification, then tracking with the re-identified delta): 9.4e-8 between the two CPUs
#: (1kg-martins b_reidentified_max_position_error_m: the 1e-9 change of the re-identified delta, through
#: the tracking run), 8.5e-8 with libm without FMA.
SWEEP_RTOL = 3e-7


def _assert_within(differences: list[compare.Difference], rtol: float, what: str) -> None:
    over = [d for d in differences if not d.relative <= rtol]
    assert not over, f"{what}: {len(over)} past {rtol:g} relative; worst {compare.worst(over)}"


def test_paper_profile_results_hold_within_the_cross_cpu_tolerance():
    now_numbers, now_traces = make_golden.split(make_golden.fingerprint())
    stored_numbers, stored_traces = make_golden.split(make_golden.load())
    assert set(now_numbers["tracking"]) == set(make_golden.SCENARIOS)
    _assert_within(compare.number_differences(now_numbers["identification"], stored_numbers["identification"]),
                   IDENTIFICATION_RTOL, "identification")
    _assert_within(compare.number_differences(now_numbers["tracking"], stored_numbers["tracking"]),
                   METRICS_RTOL, "tracking metrics")
    _assert_within(compare.trace_differences(now_traces, stored_traces), TRACES_RTOL, "traces")


def test_sweep_variant_rows_hold_within_the_cross_cpu_tolerance():
    """Two sweep variants' rows (both on-line estimators), written before the sweep path's speed-ups (#15)
    on the Intel machine, less make_sweep_golden.UNHELD (the Martins run's limit cycle, which no tolerance
    can hold: its docstring says why)."""
    stored = make_sweep_golden.held(json.loads((GOLDEN / "sweep_variant.json").read_text()))
    now = make_sweep_golden.held(make_sweep_golden.variant_rows())
    assert sorted(now) == sorted(stored)
    assert sum(len(row) for row in stored.values()) >= 40  # the held columns are most of each row
    # Columns added since (the controller's frame, #22) are not in the stored rows; every stored one is held.
    added = {c for row in now.values() for c in row} - {c for row in stored.values() for c in row}
    studies = ("a_stale", "b_reidentified", "c_online")
    assert added == {f"{s}_controller_frame_max_position_error_m" for s in studies}, added
    now = {key: {c: v for c, v in row.items() if c in stored[key]} for key, row in now.items()}
    _assert_within(compare.number_differences(now, stored), SWEEP_RTOL, "sweep rows")


def test_the_comparison_sees_a_change_of_kind_and_a_last_digit():
    """The tolerance machinery itself: a flipped flag or a missing key is never within tolerance, and a
    relative change of 1e-6 in a metric is far past it."""
    stored = {"a": {"regulated": True, "x_m": 0.25, "tiny_m": 1e-15}}
    assert compare.worst(compare.number_differences({"a": {"regulated": False, "x_m": 0.25, "tiny_m": 1e-15}},
                                                    stored)).relative == float("inf")
    assert compare.worst(compare.number_differences({"a": {"x_m": 0.25, "tiny_m": 1e-15}}, stored)).relative \
        == float("inf")
    moved = compare.number_differences({"a": {"regulated": True, "x_m": 0.25 * (1 + 1e-6), "tiny_m": 2e-15}},
                                       stored)
    assert compare.worst(moved).path == "a/x_m" and compare.worst(moved).relative > 50 * METRICS_RTOL
