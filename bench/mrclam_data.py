"""Where the benches find the MRCLAM logs: as the tests do (tests/test_logs.py), TWIN_MRCLAM_DIR, else
shared/data/mrclam inside or beside the checkout. ``MRCLAM`` is None when none of them is there."""

from __future__ import annotations

import os
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MRCLAM = next((p for p in (Path(os.environ.get("TWIN_MRCLAM_DIR", "/nonexistent")),
                           ROOT / "shared" / "data" / "mrclam", ROOT.parent / "shared" / "data" / "mrclam")
               if p.is_dir()), None)
