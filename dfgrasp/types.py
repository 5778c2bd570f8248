"""Frozen dataclasses passed between the stages of a benchmark episode.

The data flow is
``EpisodeSpec -> Scene -> Observation -> Perception -> PhysicalEstimate -> GraspPlan
-> ExecutionTrace -> EpisodeScore -> EpisodeResult``.
Units live in field names (``_m``, ``_kg``, ``_n``, ``_s``, ``_rad``); arrays document their
shape. ``ProduceInstance`` is ground truth: only ``sim/``, ``scoring/`` and the ``oracle``
method may read it. ``ExecutionConfig`` is a setting, checked on construction
(``dfgrasp.config.settings``); the trace, score and result row live in ``dfgrasp.records``.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated

import numpy as np
from pydantic import Field

from dfgrasp.config import settings
from dfgrasp.errors import UnknownNameError

Vec3 = tuple[float, float, float]
Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]
Share = Annotated[float, Field(gt=0, le=1)]  # a fraction of a whole, none excluded


# --------------------------------------------------------------------------- produce


@dataclass(frozen=True)
class Range:
    """A catalog quantity: nominal value and the range it varies in."""

    nominal: float
    low: float
    high: float

    def contains(self, value: float, rel_tol: float = 1e-9) -> bool:
        return self.low * (1 - rel_tol) <= value <= self.high * (1 + rel_tol)


@dataclass(frozen=True)
class ProduceType:
    """One row of the produce catalog (``dfgrasp/produce/data/produce_properties.csv``)."""

    name: str
    category: str
    dims_m: Vec3  # nominal length, width, height
    mass_kg: Range
    density_kg_m3: Range
    density_kind: str  # "true" (flesh) or "apparent" (mass over outer hull volume)
    friction: Range  # produce against the gripper's soft pads
    crush_force_n: Range
    shape: str  # the catalog's description of the shape
    sources: str
    confidence: str


@dataclass(frozen=True)
class MassProperties:
    """Mass, centre of mass and inertia about the centre of mass, in the mesh frame."""

    mass_kg: float
    com_m: Vec3
    inertia_kg_m2: tuple[float, float, float, float, float, float]  # ixx iyy izz ixy ixz iyz


@dataclass(frozen=True)
class VisualPart:
    """A rendered piece of an instance (body, calyx, stem ...) with its colour."""

    mesh: Path
    rgba: tuple[float, float, float, float]
    texture: Path | None = None  # a PNG the mesh's texture coordinates index (imported colours)


@dataclass(frozen=True)
class ProduceInstance:
    """Ground truth of one produce item, as stored in its ``meta.json``.

    The mesh frame has z up, the lowest point at z = 0 and the item in its resting pose.
    """

    name: str  # unique instance id, e.g. "apple-003" (generated) or a scan's own name
    produce: str  # catalog type
    category: str
    source: str  # "generated" or "imported"
    seed: int | None
    directory: Path
    body_mesh: Path  # the watertight solid that defines volume, mass and inertia
    visual_parts: tuple[VisualPart, ...]  # what the cameras see
    collision_meshes: tuple[Path, ...]  # convex parts (MuJoCo collides with their hulls)
    volume_m3: float
    density_kg_m3: float
    mass: MassProperties
    friction: float
    crush_force_n: float
    dims_m: Vec3  # extents of the mesh's axis-aligned box
    ref_force_n: float | None = None  # F_min, the measured minimum holding force
    elastic_modulus_pa: float | None = None
    notes: tuple[str, ...] = ()

    @property
    def mass_kg(self) -> float:
        return self.mass.mass_kg

    @property
    def safe_window_n(self) -> tuple[float, float] | None:
        """``[F_min, F_crush]``; None before the reference force is measured."""
        if self.ref_force_n is None:
            return None
        return (self.ref_force_n, self.crush_force_n)


# --------------------------------------------------------------------------- episode


@dataclass(frozen=True)
class GripperSpec:
    """What a method may know about the gripper (public hardware facts, no ground truth)."""

    max_opening_m: float
    max_force_n: float
    pad_material: str
    pad_size_m: tuple[float, float]  # pad face width (horizontal) and height


@settings
class ExecutionConfig:
    """Phases of a grasp episode. Defaults are the benchmark's; suites may override them."""

    approach_clearance_m: NonNegative = 0.004  # pre-grasp gap between each pad and the object
    close_force_fraction: Share = 0.3  # guarded close pushes with this share of the command
    ramp_s: NonNegative = 0.3  # contact to full force
    settle_s: NonNegative = 0.2
    lift_m: NonNegative = 0.10
    lift_s: NonNegative = 1.5
    hold_s: NonNegative = 1.5
    shake_amplitude_m: NonNegative = 0.01
    shake_hz: Positive = 1.0
    shake_cycles: Annotated[int, Field(ge=0)] = 2
    release: bool = True
    slip_tolerance_m: Positive = 0.01  # object motion relative to the pads that counts as slip
    timestep_s: Positive = 0.002


@dataclass(frozen=True)
class EpisodeSpec:
    """Everything that decides one episode's row; the same spec gives the same row."""

    instance: str
    model: str
    method: str
    force_law: str | None
    seed: int
    scene: str = "tabletop"
    repeat: int = 0
    deformable: bool = False

    @property
    def key(self) -> str:
        law = self.force_law or "-"
        return (
            f"{self.instance}|{self.model}|{self.method}|{law}|{self.scene}|"
            f"s{self.seed}|r{self.repeat}|{'flex' if self.deformable else 'rigid'}"
        )


@dataclass(frozen=True)
class CameraIntrinsics:
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @property
    def matrix(self) -> np.ndarray:
        """(3, 3) pinhole matrix K."""
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])


@dataclass(frozen=True)
class CameraFrame:
    """One rendered RGB-D view. Camera frame is OpenCV's: x right, y down, z forward."""

    name: str
    rgb: np.ndarray  # (H, W, 3) uint8
    depth_m: np.ndarray  # (H, W) float32, metric z depth; 0 where there is no return
    segmentation: np.ndarray  # (H, W) int32 produce item index, 0 = not produce (simulator oracle)
    intrinsics: CameraIntrinsics
    cam_to_world: np.ndarray  # (4, 4)


@dataclass(frozen=True)
class Observation:
    """What a method sees: camera frames, the task and the gripper's public spec."""

    frames: tuple[CameraFrame, ...]  # frames[0] is the primary (overhead) view
    target_label: str  # the task: which produce to pick
    labels: tuple[str, ...]  # the user-defined produce list given to the detector
    item_labels: tuple[str, ...]  # label of segmentation index i + 1 (oracle detector only)
    target_hint_xy_m: tuple[float, float] | None  # the task's rough position of the target
    table_z_m: float
    gripper: GripperSpec


# --------------------------------------------------------------------------- perception


@dataclass(frozen=True)
class OrientedBox:
    center_m: Vec3
    extents_m: Vec3  # full edge lengths along the box axes
    rotation: np.ndarray  # (3, 3) columns are the box axes in the world frame

    @property
    def volume_m3(self) -> float:
        return float(np.prod(self.extents_m))


@dataclass(frozen=True)
class VolumeEstimate:
    estimator: str
    volume_m3: float
    box: OrientedBox | None = None


@dataclass(frozen=True)
class GraspRect:
    """The paper's planar grasp rectangle (eq. 4), in pixels of the primary view."""

    x_px: float
    y_px: float
    theta_rad: float  # pinch axis angle against the image's horizontal axis
    h_px: float  # jaw size along the rectangle's short side
    w_px: float  # opening along the pinch axis


@dataclass(frozen=True)
class GraspPose:
    """A top-down pinch: the centre between the pads, the pinch axis yaw, the opening."""

    position_m: Vec3
    yaw_rad: float  # angle of the pinch axis (finger travel) in the world xy plane
    opening_m: float  # finger separation before closing
    width_m: float  # the object's measured width along the pinch axis


@dataclass(frozen=True)
class Perception:
    label: str
    detector: str
    mask: np.ndarray  # (H, W) bool, target pixels in the primary view
    points_m: np.ndarray  # (N, 3) cleaned target cloud of the primary view, world frame
    box: OrientedBox  # the paper's oriented bounding box of that cloud
    volumes: tuple[VolumeEstimate, ...]
    grasp_rect: GraspRect | None
    grasp: GraspPose | None
    no_grasp_reason: str | None = None
    timings_s: tuple[tuple[str, float], ...] = ()
    fused_points_m: np.ndarray | None = None  # (M, 3) all views' cleaned clouds: grasp planning
    grasp_quality: np.ndarray | None = None  # (H, W) learned planner's quality map, primary view
    # the detector's pixel box (x0, y0, x1, y1) of the target in the primary view
    box_px: tuple[float, float, float, float] | None = None

    def volume(self, estimator: str) -> VolumeEstimate:
        for est in self.volumes:
            if est.estimator == estimator:
                return est
        known = ", ".join(e.estimator for e in self.volumes)
        raise UnknownNameError(f"no volume estimate {estimator!r}; computed: {known}")


# --------------------------------------------------------------------------- reasoning


@dataclass(frozen=True)
class PromptImage:
    """An image sent with a prompt, as PNG. Logs and cache keys name it by its SHA-256; its
    bytes go to the provider and, once per run, to ``images/<sha256>.png``."""

    png: bytes = field(repr=False)
    width: int
    height: int

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.png).hexdigest()


@dataclass(frozen=True)
class Message:
    role: str  # "system", "user" or "assistant"
    content: str  # the text; an image travels in ``images``, never in here
    images: tuple[PromptImage, ...] = ()


@dataclass(frozen=True)
class LLMCall:
    """One agent question and its answer, kept verbatim for the episode record."""

    agent: str
    model: str
    prompt_version: str
    messages: tuple[Message, ...]
    raw_reply: str
    value: float | None  # the parsed answer in SI units; None when parsing failed
    values: tuple[tuple[str, float], ...] = ()  # (JSON key, SI value) of every quantity parsed
    input_tokens: int = 0
    output_tokens: int = 0
    cost_usd: float = 0.0
    cached: bool = False
    latency_s: float = 0.0
    attempts: int = 1
    sample: int = 0


@dataclass(frozen=True)
class PhysicalEstimate:
    """What reasoning concluded about the target; None where a method does not ask."""

    label: str
    mass_kg: float
    friction: float | None = None
    correction_factor: float | None = None
    density_kg_m3: float | None = None
    volume_m3: float | None = None  # the coarse (uncorrected) perception volume used
    spring_constant_n_m: float | None = None
    mass_samples_kg: tuple[float, ...] = ()  # one per reasoning sample
    calls: tuple[LLMCall, ...] = ()


@dataclass(frozen=True)
class AdaptiveForce:
    """DeliGrasp's slip reaction: on slip, close further and add a force step."""

    step_n: float
    max_force_n: float
    slip_speed_m_s: float  # relative pad-object speed that counts as slip
    stiffness_n_m: float | None = None  # closes further by step / stiffness


@dataclass(frozen=True)
class GraspPlan:
    method: str
    force_n: float
    pose: GraspPose
    force_law: str | None = None
    estimate: PhysicalEstimate | None = None
    adaptive: AdaptiveForce | None = None
    perception: Perception | None = None
