"""`bench compare A B`: two runs side by side per (model, method, force law, category).

Success rate, hit rate and mass MAPE of each run with B - A; a series or category only one
run has shows `—` for the other. Differences between the two suites are listed first, since
they explain most differences in the numbers.

`bench compare --rows A B` checks episode by episode what the series summarise: every key both
runs have, field by field (:data:`ROW_FIELDS`). It shows that a change leaves the rows alone
(one episode loop replacing another, Ray against the process pool, a resumed run against a
fresh one), or lists what it moved.
"""

from __future__ import annotations

import math
from collections import Counter
from pathlib import Path
from typing import Any

from dfgrasp.bench.run_metrics import RunMetrics, load_run
from dfgrasp.records import EpisodeResult
from dfgrasp.tables import Table, delta, pct, rate

# what an episode decided: its outcome and why, the forces, slip, lift, the safe-window flag,
# the reference force, the estimates
ROW_FIELDS = ("outcome", "reason", "predicted_force_n", "executed_force_n", "peak_force_n",
              "slip_m", "lift_height_m", "in_safe_window", "ref_force_n", "est_mass_kg",
              "est_friction", "peak_indentation_m", "peak_strain")


def _flat(value: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(value, dict):
        out: dict[str, Any] = {}
        for k, v in value.items():
            out.update(_flat(v, f"{prefix}{k}."))
        return out
    return {prefix.rstrip("."): value}


def suite_differences(a: RunMetrics, b: RunMetrics) -> list[str]:
    """`key: A -> B` for every suite setting the two runs do not share."""
    fa, fb = _flat(a.meta["suite"]), _flat(b.meta["suite"])
    return [f"{k}: {fa.get(k, '(unset)')} -> {fb.get(k, '(unset)')}"
            for k in sorted(fa.keys() | fb.keys()) if fa.get(k) != fb.get(k)]


def _diff(va: float | None, vb: float | None) -> float | None:
    return None if va is None or vb is None else vb - va


def comparison_table(a: RunMetrics, b: RunMetrics) -> Table:
    keys = list(dict.fromkeys([*a.outcomes, *b.outcomes]))
    rows = []
    for key in keys:
        cells: tuple[str, ...] = tuple(key)
        for value, fmt, digits in ((RunMetrics.success_rate, rate, 3),
                                   (RunMetrics.hit_rate, rate, 3),
                                   (RunMetrics.mass_mape, pct, 1)):
            va, vb = value(a, key), value(b, key)
            cells += (fmt(va), fmt(vb), delta(_diff(va, vb), digits))
        rows.append(cells)
    return Table(("model", "method", "force law", "category", "success A", "success B", "change",
                  "hit rate A", "hit rate B", "change", "mass MAPE % A", "mass MAPE % B",
                  "change"), tuple(rows))


def _describe(name: str, rm: RunMetrics) -> str:
    gaps = rm.gaps()
    return (f"{name}: {rm.run_dir} (suite {rm.suite.name!r}, {len(rm.rows)} episodes, "
            f"commit {rm.meta.get('git_commit') or 'unknown'})"
            + (f"\n   INCOMPLETE: {'; '.join(gaps)}" if gaps else ""))


def compare_runs(run_a: Path | str, run_b: Path | str) -> str:
    a, b = load_run(run_a), load_run(run_b)
    lines = [_describe("A", a), _describe("B", b)]
    differences = suite_differences(a, b)
    if differences:
        lines += ["the suites differ:", *(f"  {d}" for d in differences)]
    else:
        lines.append("same suite")
    lines += ["", comparison_table(a, b).text()]
    return "\n".join(lines)


def row_differences(a: EpisodeResult, b: EpisodeResult, rel: float) -> dict[str, tuple]:
    """Field -> (A, B) where two rows of one episode differ: exactly for text and flags,
    floats to the relative tolerance ``rel`` (0: bit for bit)."""
    out = {}
    for name in ROW_FIELDS:
        x, y = getattr(a, name), getattr(b, name)
        if isinstance(x, float) and isinstance(y, float):
            same = x == y or math.isclose(x, y, rel_tol=rel, abs_tol=0.0)
        else:
            same = x == y
        if not same:
            out[name] = (x, y)
    return out


def compare_rows(run_a: Path | str, run_b: Path | str, rel: float = 1e-9,
                 methods: tuple[str, ...] = (), show: int = 10) -> str:
    """Rows of two runs key by key: how many are equal bit for bit, equal to ``rel``, or
    differ (with the first ``show`` of those); ``methods``: only these."""
    a, b = ({r.key: r for r in load_run(run).rows if not methods or r.method in methods}
            for run in (run_a, run_b))
    shared = sorted(a.keys() & b.keys())
    exact = sum(not row_differences(a[k], b[k], 0.0) for k in shared)
    diffs = {k: d for k in shared if (d := row_differences(a[k], b[k], rel))}
    moved = Counter(f for d in diffs.values() for f in d)
    outcomes = Counter((a[k].outcome, b[k].outcome) for k in diffs if "outcome" in diffs[k])
    lines = [f"rows: A {len(a)}, B {len(b)}, both {len(shared)} (only A "
             f"{len(a.keys() - b.keys())}, only B {len(b.keys() - a.keys())})",
             f"bit for bit: {exact}; equal to rel {rel:g}: {len(shared) - len(diffs)}; "
             f"differ: {len(diffs)}"]
    if moved:
        lines.append("fields that differ: " + ", ".join(f"{f} {n}" for f, n in moved.most_common()))
    if outcomes:
        lines.append("outcome changes (A -> B): " + ", ".join(
            f"{x} -> {y} {n}" for (x, y), n in outcomes.most_common()))
    lines += [f"  {key}: " + "; ".join(f"{f} {x!r} -> {y!r}" for f, (x, y) in d.items())
              for key, d in list(diffs.items())[:show]]
    return "\n".join(lines)
