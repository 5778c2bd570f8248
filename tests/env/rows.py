"""Episode rows of a small suite, for the test that the one loop reproduces the closed one.

``python -m tests.env.rows OUT.json`` writes them; ``rows_before.json`` beside this file was
written so on the commit before the environment existed (0d91768, whose `sim.episode.execute`
ran every episode), with mujoco 4.1.0.
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

from dfgrasp.bench.results import read_rows
from dfgrasp.bench.runner import run
from dfgrasp.bench.suite import Suite
from dfgrasp.produce.generate import generate_set

# Slips, drops, DeliGrasp's force steps and a crush (fixed 5 N on the strawberry) all occur.
# The methods that existed on that commit (the learned one came later).
BEFORE_METHODS = ("paper", "reasoning-only", "deligrasp", "fixed-force", "oracle")
SUITE = Suite(name="rows", produce=("strawberry", "banana", "lettuce"), instances=1,
              models=("table",), methods=BEFORE_METHODS, force_laws=("paper", "coulomb"))
FIELDS = ("outcome", "reason", "predicted_force_n", "executed_force_n", "peak_force_n",
          "slip_m", "lift_height_m", "in_safe_window", "ref_force_n")


def suite_rows(root: Path) -> dict[str, dict]:
    """Every episode of `SUITE` on seed-0 instances generated under ``root``: key -> fields."""
    assets = root / "assets"
    generate_set(list(SUITE.produce), [0], assets, progress=False)
    run(SUITE, root / "run", workers=1, progress=False, asset_root=assets)
    return {r.key: {f: getattr(r, f) for f in FIELDS} for r in read_rows(root / "run")}


if __name__ == "__main__":
    with tempfile.TemporaryDirectory() as tmp:
        rows = suite_rows(Path(tmp))
    Path(sys.argv[1]).write_text(json.dumps(rows, indent=1, sort_keys=True) + "\n")
    print(f"{len(rows)} rows -> {sys.argv[1]}")
