"""Scene assembly: a scene MJCF (table, cameras, gripper) plus produce inserted with MjSpec.

Produce bodies get an explicit inertial from the instance's meta (mass, centre of mass, full
inertia computed from the watertight body mesh), collision geoms from its convex parts and
visual geoms from its coloured parts. A scene compiles once; episodes restore its settled state.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from dfgrasp.errors import SimulationError
from dfgrasp.paths import scenes_dir
from dfgrasp.registry import Registry
from dfgrasp.sim import names
from dfgrasp.sim.deformable import (FLEX_SOLIMP, RESOLUTION, add_flex_item, balance_weight,
                                    configure_options)
from dfgrasp.sim.flex_measure import FlexItem
from dfgrasp.types import ProduceInstance

# Torsional friction of a pad contact is mu * (2/3) * a for a uniform-pressure patch of radius a;
# a soft silicone pad pressed on produce makes a patch of roughly a = 5 mm.
PATCH_RADIUS_M = 0.005
ROLLING_FRICTION = 1e-4  # pads: condim 4 ignores it
# Produce on the table rolls without rolling resistance (a near-sphere like a nectarine rolled
# 5 cm while settling). Soft produce flattens where it rests; 2 mm of rolling friction holds a
# centre of mass up to 2 mm off its support, as a slightly flattened real fruit would be.
TABLE_ROLLING_M = 0.002
# Produce contacts use the same recipe as the pads; priority 1 makes them govern every contact
# a produce geom takes part in, so the catalog's friction is the one MuJoCo uses.
PRODUCE_SOLREF = (0.005, 1.0)
PRODUCE_SOLIMP = (0.95, 0.99, 0.001, 0.5, 2.0)
DROP_CLEARANCE_M = 5e-4  # items start this far above the table and settle onto it
# A flex whose grid nodes still move this fast after settling has gone unstable (a rigid item
# left rocking moves at mm/s). Before `deformable.balance_weight`, generated strawberry-001 at
# resolution 5 reached 32 m/s within a second on the table, its light corner nodes first (with
# no gravity it stayed at rest); since, every type's probe and seeds 0 to 2 rest below 0.013
# m/s (docs/damage_model.md, "Runaway flexes"). Slower jitter passes.
FLEX_UNSTABLE_SPEED_M_S = 1.0
PARK_POSITION = (-0.30, 0.0, 0.35)  # palm (x, y, z): outside all three cameras' views


@dataclass(frozen=True)
class Placement:
    instance: ProduceInstance
    xy_m: tuple[float, float]
    yaw_rad: float


@dataclass(frozen=True)
class SceneSpec:
    """A named scene: its MJCF file and how many distractor items surround the target."""

    name: str
    xml: str
    distractors: int


SCENES: Registry[SceneSpec] = Registry("scene")
SCENES.add("tabletop", SceneSpec("tabletop", "tabletop.xml", 0))
SCENES.add("clutter", SceneSpec("clutter", "clutter.xml", 3))


def _quat_z(yaw: float) -> list[float]:
    """MuJoCo's (w, x, y, z) quaternion of a turn by ``yaw`` about z."""
    return Rotation.from_euler("z", yaw).as_quat(scalar_first=True).tolist()


def produce_contact(friction: float) -> dict:
    """Contact settings of a produce geom or flex: condim 4, priority 1, the catalog friction."""
    return dict(
        condim=4, priority=1,
        friction=[friction, friction * 2 / 3 * PATCH_RADIUS_M, ROLLING_FRICTION],
        solref=list(PRODUCE_SOLREF), solimp=list(PRODUCE_SOLIMP),
    )


def _start_pose(placement: Placement) -> tuple[list[float], list[float]]:
    x, y = placement.xy_m
    return [x, y, DROP_CLEARANCE_M], _quat_z(placement.yaw_rad)


def _add_item(spec: mujoco.MjSpec, index: int, placement: Placement) -> None:
    inst = placement.instance
    name = names.item_body(index)
    pos, quat = _start_pose(placement)
    body = spec.worldbody.add_body(name=name, pos=pos, quat=quat)
    body.add_freejoint(name=f"{name}_free")
    body.explicitinertial = True
    body.mass = inst.mass.mass_kg
    body.ipos = list(inst.mass.com_m)
    body.fullinertia = list(inst.mass.inertia_kg_m2)
    contact = produce_contact(inst.friction)
    for j, path in enumerate(inst.collision_meshes):
        mesh = f"{name}_col{j}"
        spec.add_mesh(name=mesh, file=str(path), inertia=mujoco.mjtMeshInertia.mjMESH_INERTIA_CONVEX)
        body.add_geom(
            name=f"{name}_col{j}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=mesh,
            group=3, density=0, rgba=[0.8, 0.2, 0.2, 0.3], **contact,
        )
        # An explicit pair replaces the dynamic table contact: condim 6 adds rolling friction.
        mu, torsion = contact["friction"][:2]
        spec.add_pair(
            geomname1=f"{name}_col{j}", geomname2=names.TABLE_GEOM, condim=6,
            friction=[mu, mu, torsion, TABLE_ROLLING_M, TABLE_ROLLING_M],
            solref=list(PRODUCE_SOLREF), solimp=list(PRODUCE_SOLIMP),
        )
    _add_visuals(spec, body, name, inst)


def _add_flex_item(spec: mujoco.MjSpec, index: int, placement: Placement, resolution: int) -> None:
    """A deformable item (``dfgrasp.sim.deformable``): a flex, and a mocap body for the looks."""
    inst = placement.instance
    name = names.item_body(index)
    pos, quat = _start_pose(placement)
    flex = add_flex_item(spec, index, pos, quat, inst, resolution)
    for key, value in {**produce_contact(inst.friction), "solimp": list(FLEX_SOLIMP)}.items():
        setattr(flex, key, value)
    looks = spec.worldbody.add_body(name=name, pos=pos, quat=quat, mocap=True)
    _add_visuals(spec, looks, name, inst)


def _add_visuals(spec: mujoco.MjSpec, body: mujoco.MjsBody, name: str,
                 inst: ProduceInstance) -> None:
    for k, part in enumerate(inst.visual_parts):
        mesh = f"{name}_vis{k}"
        # Visual parts may be thin (calyx leaves): shell inertia keeps the compiler from
        # rejecting them; they carry no mass anyway.
        spec.add_mesh(name=mesh, file=str(part.mesh), inertia=mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL)
        geom = body.add_geom(
            name=f"{name}_vis{k}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=mesh,
            group=2, contype=0, conaffinity=0, density=0, rgba=list(part.rgba),
        )
        if part.texture is not None:  # an imported scan's colours
            _add_texture(spec, geom, mesh, part.texture)


def _add_texture(spec: mujoco.MjSpec, geom: mujoco.MjsGeom, name: str, png: Path) -> None:
    """Draw ``geom`` with the texture ``png`` through its mesh's texture coordinates."""
    spec.add_texture(name=name, type=mujoco.mjtTexture.mjTEXTURE_2D, file=str(png))
    material = spec.add_material(name=name)
    material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = name
    geom.material = name
    geom.rgba = [1.0, 1.0, 1.0, 1.0]  # the material's colour, not a tint over it


_SENSOR_TYPES = {"framepos": mujoco.mjtSensor.mjSENS_FRAMEPOS,
                 "framequat": mujoco.mjtSensor.mjSENS_FRAMEQUAT,
                 "framexaxis": mujoco.mjtSensor.mjSENS_FRAMEXAXIS,
                 "frameyaxis": mujoco.mjtSensor.mjSENS_FRAMEYAXIS,
                 "framezaxis": mujoco.mjtSensor.mjSENS_FRAMEZAXIS}
_SENSOR_OBJECTS = {"xbody": (mujoco.mjtObj.mjOBJ_XBODY, names.item_body(1)),
                   "body": (mujoco.mjtObj.mjOBJ_BODY, names.item_body(1)),
                   "site": (mujoco.mjtObj.mjOBJ_SITE, names.GRASP_SITE),
                   **{pad: (mujoco.mjtObj.mjOBJ_SITE, pad) for pad in names.PAD_SITES}}


def _episode_sensors(deformable: bool) -> list[tuple[str, str, str]]:
    """The rows of `names.EPISODE_SENSORS` that a rigid or a flex target's episode reads."""
    target = "flex" if deformable else "rigid"
    return [(name, kind, obj) for name, kind, obj, carried in names.EPISODE_SENSORS
            if carried in ("both", target)]


def _add_episode_sensors(spec: mujoco.MjSpec, deformable: bool) -> None:
    """The episode's sensors (they feed no force back: the physics is the same with or
    without them)."""
    for name, kind, obj in _episode_sensors(deformable):
        objtype, objname = _SENSOR_OBJECTS[obj]
        spec.add_sensor(name=name, type=_SENSOR_TYPES[kind], objtype=objtype, objname=objname)


def _block(sensors: dict[str, slice], block: tuple[str, ...]) -> slice:
    """One slice over sensors that must be consecutive in sensordata."""
    parts = [sensors[n] for n in block]
    if any(a.stop != b.start for a, b in zip(parts, parts[1:])):
        raise SimulationError(f"the sensors {', '.join(block)} must be consecutive")
    return slice(parts[0].start, parts[-1].stop)


class Scene:
    """A compiled scene with its MjData. Item 1 is the target.

    With ``deformable`` the target is a flex (``dfgrasp.sim.deformable``) of ``resolution``
    cells along its longest extent; a type without a deformable variant raises
    SimulationError listing those that have one. Distractors stay rigid.
    """

    def __init__(self, scene: str, placements: list[Placement], deformable: bool = False,
                 resolution: int = RESOLUTION) -> None:
        if not placements:
            raise SimulationError("a scene needs at least one produce item (the target)")
        self.spec_info = SCENES.get(scene)
        spec = mujoco.MjSpec.from_file(str(scenes_dir() / self.spec_info.xml))
        for i, placement in enumerate(placements, start=1):
            if i == 1 and deformable:
                configure_options(spec)
                _add_flex_item(spec, i, placement, resolution)
            else:
                _add_item(spec, i, placement)
        _add_episode_sensors(spec, deformable)
        try:
            self.model = spec.compile()
        except ValueError as exc:
            raise SimulationError(f"scene {scene!r} failed to compile: {exc}") from None
        self.placements = tuple(placements)
        self.data = mujoco.MjData(self.model)
        self.ids = names.Ids.of(self.model)
        B = mujoco.mjtObj.mjOBJ_BODY
        self.item_bodies = np.array(
            [names.lookup(self.model, B, names.item_body(i)) for i in range(1, len(placements) + 1)]
        )
        # geom id -> item index (1-based), 0 for everything that is not produce
        self.geom_item = np.zeros(self.model.ngeom, dtype=np.int32)
        for i, body in enumerate(self.item_bodies, start=1):
            self.geom_item[self.model.geom_bodyid == body] = i
        self.flex = FlexItem.of(self.model, 1, resolution) if deformable else None
        if self.flex is not None:
            balance_weight(self.model, self.flex.node_bodies)
        # sensordata slice of each episode sensor, and of the blocks read together
        self.episode_sensors: dict[str, slice] = {}
        for name, _, _ in _episode_sensors(deformable):
            sensor = self.model.sensor(name)
            self.episode_sensors[name] = slice(int(sensor.adr[0]),
                                               int(sensor.adr[0] + sensor.dim[0]))
        self.episode_sensors["ep_grasp_frame"] = _block(
            self.episode_sensors, ("ep_item_com",) * (not deformable) + names.GRASP_FRAME)
        if deformable:
            self.episode_sensors["ep_pads"] = _block(self.episode_sensors, names.PAD_FRAMES)
        # settling watches the free joints of the rigid items and the slides of the flex nodes
        rigid = self.item_bodies[1:] if deformable else self.item_bodies
        adr = self.model.body_dofadr[rigid]
        flex_dofs = [] if self.flex is None else [self.flex.dofs]
        self.item_dofs = np.concatenate([*flex_dofs, (adr[:, None] + np.arange(6)).ravel()])
        self.park_gripper()
        mujoco.mj_forward(self.model, self.data)

    @property
    def target(self) -> ProduceInstance:
        return self.placements[0].instance

    @property
    def target_body(self) -> int:
        """Body id of item 1 (for a flex target: the mocap body of its visual meshes)."""
        return int(self.item_bodies[0])

    def target_com(self) -> np.ndarray:
        """(3,) the target's centre of mass, world frame."""
        if self.flex is not None:
            return self.flex.com(self.data)
        return self.data.xipos[self.target_body]

    def park_gripper(self) -> None:
        """Palm out of view and fingers open."""
        d, ids = self.data, self.ids
        d.qpos[ids.palm_qpos] = [*PARK_POSITION, 0.0]
        d.qvel[ids.palm_dof] = 0
        d.qpos[ids.finger_qpos] = 0
        d.qvel[ids.finger_dof] = 0
        d.ctrl[ids.palm_ctrl] = [*PARK_POSITION, 0.0]
        d.ctrl[ids.finger_ctrl] = -1.0  # hold the fingers against their open stops

    def settle(self, max_s: float = 2.0, rest_speed: float = 2e-3, chunk_s: float = 0.1) -> float:
        """Step until every item rests (or ``max_s`` passes); returns the largest speed left.

        A slowly rocking item is still usable, so running out of time is not an error; a flex
        whose nodes still move faster than ``FLEX_UNSTABLE_SPEED_M_S`` has gone unstable, which
        raises SimulationError (the episode's row then says so).
        """
        steps = max(1, int(round(chunk_s / self.model.opt.timestep)))
        speed = np.inf
        for _ in range(max(1, int(round(max_s / chunk_s)))):
            mujoco.mj_step(self.model, self.data, nstep=steps)
            check_stable(self.data, "settling")
            speed = float(np.abs(self.data.qvel[self.item_dofs]).max(initial=0.0))
            if speed < rest_speed:
                break
        if self.flex is not None:  # show the visual meshes where the flex came to rest
            if speed > FLEX_UNSTABLE_SPEED_M_S:
                raise SimulationError(
                    f"the flex of {self.target.name} did not come to rest: its "
                    f"grid nodes still move at {speed:.2f} m/s after {self.data.time:.1f} s of "
                    f"settling (unstable at resolution {self.flex.resolution}; its rigid "
                    "episodes are unaffected)")
            self.flex.sync_visuals(self.data)
            mujoco.mj_forward(self.model, self.data)
        return speed

    def state(self) -> np.ndarray:
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        out = np.empty(mujoco.mj_stateSize(self.model, spec))
        mujoco.mj_getState(self.model, self.data, out, spec)
        return out

    def restore(self, state: np.ndarray) -> None:
        mujoco.mj_setState(self.model, self.data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
        mujoco.mj_forward(self.model, self.data)

    def item_pose(self, index: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """Position and quaternion of the item's frame (a flex: its best rigid fit)."""
        if index == 1 and self.flex is not None:
            return self.flex.pose(self.data)
        body = self.item_bodies[index - 1]
        return self.data.xpos[body].copy(), self.data.xquat[body].copy()


_WARNINGS = tuple((name[7:], int(w)) for name, w in mujoco.mjtWarning.__members__.items()
                  if w != mujoco.mjtWarning.mjNWARNING)


def check_stable(data: mujoco.MjData, phase: str) -> None:
    """Raise if MuJoCo flagged a numerical problem (the episode becomes an `error`)."""
    bad = [name for name, w in _WARNINGS if data.warning[w].number > 0]
    if bad or not np.isfinite(data.qacc).all():
        which = ", ".join(bad) or "non-finite accelerations"
        raise SimulationError(f"simulation unstable during {phase}: {which}")
