"""Physics steps of a grasp episode: in Python, or many in one `mujoco.rollout`.

The guarded phases of `dfgrasp.sim.episode` (a finger servo and a strike check, a contact
check) step in Python one physics step at a time; the open-loop phases step a control step's
physics steps in a Python loop of `mj_step` (`Stepper.run`: what a closed-loop step runs) and
longer stretches in `mujoco.rollout`, which returns the state and the sensor data
(`names.EPISODE_SENSORS`) of every substep. Both give the same data, bit for bit. `Stepper`
holds the actuator, joint and sensor slices the episode drives and reads, and reads what
the episode samples (the grasp-frame centre, the recorded series) from either source.
"""

from __future__ import annotations

import mujoco
import numpy as np
from mujoco import rollout

from dfgrasp.errors import SimulationError
from dfgrasp.sim.gripper import PAD_FACE_OPEN_M
from dfgrasp.sim.scene import Scene


def _contiguous(indices: np.ndarray, what: str) -> slice:
    """A slice over consecutive indices (gripper.xml declares the actuators in order)."""
    first = int(indices[0])
    if not np.array_equal(indices, np.arange(first, first + len(indices))):
        raise SimulationError(f"the {what} must be consecutive in the model, got {indices}")
    return slice(first, first + len(indices))


def substeps_for(control_timestep_s: float, physics_timestep_s: float) -> int:
    """Physics steps per control step; the control step must be a whole multiple of them."""
    n = control_timestep_s / physics_timestep_s
    if not np.isfinite(n) or n < 1 or abs(n - round(n)) > 1e-6:
        raise SimulationError(
            f"control timestep {control_timestep_s} s must be a whole multiple (1, 2, ...) of "
            f"the physics timestep {physics_timestep_s} s")
    return int(round(n))


class Stepper:
    """The scene's model and data as the episode steps them."""

    def __init__(self, scene: Scene) -> None:
        self.s, self.m, self.d = scene, scene.model, scene.data
        ids = scene.ids
        self.palm_xyz = _contiguous(ids.palm_ctrl[:3], "palm x, y, z actuators")
        self.fingers = _contiguous(ids.finger_ctrl, "finger actuators")
        self.left_adr, self.right_adr = (int(a) for a in ids.pad_sensor_adr)
        self.finger_q = _contiguous(ids.finger_qpos, "finger joints")
        self.finger_v = _contiguous(ids.finger_dof, "finger dofs")
        self.pad_sensors = _contiguous(ids.pad_sensor_adr, "pad touch sensors")
        self.sensors = scene.episode_sensors
        self.grasp_pos = self.sensors["ep_grasp_pos"]
        # what `grasp_frame_com` reads: a rigid target's centre, the grasp centre, its axes
        self._frame = self.sensors["ep_grasp_frame"]
        self._state_spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        self._state = np.empty((1, mujoco.mj_stateSize(self.m, self._state_spec)))
        self._warm = np.empty((1, self.m.nv))
        self._now_state = np.empty_like(self._state)
        # views into the data made once (each attribute access of MjData builds a new array)
        self.ctrl, self.qpos_now, self.qvel_now = self.d.ctrl, self.d.qpos, self.d.qvel
        self.site_xpos, self.sensordata = self.d.site_xpos, self.d.sensordata
        self._qacc_warmstart, self._state_row = self.d.qacc_warmstart, self._state[0]
        # rollout's outputs and their one-batch views, and a controls buffer, per segment
        # length (a phase's few)
        self._out: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}
        self._ctrl: dict[int, np.ndarray] = {}
        self._roller = rollout.Rollout(nthread=0)
        self._models, self._datas = [self.m], [self.d]
        self.qpos = slice(1, 1 + self.m.nq)  # FULLPHYSICS state: time, qpos, qvel, ...
        # the columns of the recorded series (`series_rows`): the state's time and finger
        # joints; the pads, the grasp centre and a rigid target's pose from the sensors
        self._series_state = np.r_[0, 1 + self.finger_q.start:1 + self.finger_q.stop]
        self._series_sensors = np.r_[self.pad_sensors, self.grasp_pos, *(
            (self.sensors["ep_item_pos"], self.sensors["ep_item_quat"]) if scene.flex is None
            else ())]

    def place_palm(self, xyz: np.ndarray, yaw: float, finger_travel_m: float) -> None:
        """The palm at rest at ``xyz``, turned by ``yaw``, the fingers at this travel: set
        directly, since in free space the transfer from the parked pose would only cost steps."""
        ids, d = self.s.ids, self.d
        d.qpos[ids.palm_qpos] = [*xyz, yaw]
        d.qvel[ids.palm_dof] = 0
        d.qpos[ids.finger_qpos] = finger_travel_m
        d.qvel[ids.finger_dof] = 0
        d.ctrl[ids.palm_ctrl] = [*xyz, yaw]
        mujoco.mj_forward(self.m, d)

    def step(self, finger_ctrl) -> tuple[float, float]:
        """One physics step in Python; returns the left and right pad forces after it."""
        d = self.d
        d.ctrl[self.fingers] = finger_ctrl
        mujoco.mj_step(self.m, d)
        return float(self.sensordata[self.left_adr]), float(self.sensordata[self.right_adr])

    def run(self, ctrl: np.ndarray) -> float:
        """``len(ctrl)`` physics steps in Python, the data's controls set to each row in turn;
        returns the largest pad force over them. `mujoco.rollout` of the same steps gives the
        same data, bit for bit; for one control step this costs less (a rollout call costs
        about 16 us more than its steps, an `mj_step` call about 1 us)."""
        m, d, data_ctrl, sensors = self.m, self.d, self.ctrl, self.sensordata
        left_adr, right_adr = self.left_adr, self.right_adr
        top = 0.0
        for row in ctrl:
            data_ctrl[:] = row
            mujoco.mj_step(m, d)
            left, right = sensors[left_adr], sensors[right_adr]
            if left > top:
                top = left
            if right > top:
                top = right
        return float(top)

    def now(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The data's state, sensors and controls as one-row arrays (what `rollout` gives of
        a step), valid until the next call."""
        mujoco.mj_getState(self.m, self.d, self._now_state[0], self._state_spec)
        return self._now_state, self.sensordata[None], self.ctrl[None]

    def rollout(self, ctrl: np.ndarray, restart: bool) -> tuple[np.ndarray, np.ndarray]:
        """``len(ctrl)`` physics steps in `mujoco.rollout` from the data's state (``restart``:
        from the state the previous call started at); returns their states and sensors."""
        m, n = self.m, len(ctrl)
        if not restart:
            mujoco.mj_getState(m, self.d, self._state_row, self._state_spec)
            self._warm[0] = self._qacc_warmstart
        out = self._out.get(n)
        if out is None:
            state, sensors = np.empty((1, n, self._state.shape[1])), np.empty((1, n, m.nsensordata))
            out = self._out[n] = (state, sensors, state[0], sensors[0])
        self._roller.rollout(self._models, self._datas, self._state, ctrl[None], skip_checks=True,
                             nstep=n, initial_warmstart=self._warm, state=out[0],
                             sensordata=out[1])
        return out[2], out[3]

    def controls(self, n: int, fingers: np.ndarray | float, palm: np.ndarray | None = None
                 ) -> np.ndarray:
        """(n, nu) controls: the data's, with these finger and palm (x, y, z) commands. The
        array is this length's buffer, valid until the next call of the same length."""
        ctrl = self._ctrl.get(n)
        if ctrl is None:
            ctrl = self._ctrl[n] = np.empty((n, self.m.nu))
        ctrl[:] = self.ctrl
        ctrl[:, self.fingers] = (fingers.reshape(-1, 1) if isinstance(fingers, np.ndarray)
                                 else fingers)
        if palm is not None:
            ctrl[:, self.palm_xyz] = palm
        return ctrl

    def grasp_frame_com(self, qpos: np.ndarray, sensors: np.ndarray) -> list[list[float]]:
        """The target's centre of mass in the grasp-centre frame at k steps, from their (k, nq)
        qpos and (k, nsensordata) sensors: ``site_xmat.T @ (com - site)``, the grasp axes'
        sensor rows being ``site_xmat.T``. In plain floats, a row at a time: a closed-loop step
        asks for one row, where numpy's calls would cost ten times the arithmetic, and a row
        has the same bits however many are asked for at once."""
        flex = self.s.flex
        if flex is None:  # a rigid target's centre is a sensor
            rows = sensors[:, self._frame].tolist()
        else:
            com = flex.com_of(flex.nodes_of(qpos))
            rows = np.concatenate((com, sensors[:, self._frame]), axis=1).tolist()
        out = []
        for cx, cy, cz, sx, sy, sz, a0, a1, a2, a3, a4, a5, a6, a7, a8 in rows:
            x, y, z = cx - sx, cy - sy, cz - sz
            out.append([a0 * x + a1 * y + a2 * z, a3 * x + a4 * y + a5 * z,
                        a6 * x + a7 * y + a8 * z])
        return out

    def grasp_frame_com_now(self) -> list[float]:
        """`grasp_frame_com` of the data: where the last physics step left the item."""
        return self.grasp_frame_com(self.qpos_now[None], self.sensordata[None])[0]

    def series_rows(self, states: np.ndarray, sensors: np.ndarray, ctrl: np.ndarray
                    ) -> np.ndarray:
        """The recorded series' rows (`episode_record.RECORDED`) of k steps, from their
        states, sensors and controls; a flex target's pose is the best rigid fit of its nodes."""
        parts = [states[:, self._series_state], ctrl[:, self.fingers],
                 sensors[:, self._series_sensors]]
        flex = self.s.flex
        if flex is not None:
            poses = [flex.pose_of(nodes) for nodes in flex.nodes_of(states[:, self.qpos])]
            parts += [np.array([p for p, _ in poses]), np.array([q for _, q in poses])]
        return np.concatenate(parts, axis=1)

    def finger_gap_m(self) -> float:
        left, right = self.qpos_now[self.finger_q].tolist()
        return 2 * PAD_FACE_OPEN_M - left - right
