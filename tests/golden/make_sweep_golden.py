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


if __name__ == "__main__":
    GOLDEN.write_text(json.dumps(variant_rows(), indent=1, sort_keys=True) + "\n")
    print(f"wrote {GOLDEN}", file=sys.stderr)
