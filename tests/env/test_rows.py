"""The built-in methods' rows through the environment equal those of the closed loop it
replaced (`rows_before.json`, written by `tests/env/rows.py` on main's commit 0d91768)."""

from __future__ import annotations

import json
from pathlib import Path

from tests.env.rows import FIELDS, suite_rows


def test_every_built_in_method_gives_the_rows_it_gave_before(tmp_path):
    before = json.loads((Path(__file__).with_name("rows_before.json")).read_text())
    now = suite_rows(tmp_path)
    assert set(now) == set(before)
    differing = {k: {f: (before[k][f], now[k][f]) for f in FIELDS if before[k][f] != now[k][f]}
                 for k in before if before[k] != now[k]}
    assert not differing, differing
    assert {r["outcome"] for r in now.values()} >= {"success", "slip", "crush"}
