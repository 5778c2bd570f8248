from __future__ import annotations

import numpy as np
import pytest
import torch

from dfgrasp.errors import ConfigError
from dfgrasp.learned import train, volume_model
from dfgrasp.learned.checkpoint import load_checkpoint
from dfgrasp.learned.features import (HAND_FEATURES, LENGTH_POWER, centred, hand_features,
                                      model_view, shape_features)


def ellipsoid_clouds(count: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Surface points of upright ellipsoids of random size on the table, and their volumes."""
    axes = rng.uniform(0.01, 0.06, size=(count, 3))
    d = rng.normal(size=(count, 400, 3))
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    pts = d * axes[:, None, :]
    pts[..., 2] += axes[:, None, 2]  # resting on z = 0
    return pts, 4 / 3 * np.pi * axes.prod(axis=1)


def features_of(clouds: np.ndarray) -> np.ndarray:
    """The shape features the PointNet's head sees, of clouds resting on z = 0."""
    return shape_features(centred(clouds, np.zeros(len(clouds))),
                          np.stack([hand_features(c, 0.0) for c in clouds]))


def test_the_shape_features_are_the_hand_features_without_the_size():
    """Scaled by 2 about its footprint, a cloud's hand features grow by log 2 (its hull volume
    by 3 log 2); the head's shape features do not change."""
    clouds, _ = ellipsoid_clouds(3, np.random.default_rng(4))
    for cloud in clouds:
        small, big = model_view(cloud, 0.0), model_view(2 * cloud, 0.0)
        assert np.allclose(big[1] - small[1], LENGTH_POWER * np.log(2), atol=1e-5)
        assert np.allclose(shape_features(*big), shape_features(*small), atol=1e-5)


def test_a_few_epochs_lower_the_loss():
    clouds, volume = ellipsoid_clouds(48, np.random.default_rng(0))
    cfg = train.TrainConfig(batch_size=16, lr=1e-2)
    volume_model.deterministic(cfg.threads)
    *_, losses = train.fit_pointnet(centred(clouds, np.zeros(48)), features_of(clouds),
                                    train.log_volume(volume), cfg, epochs=10, seed=0)
    assert losses[-1] < 0.8 * losses[0], losses  # 0.775 to 0.547 when measured


@pytest.mark.parametrize("jitter_dm", [0.0, 0.005])
def test_training_twice_gives_the_same_weights(jitter_dm):
    """The augmentation (point subsets, yaw, jitter) is drawn from the seeded generator."""
    clouds, volume = ellipsoid_clouds(32, np.random.default_rng(1))
    x, f, y = centred(clouds, np.zeros(32)), features_of(clouds), train.log_volume(volume)
    cfg = train.TrainConfig(batch_size=16, jitter_dm=jitter_dm)
    volume_model.deterministic(cfg.threads)
    a = train.fit_pointnet(x, f, y, cfg, epochs=2, seed=3)[0].state_dict()
    b = train.fit_pointnet(x, f, y, cfg, epochs=2, seed=3)[0].state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    other = train.fit_pointnet(x, f, y, cfg, epochs=2, seed=4)[0].state_dict()
    assert not all(torch.equal(a[k], other[k]) for k in a)  # the seed does reach the draws


def test_the_head_sees_the_standardised_hand_features_beside_the_pooled_feature():
    clouds, volume = ellipsoid_clouds(24, np.random.default_rng(5))
    x, f, y = centred(clouds, np.zeros(24)), features_of(clouds), train.log_volume(volume)
    cfg = train.TrainConfig(batch_size=8)
    volume_model.deterministic(cfg.threads)
    model, target, scale, _ = train.fit_pointnet(x, f, y, cfg, epochs=1, seed=0)
    assert model.head_features == len(HAND_FEATURES) and scale is not None
    seen = []
    model.head.register_forward_hook(lambda _m, inp, _o: seen.append(inp[0]))
    volume_model.predict(model, target, x[:, :256], f, scale)
    head_in = seen[0]
    assert head_in.shape == (24, cfg.widths[-1] + 1 + len(HAND_FEATURES))
    assert torch.allclose(head_in[:, -len(HAND_FEATURES):], torch.from_numpy(scale.apply(f)))
    with pytest.raises(ValueError, match="takes 8 hand features, got None"):
        model(torch.from_numpy(x))
    plain, _, none, _ = train.fit_pointnet(x, f, y, train.TrainConfig(batch_size=8,
                                           head_features=False), epochs=1, seed=0)
    assert none is None and plain.head_features == 0


def test_checkpoint_round_trip_keeps_config_seeds_metrics_and_predictions(tiny_data,
                                                                         tiny_checkpoint):
    root, data = tiny_data
    path, text = tiny_checkpoint
    assert "Held-out seeds [1001]" in text
    loaded = load_checkpoint(path)
    p = loaded.payload
    assert p["config"]["epochs"] == 2 and p["config"]["seed"] == 0 and p["config"]["head_features"]
    assert p["data"]["train_seeds"] == [1000] and p["data"]["test_seeds"] == [1001]
    assert p["data"]["spec"]["types"] == ["apple", "banana"]
    assert p["command"] == f"bench train volume --data {root} --seed 0 --epochs 2"
    held = {(r["group"], r["estimator"]): r for r in p["metrics"]["held_out"]}
    assert held["all", "learned"]["n"] == 4 and np.isfinite(held["all", "learned"]["mape_pct"])
    # the loaded models predict what the metrics were computed from
    inputs = train.model_inputs(data)
    keep = data.seed == 1001
    entry = p["models"]["learned"]
    target = volume_model.Standard.from_state(entry["target"])
    volumes = volume_model.predict(loaded.models["learned"], target, inputs.primary_eval[keep],
                            inputs.primary_head[keep], volume_model.Standard.from_state(entry["features"]))
    ape = 100 * np.abs(volumes / data.volume[keep] - 1)
    assert held["all", "learned"]["mape_pct"] == pytest.approx(ape.mean())


def test_training_needs_two_seeds_per_type():
    with pytest.raises(ConfigError, match="two seeds"):
        train.held_out_seeds([1000], 0.25)
    assert train.held_out_seeds(list(range(1000, 1010)), 0.25) == [1008, 1009]


def test_retraining_reproduces_the_checkpoint_metrics(tiny_data, tiny_checkpoint, tmp_path):
    """The small-data form of the packaged checkpoint's claim (the full-size retrain is
    benchmarks/learned_volume.py): the same data, seed and epochs give the same metrics."""
    root, _ = tiny_data
    again = tmp_path / "again.pt"
    train.train_command(root, again, epochs=2, progress=lambda _: None)
    first, second = load_checkpoint(tiny_checkpoint[0]).payload, load_checkpoint(again).payload
    assert second["metrics"] == first["metrics"]
    assert second["config"] == first["config"] and second["config"]["normalise"]


def test_the_normalised_pointnet_sees_the_shape_apart_from_the_size():
    """Scaled by 2 about its footprint, a cloud reaches the per-point MLP unchanged, and the
    head's side input (log scale) grows by log 2: the size comes from the scale alone."""
    from dfgrasp.learned.models import PointNet

    torch.manual_seed(0)
    model = PointNet(normalise=True).eval()
    seen = {"points": [], "head": []}
    model.point_mlp.register_forward_hook(lambda _m, inp, _o: seen["points"].append(inp[0]))
    model.head.register_forward_hook(lambda _m, inp, _o: seen["head"].append(inp[0][:, -1]))
    clouds, _ = ellipsoid_clouds(4, np.random.default_rng(2))
    x = torch.from_numpy(centred(clouds, np.zeros(4)))
    with torch.no_grad():
        small, big = model(x), model(2 * x)
    assert torch.allclose(seen["points"][0], seen["points"][1], atol=1e-6)
    assert torch.allclose(seen["head"][1] - seen["head"][0], torch.full((4,), float(np.log(2))),
                          atol=1e-5)
    assert (big > small).all()  # untrained, the 3 log 2 term already makes the larger one larger
