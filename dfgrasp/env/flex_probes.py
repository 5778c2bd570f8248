"""Probe items and a squeeze for studying the deformable model (tests and benchmarks).

A probe is a primitive solid with a catalog type's nominal size, density, friction and crush
force (an ellipsoid, a box for cut pieces, a cap on a stipe for mushrooms), written as a produce
instance; the squeeze pinches a settled probe and reports its peak deformation. Generated
instances work with the squeeze as well.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import trimesh

from dfgrasp.env.environment import hold
from dfgrasp.env.reference import reference_pose
from dfgrasp.produce import store
from dfgrasp.produce.catalog import produce_type
from dfgrasp.records import ExecutionTrace
from dfgrasp.sim.observe import GRIPPER
from dfgrasp.sim.scene import Placement, Scene
from dfgrasp.types import ExecutionConfig, MassProperties, ProduceInstance, VisualPart

SHAPES = ("ellipsoid", "box", "mushroom")
# close, ramp to the force and settle there; no lift: the deformation of a squeeze is the topic
SQUEEZE = ExecutionConfig(release=False, lift_m=0.0, lift_s=0.0, hold_s=0.0, shake_cycles=0)
MAX_OPENING_M = GRIPPER.max_opening_m
SUBDIVISIONS = 4  # icosphere of 2562 vertices: enough at the pads (docs/physics_recipe.md, faceting)


def _solid(shape: str, dims_m: np.ndarray, subdivisions: int) -> trimesh.Trimesh:
    if shape == "ellipsoid":
        mesh = trimesh.creation.icosphere(subdivisions=subdivisions)
        mesh.apply_scale(dims_m / 2)
    elif shape == "box":
        mesh = trimesh.creation.box(extents=dims_m).subdivide_to_size(max(dims_m) / 24)
    elif shape == "mushroom":  # cap: upper 60% of the height; stipe: 40% of the cap's width
        cap_h, stipe_h = 0.6 * dims_m[2], 0.4 * dims_m[2]
        cap = trimesh.creation.icosphere(subdivisions=subdivisions)
        cap.apply_scale([dims_m[0] / 2, dims_m[1] / 2, cap_h])
        cap.vertices[:, 2] = np.maximum(cap.vertices[:, 2], 0.0) + stipe_h  # flat underside
        stipe = trimesh.creation.cylinder(radius=0.2 * min(dims_m[:2]), height=stipe_h * 1.1,
                                          sections=48)
        stipe.apply_translation([0, 0, stipe_h * 0.45])
        mesh = trimesh.boolean.union([cap, stipe])
    else:
        raise ValueError(f"unknown probe shape {shape!r}; known: {', '.join(SHAPES)}")
    mesh.apply_translation(-mesh.bounds[0] * [0, 0, 1] - mesh.bounds.mean(axis=0) * [1, 1, 0])
    return mesh


def probe_instance(produce: str, root: Path, shape: str = "ellipsoid",
                   young_pa: float | None = None, scale: float = 1.0,
                   subdivisions: int = SUBDIVISIONS) -> ProduceInstance:
    """Write (or overwrite) ``root/<produce>/<produce>-<shape>-probe`` and load it; its
    curved surfaces are icospheres of ``subdivisions`` (4: 5120 faces, 3: 1280)."""
    ptype = produce_type(produce)
    name = f"{produce}-{shape}-probe"
    directory = store.instance_dir(name, produce, root)
    directory.mkdir(parents=True, exist_ok=True)
    mesh = _solid(shape, np.asarray(ptype.dims_m) * scale, subdivisions)
    mesh.export(directory / "body.obj")
    density = ptype.density_kg_m3.nominal
    mesh.density = density
    inertia = mesh.moment_inertia
    inst = ProduceInstance(
        name=name, produce=produce, category=ptype.category, source="generated", seed=None,
        directory=directory, body_mesh=directory / "body.obj",
        visual_parts=(VisualPart(directory / "body.obj", (0.8, 0.2, 0.2, 1.0)),),
        collision_meshes=(directory / "body.obj",), volume_m3=float(mesh.volume),
        density_kg_m3=density,
        mass=MassProperties(float(mesh.mass), tuple(mesh.center_mass),
                            tuple(inertia[[0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2]])),
        friction=ptype.friction.nominal, crush_force_n=ptype.crush_force_n.nominal,
        dims_m=tuple(mesh.extents), elastic_modulus_pa=young_pa,
        notes=(f"{shape} probe for the deformable model, not a generated instance",),
    )
    store.write_meta(inst)
    return store.load_instance(directory)


def squeeze(instance: ProduceInstance, force_n: float, resolution: int | None = None,
            yaw_offset_rad: float = 0.0, cfg: ExecutionConfig = SQUEEZE,
            disableflags: int = 0) -> ExecutionTrace:
    """Pinch the settled item with ``force_n`` (rigid when ``resolution`` is None).

    The pinch is the reference grasp turned by ``yaw_offset_rad`` about the vertical, which
    moves the contact against the flex's grid. ``disableflags`` (`mujoco.mjtDisableBit`) are
    switched off in the scene's physics on top of the benchmark's, for studies of an option.
    """
    kwargs = {} if resolution is None else {"deformable": True, "resolution": resolution}
    scene = Scene("tabletop", [Placement(instance, (0.0, 0.0), 0.0)], **kwargs)
    scene.model.opt.disableflags |= disableflags
    scene.settle()
    pose = reference_pose(scene, cfg.approach_clearance_m, MAX_OPENING_M)
    if yaw_offset_rad:  # a turned pinch may meet a wider item: open to its horizontal diagonal
        diagonal = float(np.hypot(*instance.dims_m[:2])) + 2 * cfg.approach_clearance_m
        pose = replace(pose, yaw_rad=pose.yaw_rad + yaw_offset_rad,
                       opening_m=min(max(pose.opening_m, diagonal), MAX_OPENING_M))
    return hold(scene, pose, force_n, cfg, record=False)
