"""Write tests/golden/sweep_variant.json: two sweep variants' rows, to hold speed-ups of the sweep path to them.

    python tests/golden/make_sweep_golden.py

Written before the sweep's speed-ups of issue #15 (the reduced plant left out of a sweep's tracking runs,
the on-line estimators in scalar arithmetic). Those reorder floating-point arithmetic in the estimators,
so the test holds every number to 1e-9 relative, not to the bit. Run it only when a change is *meant* to
alter results, and say why in the commit.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
GOLDEN = Path(__file__).with_name("sweep_variant.json")
SWEEP = ROOT / "scenarios" / "sweeps" / "payload.yaml"
TRACKING_S = 20.0
#: (payload_kg, adaptation): both on-line estimators, one heavy variant.
VARIANTS = ((3.0, "rls"), (1.0, "martins"))
#: Columns that no tolerance can hold: the Martins variant's on-line run. Its adaptation drives delta2 to
#: the estimator's upper bound (100) within seconds and the angular command then chatters between +pi and
#: -pi rad/s on 98 % of the ticks; in that limit cycle a last-bit difference grows by e about every 0.2 s
#: (the largest pose difference: 6e-17 at 1 s, 5e-10 at 4 s, 4e-3 at 8 s), and glibc's libm without FMA
#: moves its max position error by 23 % (bench/golden_spread.py). They stay in the file, unheld, until the
#: estimator is fixed.
UNHELD = {"1kg-martins": "c_online_"}


def variant_rows() -> dict:
    from twin.reduced.model import Delta
    from twin.robot.perturb import Perturbation, perturbed_twin_model
    from twin.studies.sweep import VariantTask, run_variant
    from twin.studies.sweep_spec import load_sweep

    spec = load_sweep(SWEEP)
    nominal: Delta = perturbed_twin_model(Perturbation()).delta
    rows = {}
    for payload, adaptation in VARIANTS:
        fields = {**spec.variants[0], "payload_kg": payload}
        task = VariantTask(f"{payload:g}kg-{adaptation}", fields, str(spec.scenario_path), TRACKING_S,
                           spec.identification.__dict__, adaptation, tuple(nominal.as_array()), None)
        row = run_variant(task)
        if row["status"] != "ok":
            raise RuntimeError(row["error"])
        rows[task.key] = {k: v for k, v in row.items() if isinstance(v, float) and k != "seconds"}
    return rows


def held(rows: dict) -> dict:
    """``rows`` without the :data:`UNHELD` columns."""
    return {key: {c: v for c, v in row.items() if not (key in UNHELD and c.startswith(UNHELD[key]))}
            for key, row in rows.items()}


if __name__ == "__main__":
    GOLDEN.write_text(json.dumps(variant_rows(), indent=1, sort_keys=True) + "\n")
    print(f"wrote {GOLDEN}", file=sys.stderr)
