"""The grasp episode as a dm_control environment (`dm_env.Environment`).

A `GraspPhysics` is a `dm_control.mujoco.Physics` over the scene's own model and data, whose
`step` advances the episode schedule (`dfgrasp.sim.episode.GraspEpisode`) by one control step;
a `GraspTask` turns actions into commands and the schedule's sensors into observations;
`GraspEnvironment` is dm_control's `rl.control.Environment` over the two.

- Action: the grip-force command in newtons, ``[0, max_force_n]`` of the gripper (100 N), held
  for one control step (``control_timestep``, default 10 ms = 5 physics steps of 2 ms; it must
  be a whole multiple of the physics step). With ``palm_control`` the action is
  ``[force, palm vertical speed]`` (``+-0.2`` m/s) and the policy lifts the item itself:
  the schedule then holds the palm where the close left it, plus what the policy moved it.
  An action outside its bounds is refused (`ConfigError` naming the bounds); with
  ``clip_actions`` it is clipped instead.
- Observation: what the robot senses (see `OBSERVATIONS`); ground truth (mass, friction,
  F_min, crush force, slip, indentation, the outcome) only in `GraspEnvironment.extras()`.
- Reward: 0 until the last step, then +1 success, -1 crush, 0 slip or no grasp. With
  ``reward="shaped"`` every holding step also pays ``-(slip growth / slip tolerance)`` and
  ``-(peak force growth / crush force)``, so slipping and squeezing cost as they happen.
- `step` on a fresh environment, or after the last step, starts a new episode and ignores its
  action (as dm_env specifies); `reset` restores the settled scene, so every episode from one
  environment with the same actions is the same, bit for bit.
- `repeat(action, n)` is ``n`` steps of one action in one call (to the episode's end by
  default): the same episode, bit for bit, as the loop of `step`, without building the
  observations in between. `run_policy` uses it for a policy that says its action never
  depends on the observation (``open_loop = True``, as `HoldForce`, the benchmark's planned
  forces): the episode's phases then run in a few `mujoco.rollout` calls.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, replace

import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.mujoco import wrapper
from dm_control.rl import control
from dm_control.suite import base
from dm_env import specs

from dfgrasp.env.policies import HoldForce
from dfgrasp.errors import ConfigError, SimulationError
from dfgrasp.produce.catalog import catalog, label
from dfgrasp.records import EpisodeScore, ExecutionTrace, Outcome
from dfgrasp.scoring.damage import limits_for
from dfgrasp.scoring.outcome import score_episode
from dfgrasp.sim.episode import CONTROL_TIMESTEP_S, MAX_PALM_SPEED_M_S, PHASES, GraspEpisode
from dfgrasp.sim.gripper import GRIPPER
from dfgrasp.sim.scene import Scene
from dfgrasp.sim.stepping import substeps_for
from dfgrasp.types import ExecutionConfig, GraspPose, Perception, ProduceInstance

_UNTIL_THE_END = 10**9  # control steps: far more than any schedule has
LABELS: tuple[str, ...] = tuple(label(name) for name in catalog().names())
REWARDS = ("outcome", "shaped")
OUTCOME_REWARD = {Outcome.SUCCESS: 1.0, Outcome.CRUSH: -1.0}

# name: (shape, dtype, low, high, what it is)
OBSERVATIONS = {
    "pad_force": ((2,), np.float64, 0.0, np.inf, "normal force on the left, right pad (N)"),
    "finger_gap": ((1,), np.float64, 0.0, np.inf,
                   "between the pad faces (m); 0.2 open, a little more against the stops"),
    "finger_velocity": ((2,), np.float64, -np.inf, np.inf, "left, right finger (m/s)"),
    "palm_height": ((1,), np.float64, -np.inf, np.inf, "grasp centre above the world (m)"),
    "phase": ((), np.int64, 0, len(PHASES) - 1, "index into dfgrasp.sim.episode.PHASES"),
    "time": ((1,), np.float64, 0.0, np.inf, "since the episode began (s)"),
    "slip_speed": ((1,), np.float64, 0.0, np.inf,
                   "tactile slip sensor: item speed relative to the pads over the last step"),
    "label": ((), np.int64, 0, len(LABELS) - 1, "the task's produce, index into LABELS"),
}
PERCEIVED = {
    "perceived_extents": ((3,), np.float64, 0.0, np.inf, "box edges of the perceived cloud (m)"),
    "perceived_volume": ((1,), np.float64, 0.0, np.inf, "volume of that box (m^3)"),
    "perceived_points": ((1,), np.float64, 0.0, np.inf, "points in the cleaned target cloud"),
}


@dataclass(frozen=True)
class EpisodeSetup:
    """A settled scene and what the robot decided before the episode: where to grasp."""

    scene: Scene
    start_state: np.ndarray
    pose: GraspPose | None  # None until `GraspEnvironment.aim`
    label: str
    truth: ProduceInstance  # extras only
    perception: Perception | None = None
    frames: tuple[np.ndarray, np.ndarray] | None = None  # (rgb, depth) of the primary view


def action_spec(palm_control: bool = False) -> specs.BoundedArray:
    low = [0.0] + ([-MAX_PALM_SPEED_M_S] if palm_control else [])
    high = [GRIPPER.max_force_n] + ([MAX_PALM_SPEED_M_S] if palm_control else [])
    return specs.BoundedArray((len(low),), np.float64, low, high,
                              name="grip_force" + ("_palm_speed" * palm_control))


def observation_spec(perceived: bool = True, frame_shape: tuple[int, int] | None = None
                     ) -> OrderedDict:
    """The observation specs; ``frame_shape`` (height, width) adds the RGB-D frames."""
    out = OrderedDict(
        (name, specs.BoundedArray(shape, dtype, low, high, name=name))
        for name, (shape, dtype, low, high, _) in
        {**OBSERVATIONS, **(PERCEIVED if perceived else {})}.items())
    if frame_shape is not None:
        out["rgb"] = specs.BoundedArray((*frame_shape, 3), np.uint8, 0, 255, name="rgb")
        out["depth"] = specs.BoundedArray(frame_shape, np.float32, 0.0, np.inf, name="depth")
    return out


class GraspPhysics(dm_mujoco.Physics):
    """dm_control physics over a Scene's MjData; one `step` is whole control steps of the
    schedule (the substeps run inside it, in `mujoco.rollout` where they are open-loop)."""

    episode: GraspEpisode | None = None
    command = 0.0
    palm_speed = 0.0

    def step(self, nstep: int = 1) -> None:
        if self.episode is None:
            raise SimulationError("reset() the environment before stepping it")
        n = self.episode.substeps
        if nstep < n or nstep % n:
            raise SimulationError(f"a grasp physics step is whole control steps of {n} "
                                  f"physics steps, not {nstep}")
        self.episode.advance(self.command, self.palm_speed, nstep // n)


class GraspTask(base.Task):
    def __init__(self, setup: EpisodeSetup, cfg: ExecutionConfig, control_timestep_s: float,
                 reward: str, palm_control: bool, clip_actions: bool, perceived: bool,
                 record: bool) -> None:
        super().__init__(random=0)
        if reward not in REWARDS:
            raise ConfigError(f"unknown reward {reward!r}; known: {', '.join(REWARDS)}")
        if setup.label not in LABELS:
            raise ConfigError(f"unknown label {setup.label!r}; known: {', '.join(LABELS)}")
        self.setup, self.cfg, self.control_timestep_s = setup, cfg, control_timestep_s
        self.reward_mode, self.palm_control, self.clip = reward, palm_control, clip_actions
        self.perceived, self.record = perceived and setup.perception is not None, record
        self._action = action_spec(palm_control)
        self._obs_spec = observation_spec(
            self.perceived, None if setup.frames is None else setup.frames[1].shape)
        self._label = np.int64(LABELS.index(setup.label))
        self._phase = {name: np.int64(i) for i, name in enumerate(PHASES)}
        # what stays the same over the episode, made once
        self._bounds = (float(self._action.minimum[0]), float(self._action.maximum[0]))
        p = setup.perception
        self._fixed = () if not self.perceived else (
            *np.asarray(p.box.extents_m, dtype=np.float64).tolist(), float(p.box.volume_m3),
            float(len(p.points_m)))
        self.score: EpisodeScore | None = None
        self._reward = 0.0

    # ---------------------------------------------------------------- dm_control Task
    def action_spec(self, physics) -> specs.BoundedArray:
        return self._action

    def observation_spec(self, physics) -> OrderedDict:
        return self._obs_spec

    def initialize_episode(self, physics: GraspPhysics) -> None:
        s = self.setup
        if s.pose is None:
            raise SimulationError("no grasp pose: aim() the environment at one first")
        s.scene.restore(s.start_state)
        physics.episode = GraspEpisode(s.scene, s.pose, self.cfg, self.control_timestep_s,
                                       record=self.record, palm_control=self.palm_control)
        self.score = None
        self._reward = 0.0
        self._slip = self._peak = 0.0

    def before_step(self, action, physics: GraspPhysics) -> None:
        if not self.palm_control and type(action) is np.ndarray and action.shape == (1,):
            force = float(action[0])  # the common case, checked without building arrays
            low, high = self._bounds
            if low <= force <= high:  # False for NaN
                physics.command, physics.palm_speed = force, 0.0
                return
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        spec = self._action
        if a.shape != spec.shape or not np.isfinite(a).all():  # NaN fails the bounds too
            raise ConfigError(f"action must be {spec.shape[0]} finite number(s) "
                              f"({spec.name}), got {action!r}")
        if self.clip:
            a = np.clip(a, spec.minimum, spec.maximum)
        elif (a < spec.minimum).any() or (a > spec.maximum).any():
            raise ConfigError(f"action {a.tolist()} outside its bounds {spec.minimum.tolist()} "
                              f"to {spec.maximum.tolist()} ({spec.name}; make(..., "
                              f"clip_actions=True) clips instead)")
        physics.command = float(a[0])
        physics.palm_speed = float(a[1]) if self.palm_control else 0.0

    def after_step(self, physics: GraspPhysics) -> None:
        ep = physics.episode
        reward = 0.0
        inst = self.setup.truth
        if self.reward_mode == "shaped":
            reward -= (ep.slip_track.slip_m - self._slip) / self.cfg.slip_tolerance_m
            reward -= (ep.peak - self._peak) / inst.crush_force_n
            self._slip, self._peak = ep.slip_track.slip_m, ep.peak
        if ep.done:
            limits = limits_for(inst) if self.setup.scene.flex is not None else None
            self.score = score_episode(ep.trace(), inst, None, self.cfg.slip_tolerance_m, limits)
            reward += OUTCOME_REWARD.get(self.score.outcome, 0.0)
        self._reward = reward

    def get_observation(self, physics: GraspPhysics) -> OrderedDict:
        """The observation; its float values are views of one new array (each step's own)."""
        ep = physics.episode
        st = ep.stepper
        left, right = ep.pads.tolist()
        v_left, v_right = st.qvel_now[st.finger_v].tolist()
        v = np.array((left, right, st.finger_gap_m(), v_left, v_right,
                      st.site_xpos[ep.ids.grasp_site, 2], ep.elapsed_s, ep.slip_track.speed_m_s,
                      *self._fixed))
        obs = OrderedDict(pad_force=v[0:2], finger_gap=v[2:3], finger_velocity=v[3:5],
                          palm_height=v[5:6], phase=self._phase[ep.last_phase], time=v[6:7],
                          slip_speed=v[7:8], label=self._label)
        if self._fixed:
            obs.update(perceived_extents=v[8:11], perceived_volume=v[11:12],
                       perceived_points=v[12:13])
        if self.setup.frames is not None:
            obs["rgb"], obs["depth"] = (f.copy() for f in self.setup.frames)
        return obs

    def get_reward(self, physics) -> float:
        return self._reward

    def get_termination(self, physics: GraspPhysics) -> float | None:
        return 0.0 if physics.episode.done else None


class GraspEnvironment(control.Environment):
    """dm_control's control loop over one settled scene and grasp pose (see the module)."""

    def __init__(self, setup: EpisodeSetup, cfg: ExecutionConfig | None = None,
                 control_timestep: float = CONTROL_TIMESTEP_S, reward: str = "outcome",
                 palm_control: bool = False, clip_actions: bool = False,
                 perceived: bool = True, record: bool = True) -> None:
        cfg = cfg or ExecutionConfig()
        n = substeps_for(control_timestep, cfg.timestep_s)
        setup.scene.model.opt.timestep = cfg.timestep_s
        physics = GraspPhysics(wrapper.MjData(setup.scene.data))
        task = GraspTask(setup, cfg, control_timestep, reward, palm_control, clip_actions,
                         perceived, record)
        super().__init__(physics, task, n_sub_steps=n)
        self.setup = setup

    def aim(self, pose: GraspPose) -> None:
        """Grasp at ``pose`` from the next `reset` on (the benchmark builds one environment
        per scene and aims it at each method's perceived grasp)."""
        self.setup = self._task.setup = replace(self.setup, pose=pose)
        self._reset_next_step = True

    def repeat(self, action, control_steps: int | None = None):
        """`step` with ``action`` ``control_steps`` times (None: until the episode ends) in
        one call; returns the last `TimeStep`, its reward the steps' rewards summed (the
        shaped terms telescope). The episode is the one the loop of `step` gives, bit for bit."""
        if control_steps is None:
            control_steps = _UNTIL_THE_END
        elif (isinstance(control_steps, bool) or not isinstance(control_steps, int | np.integer)
              or control_steps < 1):
            raise ConfigError(f"control_steps must be a whole number >= 1 or None, got "
                              f"{control_steps!r}")
        single = self._n_sub_steps  # dm_control's physics steps per `step`
        self._n_sub_steps = single * int(control_steps)
        try:
            return self.step(action)
        finally:
            self._n_sub_steps = single

    @property
    def episode(self) -> GraspEpisode:
        if self.physics.episode is None:
            raise SimulationError("reset() the environment first")
        return self.physics.episode

    def trace(self) -> ExecutionTrace:
        return self.episode.trace()

    @property
    def score(self) -> EpisodeScore | None:
        """The benchmark's outcome once the episode has ended (None before)."""
        return self._task.score

    def extras(self) -> dict:
        """Ground truth and what the simulator measured: never part of an observation."""
        ep, inst = self.episode, self.setup.truth
        out = {
            "true_mass_kg": inst.mass_kg, "true_friction": inst.friction,
            "true_volume_m3": inst.volume_m3, "ref_force_n": inst.ref_force_n,
            "crush_force_n": inst.crush_force_n, "slip_m": ep.slip_track.slip_m,
            "peak_force_n": ep.peak, "lift_height_m": ep.lift_height,
        }
        if ep.tracker is not None:
            record = ep.tracker.record()
            out.update(peak_indentation_m=record.peak_indentation_m,
                       peak_strain=record.peak_strain)
        score = self.score
        if score is not None:
            out.update(outcome=score.outcome.value, reason=score.reason)
        return out


def hold(scene: Scene, pose: GraspPose, force_n: float, cfg: ExecutionConfig | None = None,
         record: bool = True) -> ExecutionTrace:
    """One episode that holds ``force_n`` from the scene's current (settled) state."""
    setup = EpisodeSetup(scene, scene.state(), pose, label(scene.target.produce), scene.target)
    return run_policy(GraspEnvironment(setup, cfg, record=record), HoldForce(force_n))


def run_policy(env: GraspEnvironment, policy) -> ExecutionTrace:
    """One episode of ``policy`` (observation -> action) from reset to the last step; a
    policy with ``open_loop = True`` is asked once and its action held (`repeat`)."""
    step = env.reset()
    if getattr(policy, "open_loop", False):
        step = env.repeat(policy(step.observation))
    while not step.last():
        step = env.step(policy(step.observation))
    return env.trace()
