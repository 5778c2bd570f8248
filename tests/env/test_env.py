"""The dm_control environment: specs, the control step, determinism, rewards, bad input."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from absl.testing import absltest
from dm_env import StepType, specs, test_utils

from dfgrasp.env import (LABELS, OBSERVATIONS, PERCEIVED, GraspEnvironment, HoldForce, make,
                         run_policy)
from dfgrasp.errors import ConfigError, SimulationError, UnknownNameError
from dfgrasp.sim.episode import PHASES


@pytest.fixture(scope="module")
def apple(assets):
    return make("apple", root=assets)


def _episode(env, policy):
    """Every TimeStep of one episode."""
    steps = [env.reset()]
    while not steps[-1].last():
        steps.append(env.step(policy(steps[-1].observation)))
    return steps


def test_specs_and_every_observation_within_them(apple):
    action = apple.action_spec()
    assert isinstance(action, specs.BoundedArray) and action.shape == (1,)
    assert action.minimum[0] == 0.0 and action.maximum[0] == 100.0
    spec = apple.observation_spec()
    assert list(spec) == [*OBSERVATIONS, *PERCEIVED]
    assert all(isinstance(s, specs.BoundedArray) for s in spec.values())
    assert apple.control_timestep() == pytest.approx(0.01)
    assert apple.physics.timestep() == pytest.approx(0.002)
    steps = _episode(apple, HoldForce(3.0))
    for step in steps:
        for name, value in step.observation.items():
            spec[name].validate(value)
    assert steps[0].step_type is StepType.FIRST and steps[-1].step_type is StepType.LAST
    phases = [PHASES[int(s.observation["phase"])] for s in steps]
    assert [p for i, p in enumerate(phases) if i == 0 or p != phases[i - 1]] == \
        ["approach", "close", "ramp", "settle", "lift", "hold", "shake", "release"]
    assert LABELS[int(steps[0].observation["label"])] == "apple"
    assert [s.reward for s in steps[1:-1]] == [0.0] * (len(steps) - 2)
    assert steps[-1].reward == 1.0 and steps[-1].discount == 0.0  # held: success
    assert apple.extras()["outcome"] == "success"
    # the trace's series are the control steps', its peak every physics step's
    trace = apple.trace()
    assert len(steps) - 2 <= len(trace.time_s) <= len(steps) - 1  # a last partial step is not
    assert trace.peak_force_n >= trace.pad_force_n.max()


def test_the_control_step_must_be_a_whole_number_of_physics_steps(apple):
    with pytest.raises(SimulationError, match="whole multiple"):
        GraspEnvironment(apple.setup, control_timestep=0.003)
    coarse = GraspEnvironment(apple.setup, control_timestep=0.02)
    steps = _episode(coarse, HoldForce(3.0))
    assert np.diff([s.observation["time"][0] for s in steps[1:-1]]) == pytest.approx(0.02)


def test_seeded_resets_reproduce_episodes_bit_for_bit(apple, assets):
    first = _episode(apple, HoldForce(2.5))
    trace = apple.trace()
    again = _episode(apple, HoldForce(2.5))
    for a, b in zip(first, again, strict=True):
        for name in a.observation:
            np.testing.assert_array_equal(a.observation[name], b.observation[name])
    np.testing.assert_array_equal(trace.object_pos_m, apple.trace().object_pos_m)
    assert trace.peak_force_n == apple.trace().peak_force_n
    same_seed = make("apple", root=assets, seed=0)
    np.testing.assert_array_equal(trace.object_pos_m,
                                  run_policy(same_seed, HoldForce(2.5)).object_pos_m)
    other = make("apple", root=assets, seed=1)  # placed elsewhere
    assert other.setup.pose.position_m != apple.setup.pose.position_m


def _same_trace(a, b) -> None:
    for field in dataclasses.fields(a):
        if field.name != "wall_s":
            x, y = getattr(a, field.name), getattr(b, field.name)
            if isinstance(x, np.ndarray):
                np.testing.assert_array_equal(x, y, err_msg=field.name)
            else:
                assert x == y, field.name


@pytest.mark.parametrize("force", [2.5, 0.05, 60.0])  # held, dropped mid-phase, crushed
def test_repeat_is_the_loop_of_steps_bit_for_bit(apple, force):
    """One call over many control steps samples slip and the series the way one call a
    control step does (vectorised over the steps), and a drop inside a call ends there."""
    stepped = _episode(apple, HoldForce(force))
    trace, extras = apple.trace(), apple.extras()
    start = apple.reset()
    last = apple.repeat([force])
    assert last.last() and start.first()
    _same_trace(trace, apple.trace())
    assert apple.extras() == extras
    assert last.reward == sum(s.reward for s in stepped[1:])
    for name, value in stepped[-1].observation.items():
        np.testing.assert_array_equal(value, last.observation[name])
    # part of the episode repeated, the rest stepped: still the same episode
    apple.reset()
    middle = apple.repeat([force], control_steps=40)
    assert middle.mid() or middle.last()
    while not middle.last():
        middle = apple.step([force])
    _same_trace(trace, apple.trace())
    if force == 0.05:
        assert extras["outcome"] == "slip" and trace.dropped
        assert trace.steps < stepped_steps_without_drop(apple)


def test_a_flex_episode_repeated_is_the_loop_of_steps_bit_for_bit(assets):
    """A flex target's deformation is judged from the rollout's states in batches: one call
    over the whole episode and one call a control step judge the same steps alike."""
    from dfgrasp.types import ExecutionConfig

    short = ExecutionConfig(lift_s=0.3, hold_s=0.2, shake_cycles=1, shake_hz=4.0)
    env = make("strawberry", root=assets, deformable=True, cfg=short)
    _episode(env, HoldForce(0.6))
    trace = env.trace()
    assert trace.contact and trace.deformation.peak_indentation_m > 0
    env.reset()
    assert env.repeat([0.6]).last()
    _same_trace(trace, env.trace())


def stepped_steps_without_drop(env) -> int:
    """Physics steps of an episode that holds on (a drop ends it earlier)."""
    return run_policy(env, HoldForce(2.5)).steps


def test_repeat_refuses_what_is_not_a_number_of_control_steps(apple):
    apple.reset()
    for bad in (0, -3, 2.5, True):
        with pytest.raises(ConfigError, match="control_steps must be a whole number >= 1"):
            apple.repeat([3.0], control_steps=bad)


def test_a_crush_pays_minus_one_and_shaped_rewards_pay_as_it_happens(assets):
    strawberry = make("strawberry", root=assets, reward="shaped")
    steps = _episode(strawberry, HoldForce(60.0))
    assert strawberry.extras()["outcome"] == "crush"
    shaped = [s.reward for s in steps[1:]]
    assert min(shaped[:-1]) < 0  # squeezing past the crush force cost as it happened
    crush = strawberry.setup.truth.crush_force_n
    total_peak = strawberry.trace().peak_force_n / crush
    assert sum(shaped) == pytest.approx(-1.0 - total_peak
                                        - strawberry.trace().slip_m / 0.01, rel=1e-9)


def test_palm_control_hands_the_lift_to_the_policy(assets):
    env = make("lemon", root=assets, palm_control=True)
    assert env.action_spec().shape == (2,)
    lift = PHASES.index("lift")  # 0.1 m over the lift phase's 1.5 s, as the schedule would
    lifted = run_policy(env, lambda obs: np.array([3.0, 0.1 / 1.5 * (obs["phase"] == lift)]))
    assert env.extras()["outcome"] == "success" and lifted.lift_height_m > 0.09
    stay = run_policy(env, lambda obs: np.array([3.0, 0.0]))
    assert abs(stay.lift_height_m) < 0.01 and env.extras()["outcome"] == "slip"


def test_bad_input_gets_errors_that_name_what_is_valid(apple, assets):
    with pytest.raises(UnknownNameError, match="unknown produce type 'appel'; known: .*apple"):
        make("appel", root=assets)
    with pytest.raises(ConfigError, match="instance = -1: must be >= 0"):
        make("apple", instance=-1, root=assets)
    apple.reset()
    for bad in ([150.0], [-1.0], [float("nan")], [1.0, 2.0]):
        with pytest.raises(ConfigError, match="grip_force"):
            apple.step(bad)
    clipping = GraspEnvironment(apple.setup, clip_actions=True)
    clipping.reset()
    clipping.step([500.0])
    assert clipping.episode.command == 100.0
    with pytest.raises(ConfigError, match="unknown reward 'dense'; known: outcome, shaped"):
        GraspEnvironment(apple.setup, reward="dense")


def test_make_refuses_bad_arguments_before_any_work(tmp_path):
    store = tmp_path / "store"
    with pytest.raises(UnknownNameError, match="produce = \"appel\": unknown produce type"):
        make("appel", root=store)
    with pytest.raises(ConfigError, match="colour = \"red\": unknown key; valid keys: produce"):
        make("apple", root=store, colour="red")
    with pytest.raises(ConfigError, match="control timestep 0.003 s must be a whole multiple"):
        make("apple", root=store, control_timestep=0.003)
    assert not store.exists()  # nothing generated, nothing rendered


def test_make_prepares_one_instance_and_logs_each_stage(assets, caplog):
    """A training seed is made alone (not the seeds below it), and the first make of a seed
    says what it prepares."""
    import shutil

    root = assets.parent / "one-instance"
    shutil.copytree(assets, root, dirs_exist_ok=True)
    with caplog.at_level("INFO", logger="dfgrasp"):
        make("lemon", instance=1001, seed=3, root=root, record=False)
    assert sorted(p.name for p in (root / "lemon").iterdir()) == ["lemon-000", "lemon-1001"]
    said = caplog.text
    for stage in ("generating 1 instance(s): lemon-1001", "measuring the F_min of 1 instance(s): "
                  "lemon-1001", "lemon-1001: placing (seed 3), settling and rendering",
                  "lemon-1001: perceiving", "lemon-1001 seed 3 ready in"):
        assert stage in said


@pytest.fixture(scope="class")
def conformance_env(request, assets):
    request.cls.setup_under_test = make("lemon", root=assets, record=False).setup


@pytest.mark.usefixtures("conformance_env")
class TestDmEnvConformance(test_utils.EnvironmentTestMixin, absltest.TestCase):
    """dm_env's own conformance tests: a fresh environment's step starts an episode (its
    action ignored), a step after the last one starts the next."""

    def make_object_under_test(self):
        return GraspEnvironment(self.setup_under_test)

    def make_action_sequence(self):
        for _ in range(700):  # past the end of an episode (~630 control steps) and on
            yield np.array([3.0])


def test_step_without_reset_starts_an_episode_and_ignores_its_action(apple):
    fresh = GraspEnvironment(apple.setup)
    first = fresh.step([150.0])  # out of bounds, but ignored: it only starts the episode
    assert first.first() and first.reward is None
    ended = _episode(apple, HoldForce(3.0))[-1]
    assert ended.last()
    again = apple.step([150.0])
    assert again.first() and apple.episode.step_count == 0
