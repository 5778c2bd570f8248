"""Episode recordings: a synthetic episode is recorded, read back with rerun, and viewed."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import trimesh

from dfgrasp.records import EpisodeResult, ExecutionTrace
from dfgrasp.sim.scene import Placement, Scene
from dfgrasp.types import (CameraFrame, CameraIntrinsics, EpisodeSpec, GraspPlan, GraspPose,
                           GraspRect, GripperSpec, LLMCall, MassProperties, Message, Observation,
                           OrientedBox, Perception, PhysicalEstimate, ProduceInstance, PromptImage,
                           VisualPart)
from dfgrasp.viz import view
from dfgrasp.viz.view import recording_path, view_episode

rr_chunk = pytest.importorskip("rerun.chunk")  # rerun-sdk is the optional `viz` extra
from dfgrasp.viz.recording import episode_recorder  # noqa: E402

SPEC = EpisodeSpec("ball-s0000", "table", "paper", "coulomb", seed=7)
W, H = 64, 48


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    """A 6 cm sphere on the tabletop."""
    directory = tmp_path_factory.mktemp("ball")
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=0.03)
    mesh.apply_translation([0, 0, 0.03])
    mesh.export(directory / "body.obj")
    inst = ProduceInstance(
        name=SPEC.instance, produce="apple", category="round-fruits", source="generated", seed=0,
        directory=directory, body_mesh=directory / "body.obj",
        visual_parts=(VisualPart(directory / "body.obj", (0.8, 0.1, 0.1, 1.0)),),
        collision_meshes=(directory / "body.obj",), volume_m3=mesh.volume, density_kg_m3=850.0,
        mass=MassProperties(0.1, (0.0, 0.0, 0.03), (4e-5, 4e-5, 4e-5, 0.0, 0.0, 0.0)),
        friction=0.5, crush_force_n=20.0, dims_m=(0.06, 0.06, 0.06), ref_force_n=1.0)
    return Scene("tabletop", [Placement(inst, (0.0, 0.0), 0.0)])


def _observation() -> Observation:
    k = CameraIntrinsics(W, H, 50.0, 50.0, (W - 1) / 2, (H - 1) / 2)
    looking_down = np.diag([1.0, -1.0, -1.0, 1.0])
    looking_down[2, 3] = 0.5
    frame = CameraFrame("primary", np.full((H, W, 3), 120, np.uint8),
                        np.full((H, W), 0.5, np.float32), np.zeros((H, W), np.int32), k,
                        looking_down)
    return Observation((frame,), "apple", ("apple",), ("apple",), None, 0.0,
                       GripperSpec(0.17, 100.0, "silicone", (0.024, 0.024)))


def _plan() -> GraspPlan:
    pose = GraspPose((0.0, 0.0, 0.03), 0.0, 0.08, 0.06)
    mask = np.zeros((H, W), bool)
    mask[20:28, 28:36] = True
    box = OrientedBox((0.0, 0.0, 0.03), (0.06, 0.06, 0.06), np.eye(3))
    perception = Perception("apple", "segmentation", mask, np.random.default_rng(0).normal(
        0, 0.02, (300, 3)), box, (), GraspRect(32.0, 24.0, 0.3, 10.0, 20.0), pose)
    call = LLMCall("density", "table", "v1", (Message("system", "You estimate."),
                                              Message("user", "Density of an apple?")),
                   '{"density_kg_m3": 850}', 850.0, values=(("density_kg_m3", 850.0),))
    return GraspPlan("paper", 2.0, pose, "coulomb",
                     PhysicalEstimate("apple", 0.1, 0.5, calls=(call,)), perception=perception)


def _trace(n: int = 800) -> ExecutionTrace:
    t = np.arange(n) * 0.01
    return ExecutionTrace(
        time_s=t, pad_force_n=np.c_[np.minimum(t, 2.0), np.minimum(t, 2.0)],
        command_n=np.minimum(t, 2.0), object_pos_m=np.c_[0 * t, 0 * t, 0.01 * t],
        object_quat_wxyz=np.tile([1.0, 0, 0, 0], (n, 1)), palm_pos_m=np.c_[0 * t, 0 * t, 0.03 + t],
        finger_travel_m=np.full((n, 2), 0.05), palm_yaw_rad=0.2,
        phases=(("approach", 0.0), ("close", 0.25), ("lift", 1.0)), peak_force_n=2.1,
        peak_force_closing_n=2.1, contact=True, approach_blocked=False, lift_height_m=0.08, slip_m=0.001,
        dropped=False, final_force_n=2.0)


ROW = EpisodeResult(
    key=SPEC.key, instance=SPEC.instance, produce="apple", category="round-fruits",
    model="table", method="paper", force_law="coulomb", seed=SPEC.seed, repeat=0, split="test",
    deformable=False, outcome="success", reason="held through lift and shake",
    true_volume_m3=1.13e-4, true_mass_kg=0.1, true_density_kg_m3=850.0, true_friction=0.5,
    ref_force_n=1.0, crush_force_n=20.0, predicted_force_n=2.0)


def _entities(path) -> set[str]:
    return set(rr_chunk.RrdReader(path).store().schema().entity_paths())


def _text(path, entity: str) -> str:
    chunk = next(c for c in rr_chunk.RrdReader(path).stream() if c.entity_path == entity)
    return chunk.to_record_batch().column("TextDocument:text").to_pylist()[0][0]


def test_records_an_episode_with_every_panel(scene, tmp_path):
    recorder = episode_recorder(tmp_path, scene, scene.target)
    recorder(SPEC, _observation(), _plan(), _trace(), ROW)
    path = recording_path(tmp_path, SPEC.key)
    assert path.name == "ball-s0000_table_paper_coulomb_tabletop_s7_r0_rigid.rrd"
    assert {"/world/camera/image/rgb", "/world/camera/depth/image", "/world/camera/image/mask",
            "/world/camera/image/grasp_rect", "/world/perception/points",
            "/world/perception/box", "/world/produce", "/world/produce/part0",
            "/world/gripper", "/world/gripper/boxes", "/world/gripper/left_finger/boxes",
            "/world/table", "/forces/pads", "/forces/limits",
            "/text/llm", "/text/outcome", "/text/phases"} <= _entities(path)
    assert rr_chunk.RrdReader(path).blueprints()  # the default layout travels with the file
    assert "image the model saw" not in _views(path)  # no image was sent
    series = [c for c in rr_chunk.RrdReader(path).stream()
              if c.entity_path == "/forces/pads" and "episode" in c.timeline_names]
    assert sum(c.num_rows for c in series) <= 300  # 800 samples, decimated
    assert "success" in _text(path, "/text/outcome")
    llm = _text(path, "/text/llm")
    assert "Density of an apple?" in llm and "density_kg_m3 = 850" in llm
    assert path.stat().st_size < 300_000  # about 200 KB, a third of it rerun's index


def test_the_image_a_model_was_sent_is_shown_beside_the_prompts(scene, tmp_path):
    import cv2

    ok, png = cv2.imencode(".png", np.full((30, 40, 3), (20, 20, 200), np.uint8))
    image = PromptImage(png.tobytes(), 40, 30)
    plan = _plan()
    (call,) = plan.estimate.calls
    system, user = call.messages
    seen = replace(call, messages=(system, replace(user, images=(image,))))
    plan = replace(plan, estimate=replace(plan.estimate, calls=(seen, seen)))  # two agents, one crop
    episode_recorder(tmp_path, scene, scene.target)(SPEC, _observation(), plan, _trace(), ROW)
    path = recording_path(tmp_path, SPEC.key)
    entity = f"/llm/images/{image.sha256[:12]}"
    assert [e for e in _entities(path) if e.startswith("/llm/images/")] == [entity]
    chunk = next(c for c in rr_chunk.RrdReader(path).stream() if c.entity_path == entity)
    blob = chunk.to_record_batch().column("EncodedImage:blob").to_pylist()[0][0]
    assert bytes(blob) == image.png  # the PNG as sent, not re-encoded
    assert f"**user** + image `{image.sha256[:12]}` (40 x 30 px, beside)" in _text(path,
                                                                                  "/text/llm")
    assert _views(path)["image the model saw"] == "llm/images"


def _views(path) -> dict[str, str]:
    """Display name -> space origin of every view in the recording's default blueprint."""
    reader = rr_chunk.RrdReader(path)
    (blueprint,) = reader.blueprints()
    views = {}
    for chunk in reader.stream(store=blueprint):
        batch = chunk.to_record_batch()
        if "ViewBlueprint:display_name" in batch.column_names:
            name = batch.column("ViewBlueprint:display_name").to_pylist()[0][0]
            views[name] = batch.column("ViewBlueprint:space_origin").to_pylist()[0][0]
    return views


def test_episode_that_failed_before_planning(scene, tmp_path):
    row = replace(ROW, outcome="error", reason="unparseable reply", error="no JSON")
    episode_recorder(tmp_path, scene, scene.target)(SPEC, _observation(), None, None, row)
    path = recording_path(tmp_path, SPEC.key)
    entities = _entities(path)
    assert "/world/produce/part0" in entities
    assert not {"/forces/pads", "/world/gripper/boxes"} & entities  # nothing moved
    assert "no JSON" in _text(path, "/text/outcome")


def test_a_failing_recording_warns_and_does_not_raise(scene, tmp_path):
    broken = Observation(("not a frame",), "apple", (), (), None, 0.0, None)
    with pytest.warns(UserWarning, match="recording .* failed"):
        episode_recorder(tmp_path, scene, scene.target)(SPEC, broken, None, None, ROW)


def test_view_finds_the_recording_and_explains_without_a_viewer(tmp_path, monkeypatch, capsys):
    folder = tmp_path / view.RECORDINGS_DIR
    folder.mkdir()
    for key in (SPEC.key, SPEC.key.replace("coulomb", "paper")):
        recording_path(folder, key).write_bytes(b"")
    monkeypatch.setattr(view, "viewer", lambda: None)
    assert view_episode(tmp_path, SPEC.key) == 0
    assert "pip install rerun-sdk" in capsys.readouterr().out
    assert view_episode(tmp_path, "ball-s0000") == 2  # two episodes match
    assert view_episode(tmp_path, "strawberry") == 1
    assert "ball-s0000_table_paper_paper" in capsys.readouterr().out


def test_gripper_boxes_sit_where_mujoco_puts_the_gripper(scene):
    """The drawn palm and fingers (box geoms, pads as their bounding boxes) placed by the same
    transforms the recording logs land on MuJoCo's own geom positions."""
    from dfgrasp.viz import geometry as geo

    g = geo.scene_geometry(scene, scene.target)
    assert len(g.palm.centers_m) >= 1
    assert all(len(f.boxes.centers_m) >= 2 for f in g.fingers)  # a link and a pad each
    m, d, ids = scene.model, scene.data, scene.ids
    rot = d.xmat[ids.palm_body].reshape(3, 3)
    palm = geo.palm_positions(g, d.site_xpos[[ids.grasp_site]], float(np.arctan2(rot[1, 0], rot[0, 0])))[0]
    np.testing.assert_allclose(palm, d.xpos[ids.palm_body], atol=1e-9)
    for k, finger in enumerate(g.fingers):
        travel = d.qpos[ids.finger_qpos[k]]
        origin = palm + rot @ geo.finger_offsets(finger, np.array([travel]))[0]
        drawn = origin + finger.boxes.centers_m @ rot.T
        pad = ids.pad_geoms[k]
        pad_centre = d.geom_xpos[pad] + d.geom_xmat[pad].reshape(3, 3) @ m.geom_aabb[pad, :3]
        assert np.min(np.linalg.norm(drawn - pad_centre, axis=1)) < 1e-9
