"""`bench dataset ranked`: the ranked planner's candidates, each labelled by its episode.

Each (type, seed) instance (training seeds, never an imported scan: ``refuse_scans``) is placed
alone and in the clutter scene, settled and rendered with the D435 depth noise exactly as
`bench dataset grasp` does (``grasp_data.observed_scene``: the same arguments give the same
observation), and perceived as the benchmark perceives (the segmentation detector, three views
fused). From that perception alone the ranked planner's candidates are laid
(``ranked_candidates.sample_candidates``); the geometric planner's pinch and ``candidates - 1``
others drawn from the observation's own generator are run **as perceived** (the pose the
candidate gives, not set on the true geometry) through the benchmark's episode at the
``oracle`` method's force (``grasp_labels.episode_label``, ``episode_force``): a ``success`` is
a positive. Each candidate is stored with its features (``ranked_candidates.features``), so
training replays nothing. Each observation's rows are kept in ``DIR/parts`` as they come: a
stopped build resumes where it was.
"""

from __future__ import annotations

import json
import pickle
import zlib
from dataclasses import asdict
from pathlib import Path
from typing import Annotated

import numpy as np
from pydantic import Field

from dfgrasp.config import settings
from dfgrasp.errors import ConfigError, DfgraspError, NoGraspError
from dfgrasp.learned.dataset import map_jobs, refuse_scans, versioned_meta
from dfgrasp.learned.grasp_data import GraspDatasetSpec, observed_scene
from dfgrasp.learned.grasp_labels import Candidate, episode_force, episode_label, label_environment
from dfgrasp.learned.ranked_candidates import GRID_PX, SCALARS, describe
from dfgrasp.perception import perceive
from dfgrasp.perception.grasp import GraspInput
from dfgrasp.perception.pipeline import PerceptionConfig
from dfgrasp.produce.generate import generate_set
from dfgrasp.readers import read_npz, read_pickle

RANKED_DATASET_VERSION = 1
DATA_FILE = "ranked.npz"
META_FILE = "ranked_dataset.json"
REBUILD = "bench dataset ranked --out data/ranked1 --seeds 4 --workers 1"
PER_CANDIDATE = {"image": (None, 2, GRID_PX, GRID_PX), "scalars": (None, len(SCALARS)),
                 "label": (None,), "outcome": (None,), "pose": (None, 6), "owner": (None,),
                 "geometric": (None,)}
PER_OBSERVATION = ("produce", "category", "seed", "scene", "placement")


@settings
class RankedDatasetSpec(GraspDatasetSpec):
    candidates: Annotated[int, Field(ge=1)] = 12  # labelled per observation, the geometric first


def perceived_input(obs) -> GraspInput:
    """What the benchmark's perception gives a grasp planner of ``obs`` (``NoGraspError``
    when the primary view shows too little of the target)."""
    cfg = PerceptionConfig()
    p = perceive(obs, "segmentation", estimators=(), config=cfg)
    return GraspInput(p.fused_points_m, obs.table_z_m, obs.gripper, obs.frames[0], p.mask,
                      cfg.grasp_clearance_m)


def _label(job: tuple) -> tuple[dict | None, str]:
    type_name, seed, scene_name, k, spec, root = job
    scene, obs, rng = observed_scene(type_name, seed, scene_name, k, root / "instances",
                                     spec.types, asdict(spec))
    where = f"{scene.target.name} {scene_name} placement {k}"
    try:
        g = perceived_input(obs)
    except NoGraspError as exc:
        return None, f"{where}: {exc}"
    pinches, images, scalars = describe(g)
    if not pinches:
        return None, f"{where}: no feasible pinch candidate"
    first = [i for i, c in enumerate(pinches) if c.geometric]
    rest = [i for i in range(len(pinches)) if not pinches[i].geometric]
    pick = first + sorted(rng.choice(rest, size=min(len(rest), spec.candidates - len(first)),
                                     replace=False).tolist())
    env = label_environment(scene)
    force = episode_force(scene.target.mass_kg, scene.target.friction)
    outcomes = [episode_label(env, Candidate(pinches[i].pose, True, 0.0, ""), force)[1]
                for i in pick]
    pose = [(*pinches[i].pose.position_m, pinches[i].pose.yaw_rad, pinches[i].pose.opening_m,
             pinches[i].pose.width_m) for i in pick]
    return dict(image=images[pick].astype(np.float16), scalars=scalars[pick],
                outcome=np.asarray([o.split(":")[0] for o in outcomes]),
                reason=outcomes, pose=np.asarray(pose), geometric=np.asarray(
                    [pinches[i].geometric for i in pick]), pool=len(pinches),
                produce=scene.target.produce, category=scene.target.category, seed=seed,
                scene=scene_name, placement=k), ""


def _part(job: tuple) -> tuple[dict | None, str]:
    """One observation's rows, kept on disk: a stopped build resumes without redoing it."""
    type_name, seed, scene_name, k, spec, root = job
    key = json.dumps([asdict(spec) | {"types": [], "seeds": []}, type_name, seed, scene_name, k,
                      RANKED_DATASET_VERSION])
    path = root / "parts" / f"{type_name}-{seed}-{scene_name}-{k}-{zlib.crc32(key.encode()):08x}.pkl"
    if path.exists():
        return read_pickle(path, "ranked dataset part", DfgraspError, tuple)
    result = _label(job)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_bytes(pickle.dumps(result))
    tmp.replace(path)
    return result


def build_ranked_dataset(out_dir: Path, spec: RankedDatasetSpec, workers: int = 1,
                         progress: bool = True, cluster=None) -> tuple[dict, list[str]]:
    """Build ``spec``'s dataset in ``out_dir`` (``DIR/ranked.npz``, ``DIR/ranked_dataset.json``);
    returns the arrays (``load_ranked_dataset``) and the observations skipped, with why."""
    from tqdm import tqdm

    out_dir = Path(out_dir)
    refuse_scans(out_dir / "instances")  # training never sees a real scan
    generate_set(list(spec.types), list(spec.seeds), out_dir / "instances", workers=workers,
                 progress=progress, cluster=cluster)
    jobs = [(t, s, scene, k, spec, out_dir) for s in spec.seeds for t in spec.types
            for scene in spec.scenes for k in range(spec.placements)]
    results = map_jobs(_part, jobs, workers, tqdm(total=len(jobs), desc="ranked dataset",
                                                  unit="obs", disable=not progress), cluster)
    rows = [r for r, _ in results if r is not None]
    failures = [f for _, f in results if f]
    if not rows:
        raise DfgraspError(f"no observation could be labelled: {failures[:3]}")
    arrays = {k: np.asarray([r[k] for r in rows]) for k in PER_OBSERVATION}
    for k in ("image", "scalars", "outcome", "pose", "geometric"):
        arrays[k] = np.concatenate([r[k] for r in rows])
    arrays["label"] = arrays["outcome"] == "success"
    arrays["owner"] = np.concatenate([np.full(len(r["outcome"]), i) for i, r in enumerate(rows)])
    np.savez_compressed(out_dir / DATA_FILE, **arrays)
    outcomes: dict[str, int] = {}
    for r in rows:
        for why in r["reason"]:
            key = why.split(":")[0]
            outcomes[key] = outcomes.get(key, 0) + 1
    meta = dict(version=RANKED_DATASET_VERSION, spec=asdict(spec), observations=len(rows),
                candidates=int(len(arrays["label"])), positives=int(arrays["label"].sum()),
                pool=int(sum(r["pool"] for r in rows)), outcomes=outcomes, failures=failures)
    (out_dir / META_FILE).write_text(json.dumps(meta, indent=1) + "\n")
    return load_ranked_dataset(out_dir), failures


def load_ranked_dataset(data_dir: Path) -> dict[str, np.ndarray]:
    """The dataset's arrays: per candidate ``PER_CANDIDATE``, per observation ``PER_OBSERVATION``
    (a candidate's ``owner`` is its observation)."""
    versioned_meta(data_dir, META_FILE, "ranked dataset", RANKED_DATASET_VERSION,
                   REBUILD.replace("data/ranked1", str(data_dir)))
    shapes = {**PER_CANDIDATE, **{k: (None,) for k in PER_OBSERVATION}}
    return read_npz(Path(data_dir) / DATA_FILE, "ranked dataset", ConfigError, shapes)
