"""The learned grip controller: a few hundred PPO steps (finite losses, the checkpoint round
trip, the same command training the same policy), training seeds only, no truth in what it
observes at training, refusals of missing and incompatible checkpoints, and ``rl-grip``
through the benchmark's runner."""

from __future__ import annotations

import numpy as np
import pytest

from dfgrasp.env.instances import ensure, generated_ref
from dfgrasp.errors import ConfigError
from dfgrasp.learned.grip.controller import FEATURES, GripPolicy, force_of
from dfgrasp.learned.grip.env import GripTrainEnv, training_instances
from dfgrasp.produce.generate import TRAINING_SEED_BASE
from dfgrasp.sim.episode import PHASES
from tests.bench.hermetic import offline_env
from tests.bench.test_leakage import truth_values
from tests.env.test_leakage import leaks

pytest.importorskip("stable_baselines3")
torch = pytest.importorskip("torch")

REBUILD = "rebuild it with `bench train grip`"


def tiny_config(**changes):
    from dfgrasp.learned.grip.train import GripTrainConfig

    return GripTrainConfig(**{**dict(steps=256, workers=1, seeds_per_type=1, produce=("lemon",),
                                     rollout=128, batch_size=64, epochs=2), **changes})


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    """lemon-1000, a training instance, made and measured once."""
    root = tmp_path_factory.mktemp("grip-store")
    ensure([generated_ref("lemon", TRAINING_SEED_BASE, root)], root, progress=False)
    return root


@pytest.fixture(scope="module")
def trained(store, tmp_path_factory):
    from dfgrasp.learned.grip.train import train

    out = tmp_path_factory.mktemp("grip")
    return train(tiny_config(), out / "grip.pt", out / "curve.png", root=store, progress=False)


def test_a_few_hundred_steps_give_finite_losses_and_a_checkpoint_that_round_trips(trained,
                                                                                  store):
    from dfgrasp.learned.grip.checkpoint import load_policy
    from dfgrasp.paths import REPO_ROOT

    m = trained["metrics"]
    assert trained["steps"] >= 256 and m["updates"] >= 2 and m["losses_finite"]
    assert all(np.isfinite(trained["losses"])) and m["episodes"] >= 1
    assert trained["command"] == ("bench train grip --steps 256 --workers 1 --seeds-per-type 1 "
                                  "--produce lemon")
    assert trained["instances"] == {"types": ["lemon"], "seeds": [TRAINING_SEED_BASE],
                                    "count": 1}
    assert {"stable_baselines3", "torch", "mujoco", "gymnasium", "dfgrasp"} <= set(
        trained["versions"])
    assert trained["curve_png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    policy, payload = load_policy(trained["path"])
    saved = torch.load(trained["path"], weights_only=True)["policy"]["state"]
    for name, value in policy.state_dict().items():
        torch.testing.assert_close(value, saved[name], rtol=0, atol=0)
    assert payload["metrics"] == m
    text = repr(payload)  # how it was made, never where: no path of this machine
    assert str(store) not in text and str(REPO_ROOT) not in text and "/tmp" not in text


def test_the_same_command_trains_the_same_policy(trained, store, tmp_path):
    from dfgrasp.learned.grip.train import train

    again = train(tiny_config(), tmp_path / "grip.pt", root=store, progress=False)
    first = torch.load(trained["path"], weights_only=True)["policy"]["state"]
    second = torch.load(again["path"], weights_only=True)["policy"]["state"]
    for name in first:
        torch.testing.assert_close(first[name], second[name], rtol=0, atol=0)
    assert again["losses"] == trained["losses"]


def test_training_refuses_the_suites_instances(store):
    with pytest.raises(ConfigError, match="seed >= 1000 only .*refused: lemon-002"):
        training_instances([generated_ref("lemon", 2, store)])
    with pytest.raises(ConfigError, match="refused: apple-000"):
        GripTrainEnv([generated_ref("lemon", 1000, store), generated_ref("apple", 0, store)],
                     store)


def test_nothing_the_policy_observes_at_training_is_a_true_value(store):
    env = GripTrainEnv(training_instances([generated_ref("lemon", TRAINING_SEED_BASE, store)]),
                       store)
    obs, _ = env.reset(seed=0)
    seen, done, rng = [obs], False, np.random.default_rng(0)
    while not done:
        obs, reward, done, _, info = env.step(rng.uniform(-0.6, 0.0, 1))
        seen.append(obs)
        assert np.isfinite(reward)
    assert info["outcome"] in ("success", "slip", "crush")
    assert all(o.shape == (len(FEATURES),) for o in seen)
    truth = truth_values(env.env.setup.truth)
    assert not leaks([{"features": o} for o in seen], truth)


def _altered(src, dst, change) -> None:
    payload = torch.load(src, weights_only=True)
    change(payload)
    torch.save(payload, dst)


@pytest.mark.parametrize("change, why", [
    (lambda p: p.update(format=2), "is format 2, this code reads format 1"),
    (lambda p: p["input"].update(decision_steps=10), "was made for inputs"),
    (lambda p: p["input"]["features"].pop(), "was made for inputs"),
    (lambda p: p["policy"].update(net=[32, 32]), "does not fit the policy"),
])
def test_an_incompatible_checkpoint_is_refused_with_the_rebuild_command(trained, tmp_path,
                                                                       change, why):
    from dfgrasp.learned.grip.checkpoint import load_policy

    bad = tmp_path / "bad.pt"
    _altered(trained["path"], bad, change)
    with pytest.raises(ConfigError, match=why) as err:
        load_policy(bad)
    assert REBUILD in str(err.value)


def test_a_missing_checkpoint_is_refused_before_any_work(tmp_path, monkeypatch, capsys):
    from dfgrasp.cli import main
    from dfgrasp.learned.grip.checkpoint import ENV

    offline_env(monkeypatch, tmp_path)
    monkeypatch.setenv(ENV, str(tmp_path / "gone.pt"))
    assert main(["run", "--methods", "rl-grip", "--produce", "lemon", "--instances", "1",
                 "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("bench: error: grip controller checkpoint") and REBUILD in err
    assert not (tmp_path / "out").exists() and not (tmp_path / "default-assets").exists()


def test_rl_grip_runs_through_the_benchmark_as_a_method(trained, tmp_path, monkeypatch,
                                                        two_instances):
    from dfgrasp.bench.results import read_rows
    from dfgrasp.bench.runner import run
    from dfgrasp.bench.suite import Suite
    from dfgrasp.learned.grip.checkpoint import ENV
    from dfgrasp.methods import METHODS
    from tests.bench.hermetic import copy_instances

    offline_env(monkeypatch, tmp_path)
    monkeypatch.setenv(ENV, str(trained["path"]))
    assert "rl-grip" in METHODS.names()  # through the dfgrasp.methods entry point
    assets = tmp_path / "assets"
    copy_instances(two_instances, ["apple"], assets)
    suite = Suite(name="grip", produce=("apple",), instances=1, models=("table",),
                  methods=("rl-grip",), force_laws=("coulomb",))
    run(suite, tmp_path / "run", progress=False, asset_root=assets)
    (row,) = read_rows(tmp_path / "run")
    assert row.method == "rl-grip" and row.outcome in ("success", "slip", "crush"), row
    assert force_of(-1.0) <= row.executed_force_n <= force_of(1.0)


def test_the_policy_decides_every_fifth_step_and_holds_its_force_between():
    calls = []

    def act(x):
        calls.append(x)
        return 0.5 - len(calls)

    box = type("Box", (), {"extents_m": (0.05, 0.07, 0.06), "volume_m3": 2.1e-4})()
    policy = GripPolicy(act, box)
    obs = {"pad_force": np.array([0.5, 0.4]), "finger_gap": np.array([0.06]),
           "finger_velocity": np.zeros(2), "slip_speed": np.array([0.0]), "phase": np.int64(3)}
    forces = [float(policy(obs)[0]) for _ in range(11)]
    assert len(calls) == 3  # steps 0, 5 and 10
    assert forces[:5] == [force_of(-0.5)] * 5 and forces[5:10] == [force_of(-1.0)] * 5
    assert calls[1][-1] == pytest.approx(-0.5)  # it sees its own last command
    assert list(calls[0][6:15]) == [0, 0, 0, 1, 0, 0, 0, 0, 0]  # phase 3 (settle), one-hot
    lift = {**obs, "phase": np.int64(PHASES.index("lift"))}
    held = GripPolicy(lambda x: 0.4 if x[-1] < 0 else -0.9, box)  # then tries to loosen
    assert [float(held(lift)[0]) for _ in range(10)] == [force_of(0.4)] * 10  # it may not
