"""MJCF names used by the simulator, in one place; they become ids once per compiled model."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from dfgrasp.errors import AssetError

PALM_JOINTS = ("palm_x", "palm_y", "palm_z", "palm_yaw")
PALM_ACTUATORS = ("palm_x", "palm_y", "palm_z", "palm_yaw")
FINGER_JOINTS = ("left_slide", "right_slide")
FINGER_ACTUATORS = ("left_force", "right_force")
PAD_SENSORS = ("left_touch", "right_touch")
PAD_GEOMS = ("left_pad", "right_pad")
PAD_SITES = ("left_pad_site", "right_pad_site")
FINGER_BODIES = ("left_finger", "right_finger")
PALM_BODY = "palm"
GRASP_SITE = "grasp_centre"
TABLE_GEOM = "table_top"
CAMERAS = ("primary", "left", "right")
# What an episode reads after every physics step inside `mujoco.rollout`, all in the world
# frame as MuJoCo computed them for that step: the grasp centre's frame (its axes are the
# columns of its rotation matrix); a rigid target's frame and centre of mass; a flex target's
# pad frames (its deformation is judged under the pads at every step; its nodes are in the
# state). Each row: name, sensor kind, object, the targets that carry it ("rigid", "flex",
# "both").
EPISODE_SENSORS = (
    ("ep_item_pos", "framepos", "xbody", "rigid"), ("ep_item_quat", "framequat", "xbody", "rigid"),
    ("ep_item_com", "framepos", "body", "rigid"), ("ep_grasp_pos", "framepos", "site", "both"),
    ("ep_grasp_x", "framexaxis", "site", "both"), ("ep_grasp_y", "frameyaxis", "site", "both"),
    ("ep_grasp_z", "framezaxis", "site", "both"),
    *((f"ep_{pad}_{kind[5:]}", kind, pad, "flex") for pad in PAD_SITES
      for kind in ("framepos", "framexaxis", "frameyaxis", "framezaxis")),
)
# what the slip is measured from, consecutive: a rigid target's centre of mass (a flex one's
# comes from its nodes), the grasp centre and its three axes
GRASP_FRAME = ("ep_grasp_pos", "ep_grasp_x", "ep_grasp_y", "ep_grasp_z")
# a flex target's pads, consecutive too: per pad its position and its three axes, (2, 4, 3)
PAD_FRAMES = tuple(name for name, _, _, carried in EPISODE_SENSORS if carried == "flex")


def item_body(index: int) -> str:
    """Produce items are numbered from 1; item 1 is the episode's target."""
    return f"item{index}"


def lookup(model: mujoco.MjModel, objtype: mujoco.mjtObj, name: str) -> int:
    idx = mujoco.mj_name2id(model, objtype, name)
    if idx < 0:
        count = {
            mujoco.mjtObj.mjOBJ_BODY: model.nbody,
            mujoco.mjtObj.mjOBJ_JOINT: model.njnt,
            mujoco.mjtObj.mjOBJ_GEOM: model.ngeom,
            mujoco.mjtObj.mjOBJ_SITE: model.nsite,
            mujoco.mjtObj.mjOBJ_SENSOR: model.nsensor,
            mujoco.mjtObj.mjOBJ_ACTUATOR: model.nu,
            mujoco.mjtObj.mjOBJ_CAMERA: model.ncam,
        }.get(objtype, 0)
        names = [mujoco.mj_id2name(model, objtype, i) for i in range(count)]
        available = ", ".join(n for n in names if n)
        raise AssetError(f"no {objtype.name[6:].lower()} named {name!r}; available: {available}")
    return idx


@dataclass(frozen=True)
class Ids:
    """Ids and state addresses of the gripper in one compiled model."""

    palm_qpos: np.ndarray  # (4,) qpos addresses of x, y, z, yaw
    palm_dof: np.ndarray  # (4,)
    palm_ctrl: np.ndarray  # (4,)
    finger_qpos: np.ndarray  # (2,)
    finger_dof: np.ndarray  # (2,)
    finger_ctrl: np.ndarray  # (2,)
    pad_sensor_adr: np.ndarray  # (2,) sensordata addresses of the touch sensors
    pad_geoms: np.ndarray  # (2,)
    pad_sites: np.ndarray  # (2,) the touch sensors' sites
    palm_body: int
    finger_bodies: np.ndarray  # (2,)
    grasp_site: int
    table_geom: int

    @classmethod
    def of(cls, model: mujoco.MjModel) -> Ids:
        J, A, S = mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_ACTUATOR, mujoco.mjtObj.mjOBJ_SENSOR
        B, G = mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_GEOM
        palm_j = [lookup(model, J, n) for n in PALM_JOINTS]
        finger_j = [lookup(model, J, n) for n in FINGER_JOINTS]
        return cls(
            palm_qpos=model.jnt_qposadr[palm_j].copy(),
            palm_dof=model.jnt_dofadr[palm_j].copy(),
            palm_ctrl=np.array([lookup(model, A, n) for n in PALM_ACTUATORS]),
            finger_qpos=model.jnt_qposadr[finger_j].copy(),
            finger_dof=model.jnt_dofadr[finger_j].copy(),
            finger_ctrl=np.array([lookup(model, A, n) for n in FINGER_ACTUATORS]),
            pad_sensor_adr=np.array(
                [model.sensor_adr[lookup(model, S, n)] for n in PAD_SENSORS]
            ),
            pad_geoms=np.array([lookup(model, G, n) for n in PAD_GEOMS]),
            pad_sites=np.array([lookup(model, mujoco.mjtObj.mjOBJ_SITE, n) for n in PAD_SITES]),
            palm_body=lookup(model, B, PALM_BODY),
            finger_bodies=np.array([lookup(model, B, n) for n in FINGER_BODIES]),
            grasp_site=lookup(model, mujoco.mjtObj.mjOBJ_SITE, GRASP_SITE),
            table_geom=lookup(model, G, TABLE_GEOM),
        )
