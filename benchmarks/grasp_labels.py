"""Do the grasp dataset's labels agree with the benchmark's episodes, and where did the cheap
statics label not?

1. Replay: draws ``--sample`` labelled pinches (half positive, half negative: the geometric
   refusals, labelled without an episode, among them), replays each observation's scene afresh
   (``grasp_data.observation_scene``) and runs the benchmark's episode and scoring with its
   default execution (the release included; the labels ran without it) at
   ``grasp_labels.episode_force``;
   prints each pinch and the agreement of stored label and replayed outcome.
2. The cheap label (geometry and statics, stored beside every episode label) against the
   episode labels over the whole dataset, per category and by the episode's outcome.

    python benchmarks/grasp_labels.py --data data/grasp3 --sample 50 --seed 1
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

from dfgrasp.errors import DfgraspError
from dfgrasp.learned.grasp_data import load_grasp_dataset, observation_scene
from dfgrasp.learned.grasp_labels import episode_force
from dfgrasp.types import ExecutionConfig, GraspPose


def replay(ds, data_dir: Path, c: int, types: tuple[str, ...]) -> str:
    """The outcome of candidate ``c``'s pinch in a fresh replay of its observation's scene."""
    from dfgrasp.env import EpisodeSetup, GraspEnvironment, HoldForce, run_policy
    from dfgrasp.produce.catalog import label

    i = int(ds.owner[c])
    scene, _ = observation_scene(str(ds.produce[i]), int(ds.seed[i]), str(ds.scene[i]),
                                 int(ds.placement[i]), data_dir / "instances", types)
    x, y, z, yaw, opening, width = (float(v) for v in ds.poses[c])
    inst = scene.target
    env = GraspEnvironment(EpisodeSetup(scene, scene.state(), GraspPose((x, y, z), yaw, opening, width),
                                        label(inst.produce), inst), ExecutionConfig(), record=False)
    run_policy(env, HoldForce(episode_force(inst.mass_kg, inst.friction)))
    return env.score.outcome.value


def cheap_against_episodes(ds) -> None:
    agree = ds.cheap_labels == ds.labels
    cats = ds.category[ds.owner]
    print(f"\ncheap statics label against the episode labels, all {len(ds.labels)} pinches:")
    print("| category | pinches | episode positives | cheap positives | agreement % |")
    print("|---|---|---|---|---|")
    for cat in sorted(set(cats.tolist())) + ["all"]:
        sel = (cats == cat) | (cat == "all")
        print(f"| {cat} | {int(sel.sum())} | {int(ds.labels[sel].sum())} | "
              f"{int(ds.cheap_labels[sel].sum())} | {100 * agree[sel].mean():.0f} |")
    fp = Counter(ds.outcomes[ds.cheap_labels & ~ds.labels].tolist())
    fn = np.isfinite(ds.forces[~ds.cheap_labels & ds.labels])
    print(f"cheap positive, episode negative: {int((ds.cheap_labels & ~ds.labels).sum())} "
          f"({', '.join(f'{k} {v}' for k, v in fp.most_common())}); cheap negative, episode "
          f"success: {int((~ds.cheap_labels & ds.labels).sum())} ({int(fn.sum())} needed more "
          f"than the statics threshold, {int((~fn).sum())} no force held by the statics)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--sample", type=int, default=12)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    ds = load_grasp_dataset(args.data)
    types = tuple(json.loads((args.data / "grasp_dataset.json").read_text())["spec"]["types"])
    rng = np.random.default_rng(args.seed)
    pos, neg = np.flatnonzero(ds.labels), np.flatnonzero(~ds.labels)
    half = args.sample // 2
    picks = np.concatenate([rng.choice(pos, min(half, len(pos)), replace=False),
                            rng.choice(neg, min(args.sample - half, len(neg)), replace=False)])
    agree = 0
    t0 = time.perf_counter()
    for c in picks:
        i = int(ds.owner[c])
        outcome = replay(ds, args.data, int(c), types)
        agree += (outcome == "success") == bool(ds.labels[c])
        print(f"{ds.instance[i]:>26} {ds.seed[i]:>5} {ds.scene[i]:>8}  label "
              f"{ds.outcomes[c]:>8}  replayed {outcome}")
    n = len(picks)
    seeds = Counter(ds.seed[ds.owner[picks]].tolist())
    print(f"\n{n} pinches replayed in {time.perf_counter() - t0:.0f} s: the stored label and the "
          f"replayed episode agree on {agree}/{n} = {100 * agree / n:.0f} %; pinches per seed "
          f"{dict(sorted(seeds.items()))}")
    cheap_against_episodes(ds)


if __name__ == "__main__":
    try:
        main()
    except DfgraspError as exc:
        sys.exit(f"grasp_labels: error: {exc}")
