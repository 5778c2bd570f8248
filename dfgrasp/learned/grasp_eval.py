"""Grasp planner against grasp planner on a grasp dataset's held-out observations.

Each held-out observation's scene is replayed (``grasp_data.observation_scene``: the same
placement, settling and D435 noise, checked against the stored depth crop) and perceived in
full (the segmentation detector, the three views fused) once per planner. The planner's
rectangle is scored with the Cornell metric against that observation's simulator positives,
and its pinch runs the labels' episode at the ``oracle`` method's force
(``grasp_data.episode_force``: the force is right, so what fails is the grasp); a planner that
finds no pinch is a ``no_grasp``. Tabletop and clutter observations are the same instances
alone and among the other types.
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from dfgrasp.errors import DfgraspError, NoGraspError
from dfgrasp.learned.grasp_data import (META_FILE, episode_label, episode_force, label_environment,
                                        load_grasp_dataset, observation_scene)

PLANNERS = ("geometric", "learned")
OUTCOMES = ("no_grasp", "slip", "crush", "success")


def _evaluate(job: tuple) -> list[dict[str, Any]]:
    from dfgrasp.learned.grasp_data import Candidate, crop_box
    from dfgrasp.learned.grasp_net import rect_correct
    from dfgrasp.perception import perceive
    from dfgrasp.perception.pipeline import PerceptionConfig
    from dfgrasp.produce.catalog import catalog, label
    from dfgrasp.sim.camera import Cameras
    from dfgrasp.sim.depth_noise import D435
    from dfgrasp.sim.observe import observe

    produce, seed, scene_name, k, root, types, spec, depth, positives, planners = job
    scene, rng = observation_scene(produce, seed, scene_name, k, root, types)
    with Cameras(scene, spec["width"], spec["height"]) as cams:
        obs = observe(scene, cams, tuple(label(n) for n in catalog()),
                      depth_noise=D435 if spec["noise"] else None, rng=rng)
    top, left = crop_box(obs.frames[0].segmentation == 1)
    replayed = obs.frames[0].depth_m[top:top + depth.shape[0], left:left + depth.shape[1]]
    if not np.array_equal(replayed, depth[:replayed.shape[0], :replayed.shape[1]]):
        raise DfgraspError(f"{produce}-{seed} {scene_name}: the replayed view differs from the "
                           f"dataset's crop (a changed renderer or generator?)")
    env = label_environment(scene)
    force = episode_force(scene.target.mass_kg, scene.target.friction)
    rows = []
    for planner in planners:
        cfg = PerceptionConfig(grasp_planner=planner)
        try:
            p = perceive(obs, "segmentation", estimators=(), config=cfg)
            pose, rect, why = p.grasp, p.grasp_rect, p.no_grasp_reason
        except NoGraspError as exc:
            pose, rect, why = None, None, str(exc)
        if pose is None:
            outcome = f"no_grasp: {why}"
        else:
            outcome = episode_label(env, Candidate(pose, True, 0.0, ""), force)[1]
        correct = bool(rect is not None and len(positives) and rect_correct(
            np.array([rect.x_px - left, rect.y_px - top, rect.theta_rad, rect.h_px, rect.w_px]),
            positives))
        rows.append(dict(planner=planner, produce=produce, category=scene.target.category,
                         seed=seed, scene=scene_name, outcome=outcome.split(":")[0],
                         reason=outcome, positives=len(positives), rect_correct=correct))
    return rows


def evaluate_planners(data_dir: Path, seeds: list[int] | None = None,
                      planners: tuple[str, ...] = PLANNERS, workers: int = 1,
                      progress: bool = True) -> list[dict[str, Any]]:
    """One row per (held-out observation, planner); ``seeds`` default: the test seeds of the
    learned planner's checkpoint (the packaged one, or ``$DFGRASP_GRASP_CHECKPOINT``)."""
    from tqdm import tqdm

    from dfgrasp.learned.dataset import map_jobs
    from dfgrasp.learned.grasp_net import load

    data_dir = Path(data_dir)
    ds = load_grasp_dataset(data_dir)
    spec = json.loads((data_dir / META_FILE).read_text())["spec"]
    if seeds is None:
        seeds = load()[1]["data"]["test_seeds"]
    keep = np.flatnonzero(np.isin(ds.seed, seeds))
    if not len(keep):
        raise DfgraspError(f"{data_dir} has no observation of seeds {seeds}; it holds seeds "
                           f"{sorted(set(ds.seed.tolist()))}")
    jobs = [(str(ds.produce[i]), int(ds.seed[i]), str(ds.scene[i]), int(ds.placement[i]),
             data_dir / "instances", tuple(spec["types"]), spec, ds.depth[i],
             ds.rects[(ds.owner == i) & ds.labels], planners) for i in keep]
    bar = tqdm(total=len(jobs), desc="planners", unit="obs", disable=not progress)
    return [row for rows in map_jobs(_evaluate, jobs, workers, bar) for row in rows]


def planner_table(rows: list[dict[str, Any]], scene: str) -> str:
    """Per category: no_grasp, slip and success rates and the rectangle metric, geometric /
    learned, for the observations of ``scene``."""
    by: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for r in rows:
        if r["scene"] == scene:
            by[r["category"], r["planner"]].append(r)
            by["all", r["planner"]].append(r)
    planners = sorted({p for _, p in by}, key=PLANNERS.index)
    cats = sorted({c for c, _ in by} - {"all"}) + ["all"]
    head = " / ".join(planners)
    lines = [f"| {scene} | n | no_grasp ({head}) | slip | crush | success | rectangle metric % |",
             "|---|---|---|---|---|---|---|"]
    for cat in cats:
        cells = []
        for key in ("no_grasp", "slip", "crush", "success"):
            cells.append(" / ".join(f"{np.mean([r['outcome'] == key for r in by[cat, p]]):.2f}"
                                    for p in planners))
        rect = []
        for p in planners:
            has = [r for r in by[cat, p] if r["positives"]]
            rect.append(f"{100 * np.mean([r['rect_correct'] for r in has]):.0f}" if has else "-")
        lines.append(f"| {cat} | {len(by[cat, planners[0]])} | " + " | ".join(cells)
                     + f" | {' / '.join(rect)} |")
    return "\n".join(lines)
