"""Grasp planner against grasp planner on a grasp dataset's held-out observations.

Each held-out observation's scene is replayed (``grasp_data.observation_scene``: the same
placement, settling and D435 noise, checked against the stored depth crop) and perceived in
full (the segmentation detector, the three views fused) once per planner. The planner's
rectangle is scored with the Cornell metric against that observation's simulator positives,
and its pinch runs the labels' episode at the ``oracle`` method's force
(``grasp_labels.episode_force``: the force is right, so what fails is the grasp); a planner that
finds no pinch is a ``no_grasp``. Tabletop and clutter observations are the same instances
alone and among the other types.
"""

from __future__ import annotations

import contextlib
import os
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from dfgrasp.errors import DfgraspError, NoGraspError
from dfgrasp.learned.dataset import map_jobs
from dfgrasp.learned.grasp_data import META_FILE, load_grasp_dataset, replay_view
from dfgrasp.learned.grasp_labels import Candidate, episode_force, episode_label, label_environment
from dfgrasp.learned.grasp_net import ENV, angle_gap, load, rect_correct
from dfgrasp.learned.grasp_planner import rect_pose
from dfgrasp.perception import perceive
from dfgrasp.perception.pipeline import PerceptionConfig
from dfgrasp.readers import read_json

PLANNERS = ("geometric", "learned", "ranked")  # every planner this compares, in table order
OUTCOMES = ("no_grasp", "slip", "crush", "success")


def _replay(produce, seed, scene_name, k, root, types, spec, depth):
    """The observation's settled scene, its view (checked equal to the stored crop), the crop's
    top-left pixel, the labels' environment and the oracle's force."""
    scene, obs, origin = replay_view(produce, seed, scene_name, k, root, types, spec, depth)
    env = label_environment(scene)
    return scene, obs, origin, env, episode_force(scene.target.mass_kg, scene.target.friction)


@contextlib.contextmanager
def _checkpoint(path: str | None):
    """The learned planner reads ``path``'s checkpoint inside (None: the usual one)."""
    before = os.environ.get(ENV)
    if path is not None:
        os.environ[ENV] = path
    try:
        yield
    finally:
        if before is None:
            os.environ.pop(ENV, None)
        else:
            os.environ[ENV] = before


def _evaluate(job: tuple) -> list[dict[str, Any]]:
    produce, seed, scene_name, k, root, types, spec, depth, positives, (planners, ckpt) = job
    scene, obs, (top, left), env, force = _replay(produce, seed, scene_name, k, root, types, spec,
                                                  depth)
    rows = []
    for planner in planners:
        cfg = PerceptionConfig(grasp_planner=planner)
        try:
            with _checkpoint(ckpt):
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


def _convert(job: tuple) -> list[dict[str, Any]]:
    """Each simulator positive's rectangle through the learned planner's pose conversion
    (``grasp_learned.rect_pose`` over the perceived cloud) and the episode."""

    produce, seed, scene_name, k, root, types, spec, depth, positives, poses = job
    scene, obs, origin, env, force = _replay(produce, seed, scene_name, k, root, types, spec, depth)
    try:
        p = perceive(obs, "segmentation", estimators=(), config=PerceptionConfig())
    except NoGraspError as exc:
        return [dict(produce=produce, category=scene.target.category, seed=seed,
                     scene=scene_name, outcome="no_grasp", reason=f"no_grasp: {exc}",
                     offset_mm=np.nan, yaw_deg=np.nan) for _ in positives]
    rows = []
    for rect, stored in zip(positives, poses):
        pose, why = rect_pose(rect, origin, p.fused_points_m, obs.table_z_m, obs.gripper,
                              obs.frames[0])
        if pose is None:
            outcome, off, dyaw = f"no_grasp: {why}", np.nan, np.nan
        else:
            outcome = episode_label(env, Candidate(pose, True, 0.0, ""), force)[1]
            off = 1000 * float(np.linalg.norm(np.subtract(pose.position_m, stored[:3])))
            dyaw = float(np.degrees(angle_gap(pose.yaw_rad, float(stored[3]))))
        rows.append(dict(produce=produce, category=scene.target.category, seed=seed,
                         scene=scene_name, outcome=outcome.split(":")[0], reason=outcome,
                         offset_mm=off, yaw_deg=dyaw))
    return rows


def _held_out_jobs(data_dir: Path, seeds: list[int] | None, tail,
                   category: str | None = None) -> list[tuple]:
    """One job per held-out observation (of ``category`` only, when given): its replay's
    arguments, its depth crop, its simulator positives' rectangles and ``tail(dataset, the
    positives' mask)``."""

    data_dir = Path(data_dir)
    ds = load_grasp_dataset(data_dir)
    spec = read_json(data_dir / META_FILE, "grasp dataset file", keys=("spec",))["spec"]
    if seeds is None:
        seeds = load()[1]["data"]["test_seeds"]
    keep = np.flatnonzero(np.isin(ds.seed, seeds) & ((ds.category == category) | (category is None)))
    if not len(keep):
        raise DfgraspError(f"{data_dir} has no observation of seeds {seeds}; it holds seeds "
                           f"{sorted(set(ds.seed.tolist()))}")
    jobs = []
    for i in keep:
        pos = (ds.owner == i) & ds.labels
        jobs.append((str(ds.produce[i]), int(ds.seed[i]), str(ds.scene[i]), int(ds.placement[i]),
                     data_dir / "instances", tuple(spec["types"]), spec, ds.depth[i],
                     ds.rects[pos], tail(ds, pos)))
    return jobs


def _map(fn, jobs: list[tuple], workers: int, desc: str, progress: bool) -> list[dict[str, Any]]:
    from tqdm import tqdm


    bar = tqdm(total=len(jobs), desc=desc, unit="obs", disable=not progress)
    return [row for rows in map_jobs(fn, jobs, workers, bar) for row in rows]


def evaluate_planners(data_dir: Path, seeds: list[int] | None = None,
                      planners: tuple[str, ...] = PLANNERS, workers: int = 1,
                      progress: bool = True) -> list[dict[str, Any]]:
    """One row per (held-out observation, planner); ``seeds`` default: the test seeds of the
    learned planner's checkpoint (the packaged one, or ``$DFGRASP_GRASP_CHECKPOINT``)."""
    jobs = _held_out_jobs(data_dir, seeds, lambda ds, pos: (planners, None))
    return _map(_evaluate, jobs, workers, "planners", progress)


def evaluate_loco(data_dir: Path, splits: Path, seeds: list[int] | None = None, workers: int = 1,
                  progress: bool = True) -> list[dict[str, Any]]:
    """Leave one category out through episodes: for each split checkpoint in ``splits``
    (``bench train grasp --loco``: ``CATEGORY.pt``, trained on the other categories), the
    learned planner with it over that category's observations of ``seeds`` (default: all of
    the dataset's: the split saw none of them). One row per observation."""

    paths = sorted(Path(splits).glob("*.pt"))
    if not paths:
        raise DfgraspError(f"{splits} holds no split checkpoint (*.pt); `bench train grasp "
                           f"--data {data_dir} --loco --out DIR/grasp_loco.pt` writes them to "
                           f"DIR/grasp_loco-loco")
    if seeds is None:
        seeds = sorted(set(load_grasp_dataset(data_dir).seed.tolist()))
    jobs = []
    for path in paths:
        category = load(path)[1]["left_out"]
        jobs += _held_out_jobs(data_dir, seeds, lambda ds, pos: (("learned",), str(path)),
                               category)
    return _map(_evaluate, jobs, workers, "left out", progress)


def convert_positives(data_dir: Path, seeds: list[int] | None = None, workers: int = 1,
                      progress: bool = True) -> list[dict[str, Any]]:
    """One row per simulator positive of the held-out observations: its rectangle through the
    learned planner's pose conversion, the episode's outcome, and how far the pose lies from
    the labelled pinch (centre offset in mm, yaw gap in degrees). The network plays no part:
    this separates the conversion and the crop geometry from what the network predicts."""
    jobs = _held_out_jobs(data_dir, seeds, lambda ds, pos: ds.poses[pos])
    return _map(_convert, jobs, workers, "positives", progress)


def planner_table(rows: list[dict[str, Any]], scene: str) -> str:
    """Per category: no_grasp, slip and success rates and the rectangle metric of each planner
    in the rows (geometric / learned / ranked), for the observations of ``scene``."""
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
