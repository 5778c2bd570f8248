from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dfgrasp.errors import ConfigError
from dfgrasp.bench.suite import load_suite, suite_names
from dfgrasp.learned.dataset import build_dataset, build_profile, dataset_meta, load_dataset
from dfgrasp.produce.generate import TRAINING_SEED_BASE
from tests.learned.conftest import TINY


def test_dataset_holds_clouds_labels_and_truth(tiny_data):
    root, data = tiny_data
    assert len(data) == 8
    assert data.primary.shape == data.fused.shape == (8, TINY.points, 3)
    assert sorted(set(data.placement.tolist())) == [0, 1]
    assert sorted(set(data.produce.tolist())) == ["apple", "banana"]
    assert (data.fused_count > data.primary_count).all()  # three views see more than one
    assert (data.volume > 0).all() and (data.mass > 0).all() and (data.occupancy > 0).all()
    # the clouds sit on the table, where the instances were placed
    assert (data.primary[..., 2].min(axis=1) >= data.table_z - 0.005).all()
    meta = dataset_meta(root)
    assert meta["spec"]["seeds"] == [1000, 1001]
    # the build says where its time went
    assert {"generate", "compile", "settle", "render + depth noise", "perceive"} == set(meta["stage_s"])
    assert all(v > 0 for v in meta["stage_s"].values()) and meta["wall_s"] > 0
    assert build_profile(meta).startswith("8 observations in ")
    assert meta["instances"] == 4 and meta["kept_instances"] == 0


def test_placements_reuse_one_scene_and_start_as_a_fresh_scene_would(two_instances):
    """The builder compiles a scene once per instance and drops the item at each placement's
    pose; the settled state is that of a scene built for the placement, to float rounding
    (4e-14 when measured: the two models differ in the body's compiled start pose only)."""
    from dfgrasp.learned.dataset import _replace_target
    from dfgrasp.sim.placement import place
    from dfgrasp.sim.scene import Scene

    banana = two_instances["banana"]
    placements = [place("tabletop", banana, [], np.random.default_rng(k)) for k in range(3)]
    reused = Scene("tabletop", placements[0])
    reused.settle()  # placement 0 has been run before the others are dropped
    for placement in placements[1:]:
        fresh = Scene("tabletop", placement)
        fresh.settle()
        _replace_target(reused, placement[0])
        reused.settle()
        np.testing.assert_allclose(reused.state(), fresh.state(), rtol=0, atol=1e-9)


def test_the_same_spec_builds_the_same_arrays(tiny_data, tmp_path):
    _, first = tiny_data
    spec = dataclasses.replace(TINY, types=("banana",))
    again, _ = build_dataset(tmp_path, spec, progress=False)
    keep = first.produce == "banana"
    for name, value in dataclasses.asdict(again).items():
        np.testing.assert_array_equal(value, getattr(first, name)[keep], err_msg=name)
    # built again in the same folder, every instance comes from DIR/parts, and the profile says so
    build_dataset(tmp_path, spec, progress=False)
    meta = dataset_meta(tmp_path)
    assert meta["kept_instances"] == meta["instances"] == 2
    assert "2 of 2 instances kept from an earlier build" in build_profile(meta)


def test_dataset_seeds_never_meet_the_suites_instance_seeds():
    assert all(load_suite(name).instances <= TRAINING_SEED_BASE for name in suite_names())
    for seeds in [(0, 1000), (999,)]:  # any seed a suite could run (instances up to 1000)
        with pytest.raises(ConfigError, match="benchmark instance seeds"):
            dataclasses.replace(TINY, seeds=seeds)


def test_a_folder_without_a_dataset_names_the_command(tmp_path):
    with pytest.raises(ConfigError, match="bench dataset volume --out"):
        load_dataset(tmp_path)


def test_the_dataset_builders_refuse_an_imported_scan_before_any_work(tmp_path):
    """Training never sees a real scan: a builder whose instance folder holds an imported
    instance stops before generating or observing anything, naming it."""
    import shutil

    import trimesh

    from dfgrasp.learned.grasp_data import GraspDatasetSpec, build_grasp_dataset
    from dfgrasp.learned.ranked_data import RankedDatasetSpec, build_ranked_dataset
    from dfgrasp.produce.importer import import_mesh
    from dfgrasp.produce.store import list_instances

    mesh = tmp_path / "apple.ply"
    trimesh.creation.icosphere(subdivisions=3, radius=0.038).export(mesh)
    scan = import_mesh(mesh, "apple", name="my-apple", root=tmp_path / "store")
    grasp = GraspDatasetSpec(types=("apple",), seeds=(1000,), scenes=("tabletop",), candidates=2)
    ranked = RankedDatasetSpec(types=("apple",), seeds=(1000,), scenes=("tabletop",), candidates=2)
    for build, spec in ((build_dataset, TINY), (build_grasp_dataset, grasp),
                        (build_ranked_dataset, ranked)):
        out = tmp_path / build.__name__
        shutil.copytree(scan.directory, out / "instances" / "apple" / "my-apple")
        with pytest.raises(ConfigError, match="instances holds imported instance.s. my-apple: "
                                              "scans are evaluation data only"):
            build(out, spec, progress=False)
        assert [d.name for d in list_instances(out / "instances")] == ["my-apple"]
        assert sorted(p.name for p in out.iterdir()) == ["instances"]  # nothing built
