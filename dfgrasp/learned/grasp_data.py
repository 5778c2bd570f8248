"""`bench dataset grasp`: depth crops of generated produce with simulator-labelled pinches.

Each (type, seed) instance (seeds apart from the suites', and never an imported scan, as for
the volume dataset) is placed alone and in the clutter scene, settled and rendered with the D435
depth noise. Around the target the primary view is cropped to ``CROP_PX`` square;
``candidates`` antipodal pinch candidates are drawn over the target's pixels (centre pixel,
random pinch-axis angle) and each pinch is set on the target's true geometry
(``geometry.pinch_at`` over its collision hulls: centre on the chord, opening the column the
fingers sweep plus the clearance).

**The label is the benchmark's episode.** A pinch whose pads' band misses the target or that
needs more than the gripper's opening is a negative as it stands; every other pinch runs the
whole episode (approach, guarded close, lift, hold, shake: ``dfgrasp.env``'s environment over
the settled scene, reset to it for each pinch) at ``episode_force``, the force the ``oracle``
method plans (the suite default's Coulomb safety factor times m g / (2 mu) of the true mass and
friction), and the benchmark's scoring decides: a positive is a ``success`` (held, no crush),
a negative keeps its outcome and reason (``no_grasp`` when a pad strikes, ``slip``, ``crush``).

The cheap label of the first build (the quasi-static minimum grip force of the pads' contacts,
``sim.statics.minimal_grip_force``, at most ``LABEL_MARGIN`` times the canonical pinch's) is
still computed for every pinch and stored beside the episode's (``cheap_labels``, ``forces``):
``benchmarks/grasp_labels.py`` measures where it disagrees with the episodes.

Each crop's view (``VIEW_FIELDS``: its top-left pixel, the primary camera's intrinsics and pose,
the table's height) is stored beside it: the network's input is the height above the table, which
the depth alone does not give through the oblique camera. A build into a folder that holds the
same spec with fewer seeds adds the missing seeds only.

Rectangles are stored in the Cornell/Jacquard convention (``DIR/cornell``: per crop a
float32 depth ``.tiff`` and ``cpos.txt``/``cneg.txt`` with four ``x y`` corner lines per
rectangle, the first edge along the opening) and as arrays in ``DIR/grasp.npz``.
"""

from __future__ import annotations

import json
import zlib
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Annotated

import numpy as np
from pydantic import Field

from dfgrasp.config import known, settings
from dfgrasp.errors import ConfigError, DfgraspError
from dfgrasp.learned.dataset import DatasetSpec, map_jobs, refuse_scans
from dfgrasp.learned.grasp_crop import CROP_PX, CropView, crop_box
from dfgrasp.learned.grasp_labels import (LABEL_MARGIN, Truth, episode_force, episode_label,
                                          label_environment, label_force, label_pinch, scene_truth)
from dfgrasp.perception.cloud import to_world, unproject
from dfgrasp.perception.grasp import grasp_rect
from dfgrasp.produce.catalog import catalog, label
from dfgrasp.produce.generate import generate_set, instance_name
from dfgrasp.produce.store import instance_dir, load_instance
from dfgrasp.readers import read_json, read_npz
from dfgrasp.sim.camera import Cameras
from dfgrasp.sim.depth_noise import D435
from dfgrasp.sim.gripper import GRIPPER
from dfgrasp.sim.observe import observe
from dfgrasp.sim.placement import place
from dfgrasp.sim.scene import SCENES, Scene

GRASP_DATASET_VERSION = 3  # 2: labels from full episodes; 3: each crop's view (camera, origin, table)
DATA_FILE = "grasp.npz"
META_FILE = "grasp_dataset.json"
VIEW_FIELDS = ("origin", "intrinsics", "cam_to_world", "table_z")  # where each crop sits


@settings
class GraspDatasetSpec(DatasetSpec):
    scenes: tuple[Annotated[str, known(SCENES.canonical)], ...] = ("tabletop", "clutter")
    placements: Annotated[int, Field(ge=1)] = 1  # observations per instance and scene
    candidates: Annotated[int, Field(ge=1)] = 40  # pinch candidates per observation




def pixel_on_plane(frame, u: float, v: float, z: float) -> np.ndarray:
    """(3,) world point where pixel (u, v)'s ray meets the horizontal plane at height ``z``."""
    k = frame.intrinsics
    ray = frame.cam_to_world[:3, :3] @ np.array([(u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0])
    origin = frame.cam_to_world[:3, 3]
    return origin + (z - origin[2]) / ray[2] * ray


def image_to_world_yaw(frame, theta_px: float, u: float, v: float, z: float) -> float:
    """World yaw of the horizontal line at height ``z`` that the image shows through pixel
    (u, v) at angle ``theta_px``: the inverse of ``perception.grasp.grasp_rect``'s angle. The
    primary view looks 55 degrees down, so the image foreshortens the lines along its view."""
    a = pixel_on_plane(frame, u, v, z)
    b = pixel_on_plane(frame, u + 10 * np.cos(theta_px), v + 10 * np.sin(theta_px), z)
    return float(np.arctan2(b[1] - a[1], b[0] - a[0]))


def observation_scene(type_name: str, seed: int, scene_name: str, k: int, root: Path,
                      all_types: tuple[str, ...]):
    """The settled scene of one dataset observation and the generator that drew it (the same
    arguments give the same scene: the label check replays it)."""

    root = Path(root).absolute()  # the scene's MJCF names each mesh by this path

    def load(t: str):
        return load_instance(instance_dir(instance_name(t, seed), t, root))

    rng = np.random.default_rng([seed, zlib.crc32(type_name.encode()),
                                 zlib.crc32(scene_name.encode()), k])
    others = [load(t) for t in all_types if t != type_name]
    scene = Scene(scene_name, place(scene_name, load(type_name), others, rng))
    scene.settle()
    return scene, rng


def observed_scene(type_name: str, seed: int, scene_name: str, k: int, root: Path,
                   all_types: tuple[str, ...], spec: dict):
    """(settled scene, what the cameras saw, the generator after them) of one dataset
    observation; ``spec``: the dataset spec's fields (``width``, ``height``, ``noise``)."""
    scene, rng = observation_scene(type_name, seed, scene_name, k, root, all_types)
    with Cameras(scene, spec["width"], spec["height"]) as cams:
        obs = observe(scene, cams, tuple(label(n) for n in catalog()),
                      depth_noise=D435 if spec["noise"] else None, rng=rng)
    return scene, obs, rng


def replay_view(type_name: str, seed: int, scene_name: str, k: int, root: Path,
                all_types: tuple[str, ...], spec: dict, depth: np.ndarray):
    """(scene, observation, crop origin) of one stored observation replayed; its primary view's
    crop must equal the stored ``depth`` (else a changed renderer or generator)."""

    scene, obs, _ = observed_scene(type_name, seed, scene_name, k, root, all_types, spec)
    top, left = crop_box(obs.frames[0].segmentation == 1)
    replayed = obs.frames[0].depth_m[top:top + depth.shape[0], left:left + depth.shape[1]]
    if not np.array_equal(replayed, depth[:replayed.shape[0], :replayed.shape[1]]):
        raise DfgraspError(f"{type_name}-{seed} {scene_name}: the replayed view differs from the "
                           f"dataset's crop (a changed renderer or generator?)")
    return scene, obs, (top, left)


def _view_of(job: tuple) -> list[dict]:
    _, obs, origin = replay_view(*job)
    frame = obs.frames[0]
    k = frame.intrinsics
    return [dict(origin=origin, intrinsics=(k.fx, k.fy, k.cx, k.cy),
                 cam_to_world=np.asarray(frame.cam_to_world, np.float64), table_z=obs.table_z_m)]


def upgrade_grasp_dataset(data_dir: Path, workers: int = 1, progress: bool = True) -> None:
    """Add each crop's view (``VIEW_FIELDS``) to a version 2 dataset by replaying its
    observations (each replay checked equal to the stored crop); labels are kept as they are."""
    from tqdm import tqdm

    data_dir = Path(data_dir)
    meta_path = data_dir / META_FILE
    if not meta_path.exists():
        raise ConfigError(f"{data_dir} holds no grasp dataset ({META_FILE} is missing)")
    meta = read_json(meta_path, "grasp dataset file", keys=("spec",))
    if meta.get("version") != 2:
        raise ConfigError(f"{data_dir} is a version {meta.get('version')} grasp dataset; only "
                          f"version 2 is upgraded (to {GRASP_DATASET_VERSION})")
    arrays = read_npz(data_dir / DATA_FILE, "grasp dataset", ConfigError,
                      {k: v for k, v in _ARRAYS.items() if k not in VIEW_FIELDS})
    spec = meta["spec"]
    jobs = [(str(arrays["produce"][i]), int(arrays["seed"][i]), str(arrays["scene"][i]),
             int(arrays["placement"][i]), data_dir / "instances", tuple(spec["types"]), spec,
             arrays["depth"][i]) for i in range(len(arrays["depth"]))]
    bar = tqdm(total=len(jobs), desc="views", unit="obs", disable=not progress)
    views = [v for rows in map_jobs(_view_of, jobs, workers, bar) for v in rows]
    for key in VIEW_FIELDS:
        arrays[key] = np.asarray([v[key] for v in views])
    np.savez_compressed(data_dir / DATA_FILE, **arrays)
    meta_path.write_text(json.dumps({**meta, "version": GRASP_DATASET_VERSION}, indent=1) + "\n")


def _label_candidates(scene, truth: Truth, frame, mask: np.ndarray, origin: tuple[int, int],
                      count: int, force_ref: float, force_ep: float, rng: np.random.Generator
                      ) -> tuple[list, ...]:
    """``count`` pinches drawn over the target's pixels (a depth hole draws none), each labelled
    by its episode: (crop rectangles, labels, cheap labels, statics forces, poses, reasons)."""

    top, left = origin
    env = label_environment(scene)
    rows, cols = np.nonzero(mask)
    pick = rng.choice(len(rows), size=count, replace=len(rows) < count)
    rects, labels, cheap, forces, poses, reasons = [], [], [], [], [], []
    for r, c in zip(rows[pick], cols[pick]):
        one = np.zeros_like(mask)
        one[r, c] = True
        hit = unproject(frame.depth_m, frame.intrinsics, one)
        if not len(hit):  # a depth hole
            continue
        point = to_world(hit, frame.cam_to_world)[0]
        theta = float(rng.uniform(-np.pi / 2, np.pi / 2))
        yaw = image_to_world_yaw(frame, theta, c, r, point[2])
        cand = label_pinch(truth, point[:2], yaw, force_ref, rng)
        positive, why = episode_label(env, cand, force_ep)
        g = grasp_rect(cand.pose, GRIPPER, frame)
        rects.append((g.x_px - left, g.y_px - top, g.theta_rad, g.h_px, g.w_px))
        labels.append(positive)
        cheap.append(cand.label)
        forces.append(cand.force_n)
        poses.append((*cand.pose.position_m, cand.pose.yaw_rad, cand.pose.opening_m, cand.pose.width_m))
        reasons.append(why)
    return rects, labels, cheap, forces, poses, reasons


def _observe(job: tuple[str, int, str, int, GraspDatasetSpec, Path, tuple[str, ...]]) -> tuple[dict | None, str]:
    type_name, seed, scene_name, k, spec, root, all_types = job
    scene, obs, rng = observed_scene(type_name, seed, scene_name, k, root, all_types,
                                     asdict(spec))
    inst = scene.target
    frame = obs.frames[0]
    mask = frame.segmentation == 1
    where = f"{inst.name} {scene_name} placement {k}"
    if mask.sum() < 10:
        return None, f"{where}: {int(mask.sum())} target pixels in the primary view"
    top, left = crop_box(mask)
    truth = scene_truth(scene)
    force_ref = label_force(truth, scene)
    force_ep = episode_force(inst.mass_kg, inst.friction)
    rects, labels, cheap, forces, poses, reasons = _label_candidates(
        scene, truth, frame, mask, (top, left), spec.candidates, force_ref, force_ep, rng)
    if not rects:
        return None, f"{where}: every candidate pixel is a depth hole"
    crop = np.zeros((CROP_PX, CROP_PX), np.float32)
    piece = frame.depth_m[top:top + CROP_PX, left:left + CROP_PX]
    crop[:piece.shape[0], :piece.shape[1]] = piece
    mask_crop = np.zeros((CROP_PX, CROP_PX), bool)
    mask_crop[:piece.shape[0], :piece.shape[1]] = mask[top:top + CROP_PX, left:left + CROP_PX]
    return dict(depth=crop, mask=mask_crop, rects=np.asarray(rects, np.float32),
                labels=np.asarray(labels), cheap_labels=np.asarray(cheap),
                forces=np.asarray(forces), poses=np.asarray(poses), reasons=reasons,
                outcomes=np.asarray([w.split(":")[0] for w in reasons]), label_force=force_ref,
                episode_force=force_ep, origin=(top, left),
                intrinsics=(frame.intrinsics.fx, frame.intrinsics.fy, frame.intrinsics.cx,
                            frame.intrinsics.cy),
                cam_to_world=np.asarray(frame.cam_to_world, np.float64), table_z=obs.table_z_m,
                produce=inst.produce, category=inst.category, instance=inst.name, seed=seed,
                scene=scene_name, placement=k), ""


def cornell_corners(rect: np.ndarray) -> np.ndarray:
    """(4, 2) corners of (x, y, theta, h, w); the first edge runs along the opening (w)."""
    import cv2

    x, y, theta, h, w = (float(v) for v in rect)
    corners = cv2.boxPoints(((x, y), (w, h), float(np.degrees(theta))))
    return np.roll(corners, -1, axis=0)  # boxPoints' edge 1 -> 2 runs along the first size


def _write_cornell(out: Path, index: int, obs: dict) -> None:
    import cv2

    out.mkdir(parents=True, exist_ok=True)
    stem = f"pcd{index:04d}"
    cv2.imwrite(str(out / f"{stem}d.tiff"), obs["depth"])
    for tag, keep in (("cpos", obs["labels"]), ("cneg", ~obs["labels"])):
        lines = [f"{px:.2f} {py:.2f}" for r in obs["rects"][keep] for px, py in cornell_corners(r)]
        (out / f"{stem}{tag}.txt").write_text("\n".join(lines) + ("\n" if lines else ""))


@dataclass(frozen=True)
class GraspDataset:
    """One row per observation; candidates flattened with ``owner`` their observation."""

    depth: np.ndarray  # (K, CROP_PX, CROP_PX) float32 raw noisy depth, 0 = hole
    mask: np.ndarray  # (K, CROP_PX, CROP_PX) bool target pixels (simulator's segmentation)
    produce: np.ndarray
    category: np.ndarray
    instance: np.ndarray
    seed: np.ndarray
    scene: np.ndarray
    placement: np.ndarray
    label_force: np.ndarray  # (K,) the cheap label's statics threshold
    episode_force: np.ndarray  # (K,) the force the labels' episodes grasped at
    owner: np.ndarray  # (C,) observation of each candidate
    rects: np.ndarray  # (C, 5) x, y (crop pixels), theta, h, w
    labels: np.ndarray  # (C,) bool: the episode's outcome is success
    outcomes: np.ndarray  # (C,) the episode's outcome (no_grasp, slip, crush, success)
    cheap_labels: np.ndarray  # (C,) bool: the statics label
    forces: np.ndarray  # (C,) statics force, inf: no hold
    poses: np.ndarray  # (C, 6) x, y, z, yaw, opening, width
    origin: np.ndarray  # (K, 2) the crop's top-left (row, col) in the primary view
    intrinsics: np.ndarray  # (K, 4) the primary camera's fx, fy, cx, cy
    cam_to_world: np.ndarray  # (K, 4, 4) its pose
    table_z: np.ndarray  # (K,) the table's height

    def __len__(self) -> int:
        return len(self.depth)

    def view(self, i: int):
        """Crop ``i``'s ``perception.grasp_learned.CropView``."""

        return CropView(int(self.origin[i, 0]), int(self.origin[i, 1]),
                        tuple(float(v) for v in self.intrinsics[i]), self.cam_to_world[i],
                        float(self.table_z[i]))


# each GraspDataset array's shape (None: any size), as read_npz checks it
_ARRAYS = {**{k: (None,) for k in GraspDataset.__dataclass_fields__},
           "depth": (None, CROP_PX, CROP_PX), "mask": (None, CROP_PX, CROP_PX), "rects": (None, 5),
           "poses": (None, 6), "origin": (None, 2), "intrinsics": (None, 4),
           "cam_to_world": (None, 4, 4)}


def _held_seeds(out_dir: Path, spec: GraspDatasetSpec) -> tuple[int, ...]:
    """The seeds of the dataset already in ``out_dir`` that ``spec`` extends (the same spec
    but for more seeds); () when there is none. Another spec there is refused."""
    path = out_dir / META_FILE
    if not path.exists():
        return ()
    meta = read_json(path, "grasp dataset file", keys=("spec",))
    held = dict(meta["spec"])
    same = {**asdict(spec), "seeds": held.get("seeds")}
    if meta.get("version") != GRASP_DATASET_VERSION or json.loads(json.dumps(same)) != held \
            or not set(held["seeds"]) <= set(spec.seeds):
        raise ConfigError(f"{out_dir} holds another grasp dataset (version {meta.get('version')}, "
                          f"seeds {held.get('seeds')}); a build adds seeds only to a version "
                          f"{GRASP_DATASET_VERSION} dataset of the same types, scenes, placements "
                          f"and candidates: choose another --out")
    return tuple(held["seeds"])


def build_grasp_dataset(out_dir: Path, spec: GraspDatasetSpec, workers: int = 1,
                        progress: bool = True, cluster=None) -> tuple[GraspDataset, list[str]]:
    """Build ``spec``'s dataset in ``out_dir``; a dataset there of the same spec with fewer
    seeds is extended by the missing seeds only (each observation's candidates come from its
    own generator, so the result equals a build from scratch)."""
    from tqdm import tqdm


    out_dir = Path(out_dir)
    held = _held_seeds(out_dir, spec)
    new_seeds = [s for s in spec.seeds if s not in held]
    root = out_dir / "instances"
    refuse_scans(root)  # training never sees a real scan
    generate_set(list(spec.types), new_seeds, root, workers=workers, progress=progress,
                 cluster=cluster)
    jobs = [(t, s, scene, k, spec, root, spec.types) for t in spec.types for s in new_seeds
            for scene in spec.scenes for k in range(spec.placements)]
    results = map_jobs(_observe, jobs, workers,
                       tqdm(total=len(jobs), desc="grasp dataset", unit="obs", disable=not progress),
                       cluster)
    rows = [r for r, _ in results if r is not None]
    failures = [f for _, f in results if f]
    old: dict[str, np.ndarray] = {}
    old_meta: dict = {"outcomes": {}, "failures": []}
    if held:
        old = read_npz(out_dir / DATA_FILE, "grasp dataset", ConfigError, _ARRAYS)
        old_meta = read_json(out_dir / META_FILE, "grasp dataset file",
                             keys=("outcomes", "failures"))
    first = len(old["depth"]) if old else 0
    if not rows and not first:
        raise DfgraspError(f"no observation could be labelled: {failures[:3]}")
    for i, row in enumerate(rows):
        _write_cornell(out_dir / "cornell", first + i, row)
    arrays = old
    if rows:
        per_obs = ("depth", "mask", "produce", "category", "instance", "seed", "scene",
                   "placement", "label_force", "episode_force", *VIEW_FIELDS)
        new = {k: np.stack([r[k] for r in rows]) if k in ("depth", "mask")
               else np.asarray([r[k] for r in rows]) for k in per_obs}
        new["owner"] = first + np.concatenate([np.full(len(r["labels"]), i)
                                               for i, r in enumerate(rows)])
        for k in ("rects", "labels", "outcomes", "cheap_labels", "forces", "poses"):
            new[k] = np.concatenate([r[k] for r in rows])
        arrays = {k: np.concatenate([old[k], v]) for k, v in new.items()} if old else new
    np.savez_compressed(out_dir / DATA_FILE, **arrays)
    reasons: dict[str, int] = dict(old_meta["outcomes"])
    for r in rows:
        for why in r["reasons"]:
            key = why.split(":")[0] if why.startswith(("success", "slip", "crush")) else why
            reasons[key] = reasons.get(key, 0) + 1
    failures = old_meta["failures"] + failures
    meta = dict(version=GRASP_DATASET_VERSION, spec=asdict(spec), observations=len(arrays["depth"]),
                candidates=int(len(arrays["labels"])), positives=int(arrays["labels"].sum()),
                outcomes=reasons, cheap_positives=int(arrays["cheap_labels"].sum()),
                label_margin=LABEL_MARGIN, failures=failures)
    (out_dir / META_FILE).write_text(json.dumps(meta, indent=1) + "\n")
    return load_grasp_dataset(out_dir), failures


def load_grasp_dataset(data_dir: Path) -> GraspDataset:
    path = Path(data_dir) / META_FILE
    rebuild = f"build one with `bench dataset grasp --out {data_dir}`"
    if not path.exists():
        raise ConfigError(f"{data_dir} holds no grasp dataset ({META_FILE} is missing); {rebuild}")
    meta = read_json(path, "grasp dataset file")
    if meta.get("version") == 2:
        raise ConfigError(f"{data_dir} is a version 2 grasp dataset without its crops' views; "
                          f"add them with `bench dataset grasp --out {data_dir} --upgrade` "
                          f"(replays its observations) or {rebuild}")
    if meta.get("version") != GRASP_DATASET_VERSION:
        raise ConfigError(f"{data_dir} is a version {meta.get('version')} grasp dataset, this code "
                          f"reads version {GRASP_DATASET_VERSION}; {rebuild}")
    arrays = read_npz(Path(data_dir) / DATA_FILE, "grasp dataset", ConfigError, _ARRAYS)
    return GraspDataset(**{k: arrays[k] for k in GraspDataset.__dataclass_fields__})
