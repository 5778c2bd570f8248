"""Rerun recordings of grasp episodes (`bench run --record`): one ``.rrd`` per episode.

A recording holds the primary view's RGB, depth and target mask with the grasp rectangle,
the perceived point cloud and its oriented box, the produce and gripper moving through the
episode, pad forces against F_crush and F_min, the LLM prompts and replies (and, for a vision
method, the image the model was sent, beside them) and the outcome, laid out by a default
blueprint. RGB is stored as JPEG, depth as millimetres, meshes are
decimated and series kept to ``MAX_SAMPLES`` so that a recording stays small.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

from dfgrasp.errors import ConfigError
from dfgrasp.learned.grasp_data import cornell_corners
from dfgrasp.records import EpisodeResult, ExecutionTrace
from dfgrasp.sim.scene import Scene
from dfgrasp.types import (CameraFrame, CameraIntrinsics, EpisodeSpec, GraspPlan, GraspRect,
                           Observation, Perception, ProduceInstance)
from dfgrasp.viz import geometry as geo
from dfgrasp.viz.text import llm_markdown, outcome_markdown
from dfgrasp.viz.view import recording_path

try:
    import rerun as rr
    import rerun.blueprint as rrb
except ImportError:
    raise ConfigError("recording episodes needs rerun-sdk: pip install 'dfgrasp[viz]'") from None

TIMELINE = "episode"  # seconds since the episode's start
MAX_SAMPLES = 300  # per series: 50 Hz over a 6 s episode (traces are sampled every 10 ms)
MAX_POINTS = 5000
JPEG_QUALITY = 85
# Depth is stored at every DEPTH_STRIDE-th pixel under its own pinhole: sensor noise makes
# depth incompressible, and at full resolution it would be most of a recording.
DEPTH_STRIDE = 2
IMAGE = "world/camera/image"
DEPTH = "world/camera/depth"
LLM_IMAGES = "llm/images"  # each image the prompts carried, as the PNG the model was sent
COLOURS = {"left": (31, 119, 180), "right": (255, 127, 14), "command": (120, 120, 120),
           "F_crush": (198, 40, 40), "F_min": (46, 125, 50), "planned": (106, 27, 154)}

Recorder = Callable[[EpisodeSpec, Observation, GraspPlan | None, ExecutionTrace | None,
                     EpisodeResult], None]


EYE_DIRECTION = np.array([0.65, -0.55, 0.52]) / np.linalg.norm([0.65, -0.55, 0.52])


def blueprint(focus_m: np.ndarray, size_m: float, llm_images: bool = False) -> rrb.Blueprint:
    """3D scene and forces on the left; camera images and the text panels on the right. The
    3D eye looks at ``focus_m`` from far enough to frame an item ``size_m`` across and the
    lift above it (the scene's bounds, parked gripper and cameras included, would make a
    strawberry a dot). ``llm_images``: the prompts carried images, shown beside them."""
    distance = max(0.3, 5.0 * size_m)
    prompts = rrb.TextDocumentView(origin="text/llm", name="prompts and replies")
    if llm_images:
        prompts = rrb.Horizontal(prompts, rrb.Spatial2DView(origin=LLM_IMAGES,
                                                            name="image the model saw"),
                                 column_shares=[3, 2], name="prompts, image and replies")
    eye = rrb.EyeControls3D(position=np.asarray(focus_m) + distance * EYE_DIRECTION,
                            look_target=focus_m)
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(rrb.Spatial3DView(origin="world", name="scene", eye_controls=eye),
                         rrb.TimeSeriesView(origin="forces", name="pad forces (N)"),
                         row_shares=[3, 2]),
            rrb.Vertical(
                rrb.Spatial2DView(origin=IMAGE, contents=["$origin/rgb", "$origin/grasp_quality",
                                                           "$origin/grasp_rect"],
                                  name="RGB and grasp rectangle"),
                rrb.Horizontal(
                    rrb.Spatial2DView(origin=DEPTH, name="depth"),
                    rrb.Spatial2DView(origin=IMAGE, contents=["$origin/rgb", "$origin/mask"],
                                      name="target mask")),
                rrb.Tabs(rrb.TextDocumentView(origin="text/outcome", name="outcome"),
                         prompts,
                         rrb.TextLogView(origin="text/phases", name="phases")),
                row_shares=[2, 1, 2]),
            column_shares=[3, 2]),
        rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(timeline=TIMELINE))


def _log_mesh(rec: rr.RecordingStream, path: str, mesh: geo.Mesh) -> None:
    colours = {"albedo_factor": np.array(mesh.rgba, np.float32)} if mesh.vertex_rgba is None \
        else {"vertex_colors": mesh.vertex_rgba}  # an imported scan's own colours
    rec.log(path, rr.Mesh3D(vertex_positions=mesh.vertices_m, triangle_indices=mesh.faces,
                            vertex_normals=mesh.normals, **colours), static=True)


def _log_boxes(rec: rr.RecordingStream, path: str, boxes: geo.Boxes) -> None:
    rec.log(path, rr.Boxes3D(centers=boxes.centers_m, half_sizes=boxes.half_sizes_m,
                             quaternions=boxes.quats_xyzw, colors=boxes.rgba,
                             fill_mode=rr.components.FillMode.Solid), static=True)


def _log_meshes(rec: rr.RecordingStream, path: str, item: geo.Item) -> None:
    for k, mesh in enumerate(item.meshes):
        _log_mesh(rec, f"{path}/part{k}", mesh)


def _log_resting(rec: rr.RecordingStream, path: str, item: geo.Item) -> None:
    rec.log(path, rr.Transform3D(translation=item.pos_m, quaternion=item.quat_xyzw),
            static=True)


def _log_scene(rec: rr.RecordingStream, g: geo.SceneGeometry) -> None:
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    _log_boxes(rec, "world/table", g.table)
    for i, item in enumerate(g.distractors, start=2):
        _log_resting(rec, f"world/items/item{i}", item)
        _log_meshes(rec, f"world/items/item{i}", item)
    _log_meshes(rec, "world/produce", g.target)


def _rect_corners(rect: GraspRect) -> np.ndarray:
    """(5, 2) closed outline: w along the pinch axis, h across it (image pixels)."""
    corners = cornell_corners(np.array([rect.x_px, rect.y_px, rect.theta_rad, rect.h_px,
                                        rect.w_px]))
    return np.vstack([corners, corners[:1]])


def _quality_rgba(quality: np.ndarray) -> np.ndarray:
    """(H, W, 4) uint8 heat map of a grasp-quality image, transparent where it is 0 or below."""
    from matplotlib import colormaps

    q = np.clip(quality, 0.0, 1.0)
    rgba = (colormaps["inferno"](q) * 255).astype(np.uint8)
    rgba[..., 3] = np.where(quality > 0, (160 * q).astype(np.uint8) + 60, 0)
    return rgba


def _pinhole(k: CameraIntrinsics, stride: int = 1) -> rr.Pinhole:
    """Intrinsics of every ``stride``-th pixel (pixel j of the subsample is pixel stride * j)."""
    return rr.Pinhole(image_from_camera=np.diag([1 / stride, 1 / stride, 1.0]) @ k.matrix,
                      resolution=[-(-k.width // stride), -(-k.height // stride)],
                      camera_xyz=rr.ViewCoordinates.RDF)


def _log_camera(rec: rr.RecordingStream, frame: CameraFrame) -> None:
    rec.log("world/camera", rr.Transform3D(translation=frame.cam_to_world[:3, 3],
                                           mat3x3=frame.cam_to_world[:3, :3]), static=True)
    rec.log(IMAGE, _pinhole(frame.intrinsics), static=True)
    rec.log(f"{IMAGE}/rgb", rr.Image(frame.rgb).compress(jpeg_quality=JPEG_QUALITY),
            static=True)
    depth = frame.depth_m[::DEPTH_STRIDE, ::DEPTH_STRIDE]
    depth_mm = np.round(np.clip(depth, 0, 65.535) * 1000).astype(np.uint16)
    rec.log(DEPTH, _pinhole(frame.intrinsics, DEPTH_STRIDE), static=True)
    rec.log(f"{DEPTH}/image", rr.DepthImage(depth_mm, meter=1000.0), static=True)


def _log_perception(rec: rr.RecordingStream, perception: Perception) -> None:
    rec.log(f"{IMAGE}/mask", rr.AnnotationContext([(1, "target", (255, 64, 64))]), static=True)
    rec.log(f"{IMAGE}/mask", rr.SegmentationImage(perception.mask.astype(np.uint8),
                                                  opacity=0.5), static=True)
    if perception.grasp_rect is not None:
        rec.log(f"{IMAGE}/grasp_rect", rr.LineStrips2D([_rect_corners(perception.grasp_rect)],
                                                       colors=[(0, 255, 0)], radii=1.5),
                static=True)
    if perception.grasp_quality is not None:
        rec.log(f"{IMAGE}/grasp_quality", rr.Image(_quality_rgba(perception.grasp_quality)),
                static=True)
    clouds = {"points": (perception.points_m, (255, 200, 0)),  # the primary view: the box's
              "fused": (perception.fused_points_m, (0, 170, 255))}  # all views: the grasp's
    for name, (cloud, colour) in clouds.items():
        if cloud is None or not len(cloud):
            continue
        step = max(1, -(-len(cloud) // MAX_POINTS))
        rec.log(f"world/perception/{name}", rr.Points3D(cloud[::step].astype(np.float32),
                                                       radii=0.0008, colors=[colour]),
                static=True)
    box = perception.box
    rec.log("world/perception/box", rr.Transform3D(translation=box.center_m,
                                                   mat3x3=box.rotation), static=True)
    rec.log("world/perception/box", rr.Boxes3D(half_sizes=[np.asarray(box.extents_m) / 2],
                                               colors=[(255, 200, 0)]), static=True)


def _log_plan(rec: rr.RecordingStream, plan: GraspPlan) -> None:
    pose = plan.pose
    along = np.array([np.cos(pose.yaw_rad), np.sin(pose.yaw_rad), 0.0]) * pose.opening_m / 2
    centre = np.asarray(pose.position_m)
    rec.log("world/grasp", rr.LineStrips3D([[centre - along, centre + along]], radii=0.001,
                                           colors=[(0, 255, 0)]), static=True)


def _series(rec: rr.RecordingStream, path: str, names: tuple[str, ...], t: np.ndarray,
            values: np.ndarray) -> None:
    """Several series in one entity: every entity costs a recording about 2 KB of overhead."""
    rec.log(path, rr.SeriesLines(colors=[COLOURS[n] for n in names], names=names), static=True)
    rec.send_columns(path, indexes=[rr.TimeColumn(TIMELINE, duration=t)],
                     columns=rr.Scalars.columns(scalars=values))


def _log_trace(rec: rr.RecordingStream, g: geo.SceneGeometry, trace: ExecutionTrace,
               row: EpisodeResult) -> None:
    """Produce and gripper moving, pad forces against the limits, phase starts."""
    _log_boxes(rec, "world/gripper/boxes", g.palm)
    for side, finger in zip(("left", "right"), g.fingers):
        _log_boxes(rec, f"world/gripper/{side}_finger/boxes", finger.boxes)
    stride = max(1, -(-len(trace.time_s) // MAX_SAMPLES))
    t = trace.time_s[::stride]
    index = [rr.TimeColumn(TIMELINE, duration=t)]
    rec.send_columns("world/produce", indexes=index, columns=rr.Transform3D.columns(
        translation=trace.object_pos_m[::stride],
        quaternion=geo.xyzw(trace.object_quat_wxyz[::stride])))
    yaw = np.array([0.0, 0.0, np.sin(trace.palm_yaw_rad / 2), np.cos(trace.palm_yaw_rad / 2)])
    rec.send_columns("world/gripper", indexes=index, columns=rr.Transform3D.columns(
        translation=geo.palm_positions(g, trace.palm_pos_m[::stride], trace.palm_yaw_rad),
        quaternion=np.tile(yaw, (len(t), 1))))
    for k, side in enumerate(("left", "right")):
        rec.send_columns(f"world/gripper/{side}_finger", indexes=index,
                         columns=rr.Transform3D.columns(translation=geo.finger_offsets(
                             g.fingers[k], trace.finger_travel_m[::stride, k])))
    _series(rec, "forces/pads", ("left", "right", "command"), t,
            np.c_[trace.pad_force_n[::stride], trace.command_n[::stride]])
    limits = [row.crush_force_n, row.ref_force_n, row.predicted_force_n]
    _series(rec, "forces/limits", ("F_crush", "F_min", "planned"), trace.time_s[[0, -1]],
            np.tile([np.nan if v is None else float(v) for v in limits], (2, 1)))
    if trace.phases:
        start, names = zip(*((s, n) for n, s in trace.phases))
        rec.send_columns("text/phases", indexes=[rr.TimeColumn(TIMELINE, duration=start)],
                         columns=rr.TextLog.columns(text=names))


def record_episode(path: Path, g: geo.SceneGeometry, spec: EpisodeSpec, obs: Observation,
                   plan: GraspPlan | None, trace: ExecutionTrace | None,
                   row: EpisodeResult) -> Path:
    """Write one episode's recording to ``path``."""
    rec = rr.RecordingStream("dfgrasp", recording_id=spec.key)
    focus = np.asarray(g.target.pos_m) + [0.0, 0.0, 0.05]  # the item and its 10 cm lift
    calls = plan.estimate.calls if plan is not None and plan.estimate is not None else ()
    images = {i.sha256: i for c in calls for m in c.messages for i in m.images}
    rec.save(path, default_blueprint=blueprint(focus, g.target.size_m, bool(images)))
    _log_scene(rec, g)
    if obs.frames:
        _log_camera(rec, obs.frames[0])
    if plan is not None:
        _log_plan(rec, plan)
        if plan.perception is not None:
            _log_perception(rec, plan.perception)
    if trace is not None and len(trace.time_s):
        _log_trace(rec, g, trace, row)
    else:  # the episode ended before the grasp: the produce rests where it settled
        _log_resting(rec, "world/produce", g.target)
    for sha, image in images.items():
        rec.log(f"{LLM_IMAGES}/{sha[:12]}", rr.EncodedImage(contents=image.png,
                                                          media_type="image/png"), static=True)
    rec.log("text/outcome", rr.TextDocument(outcome_markdown(row, trace),
                                            media_type=rr.MediaType.MARKDOWN), static=True)
    rec.log("text/llm", rr.TextDocument(llm_markdown(calls, spec.method),
                                        media_type=rr.MediaType.MARKDOWN), static=True)
    rec.flush()
    rec.disconnect()
    return path


def episode_recorder(record_dir: Path, scene: Scene, instance: ProduceInstance) -> Recorder:
    """A recorder for every episode of ``instance``, the scene's target; create it while the
    scene is still in its settled state (the poses it rests in are read now)."""
    record_dir = Path(record_dir)
    record_dir.mkdir(parents=True, exist_ok=True)
    g = geo.scene_geometry(scene, instance)

    def record(spec: EpisodeSpec, obs: Observation, plan: GraspPlan | None,
               trace: ExecutionTrace | None, row: EpisodeResult) -> None:
        try:
            record_episode(recording_path(record_dir, spec.key), g, spec, obs, plan, trace, row)
        except Exception as exc:  # a failed recording must not cost the episode its row
            warnings.warn(f"recording {spec.key} failed: {type(exc).__name__}: {exc}",
                          stacklevel=2)

    return record
