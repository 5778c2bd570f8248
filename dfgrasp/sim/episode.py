"""The one grasp episode: approach, guarded close with a force ramp, lift, hold, shake, release.

`GraspEpisode` is a schedule that advances by itself, one control step at a time; what a
policy chooses at each control step is the grip-force command (and, with ``palm_control``,
the palm's vertical speed). `dfgrasp.env` wraps it as a dm_control environment; every episode
of the benchmark, the reference-force search and the examples run through it.

Pad forces are read at every physics step (2 ms), so the recorded peak is the true peak, not a
control-rate sample. The guarded approach and close step in Python one physics step at a
time; the open-loop phases (ramp, settle, lift, hold, shake, release) run one control step's
physics steps in a Python loop of `mj_step` and more in one `mujoco.rollout` call
(`dfgrasp.sim.stepping`; a flex target's always roll out). Slip, drops and the recorded series
are sampled where each control step ends (`dfgrasp.sim.episode_record`); a flex target's
deformation is judged at every physics step, from the rollout's states (its nodes) and the
pads' frames. The phases' lengths and paths are `dfgrasp.sim.schedule`'s.

`advance` may run several control steps with one command (`GraspEnvironment.repeat`: a policy
that holds its force): a phase then runs in one rollout call however many control steps it
spans, and the episode is the same, bit for bit, as when stepped one control step at a time (a
drop found inside a call re-runs that call up to the step where the item fell).
"""

from __future__ import annotations

import time

import numpy as np

from dfgrasp.errors import SimulationError
from dfgrasp.geometry import wrap_half_turn
from dfgrasp.records import ExecutionTrace
from dfgrasp.sim.episode_record import Series, SlipTracker
from dfgrasp.sim.flex_measure import DeformationTracker
from dfgrasp.sim.gripper import PAD_FACE_OPEN_M
from dfgrasp.sim.scene import Scene, check_stable
from dfgrasp.sim.schedule import (finger_servo, finger_travel_for, gentle_close_force, palm_path,
                                  phase_steps, shake_offsets)
from dfgrasp.sim.stepping import Stepper, substeps_for
from dfgrasp.types import ExecutionConfig, GraspPose

APPROACH_HEIGHT_M = 0.04  # the palm descends this far onto the grasp pose
CONTACT_FRACTION = 0.5  # a pad is in contact when it reads this share of the closing force
RELEASE_FORCE_N = -5.0  # finger command that opens the gripper
APPROACH_CONTACT_N = 0.2  # a pad reading this during the descent struck something: stop
APPROACH_ATTEMPTS = 2
RETRY_WIDEN_M = 0.015  # per side, for the second descent (a perceived broccoli missed its
# dome hull by up to 15 mm a side)
CONTROL_TIMESTEP_S = 0.01  # default control step: 5 physics steps of 2 ms
MAX_PALM_SPEED_M_S = 0.2  # bound of the palm's vertical speed under ``palm_control``
_MAX = np.maximum.reduce  # ndarray.max without its Python wrapper (every control step)

# Phases in order; "done" once the episode has ended. A policy sees the phase of the last
# physics step of the control step.
PHASES = ("approach", "close", "ramp", "settle", "lift", "hold", "shake", "release", "done")
HOLDING = frozenset(("lift", "hold", "shake"))  # slip is tracked (and may drop the item)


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
        self.steps = {phase: phase_steps(phase, cfg, self.dt) for phase in PHASES[:-1]}
        self._palm_path: np.ndarray | None = None  # the lift's palm targets
        self.record, self.palm_control = record, palm_control
        self.stepper = Stepper(scene)
        self.t_start = float(self.d.time)  # trace times count from the episode's start
        self.series = Series(self.t_start)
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
        self.slip_track = SlipTracker(self.substeps * self.dt)
        self.force_steps = 0
        self.contact = self.blocked = False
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
        self.z_ref = float(scene.target_com()[2])
        self.wall_s = 0.0
        self._mark("approach")

    # ------------------------------------------------------------------ sensing
    @property
    def done(self) -> bool:
        return self.phase == "done"

    @property
    def elapsed_s(self) -> float:
        return float(self.d.time - self.t_start)

    # ------------------------------------------------------------------ stepping
    def _mark(self, name: str, shown: str | None = None) -> None:
        """Enter phase ``name`` (listed in the trace as ``shown``, e.g. "approach-retry")."""
        self.phase, self.index = name, 0
        self.phases.append((shown or name, self.elapsed_s))

    def _end(self) -> None:
        self.phase, self.index = "done", 0

    def _one_step(self, finger_ctrl) -> float:
        """One physics step in Python; returns the smaller pad force after it."""
        left, right = self.stepper.step(finger_ctrl)
        self.step_count += 1
        self.last_phase = self.phase
        self.pads[:] = left, right
        if self.scoring:
            if self.tracker is not None:
                self.tracker.update(self.d)
            top = left if left > right else right
            if top > self.peak:
                self.peak = top
        if self.step_count % self.substeps == 0:
            self._sample_data()
        return left if left < right else right

    def _sample_data(self) -> None:
        """Where a control step ends in Python, from the data: while holding the slip, and the
        series."""
        if self.phase in HOLDING:
            self._track_slip([self.stepper.grasp_frame_com_now()])
        if self.record:
            self._record(*self.stepper.now())

    def _record(self, states: np.ndarray, sensors: np.ndarray, ctrl: np.ndarray) -> None:
        """The series at k control-step ends, from their states, sensors and controls."""
        self.series.add(self.stepper.series_rows(states, sensors, ctrl))

    def _open_loop(self, ctrl: np.ndarray) -> None:
        """Physics steps with these controls (n, nu) that follow no observation: in Python
        where they end by the next control-step end (a closed-loop step, where a rollout call
        would cost more than its steps' own calls), else in one `mujoco.rollout` call. A flex
        target's deformation is judged from a rollout's states, so its steps always roll out."""
        st, used, n = self.stepper, len(ctrl), self.substeps
        first = n - 1 - self.step_count % n  # the first of the steps that ends a control step
        if used <= first + 1 and self.tracker is None:
            top = st.run(ctrl)
            if used == first + 1:  # the data is where the control step ends
                self._sample_data()
            self._ran(used, st.sensordata[st.pad_sensors], ctrl[used - 1], top)
            return
        states, sensors = st.rollout(ctrl, restart=False)
        ends = slice(first, used, n)  # the steps that end a control step
        sampled = sensors[ends]
        if self.phase in HOLDING and len(sampled):
            kept = self._track_slip(st.grasp_frame_com(states[ends, st.qpos], sampled))
            if self.slip_track.dropped:  # the episode ends at the step where the item fell
                ends, sampled = slice(first, first + (kept - 1) * n + 1, n), sampled[:kept]
                if ends.stop < used:
                    used = ends.stop
                    st.rollout(ctrl[:used], restart=True)
        if self.record and len(sampled):
            self._record(states[ends], sampled, ctrl[ends])
        pads = sensors[:used, st.pad_sensors]
        self._ran(used, pads[used - 1], ctrl[used - 1], float(_MAX(pads, axis=None)))
        if self.scoring and self.tracker is not None:
            frames = sensors[:used, st.sensors["ep_pads"]].reshape(used, -1, 4, 3)
            self.tracker.update_many(states[:used, st.qpos], frames[:, :, 0], frames[:, :, 1:])

    def _ran(self, used: int, pads: np.ndarray, ctrl: np.ndarray, top: float) -> None:
        """After ``used`` open-loop steps: the pads and the fingers' command at the last, the
        largest pad force over them (``top``) into the peak."""
        self.pads[:] = pads
        left, right = ctrl[self.stepper.fingers].tolist()
        self.finger_ctrl = (left + right) / 2
        if self.scoring and top > self.peak:
            self.peak = top
        self.step_count += used
        self.index += used
        self.last_phase = self.phase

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
        phase, cfg = self.phase, self.cfg
        if phase == "approach":
            return self._approach(budget)
        if phase == "close":
            return self._close(budget)
        before = self.step_count
        if phase in HOLDING:
            self._holding(phase, budget)
            return self.step_count - before
        n = self.steps[phase]
        k = min(budget, n - self.index)
        if phase == "ramp":
            i = self.index + 1 + np.arange(k)
            self._open_loop(self.stepper.controls(k, self.gentle + (self.command - self.gentle) * i / n))
            if self.index >= n:
                self._mark("settle")
        elif phase == "settle":
            if k > 0:
                self._open_loop(self.stepper.controls(k, self.command))
            if self.index >= n:
                self.peak_closing = self.peak
                self.slip_track.ref = self.stepper.grasp_frame_com_now()  # where it settled
                check_stable(self.d, "close")
                self.z_ref = float(self.s.target_com()[2])
                self.lift_start = self.d.ctrl[self.stepper.palm_xyz].copy()
                self.lift_top = self.lift_start + [0.0, 0.0, cfg.lift_m]
                self._mark("lift")
                if not self.palm_control:  # the whole lift's path: each step slices it
                    self._palm_path = palm_path(self.lift_start, self.lift_top, 0,
                                                self.steps["lift"], self.steps["lift"])
        elif phase == "release":
            self._open_loop(self.stepper.controls(k, RELEASE_FORCE_N))
            if self.index >= n:
                self._end()
        return self.step_count - before

    def _holding(self, phase: str, budget: int) -> None:
        """Lift, hold and shake; the slip is sampled where a control step ends, before the
        phase moves on."""
        n = self.steps[phase]
        k = min(budget, n - self.index)
        if k > 0:
            self._open_loop(self.stepper.controls(k, self.command, self._palm(phase, k)))
        if self.done or self.index < n:
            return
        if phase == "lift":
            self._mark("hold")
        elif phase == "hold":
            self.lift_height = float(self.s.target_com()[2] - self.z_ref)
            if self.cfg.shake_cycles > 0:
                self._mark("shake")  # the palm's offsets across the pinch axis, all the shake's
                self._shake = shake_offsets(self.cfg, 0, self.steps["shake"], self.dt)[:, None] \
                    * self.across
            else:
                self._after_shake()
        else:
            self._after_shake()

    def _palm(self, phase: str, k: int) -> np.ndarray | None:
        """(k, 3) palm targets of the next k steps of a holding phase; None: where it is. The
        lift follows its path, the hold stays where the lift left it, the shake moves across
        the pinch axis; with ``palm_control`` at the height the policy moved it to."""
        i = self.index
        if not self.palm_control and phase != "shake":
            return None if phase == "hold" else self._palm_path[i:i + k]
        top = (self.lift_start + [0.0, 0.0, self.palm_z_offset] if self.palm_control
               else self.lift_top)
        return top + self._shake[i:i + k] if phase == "shake" else np.repeat(top[None], k, axis=0)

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
        n = self.steps["approach"]
        if self.index == 0:  # placed above the item, then its path down, one target per step
            self.stepper.place_palm(start, self.palm_yaw, travel)
            self._descent = palm_path(start, goal, 0, n, n)
        (lq, rq), (lv, rv) = ids.finger_qpos.tolist(), ids.finger_dof.tolist()  # scalars
        qpos, qvel = d.qpos, d.qvel
        for done in range(1, budget + 1):
            d.ctrl[self.stepper.palm_xyz] = self._descent[self.index]
            left = finger_servo(travel, qpos[lq], qvel[lv])
            right = finger_servo(travel, qpos[rq], qvel[rv])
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
            self.gentle = gentle_close_force(self.cfg, self.command)
        threshold = CONTACT_FRACTION * self.gentle
        n = self.steps["close"]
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

    def _track_slip(self, rel: list[list[float]]) -> int:
        """`SlipTracker.track`; a drop ends the episode at its step."""
        k = self.slip_track.track(rel)
        if self.slip_track.dropped:
            self._end()
        return k

    # ------------------------------------------------------------------ result
    def trace(self) -> ExecutionTrace:
        rec = self.series.arrays()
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
            slip_m=self.slip_track.slip_m,
            dropped=bool(self.slip_track.dropped or (self.contact
                                          and self.final_height < 0.5 * self.cfg.lift_m)),
            final_force_n=self.command,
            force_steps=self.force_steps,
            deformation=None if self.tracker is None else self.tracker.record(),
            error=self.error,
            steps=self.step_count,
            wall_s=self.wall_s,
        )
