"""`bench compare A B`: two runs side by side per (model, method, force law, category).

Success rate, hit rate and mass MAPE of each run with B - A; a series or category only one
run has shows `—` for the other. Differences between the two suites are listed first, since
they explain most differences in the numbers.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from dfgrasp.bench.run_metrics import RunMetrics, load_run
from dfgrasp.tables import Table, delta, pct, rate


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
