"""``perceive``: observation -> target mask, cleaned cloud, boxes, volumes and grasp pose.

Each view runs the paper's chain (detect, mask the depth, unproject, downsample, remove the
table plane, keep the largest Euclidean cluster, remove statistical outliers). The primary
view's cloud gives the paper's oriented box; all views' clouds together give the fused
estimators and the grasp. This is what the grasp methods call.
"""

from __future__ import annotations

import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from dfgrasp.errors import NoGraspError
from dfgrasp.perception import cloud as pc
from dfgrasp.perception.detection import Detector, choose_target, make_detector
from dfgrasp.perception.grasp import DEFAULT_PLANNER, GRASP_PLANNERS, GraspInput
from dfgrasp.perception.volume import ESTIMATORS, PAPER_ESTIMATOR, MaskedView, TargetClouds
from dfgrasp.types import CameraFrame, Observation, Perception


@dataclass(frozen=True)
class PerceptionConfig:
    voxel_fraction: float = 0.02  # voxel edge per largest extent: ~50 voxels across the item
    min_voxel_m: float = 0.001  # about one pixel's footprint at 0.55 m
    max_voxel_m: float = 0.004
    plane_distance_m: float = 0.003  # 3 sigma of D435 noise at 0.55 m plus the 1 mm step
    cluster_eps_m: float = 0.005  # at least 3 voxels; steep surfaces sample a pixel every few mm
    cluster_min_points: int = 5
    outlier_neighbours: int = 20
    outlier_std_ratio: float = 2.0
    min_points: int = 30  # fewer in the primary view: no target worth measuring
    grasp_clearance_m: float = 0.005
    fuse_views: bool = True  # False: the primary view only, as in the paper
    grasp_planner: str = DEFAULT_PLANNER  # perception.grasp.GRASP_PLANNERS
    seed: int = 0  # RANSAC


class Stopwatch:
    """Wall time per named stage, summed over the views."""

    def __init__(self) -> None:
        self._totals: dict[str, float] = {}

    @contextmanager
    def __call__(self, stage: str) -> Iterator[None]:
        start = time.perf_counter()
        try:
            yield
        finally:
            self._totals[stage] = self._totals.get(stage, 0.0) + time.perf_counter() - start

    def timings(self) -> tuple[tuple[str, float], ...]:
        return tuple(self._totals.items())


def voxel_size(points: np.ndarray, cfg: PerceptionConfig) -> float:
    extent = float(np.ptp(points, axis=0).max()) if len(points) else 0.0
    return float(np.clip(cfg.voxel_fraction * extent, cfg.min_voxel_m, cfg.max_voxel_m))


def clean_view(frame: CameraFrame, mask: np.ndarray, table_z_m: float, cfg: PerceptionConfig,
               rng: np.random.Generator, watch: Stopwatch) -> np.ndarray:
    """(N, 3) cleaned world cloud of the target under ``mask`` ((H, W) bool) in one view."""
    with watch("unproject"):
        pts = pc.to_world(pc.unproject(frame.depth_m, frame.intrinsics, mask), frame.cam_to_world)
    with watch("downsample"):
        voxel = voxel_size(pts, cfg)
        pts = pc.voxel_downsample(pts, voxel)
    with watch("plane"):
        pts = pc.remove_table(pts, table_z_m, cfg.plane_distance_m, rng)
    with watch("cluster"):
        eps = max(cfg.cluster_eps_m, 3 * voxel)
        pts = pc.largest_cluster(pts, pc.euclidean_clusters(pts, eps, cfg.cluster_min_points))
    with watch("outliers"):
        pts = pc.remove_statistical_outliers(pts, cfg.outlier_neighbours, cfg.outlier_std_ratio)
    return pts


def _target_views(obs: Observation, det: Detector, config: PerceptionConfig,
                  rng: np.random.Generator, watch: Stopwatch):
    """Each view's target mask and cleaned cloud (a view that shows too little of it is left
    out; the primary view must show it), and the primary view's detection box."""
    views: list[MaskedView] = []
    clouds: list[np.ndarray] = []
    box_px = None
    frames = obs.frames if config.fuse_views else obs.frames[:1]
    for i, frame in enumerate(frames):
        with watch("detect"):
            target = choose_target(det(obs, i), obs, frame)
        if target is None:
            if i == 0:
                raise NoGraspError(f"{det.name} found no {obs.target_label!r} in the primary view")
            continue
        points = clean_view(frame, target.mask, obs.table_z_m, config, rng, watch)
        if len(points) < config.min_points:
            if i == 0:
                raise NoGraspError(f"{len(points)} points of the {obs.target_label} in the primary "
                                   f"view after cleaning; {config.min_points} needed")
            continue
        views.append(MaskedView(frame, target.mask))
        clouds.append(points)
        if i == 0:
            box_px = target.box_px
    return views, clouds, box_px


def perceive(obs: Observation, detector: str | Detector = "segmentation",
             estimators: Sequence[str] | None = None,
             config: PerceptionConfig = PerceptionConfig()) -> Perception:
    """Perceive the task's target. ``estimators``: volume estimator names (None: all).

    Raises ``NoGraspError`` when the primary view shows no target or too few points of it;
    a target too wide for the gripper comes back with ``grasp=None`` and the reason.
    """
    det = make_detector(detector) if isinstance(detector, str) else detector
    planner = GRASP_PLANNERS.get(config.grasp_planner)
    names = ESTIMATORS.names() if estimators is None else [ESTIMATORS.canonical(n) for n in estimators]
    rng = np.random.default_rng(config.seed)
    watch = Stopwatch()
    views, clouds, box_px = _target_views(obs, det, config, rng, watch)
    with watch("fuse"):
        fused = pc.voxel_downsample(np.vstack(clouds), voxel_size(clouds[0], config))
    target_clouds = TargetClouds(clouds[0], fused, obs.table_z_m, tuple(views))
    with watch("box"):
        paper = ESTIMATORS.get(PAPER_ESTIMATOR)(target_clouds)
    volumes = []
    for name in names:
        if name == PAPER_ESTIMATOR:
            volumes.append(paper)
            continue
        with watch(f"volume:{name}"):
            volumes.append(ESTIMATORS.get(name)(target_clouds))
    with watch("grasp"):
        grasp = planner(GraspInput(fused, obs.table_z_m, obs.gripper, obs.frames[0], views[0].mask,
                                   config.grasp_clearance_m))
    return Perception(
        label=obs.target_label,
        detector=det.name,
        mask=views[0].mask,
        points_m=clouds[0],
        fused_points_m=fused,
        box=paper.box,
        volumes=tuple(volumes),
        grasp_rect=grasp.rect,
        grasp=grasp.pose,
        no_grasp_reason=grasp.reason,
        grasp_quality=grasp.quality,
        timings_s=watch.timings(),
        box_px=box_px,
    )
