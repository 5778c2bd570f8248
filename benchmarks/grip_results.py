"""The grip controller beside the other methods, from run folders: per method, the share of
success, slip, crush and no grasp, and, in the episodes whose pads closed on the item, the peak
pad force over F_min (median and 90th percentile) and over the crush force (largest), as the
docs' results table shows them.

    bench run --methods rl-grip,deligrasp,oracle,fixed-force --force-laws coulomb --workers 2
    bench run --suite clutter --methods rl-grip,deligrasp,oracle,fixed-force --workers 2
    bench run --suite deformable --methods rl-grip,deligrasp,oracle,fixed-force --workers 2
    python benchmarks/grip_results.py runs/<stamp>-default runs/<stamp>-clutter ...
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from dfgrasp.bench.results import read_rows
from dfgrasp.tables import Table

OUTCOMES = ("success", "slip", "crush", "no_grasp")


def method_rows(rows: list[dict]) -> list[tuple[str, ...]]:
    out = []
    for method in dict.fromkeys(r["method"] for r in rows):
        mine = [r for r in rows if r["method"] == method]
        share = {o: sum(r["outcome"] == o for r in mine) / len(mine) for o in OUTCOMES}
        held = [r for r in mine if r["outcome"] in OUTCOMES[:3]]  # the pads closed on it
        over_min = [r["peak_force_n"] / r["ref_force_n"] for r in held if r["ref_force_n"]]
        over_crush = [r["peak_force_n"] / r["crush_force_n"] for r in held]
        out.append((method, str(len(mine)), f"{share['success']:.3f}", f"{share['slip']:.3f}",
                    f"{share['crush']:.3f}", f"{share['no_grasp']:.3f}",
                    f"{np.median(over_min):.2f}",
                    f"{np.percentile(over_min, 90):.2f}", f"{max(over_crush):.2f}"))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", type=Path, nargs="+")
    for run in ap.parse_args().runs:
        print(f"{run.name}\n")
        print(Table(("method", "episodes", "success", "slip", "crush", "no grasp",
                     "peak / F_min median",
                     "peak / F_min p90", "peak / crush max"),
                    tuple(method_rows(read_rows(run)))).markdown())
        print()


if __name__ == "__main__":
    main()
