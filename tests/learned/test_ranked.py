"""The ranked planner: its candidates, its dataset, its training, its checkpoint and its plug."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dfgrasp.errors import ConfigError
from dfgrasp.learned import ranked_candidates as rc
from dfgrasp.learned import ranked_net as rn
from dfgrasp.learned.ranked_data import (DATA_FILE, META_FILE, RANKED_DATASET_VERSION,
                                         RankedDatasetSpec, build_ranked_dataset, perceived_input)
from dfgrasp.perception.grasp import GRASP_PLANNERS, plan_grasp


@pytest.fixture(scope="module")
def apple_input(two_instances):
    """What perception gives a grasp planner of the seed-0 apple alone on the table."""
    from dfgrasp.produce.catalog import catalog, label
    from dfgrasp.sim.camera import Cameras
    from dfgrasp.sim.observe import observe
    from dfgrasp.sim.scene import Placement, Scene

    scene = Scene("tabletop", [Placement(two_instances["apple"], (0.0, 0.0), 0.0)])
    scene.settle()
    with Cameras(scene, 640, 480) as cams:
        obs = observe(scene, cams, tuple(label(n) for n in catalog()))
    return scene, perceived_input(obs)


def test_candidate_0_is_the_geometric_planners_pinch_and_all_fit_the_gripper(apple_input):
    _, g = apple_input
    pinches, images, scalars = rc.describe(g)
    geo = plan_grasp(g.points_m, g.table_z_m, g.gripper, g.frame, g.clearance_m)
    assert pinches[0].geometric and pinches[0].pose == geo.pose
    assert not any(c.geometric for c in pinches[1:])
    assert len(pinches) > 30  # the grid: heights x centres x yaws, less the infeasible
    assert all(c.pose.opening_m <= g.gripper.max_opening_m for c in pinches)
    assert len({(c.pose.position_m, c.pose.yaw_rad) for c in pinches}) == len(pinches)
    assert images.shape == (len(pinches), 2, rc.GRID_PX, rc.GRID_PX)
    assert scalars.shape == (len(pinches), len(rc.SCALARS)) and np.isfinite(scalars).all()
    assert images[:, 1].sum(axis=(1, 2)).min() > 0  # every image shows the cloud
    assert scalars[0, rc.SCALARS.index("geometric")] == 1 and scalars[1:, 10].sum() == 0


def test_a_candidates_features_are_its_own_whatever_the_others(apple_input):
    _, g = apple_input
    f = rc.cloud_frame(g)
    pinches = rc.sample_candidates(g, f)
    all_images, all_scalars = rc.features(g, f, pinches)
    one_image, one_scalars = rc.features(g, f, pinches[5:6])
    np.testing.assert_array_equal(all_images[5], one_image[0])
    np.testing.assert_array_equal(all_scalars[5], one_scalars[0])


def test_mirroring_twice_is_the_identity_and_once_flips_the_signed_numbers():
    rng = np.random.default_rng(0)
    image = rng.normal(size=(3, 2, rc.GRID_PX, rc.GRID_PX)).astype(np.float32)
    scalars = rng.normal(size=(3, len(rc.SCALARS))).astype(np.float32)
    along, across = np.array([True, False, True]), np.array([False, True, True])
    once = rn.mirrored(image, scalars, along, across)
    twice = rn.mirrored(*once, along, across)
    np.testing.assert_array_equal(twice[0], image)
    np.testing.assert_array_equal(twice[1], scalars)
    np.testing.assert_array_equal(once[0][0], image[0][..., ::-1])
    np.testing.assert_array_equal(once[0][2], image[2][..., ::-1, ::-1])
    a, s = rc.SCALARS.index("along"), rc.SCALARS.index("sin2yaw")
    assert once[1][0, a] == -scalars[0, a] and once[1][2, s] == scalars[2, s]  # two flips


@pytest.fixture(scope="module")
def tiny_ranked(tmp_path_factory):
    root = tmp_path_factory.mktemp("ranked-data")
    spec = RankedDatasetSpec(types=("apple",), seeds=(1000,), scenes=("tabletop",), candidates=3)
    data, failures = build_ranked_dataset(root, spec, progress=False)
    assert not failures
    return root, data


def test_the_dataset_labels_the_geometric_pinch_and_others_by_their_episodes(tiny_ranked):
    root, data = tiny_ranked
    assert len(data["label"]) == 3 and list(data["geometric"]) == [True, False, False]
    assert set(data["outcome"]) <= {"no_grasp", "slip", "crush", "success"}
    assert (data["label"] == (data["outcome"] == "success")).all()
    assert list(data["owner"]) == [0, 0, 0] and list(data["produce"]) == ["apple"]
    meta = json.loads((root / META_FILE).read_text())
    assert meta["candidates"] == 3 and meta["pool"] > 3
    again, _ = build_ranked_dataset(root, RankedDatasetSpec(
        types=("apple",), seeds=(1000,), scenes=("tabletop",), candidates=3), progress=False)
    np.testing.assert_array_equal(again["image"], data["image"])  # kept parts, the same rows


def _synthetic(folder, seeds=(1000, 1001), per_seed=12, candidates=4):
    """A ranked dataset written by hand: random features, label = the first scalar's sign."""
    rng = np.random.default_rng(3)
    n = len(seeds) * per_seed
    scalars = rng.normal(size=(n * candidates, len(rc.SCALARS))).astype(np.float32)
    geometric = np.tile(np.arange(candidates) == 0, n)
    scalars[:, rc.SCALARS.index("geometric")] = geometric
    arrays = dict(image=rng.random((n * candidates, 2, rc.GRID_PX, rc.GRID_PX)).astype(np.float16),
                  scalars=scalars, label=scalars[:, 0] > 0,
                  outcome=np.where(scalars[:, 0] > 0, "success", "slip"),
                  pose=np.zeros((n * candidates, 6)), owner=np.repeat(np.arange(n), candidates),
                  geometric=geometric, produce=np.full(n, "apple"),
                  category=np.full(n, "round-fruits"), seed=np.repeat(seeds, per_seed),
                  scene=np.full(n, "tabletop"), placement=np.zeros(n, int))
    folder.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(folder / DATA_FILE, **arrays)
    (folder / META_FILE).write_text(json.dumps({"version": RANKED_DATASET_VERSION}))
    return folder


def test_training_is_finite_reproducible_and_round_trips(tmp_path):
    import torch

    data = _synthetic(tmp_path / "data")
    text = rn.train_ranked_command(data, tmp_path / "a.pt", epochs=3, progress=lambda _: None)
    rn.train_ranked_command(data, tmp_path / "b.pt", epochs=3, progress=lambda _: None)
    assert "Each seed of [1000, 1001] scored by the network trained on the others" in text
    assert "checkpoint:" in text
    a, pa = rn.load(tmp_path / "a.pt")
    b, _ = rn.load(tmp_path / "b.pt")
    for (name, x), (_, y) in zip(a.state_dict().items(), b.state_dict().items()):
        assert torch.equal(x, y), name  # the same command, the same weights
    assert all(np.isfinite(pa["losses"])) and len(pa["losses"]) == 3
    assert pa["margin"] in rn.RankedTrainConfig().margins
    assert pa["data"]["train_seeds"] == [1000, 1001] and len(pa["metrics"]["validation"]) == 24
    assert pa["command"].startswith("bench train ranked --data ") and "--epochs 3" in pa["command"]
    x = torch.zeros(2, 2, rc.GRID_PX, rc.GRID_PX)
    s = torch.ones(2, len(rc.SCALARS))
    cfg = rn.RankedTrainConfig(**{**pa["config"], "channels": tuple(pa["config"]["channels"]),
                                  "margins": tuple(pa["config"]["margins"])})
    fresh = rn.build_ranker(cfg)
    fresh.load_state_dict(torch.load(tmp_path / "a.pt", weights_only=True)["state"])
    with torch.no_grad():
        assert torch.equal(fresh.eval()(x, s), a(x, s))


def test_the_ranker_picks_the_geometric_pinch_within_the_margin():
    geometric = np.array([True, False, False])
    assert rn.choose(np.array([0.5, 0.58, 0.2]), geometric, 0.1) == 0
    assert rn.choose(np.array([0.5, 0.7, 0.2]), geometric, 0.1) == 1
    assert rn.choose(np.array([0.5, 0.7, 0.9]), np.zeros(3, bool), 0.3) == 2  # none geometric


def test_a_missing_or_foreign_checkpoint_names_the_commands_that_rebuild_it(tmp_path):
    import torch

    with pytest.raises(ConfigError, match="bench dataset ranked .*bench train ranked"):
        rn.load(tmp_path / "none.pt")
    torch.save({"format": 99}, tmp_path / "old.pt")
    with pytest.raises(ConfigError, match="format 99.*bench train ranked"):
        rn.load(tmp_path / "old.pt")
    torch.save({"format": rn.CHECKPOINT_FORMAT, "input": {"grid_px": 16}}, tmp_path / "other.pt")
    with pytest.raises(ConfigError, match="made for inputs"):
        rn.load(tmp_path / "other.pt")


def test_the_planner_plugs_into_the_registry_and_is_listed():
    from dfgrasp.bench.listing import LISTINGS
    from dfgrasp.learned.checkpoints import deciding_files

    assert "ranked" in GRASP_PLANNERS and "learned" in GRASP_PLANNERS
    assert "ranked" in LISTINGS["grasp-planners"]().split("\n")
    assert deciding_files()["ranked"] == rn.checkpoint_path()


def test_the_shipped_ranker_plans_on_the_apple(apple_input):
    scene, g = apple_input
    out = GRASP_PLANNERS.get("ranked")(g)
    assert out.pose is not None, out.reason
    com = scene.data.xipos[scene.target_body]
    assert np.linalg.norm(np.asarray(out.pose.position_m[:2]) - com[:2]) < 0.03
    assert out.pose.opening_m <= g.gripper.max_opening_m and out.rect is not None
    payload = rn.load()[1]
    assert payload["command"].startswith("bench train ranked --data data/")
    assert not payload["data"]["dir"].startswith("/")  # relative paths only


def test_bench_run_refuses_a_missing_ranked_checkpoint_before_any_work(tmp_path, monkeypatch,
                                                                       capsys):
    from dfgrasp.cli import main
    from tests.bench.hermetic import offline_env

    offline_env(monkeypatch, tmp_path)
    monkeypatch.setenv(rn.ENV, str(tmp_path / "none.pt"))
    code = main(["run", "--grasp-planner", "ranked", "--produce", "apple", "--instances", "1",
                 "--methods", "oracle", "--out", str(tmp_path / "runs")])
    err = capsys.readouterr().err
    assert code != 0 and "does not exist" in err and "bench train ranked" in err
    assert not (tmp_path / "runs").exists() and not (tmp_path / "default-assets").exists()
