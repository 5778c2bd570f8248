"""The built-in methods' rows through the environment equal those of the closed loop it
replaced (`rows_before.json`, written by `tests/env/rows.py` on main's commit 0d91768)."""

from __future__ import annotations

import json
import math
from pathlib import Path

from tests.env.rows import FIELDS, suite_rows


def _same(a, b) -> bool:
    """Equal, floats to 1e-9 relative: merged changes elsewhere (the grasp geometry, instance
    generation) reorder float operations and move the last digits (5.033326414796209 against
    ...212 N); a behavioural change moves far more."""
    if isinstance(a, float) and isinstance(b, float):
        return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)
    return a == b


def test_every_built_in_method_gives_the_rows_it_gave_before(tmp_path):
    before = json.loads((Path(__file__).with_name("rows_before.json")).read_text())
    now = suite_rows(tmp_path)
    assert set(now) == set(before)
    differing = {k: diff for k in before
                 if (diff := {f: (before[k][f], now[k][f]) for f in FIELDS
                              if not _same(before[k][f], now[k][f])})}
    assert not differing, differing
    assert {r["outcome"] for r in now.values()} >= {"success", "slip", "crush"}
