"""The one grasp episode: approach, guarded close with a force ramp, lift, hold, shake, release.

`GraspEpisode` is a schedule that advances by itself, one control step at a time; what a
policy chooses at each control step is the grip-force command (and, with ``palm_control``,
the palm's vertical speed). `dfgrasp.env` wraps it as a dm_control environment; every episode
of the benchmark, the reference-force search and the examples run through it.

Pad forces are read at every physics step (2 ms), so the recorded peak is the true peak, not a
control-rate sample. The open-loop phases (ramp, settle, lift, hold, shake, release) run their
physics steps in `mujoco.rollout`, which returns the state and sensor data of every substep;
only the guarded approach (a finger servo and a strike check at every step) and the guarded
close (a contact check at every step) step in Python. Slip, drops and the recorded series are
sampled where each control step ends (10 ms by default: slip is millimetres over tenths of a
second), from the rollout's per-step sensors (`names.EPISODE_SENSORS`); a flex target's
deformation is judged at every physics step, from the rollout's states (its nodes) and the
pads' frames.

`advance` may run several control steps with one command (`GraspEnvironment.repeat`: a policy
that holds its force): a phase then runs in one rollout call however many control steps it
spans, and the episode is the same, bit for bit, as when stepped one control step at a time (a
drop found inside a call re-runs that call up to the step where the item fell).
"""

from __future__ import annotations

import time

import mujoco
import numpy as np
from mujoco import rollout

from dfgrasp.errors import SimulationError
from dfgrasp.geometry import wrap_half_turn
from dfgrasp.sim.flex_measure import DeformationTracker
from dfgrasp.sim.gripper import FINGER_DAMPING, PAD_FACE_OPEN_M
from dfgrasp.sim.scene import Scene, check_stable
from dfgrasp.types import ExecutionConfig, ExecutionTrace, GraspPose

APPROACH_HEIGHT_M = 0.04  # the palm descends this far onto the grasp pose
APPROACH_S = 0.25
FINGER_KP = 200.0  # finger position servo during approach; with the damping, zeta ~ 0.9
# A guarded close pushes gently so the pads arrive slowly: under a constant force the fingers
# move at force / damping. 0.125 N caps that at 25 mm/s (a 2 N close on a strawberry at 0.12 m/s
# overshot by 12%); the 4 mm pre-grasp gap then closes in 0.16 s.
MAX_CLOSE_FORCE_N = 0.125
CONTACT_FRACTION = 0.5  # a pad is in contact when it reads this share of the closing force
CLOSE_TIMEOUT_S = 2.5
MIN_CLOSE_FORCE_N = 0.02
RELEASE_S = 0.3
RELEASE_FORCE_N = -5.0  # finger command that opens the gripper
DROP_DISTANCE_M = 0.03  # object this far from where the pads held it: dropped, episode ends
APPROACH_CONTACT_N = 0.2  # a pad reading this during the descent struck something: stop
APPROACH_ATTEMPTS = 2
RETRY_WIDEN_M = 0.015  # per side, for the second descent (a perceived broccoli missed its
# dome hull by up to 15 mm a side)
CONTROL_TIMESTEP_S = 0.01  # default control step: 5 physics steps of 2 ms
MAX_PALM_SPEED_M_S = 0.2  # bound of the palm's vertical speed under ``palm_control``

# Phases in order; "done" once the episode has ended. A policy sees the phase of the last
# physics step of the control step.
PHASES = ("approach", "close", "ramp", "settle", "lift", "hold", "shake", "release", "done")
HOLDING = frozenset(("lift", "hold", "shake"))  # slip is tracked (and may drop the item)


def _contiguous(indices: np.ndarray, what: str) -> slice:
    """A slice over consecutive indices (gripper.xml declares the actuators in order)."""
    first = int(indices[0])
    if not np.array_equal(indices, np.arange(first, first + len(indices))):
        raise SimulationError(f"the {what} must be consecutive in the model, got {indices}")
    return slice(first, first + len(indices))


def min_jerk(s: np.ndarray | float) -> np.ndarray | float:
    """0..1 -> 0..1 with zero velocity and acceleration at both ends."""
    s = np.clip(s, 0.0, 1.0)
    return s * s * s * (10 - 15 * s + 6 * s * s)


def finger_travel_for(opening_m: float) -> float:
    """Joint travel of each finger that leaves ``opening_m`` between the pad faces."""
    return float(np.clip(PAD_FACE_OPEN_M - opening_m / 2, 0.0, PAD_FACE_OPEN_M))


def substeps_for(control_timestep_s: float, physics_timestep_s: float) -> int:
    """Physics steps per control step; the control step must be a whole multiple of them."""
    n = control_timestep_s / physics_timestep_s
    if not np.isfinite(n) or n < 1 or abs(n - round(n)) > 1e-6:
        raise SimulationError(
            f"control timestep {control_timestep_s} s must be a whole multiple (1, 2, ...) of "
            f"the physics timestep {physics_timestep_s} s")
    return int(round(n))


class GraspEpisode:
    """One running episode from the scene's current state (restore a settled state first).

    Call `advance` once per control step with the command; `done` tells when the schedule
    has ended (released, dropped, blocked on the way down, never in contact, or unstable) and
    `trace` returns what happened. ``record`` keeps the series of each control step (plots,
    recordings); peaks use every physics step either way.
    """

    def __init__(self, scene: Scene, pose: GraspPose, cfg: ExecutionConfig | None = None,
                 control_timestep_s: float = CONTROL_TIMESTEP_S, record: bool = True,
                 palm_control: bool = False) -> None:
        self.cfg = cfg = cfg or ExecutionConfig()
        scene.model.opt.timestep = cfg.timestep_s
        self.s, self.m, self.d = scene, scene.model, scene.data
        self.ids = ids = scene.ids
        self.pose = pose
        self.dt = self.m.opt.timestep
        self.substeps = substeps_for(control_timestep_s, self.dt)
        self.record, self.palm_control = record, palm_control
        self.series: dict[str, list] = {k: [] for k in (
            "time", "force", "command", "obj_pos", "obj_quat", "palm_pos", "fingers")}
        self.command = 0.0  # grip force the policy asked for at this control step
        self.finger_ctrl = 0.0  # what the fingers were last driven with
        self.step_count = 0
        self.pads = np.zeros(2)
        self.peak = self.peak_closing = 0.0
        # Peaks (force, deformation) are scored up to the release: opening the fingers on a
        # flex gave one-step pad impulses of 7x the held force (4.7 N on a 0.62 N hold).
        self.scoring = True
        self.phases: list[tuple[str, float]] = []
        self.phase = self.last_phase = "approach"
        self.index = 0  # steps done in the current phase
        self.attempt = 0
        self.opening = pose.opening_m
        self.rel_ref: np.ndarray | None = None
        self.prev_rel: np.ndarray | None = None
        self.slip = 0.0
        self.slip_speed = 0.0  # pad-relative item speed over the last control step
        self.force_steps = 0
        self.contact = self.blocked = self.dropped = False
        self.error: str | None = None
        self.lift_height = self.final_height = 0.0
        self.palm_z_offset = 0.0  # ``palm_control``: the policy's lift so far
        # The fingers travel along the palm's y axis, so the palm yaw is the pinch-axis angle
        # less 90 degrees; the shake moves along the palm's x axis, across the pinch axis.
        self.palm_yaw = wrap_half_turn(pose.yaw_rad - np.pi / 2)
        self.across = np.array([np.cos(self.palm_yaw), np.sin(self.palm_yaw), 0.0])
        # A flex target's deformation is judged at every physics step, like the pad forces,
        # from the rollout's states and pad frames in batches (`DeformationTracker`).
        self.tracker = (DeformationTracker(scene.flex, scene.model, ids.pad_sites)
                        if scene.flex is not None else None)
        self.t_start = float(self.d.time)  # trace times count from the episode's start
        self.z_ref = float(scene.target_com()[2])
        self.wall_s = 0.0
        self.palm_xyz = _contiguous(ids.palm_ctrl[:3], "palm x, y, z actuators")
        self.fingers = _contiguous(ids.finger_ctrl, "finger actuators")
        self.left_adr, self.right_adr = (int(a) for a in ids.pad_sensor_adr)
        self.finger_q = _contiguous(ids.finger_qpos, "finger joints")
        self.finger_v = _contiguous(ids.finger_dof, "finger dofs")
        self._state_spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        nstate = mujoco.mj_stateSize(self.m, self._state_spec)
        self._state = np.empty((1, nstate))
        self._warm = np.empty((1, self.m.nv))
        # rollout's outputs, one pair per segment length (at most ``substeps`` of them)
        self._out: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._roller = rollout.Rollout(nthread=0)
        self._sensors = scene.episode_sensors
        self._qpos = slice(1, 1 + self.m.nq)  # FULLPHYSICS state: time, qpos, qvel, ...
        self._finger_state = 1 + ids.finger_qpos
        self.pad_sensors = _contiguous(ids.pad_sensor_adr, "pad touch sensors")
        self._mark("approach")

    # ------------------------------------------------------------------ sensing
    @property
    def done(self) -> bool:
        return self.phase == "done"

    @property
    def elapsed_s(self) -> float:
        return float(self.d.time - self.t_start)

    def rel_pos(self) -> np.ndarray:
        """Target's centre of mass in the grasp-centre frame (follows the palm)."""
        site = self.ids.grasp_site
        rot = self.d.site_xmat[site].reshape(3, 3)
        return rot.T @ (self.s.target_com() - self.d.site_xpos[site])

    def finger_gap_m(self) -> float:
        q = self.d.qpos[self.finger_q]
        return float(2 * PAD_FACE_OPEN_M - q[0] - q[1])

    # ------------------------------------------------------------------ stepping
    def _mark(self, name: str, shown: str | None = None) -> None:
        """Enter phase ``name`` (listed in the trace as ``shown``, e.g. "approach-retry")."""
        self.phase, self.index = name, 0
        self.phases.append((shown or name, self.elapsed_s))

    def _end(self) -> None:
        self.phase, self.index = "done", 0

    def _one_step(self, finger_ctrl) -> float:
        """One physics step in Python; returns the smaller pad force after it."""
        d = self.d
        d.ctrl[self.fingers] = finger_ctrl
        mujoco.mj_step(self.m, d)
        self.step_count += 1
        self.last_phase = self.phase
        left, right = float(d.sensordata[self.left_adr]), float(d.sensordata[self.right_adr])
        self.pads[:] = left, right
        if self.scoring:
            if self.tracker is not None:
                self.tracker.update(d)
            top = left if left > right else right
            if top > self.peak:
                self.peak = top
        if self.step_count % self.substeps == 0:
            self._sample_data()
        return left if left < right else right

    def _sample_data(self) -> None:
        """Where a control step ends, from the data: the series and, while holding, the slip."""
        d = self.d
        if self.phase in HOLDING:
            self._track_slip(self.rel_pos()[None])
        if self.record:
            pos, quat = self.s.item_pose(1)
            self._record(np.array([d.time]), self.pads[None], np.array([self.finger_ctrl]),
                         pos[None], quat[None], d.site_xpos[self.ids.grasp_site][None],
                         d.qpos[self.ids.finger_qpos][None])

    def _open_loop(self, ctrl: np.ndarray) -> None:
        """Physics steps with these controls (n, nu), in one `mujoco.rollout` call."""
        states, sensors = self._rollout(ctrl, restart=False)
        used, n = len(ctrl), self.substeps
        first = n - 1 - self.step_count % n
        ends = slice(first, used, n)  # the steps that end a control step
        sampled, at = sensors[ends], self._sensors
        qpos = states[:, self._qpos]
        if len(sampled) and self.phase in HOLDING:
            kept = self._track_slip(np.einsum(  # rel_pos: site_xmat.T @ (com - site)
                "nkj,nj->nk", sampled[:, at["ep_grasp_axes"]].reshape(-1, 3, 3),
                self._item_com(qpos[ends], sampled) - sampled[:, at["ep_grasp_pos"]]))
            if self.dropped:  # the episode ends at the step where the item fell
                ends, sampled = slice(first, first + (kept - 1) * n + 1, n), sampled[:kept]
                if ends.stop < used:
                    used = ends.stop
                    self._rollout(ctrl[:used], restart=True)
        pads = sensors[:used, self.pad_sensors]
        fingers = ctrl[:used, self.fingers]
        fingers = (fingers[:, 0] + fingers[:, 1]) / 2
        if self.record and len(sampled):
            pos, quat = self._item_pose(qpos[ends], sampled)
            self._record(states[ends, 0], pads[ends], fingers[ends], pos, quat,
                         sampled[:, at["ep_grasp_pos"]], states[ends][:, self._finger_state])
        self.pads[:] = pads[used - 1]
        self.finger_ctrl = float(fingers[used - 1])
        if self.scoring:
            top = float(pads[:used].max())
            if top > self.peak:
                self.peak = top
            if self.tracker is not None:
                frames = sensors[:used, at["ep_pads"]].reshape(used, -1, 4, 3)
                self.tracker.update_many(qpos[:used], frames[:, :, 0], frames[:, :, 1:])
        self.step_count += used
        self.index += used
        self.last_phase = self.phase

    def _item_com(self, qpos: np.ndarray, sensors: np.ndarray) -> np.ndarray:
        """(k, 3) target centre of mass at k rollout steps, from their qpos and sensors."""
        flex = self.s.flex
        if flex is None:
            return sensors[:, self._sensors["ep_item_com"]]
        return flex.com_of(flex.nodes_of(qpos))

    def _item_pose(self, qpos: np.ndarray, sensors: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
        """(k, 3) positions and (k, 4) quaternions of the target's frame (a flex: its best
        rigid fit) at k rollout steps."""
        flex = self.s.flex
        if flex is None:
            return sensors[:, self._sensors["ep_item_pos"]], sensors[:, self._sensors[
                "ep_item_quat"]]
        poses = [flex.pose_of(nodes) for nodes in flex.nodes_of(qpos)]
        return np.array([p for p, _ in poses]), np.array([q for _, q in poses])

    def _rollout(self, ctrl: np.ndarray, restart: bool) -> tuple[np.ndarray, np.ndarray]:
        """``len(ctrl)`` physics steps in `mujoco.rollout` from the data's state (``restart``:
        from the state the previous call started at); returns their states and sensors."""
        m, d, n = self.m, self.d, len(ctrl)
        if not restart:
            mujoco.mj_getState(m, d, self._state[0], self._state_spec)
            self._warm[0] = d.qacc_warmstart
        out = self._out.get(n)
        if out is None:
            out = self._out[n] = (np.empty((1, n, self._state.shape[1])),
                                  np.empty((1, n, m.nsensordata)))
        self._roller.rollout([m], [d], self._state, ctrl[None], skip_checks=True, nstep=n,
                             initial_warmstart=self._warm, state=out[0], sensordata=out[1])
        return out[0][0], out[1][0]

    def _controls(self, n: int, fingers: np.ndarray | float, palm: np.ndarray | None = None
                  ) -> np.ndarray:
        ctrl = np.repeat(self.d.ctrl[None], n, axis=0)
        ctrl[:, self.fingers] = np.asarray(fingers).reshape(-1, 1) if np.ndim(fingers) else fingers
        if palm is not None:
            ctrl[:, self.palm_xyz] = palm
        return ctrl

    def advance(self, command_n: float, palm_speed_m_s: float = 0.0,
                control_steps: int = 1) -> None:
        """``control_steps`` control steps with this command: the schedule runs ``substeps``
        physics steps each (fewer if it ends). A moving palm (``palm_control``) is advanced
        one control step at a time."""
        if self.done:
            raise SimulationError("the episode has ended; start a new one")
        if self.palm_control and palm_speed_m_s and control_steps > 1:
            for _ in range(control_steps):
                self.advance(command_n, palm_speed_m_s)
                if self.done:
                    return
            return
        t0 = time.perf_counter()
        if self.last_phase in HOLDING and command_n > self.command:
            self.force_steps += 1  # the policy raised its grip while holding
        self.command = float(command_n)
        if self.palm_control and self.phase in HOLDING:
            self.palm_z_offset += float(palm_speed_m_s) * self.substeps * self.dt
        left, idle = self.substeps * control_steps, 0
        try:
            while left and not self.done:
                ran = self._segment(left)
                left -= ran
                idle = 0 if ran else idle + 1
                if idle > len(PHASES):  # only zero-length phases pass without a step
                    raise SimulationError(f"the schedule made no progress in {self.phase!r}")
        except SimulationError as exc:
            self.error = str(exc)
            self._end()
        self.wall_s += time.perf_counter() - t0

    def _segment(self, budget: int) -> int:
        """Up to ``budget`` physics steps of the current phase; returns how many ran."""
        phase, cfg, dt = self.phase, self.cfg, self.dt
        if phase == "approach":
            return self._approach(budget)
        if phase == "close":
            return self._close(budget)
        before = self.step_count
        if phase in HOLDING:
            self._holding(phase, budget)
            return self.step_count - before
        if phase == "ramp":
            n = max(1, int(round(cfg.ramp_s / dt)))
            k = min(budget, n - self.index)
            i = self.index + 1 + np.arange(k)
            self._open_loop(self._controls(k, self.gentle + (self.command - self.gentle) * i / n))
            if self.index >= n:
                self._mark("settle")
        elif phase == "settle":
            n = int(round(cfg.settle_s / dt))
            k = min(budget, n - self.index)
            if k > 0:
                self._open_loop(self._controls(k, self.command))
            if self.index >= n:
                self.peak_closing = self.peak
                self.rel_ref = self.rel_pos()
                check_stable(self.d, "close")
                self.z_ref = float(self.s.target_com()[2])
                self.lift_start = self.d.ctrl[self.palm_xyz].copy()
                self.lift_top = self.lift_start + [0.0, 0.0, cfg.lift_m]
                self._mark("lift")
        elif phase == "release":
            n = int(round(RELEASE_S / dt))
            k = min(budget, n - self.index)
            self._open_loop(self._controls(k, RELEASE_FORCE_N))
            if self.index >= n:
                self._end()
        return self.step_count - before

    def _holding(self, phase: str, budget: int) -> None:
        """Lift, hold and shake; the slip is sampled where a control step ends, before the
        phase moves on."""
        cfg, dt = self.cfg, self.dt
        if phase == "lift":
            n = int(round(cfg.lift_s / dt))
            k = min(budget, n - self.index)
            if k > 0:
                self._open_loop(self._controls(k, self.command, self._lift_palm(k, n)))
        elif phase == "hold":
            n = int(round(cfg.hold_s / dt))
            k = min(budget, n - self.index)
            if k > 0:  # the palm stays where the lift left it
                self._open_loop(self._controls(
                    k, self.command, self._hold_palm(k) if self.palm_control else None))
        else:
            period = cfg.shake_cycles / cfg.shake_hz
            n = int(round(period / dt))
            k = min(budget, n - self.index)
            t = (self.index + 1 + np.arange(k)) * dt
            envelope = np.sin(np.pi * t / period) ** 2  # smooth start and stop
            offset = cfg.shake_amplitude_m * envelope * np.sin(2 * np.pi * cfg.shake_hz * t)
            self._open_loop(self._controls(k, self.command, self._hold_palm(k)
                                           + offset[:, None] * self.across))
        if self.done or self.index < n:
            return
        if phase == "lift":
            self._mark("hold")
        elif phase == "hold":
            self.lift_height = float(self.s.target_com()[2] - self.z_ref)
            self._mark("shake") if cfg.shake_cycles > 0 else self._after_shake()
        else:
            self._after_shake()

    def _lift_palm(self, k: int, n: int) -> np.ndarray:
        if self.palm_control:  # the policy lifts: the schedule holds the palm where it is
            return self._hold_palm(k)
        s = min_jerk((self.index + 1 + np.arange(k)) / n)
        return self.lift_start + (self.lift_top - self.lift_start) * s[:, None]

    def _hold_palm(self, k: int) -> np.ndarray:
        top = (self.lift_start + [0.0, 0.0, self.palm_z_offset] if self.palm_control
               else self.lift_top)
        return np.repeat(top[None], k, axis=0)

    def _after_shake(self) -> None:
        self.final_height = float(self.s.target_com()[2] - self.z_ref)
        check_stable(self.d, "lift")
        if self.cfg.release:
            self.scoring = False
            self._mark("release")
        else:
            self._end()

    def _approach(self, budget: int) -> int:
        """Guarded descent onto the grasp pose with the fingers held open.

        A pad that strikes something on the way down stops the descent; the gripper rises,
        opens ``RETRY_WIDEN_M`` wider on each side and tries once more (what a perceived width
        that missed a bulge needs), then gives up (``approach_blocked``).
        """
        ids, d = self.ids, self.d
        goal = np.asarray(self.pose.position_m, dtype=float)
        start = goal + [0.0, 0.0, APPROACH_HEIGHT_M]
        travel = finger_travel_for(self.opening)
        if self.index == 0:
            # The palm is placed above the item directly: in free space the transfer from the
            # parked pose would only cost steps.
            d.qpos[ids.palm_qpos] = [*start, self.palm_yaw]
            d.qvel[ids.palm_dof] = 0
            d.qpos[ids.finger_qpos] = travel
            d.qvel[ids.finger_dof] = 0
            d.ctrl[ids.palm_ctrl] = [*start, self.palm_yaw]
            mujoco.mj_forward(self.m, d)
        n = int(round(APPROACH_S / self.dt))
        if self.index == 0:  # the palm's path down, one target per step
            self._descent = start + (goal - start) * min_jerk(np.arange(1, n + 1) / n)[:, None]
        (lq, rq), (lv, rv) = ids.finger_qpos.tolist(), ids.finger_dof.tolist()  # scalars
        qpos, qvel = d.qpos, d.qvel
        for done in range(1, budget + 1):
            d.ctrl[self.palm_xyz] = self._descent[self.index]
            left = min(max(FINGER_KP * (travel - qpos[lq]) - FINGER_DAMPING * qvel[lv],
                           -20.0), 20.0)
            right = min(max(FINGER_KP * (travel - qpos[rq]) - FINGER_DAMPING * qvel[rv],
                            -20.0), 20.0)
            self.finger_ctrl = (left + right) / 2
            self._one_step((left, right))
            self.index += 1
            if self.pads.max() > APPROACH_CONTACT_N:
                self.attempt += 1
                if self.attempt >= APPROACH_ATTEMPTS:
                    self.blocked = True
                    self._end()
                else:
                    self.opening = min(self.opening + 2 * RETRY_WIDEN_M, 2 * PAD_FACE_OPEN_M)
                    self._mark("approach", "approach-retry")
                return done
            if self.index >= n:
                check_stable(d, "approach")
                self._mark("close")
                return done
        return budget

    def _close(self, budget: int) -> int:
        """Guarded close: push gently until both pads touch, then ramp to the command."""
        if self.index == 0:
            self.gentle = float(np.clip(self.cfg.close_force_fraction * self.command,
                                        MIN_CLOSE_FORCE_N, MAX_CLOSE_FORCE_N))
        threshold = CONTACT_FRACTION * self.gentle
        n = int(round(CLOSE_TIMEOUT_S / self.dt))
        self.finger_ctrl = self.gentle
        for done in range(1, budget + 1):
            touching = self._one_step(self.gentle) > threshold
            self.index += 1
            if touching:
                self.contact = True
                self._mark("ramp")
                return done
            if self.index >= n:
                check_stable(self.d, "close")
                self._end()
                return done
        return budget

    def _track_slip(self, rel: np.ndarray) -> int:
        """At consecutive control-step ends in lift, hold or shake, with the item's centre in
        the grasp frame there (`rel_pos`, (k, 3)): the slip so far, the pad-relative speed over
        the last step (what a tactile slip sensor reads) and a drop, which ends the episode at
        its step. Returns how many of the k steps the episode lived to see."""
        dist = np.linalg.norm(rel - self.rel_ref, axis=1)
        over = np.flatnonzero(dist > DROP_DISTANCE_M)
        k = int(over[0]) + 1 if over.size else len(rel)
        self.slip = max(self.slip, float(dist[:k].max()))
        prev = rel[k - 2] if k > 1 else self.prev_rel
        self.slip_speed = (0.0 if prev is None else
                           float(np.linalg.norm(rel[k - 1] - prev)) / (self.substeps * self.dt))
        self.prev_rel = rel[k - 1]
        if over.size:
            self.dropped = True
            self._end()
        return k

    def _record(self, t: np.ndarray, pads: np.ndarray, command: np.ndarray, pos: np.ndarray,
                quat: np.ndarray, palm: np.ndarray, fingers: np.ndarray) -> None:
        """The series at control-step ends, one row each ((k,) or (k, ...) arrays)."""
        for key, rows in (("time", t - self.t_start), ("force", pads), ("command", command),
                          ("obj_pos", pos), ("obj_quat", quat), ("palm_pos", palm),
                          ("fingers", fingers)):
            self.series[key].append(np.array(rows, dtype=np.float64))

    # ------------------------------------------------------------------ result
    def trace(self) -> ExecutionTrace:
        width = {"time": (), "command": (), "force": (2,), "obj_pos": (3,), "obj_quat": (4,),
                 "palm_pos": (3,), "fingers": (2,)}
        rec = {k: np.concatenate(v) if v else np.empty((0, *width[k]))
               for k, v in self.series.items()}
        return ExecutionTrace(
            time_s=rec["time"],
            pad_force_n=rec["force"],
            command_n=rec["command"],
            object_pos_m=rec["obj_pos"],
            object_quat_wxyz=rec["obj_quat"],
            palm_pos_m=rec["palm_pos"],
            finger_travel_m=rec["fingers"],
            palm_yaw_rad=self.palm_yaw,
            phases=tuple(self.phases),
            peak_force_n=self.peak,
            peak_force_closing_n=self.peak_closing,
            contact=self.contact,
            approach_blocked=self.blocked,
            lift_height_m=self.lift_height,
            slip_m=self.slip,
            dropped=bool(self.dropped or (self.contact
                                          and self.final_height < 0.5 * self.cfg.lift_m)),
            final_force_n=self.command,
            force_steps=self.force_steps,
            deformation=None if self.tracker is None else self.tracker.record(),
            error=self.error,
            steps=self.step_count,
            wall_s=self.wall_s,
        )
