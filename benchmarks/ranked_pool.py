"""Does the ranked planner's candidate pool hold what the geometric planner misses?

Per scene and category of a ranked dataset (`bench dataset ranked`): how often the geometric
planner's pinch (candidate 0) holds, how often another labelled candidate does, in how many of
the observations where the geometric pinch fails another one holds, and the share of labelled
candidates that hold. Reads the dataset's arrays; runs nothing.

    python benchmarks/ranked_pool.py --data data/ranked1
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from dfgrasp.errors import DfgraspError
from dfgrasp.learned.ranked_data import META_FILE, load_ranked_dataset
from dfgrasp.readers import read_json
from dfgrasp.tables import Table


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, required=True, help="a ranked dataset")
    args = ap.parse_args()
    d = load_ranked_dataset(args.data)
    meta = read_json(args.data / META_FILE, "ranked dataset file")
    print({k: meta.get(k) for k in ("observations", "candidates", "positives", "pool",
                                    "outcomes", "failures")})
    by: dict[tuple[str, str], list[tuple[bool, bool, float]]] = defaultdict(list)
    for i in range(len(d["seed"])):
        own = d["owner"] == i
        geo = d["label"][own & d["geometric"]]
        row = (bool(len(geo) and geo[0]), bool(d["label"][own & ~d["geometric"]].any()),
               float(d["label"][own].mean()))
        by[str(d["scene"][i]), str(d["category"][i])].append(row)
        by[str(d["scene"][i]), "all"].append(row)
    rows = []
    for key in sorted(by, key=lambda k: (k[0] != "tabletop", k[1] == "all", k[1])):
        r = np.array(by[key], float)
        fails = r[:, 0] == 0
        rescued = f"{int((r[fails, 1] > 0).sum())} of {int(fails.sum())}" if fails.any() else "-"
        rows.append((key[0], key[1], str(len(r)), f"{r[:, 0].mean():.2f}",
                     f"{r[:, 1].mean():.2f}", rescued, f"{r[:, 2].mean():.2f}"))
    print(Table(("scene", "category", "observations", "geometric pinch holds",
                 "another labelled candidate holds", "where the geometric fails, another holds",
                 "share of candidates that hold"), tuple(rows)).markdown())

if __name__ == "__main__":
    try:
        main()
    except DfgraspError as exc:
        sys.exit(f"ranked_pool: error: {exc}")
