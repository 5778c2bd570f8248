"""`bench dataset volume`: observations of generated produce, with their clouds and truth.

Each (type, seed) instance is generated into ``DIR/instances``, placed ``placements`` times
(the benchmark's own placement: jitter about the table centre, random yaw), settled, rendered
by the three cameras with the D435 depth noise and perceived by the benchmark's chain. Per
observation the dataset keeps the segmented primary-view cloud, the fused cloud (both
resampled to ``POINTS`` points, world frame), the label, the table height and the truth
(volume, mass, the paper box's occupancy). Seeds are training seeds (from
``TRAINING_SEED_BASE`` on), apart from every suite's instance seeds (checked). The arrays come
out in job order, so the same arguments give the same file for any number of workers. Instances and each instance's observations are kept in
``DIR/instances`` and ``DIR/parts``, so a stopped build resumes without redoing them. Training
never sees a real scan: a ``DIR/instances`` holding an imported instance is refused
(:func:`refuse_scans`).
"""

from __future__ import annotations

import json
import pickle
import time
import zlib
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Annotated

import numpy as np
from pydantic import Field

from dfgrasp.config import known, settings
from dfgrasp.errors import ConfigError, DfgraspError
from dfgrasp.jobs.executor import jobs_executor, run_jobs
from dfgrasp.perception import perceive
from dfgrasp.perception.pipeline import Stopwatch
from dfgrasp.perception.volume import PAPER_ESTIMATOR
from dfgrasp.produce.catalog import catalog, label
from dfgrasp.produce.generate import TRAINING_SEED_BASE, generate_set
from dfgrasp.produce.store import list_instances, read_meta
from dfgrasp.readers import read_json, read_npz, read_pickle, shown
from dfgrasp.sim.camera import Cameras
from dfgrasp.sim.depth_noise import D435
from dfgrasp.sim.observe import observe
from dfgrasp.sim.placement import place
from dfgrasp.sim.scene import Scene, _start_pose

DATASET_VERSION = 2  # 2: one scene and one set of cameras per instance
POINTS = 1024  # points stored per cloud
DATA_FILE = "volume.npz"
META_FILE = "dataset.json"


@settings
class DatasetSpec:
    types: tuple[Annotated[str, known(lambda t: catalog().canonical(t))], ...]
    seeds: Annotated[tuple[int, ...], Field(min_length=1)]
    placements: Annotated[int, Field(ge=1)] = 1  # observations per instance
    noise: bool = True
    width: Annotated[int, Field(ge=1)] = 640
    height: Annotated[int, Field(ge=1)] = 480
    points: Annotated[int, Field(ge=1)] = POINTS

    def __post_init__(self) -> None:
        clash = sorted(s for s in self.seeds if s < TRAINING_SEED_BASE)
        if clash:
            raise ValueError(f"dataset seeds {clash[:5]} are benchmark instance seeds; "
                             f"training seeds start at {TRAINING_SEED_BASE}")


def refuse_scans(root: Path) -> None:
    """Training never sees a real scan: a builder's instance folder (``DIR/instances``) that
    holds an imported instance (``source`` "imported", e.g. copied from the benchmark's store)
    is refused before any work. The builders generate every instance they use."""
    scans = [d.name for d in list_instances(root) if read_meta(d).get("source") == "imported"]
    if scans:
        raise ConfigError(f"{shown(root)} holds imported instance(s) {', '.join(scans)}: scans "
                          "are evaluation data only and no training set holds one; a dataset's "
                          f"instances are generated (seeds from {TRAINING_SEED_BASE}): remove "
                          "them, or build into another --out")


def resample(points: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
    """(count, 3) float32: a subset without replacement, or with it when there are fewer."""
    idx = rng.choice(len(points), size=count, replace=len(points) < count)
    return points[idx].astype(np.float32)


def _part_path(root: Path, spec: DatasetSpec, type_name: str, seed: int) -> Path:
    """Where one instance's observations are kept, keyed by what makes them."""
    key = json.dumps([asdict(spec) | {"types": [], "seeds": []}, type_name, seed, DATASET_VERSION])
    return root / "parts" / f"{type_name}-{seed:04d}-{zlib.crc32(key.encode()):08x}.pkl"


def _observe_instance(job: tuple[str, int, DatasetSpec, Path]) -> Observed:
    """One instance's observations; kept on disk, so a stopped build resumes where it was."""
    type_name, seed, spec, root = job
    part = _part_path(root, spec, type_name, seed)
    if part.exists():
        return read_pickle(part, "dataset part", DfgraspError, Observed)
    result = _observe(type_name, seed, spec, root)
    part.parent.mkdir(parents=True, exist_ok=True)
    tmp = part.with_suffix(".tmp")
    tmp.write_bytes(pickle.dumps(result))
    tmp.replace(part)
    return result


@dataclass(frozen=True)
class Observed:
    """One instance's observations, the placements perception gave up on, and the wall
    seconds of each stage (summed over the placements)."""

    rows: list[dict]
    failures: list[str]
    timings_s: dict[str, float]


def _replace_target(scene, placement) -> None:
    """Reset ``scene`` with its target dropped from ``placement``'s pose: the same start
    state a scene built for that placement has, without compiling the model again."""
    import mujoco


    mujoco.mj_resetData(scene.model, scene.data)
    scene.park_gripper()
    adr = scene.model.jnt_qposadr[scene.model.body_jntadr[scene.target_body]]
    pos, quat = _start_pose(placement)
    scene.data.qpos[adr:adr + 7] = [*pos, *quat]
    mujoco.mj_forward(scene.model, scene.data)


def _observe(type_name: str, seed: int, spec: DatasetSpec, root: Path) -> Observed:
    """Generate the instance once, compile its scene and open its cameras once, then for
    every placement: drop the item at the placement's pose, settle, render, perceive."""

    watch = Stopwatch()
    with watch("generate"):
        (inst,) = generate_set([type_name], [seed], root / "instances", progress=False)
    labels = tuple(label(n) for n in catalog())
    rngs = [np.random.default_rng([seed, zlib.crc32(type_name.encode()), k])
            for k in range(spec.placements)]
    placements = [place("tabletop", inst, [], rng) for rng in rngs]
    rows, failures = [], []
    with watch("compile"):
        scene = Scene("tabletop", placements[0])
        cams = Cameras(scene, spec.width, spec.height)
    with cams:
        for k, (rng, placement) in enumerate(zip(rngs, placements)):
            with watch("settle"):
                _replace_target(scene, placement[0])
                scene.settle()
            with watch("render + depth noise"):
                obs = observe(scene, cams, labels, depth_noise=D435 if spec.noise else None,
                              rng=rng)
            try:
                with watch("perceive"):
                    p = perceive(obs, estimators=[PAPER_ESTIMATOR])
            except DfgraspError as exc:
                failures.append(f"{inst.name} placement {k}: {exc}")
                continue
            rows.append(dict(
                primary=resample(p.points_m, spec.points, rng),
                fused=resample(p.fused_points_m, spec.points, rng),
                primary_count=len(p.points_m), fused_count=len(p.fused_points_m),
                table_z=obs.table_z_m, produce=inst.produce, category=inst.category,
                label=label(inst.produce), seed=seed, placement=k, volume=inst.volume_m3,
                mass=inst.mass_kg, occupancy=inst.volume_m3 / p.box.volume_m3,
            ))
    return Observed(rows, failures, dict(watch.timings()))


@dataclass(frozen=True)
class VolumeDataset:
    """The stored observations; every array has one row per observation."""

    primary: np.ndarray  # (K, P, 3) float32, world frame
    fused: np.ndarray
    table_z: np.ndarray  # (K,)
    produce: np.ndarray  # (K,) str
    category: np.ndarray
    label: np.ndarray
    seed: np.ndarray  # (K,) int, the instance seed
    placement: np.ndarray
    primary_count: np.ndarray  # points before resampling
    fused_count: np.ndarray
    volume: np.ndarray  # (K,) true volume, m^3: training targets only
    mass: np.ndarray  # true mass, kg
    occupancy: np.ndarray  # true volume / the paper's box volume

    def __len__(self) -> int:
        return len(self.volume)

    def subset(self, keep: np.ndarray) -> VolumeDataset:
        return VolumeDataset(**{k: v[keep] for k, v in asdict_arrays(self).items()})


def asdict_arrays(ds: VolumeDataset) -> dict[str, np.ndarray]:
    return {f: getattr(ds, f) for f in VolumeDataset.__dataclass_fields__}


def map_jobs(fn, jobs: list, workers: int, bar, cluster=None) -> list:
    """``fn`` over ``jobs`` in order, on the benchmark's executor (``dfgrasp.jobs``): the Ray
    ``cluster`` when one is given, else ``workers`` worker processes; ticks and closes ``bar``.
    Ctrl-C cancels the remaining jobs and stops the workers."""
    return run_jobs(fn, jobs, jobs_executor(workers, len(jobs), cluster), bar)


def build_dataset(out_dir: Path, spec: DatasetSpec, workers: int = 1,
                  progress: bool = True, cluster=None) -> tuple[VolumeDataset, list[str]]:
    """Render and perceive every (type, seed, placement); write ``DIR/volume.npz`` and
    ``DIR/dataset.json`` (the spec, the seeds, the failures). Returns the data and failures.

    With a :class:`~dfgrasp.jobs.ray.RayCluster` each instance is observed by a Ray
    task (its per-instance cache then lives on that worker's disk); else by ``workers``
    processes here."""
    from tqdm import tqdm

    out_dir = Path(out_dir)
    refuse_scans(out_dir / "instances")
    out_dir.mkdir(parents=True, exist_ok=True)
    # seed-major: a build stopped early has every type's first seeds
    jobs = [(t, s, spec, out_dir) for s in spec.seeds for t in spec.types]
    kept = sum(_part_path(out_dir, spec, t, s).exists() for t, s, *_ in jobs)
    t0 = time.perf_counter()
    results: list[Observed] = map_jobs(
        _observe_instance, jobs, workers,
        tqdm(total=len(jobs), desc="dataset", unit="inst", disable=not progress), cluster)
    wall_s = time.perf_counter() - t0
    rows = [r for res in results for r in res.rows]
    failures = [f for res in results for f in res.failures]
    if not rows:
        raise DfgraspError(f"no observation could be perceived: {failures[:3]}")
    arrays = {k: np.stack([r[k] for r in rows]) if k in ("primary", "fused")
              else np.asarray([r[k] for r in rows]) for k in rows[0]}
    np.savez_compressed(out_dir / DATA_FILE, **arrays)
    stages = sorted({k for res in results for k in res.timings_s})
    timings = {k: round(sum(res.timings_s.get(k, 0.0) for res in results), 2) for k in stages}
    meta = dict(version=DATASET_VERSION, spec=asdict(spec), observations=len(rows),
                failures=failures, workers=workers, wall_s=round(wall_s, 1), stage_s=timings,
                instances=len(jobs), kept_instances=kept)
    (out_dir / META_FILE).write_text(json.dumps(meta, indent=1) + "\n")
    return load_dataset(out_dir), failures


def build_profile(meta: dict) -> str:
    """Where a build's time went: its wall time, observations a second, and each stage's
    seconds summed over the workers (with the stages of instances kept from an earlier build,
    whose time the wall time does not include)."""
    total = sum(meta["stage_s"].values()) or 1.0
    kept = (f" ({meta['kept_instances']} of {meta['instances']} instances kept from an earlier "
            f"build: not a build rate)" if meta["kept_instances"] else "")
    stages = ", ".join(f"{k} {v:.0f} s ({100 * v / total:.0f}%)"
                       for k, v in sorted(meta["stage_s"].items(), key=lambda kv: -kv[1]))
    return (f"{meta['observations']} observations in {meta['wall_s']:.0f} s wall with "
            f"{meta['workers']} worker(s): {meta['observations'] / max(meta['wall_s'], 1e-9):.1f} obs/s"
            f"{kept}; "
            f"stage seconds summed over workers: {stages}")


def versioned_meta(data_dir: Path, meta_file: str, what: str, version: int,
                   rebuild: str) -> dict:
    """A dataset's meta file, refused when missing or of another version (naming ``rebuild``)."""
    path = Path(data_dir) / meta_file
    if not path.exists():
        raise ConfigError(f"{data_dir} holds no {what} ({meta_file} is missing); build one with "
                          f"`{rebuild}`")
    meta = read_json(path, f"{what} file")
    if meta.get("version") != version:
        raise ConfigError(f"{data_dir} is a version {meta.get('version')} {what}, this code reads "
                          f"version {version}; rebuild it with `{rebuild}`")
    return meta


def dataset_meta(data_dir: Path) -> dict:
    return versioned_meta(data_dir, META_FILE, "volume dataset", DATASET_VERSION,
                          f"bench dataset volume --out {data_dir}")


def load_dataset(data_dir: Path) -> VolumeDataset:
    dataset_meta(data_dir)
    arrays = read_npz(Path(data_dir) / DATA_FILE, "volume dataset", ConfigError,
                      {k: (None, None, 3) if k in ("primary", "fused") else (None,)
                       for k in VolumeDataset.__dataclass_fields__})
    return VolumeDataset(**{k: arrays[k] for k in VolumeDataset.__dataclass_fields__})
