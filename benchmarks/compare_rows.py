"""Episode rows of two runs, key by key: how many are equal, equal to a tolerance, or differ.

What `bench compare` summarises per series, this checks per episode: every row key both runs
have, field by field (the outcome, its reason, the forces, slip, lift, the safe-window flag,
the reference force, the estimates). Use it to show that a change leaves the rows alone (one
episode loop replacing another, Ray against the process pool, a resumed run against a fresh
one), or to list what it moved.

    python benchmarks/compare_rows.py RUN_A RUN_B [--rel 1e-9] [--methods paper,oracle] [--show 10]
"""

from __future__ import annotations

import argparse
import math
from collections import Counter
from pathlib import Path

from dfgrasp.bench.results import read_rows

FIELDS = ("outcome", "reason", "predicted_force_n", "executed_force_n", "peak_force_n",
          "slip_m", "lift_height_m", "in_safe_window", "ref_force_n", "est_mass_kg",
          "est_friction", "peak_indentation_m", "peak_strain")


def differences(a: dict, b: dict, rel: float) -> dict[str, tuple]:
    """Field -> (A, B) where the two rows differ: exactly for text and flags, floats to ``rel``
    (0: bit for bit)."""
    out = {}
    for field in FIELDS:
        x, y = a.get(field), b.get(field)
        if isinstance(x, float) and isinstance(y, float):
            same = x == y or math.isclose(x, y, rel_tol=rel, abs_tol=0.0)
        else:
            same = x == y
        if not same:
            out[field] = (x, y)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run_a", type=Path)
    ap.add_argument("run_b", type=Path)
    ap.add_argument("--rel", type=float, default=1e-9,
                    help="relative tolerance of float fields (0: bit for bit)")
    ap.add_argument("--methods", default="", help="only these methods (comma-separated)")
    ap.add_argument("--show", type=int, default=10, help="differing rows to print")
    args = ap.parse_args()
    wanted = set(filter(None, args.methods.split(",")))
    rows = []
    for run in (args.run_a, args.run_b):
        if not (run / "episodes.jsonl").is_file():
            raise SystemExit(f"compare_rows: error: {run} has no episodes.jsonl")
        rows.append({r["key"]: r for r in read_rows(run)
                     if not wanted or r.get("method") in wanted})
    a, b = rows
    shared = sorted(a.keys() & b.keys())
    exact = sum(not differences(a[k], b[k], 0.0) for k in shared)
    diffs = {k: d for k in shared if (d := differences(a[k], b[k], args.rel))}
    moved = Counter(f for d in diffs.values() for f in d)
    outcome_changes = Counter((a[k]["outcome"], b[k]["outcome"]) for k in diffs
                              if "outcome" in diffs[k])
    print(f"rows: A {len(a)}, B {len(b)}, both {len(shared)} (only A {len(a.keys() - b.keys())}, "
          f"only B {len(b.keys() - a.keys())})")
    print(f"bit for bit: {exact}; equal to rel {args.rel:g}: {len(shared) - len(diffs)}; "
          f"differ: {len(diffs)}")
    if moved:
        print("fields that differ: " + ", ".join(f"{f} {n}" for f, n in moved.most_common()))
    if outcome_changes:
        print("outcome changes (A -> B): " + ", ".join(
            f"{x} -> {y} {n}" for (x, y), n in outcome_changes.most_common()))
    for key in list(diffs)[:args.show]:
        print(f"  {key}: " + "; ".join(f"{f} {x!r} -> {y!r}" for f, (x, y) in diffs[key].items()))


if __name__ == "__main__":
    main()
