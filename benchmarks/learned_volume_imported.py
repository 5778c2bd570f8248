"""The volume estimators on the real scans of ``data/scans`` beside generated instances of the
same types (protocol 3 of the learned-volume evaluation, docs/learned_volume.md).

The scans are imported as the ``real-scans`` suite imports them (``bench.assets.suite_refs``:
repair, units, CoACD) into a store, a temporary one unless ``--keep DIR`` is given. Every
registered volume estimator (``ESTIMATORS``: obb, hull, carved, learned, learned-fused, ...) is
then scored with the perception report, D435 depth noise on, ``--yaws`` yaws per item (drawn
from one seed; more keep the fewer's and add to them): on the scans,
and on the generated instances (seeds 0 .. ``--instances`` - 1, never trained on) of the
catalog types the scans map to (peach and plum are nectarines, the pear an avocado). No
estimator was trained on a scan: the dataset builders refuse imported instances.

    python benchmarks/learned_volume_imported.py [--instances 3] [--yaws 8] [--workers 2]
                                                 [--keep DIR]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from dfgrasp.bench.assets import suite_refs
from dfgrasp.bench.perception_report import perception_report, side_by_side
from dfgrasp.bench.suite import load_suite
from dfgrasp.env.instances import ensure, generated_refs
from dfgrasp.sim.depth_noise import D435

SCANS = "real-scans"  # the suite whose scans are measured


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--instances", type=int, default=3,
                    help="generated instances per type beside the scans (default 3)")
    ap.add_argument("--yaws", type=int, default=8,
                    help="observations of each item, at yaws drawn from one seed (default 8, "
                         "the figures of docs/learned_volume.md)")
    ap.add_argument("--workers", type=int, default=1, help="processes generating the instances")
    ap.add_argument("--keep", type=Path, help="keep the store and reports here (default: a temp "
                                              "folder)")
    args = ap.parse_args()
    if args.yaws < 1:
        ap.error(f"--yaws must be 1 or more (observations of each item), got {args.yaws}")
    with tempfile.TemporaryDirectory() as tmp:
        root = args.keep or Path(tmp)
        store = root / "store"
        selection = suite_refs(load_suite(SCANS), store, progress=True)
        scans = ensure(selection.refs, store, measure=set())
        types = list(dict.fromkeys(inst.produce for inst in scans))
        generated = ensure(generated_refs(types, args.instances, store), store, args.workers,
                           measure=set())
        reports = {
            "generated": perception_report(generated, root / "generated", depth_noise=D435,
                                           yaws=args.yaws),
            "real scans": perception_report(scans, root / "scans", depth_noise=D435, yaws=args.yaws,
                                            refused=tuple((r.name, r.reason)
                                                          for r in selection.refused)),
        }
        print(f"\n{len(scans)} real scans ({len(selection.refused)} refused) and {len(generated)} "
              f"generated instances of their {len(types)} types ({', '.join(types)}), "
              f"{args.yaws} yaw{'s' * (args.yaws > 1)} each, D435 noise on:\n")
        print(side_by_side(reports).markdown())
        print("\nThe real scans, per category and per scan:\n")
        print(reports["real scans"].markdown())
    return 0


if __name__ == "__main__":
    sys.exit(main())
