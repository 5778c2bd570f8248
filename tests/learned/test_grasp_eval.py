"""A tiny grasp dataset end to end: episode labels, Cornell files, the held-out replay."""

from __future__ import annotations

import pytest

from dfgrasp.learned.grasp_data import GraspDatasetSpec, build_grasp_dataset
from dfgrasp.learned.grasp_eval import evaluate_planners, planner_table


@pytest.fixture(scope="module")
def tiny_grasps(tmp_path_factory):
    root = tmp_path_factory.mktemp("grasp-data")
    spec = GraspDatasetSpec(types=("apple",), seeds=(1000,), scenes=("tabletop",), candidates=4)
    data, failures = build_grasp_dataset(root, spec, progress=False)
    assert not failures
    return root, data


def test_labels_are_episode_outcomes_with_cornell_files(tiny_grasps):
    root, data = tiny_grasps
    assert len(data) == 1 and len(data.labels) == len(data.outcomes) == len(data.cheap_labels)
    assert set(data.outcomes) <= {"no_grasp", "slip", "crush", "success"}
    assert (data.labels == (data.outcomes == "success")).all()
    pos = (root / "cornell" / "pcd0000cpos.txt").read_text().split("\n")
    neg = (root / "cornell" / "pcd0000cneg.txt").read_text().split("\n")
    assert len([x for x in pos + neg if x]) == 4 * len(data.labels)  # four corners each


def test_the_replayed_observation_is_the_stored_one_and_both_planners_are_scored(tiny_grasps):
    root, data = tiny_grasps
    rows = evaluate_planners(root, [1000], planners=("geometric",), progress=False)
    (row,) = rows  # the replay raises when its depth differs from the stored crop
    assert row["planner"] == "geometric" and row["scene"] == "tabletop"
    assert row["outcome"] in {"no_grasp", "slip", "crush", "success"}
    assert row["positives"] == int(data.labels.sum())
    table = planner_table(rows, "tabletop")
    assert "| round-fruits | 1 |" in table and "| all | 1 |" in table


def test_planner_table_rates():
    rows = [dict(planner=p, category="berries", scene="clutter", outcome=o, positives=1,
                 rect_correct=c)
            for p, o, c in (("geometric", "success", False), ("geometric", "slip", False),
                            ("learned", "success", True), ("learned", "success", False))]
    table = planner_table(rows, "clutter")
    assert "| berries | 2 | 0.00 / 0.00 | 0.50 / 0.00 | 0.00 / 0.00 | 0.50 / 1.00 | 0 / 50 |" in table


def _copy(src, dst):
    import shutil

    shutil.copytree(src, dst)
    return dst


def test_a_build_adds_missing_seeds_to_the_dataset_in_out(tiny_grasps, tmp_path):
    """Extending seed 1000's dataset by seed 1001 keeps seed 1000's rows as they were and adds
    seed 1001's as a build of that seed alone makes them; another spec there is refused."""
    import numpy as np

    from dfgrasp.errors import ConfigError

    root, data = tiny_grasps
    spec = GraspDatasetSpec(types=("apple",), seeds=(1000, 1001), scenes=("tabletop",),
                            candidates=4)
    grown, _ = build_grasp_dataset(_copy(root, tmp_path / "grown"), spec, progress=False)
    alone_dir = tmp_path / "alone"
    _copy(root / "instances", alone_dir / "instances")  # seed 1000's instance, not its rows
    alone, _ = build_grasp_dataset(alone_dir, GraspDatasetSpec(
        types=("apple",), seeds=(1001,), scenes=("tabletop",), candidates=4), progress=False)
    assert list(grown.seed) == [1000, 1001]
    old = grown.owner == 0
    assert np.array_equal(grown.depth[0], data.depth[0]) and np.array_equal(grown.rects[old], data.rects)
    assert np.array_equal(grown.depth[1], alone.depth[0])
    assert np.array_equal(grown.rects[~old], alone.rects) and np.array_equal(grown.labels[~old], alone.labels)
    assert (tmp_path / "grown" / "cornell" / "pcd0001cpos.txt").exists()
    with pytest.raises(ConfigError, match="another grasp dataset"):
        build_grasp_dataset(tmp_path / "grown", GraspDatasetSpec(
            types=("apple",), seeds=(1000, 1001), scenes=("tabletop",), candidates=8),
            progress=False)


def test_a_version_2_dataset_is_refused_and_upgraded_by_replay(tiny_grasps, tmp_path):
    import json

    import numpy as np

    from dfgrasp.errors import ConfigError
    from dfgrasp.learned.grasp_data import (DATA_FILE, META_FILE, VIEW_FIELDS, load_grasp_dataset,
                                            upgrade_grasp_dataset)

    root, data = tiny_grasps
    old = _copy(root, tmp_path / "v2")
    with np.load(old / DATA_FILE) as f:
        arrays = {k: f[k] for k in f.files if k not in VIEW_FIELDS}
    np.savez_compressed(old / DATA_FILE, **arrays)
    meta = json.loads((old / META_FILE).read_text())
    (old / META_FILE).write_text(json.dumps({**meta, "version": 2}))
    with pytest.raises(ConfigError, match="--upgrade"):
        load_grasp_dataset(old)
    upgrade_grasp_dataset(old, progress=False)
    up = load_grasp_dataset(old)
    for key in VIEW_FIELDS:
        assert np.array_equal(getattr(up, key), getattr(data, key)), key


@pytest.fixture(scope="module")
def grape_grasps(tmp_path_factory):
    """A berry's crop: most of its pinches hold."""
    root = tmp_path_factory.mktemp("grape-grasps")
    spec = GraspDatasetSpec(types=("grape",), seeds=(1000,), scenes=("tabletop",), candidates=4)
    return root, build_grasp_dataset(root, spec, progress=False)[0]


def test_the_simulators_positives_through_the_pose_conversion(grape_grasps):
    """The conversion check: every positive of the crop becomes a pose near its labelled pinch
    and runs its episode (the network plays no part)."""
    from dfgrasp.learned.grasp_eval import convert_positives

    root, data = grape_grasps
    rows = convert_positives(root, [1000], progress=False)
    assert len(rows) == int(data.labels.sum()) > 0
    assert {r["outcome"] for r in rows} <= {"no_grasp", "slip", "crush", "success"}
    assert all(r["offset_mm"] < 5 and r["yaw_deg"] < 2 for r in rows), rows


def test_leave_one_category_out_runs_each_category_with_its_split(grape_grasps, tmp_path):
    """A split checkpoint whose network outputs zeros: the berry is planned with it (best
    quality 0.00, a no_grasp saying so), not with the packaged network."""
    import torch

    from dfgrasp.errors import DfgraspError
    from dfgrasp.learned import grasp_net as gn
    from dfgrasp.learned.grasp_eval import evaluate_loco

    root, _ = grape_grasps
    with pytest.raises(DfgraspError, match="no split checkpoint"):
        evaluate_loco(root, tmp_path, progress=False)
    cfg = gn.GraspTrainConfig()
    model = gn.build_ggcnn(cfg)
    with torch.no_grad():
        for w in model.parameters():
            w.zero_()
    gn.save(tmp_path / "berries.pt", model, cfg, {"left_out": "berries"})
    (row,) = evaluate_loco(root, tmp_path, progress=False)
    assert (row["planner"], row["category"], row["outcome"]) == ("learned", "berries", "no_grasp")
    assert "quality on the target is 0.00, below 0.1" in row["reason"], row


def test_loco_needs_an_out_beside_which_its_splits_go(tiny_grasps):
    from dfgrasp.errors import ConfigError
    from dfgrasp.learned.grasp_net import train_grasp_command

    with pytest.raises(ConfigError, match="--loco writes its eight split checkpoints"):
        train_grasp_command(tiny_grasps[0], loco=True)


def _grasp_eval_script(monkeypatch, *argv: str) -> None:
    """``benchmarks/grasp_eval.py`` run in this process with ``argv``."""
    import runpy
    import sys

    from dfgrasp.paths import benchmarks_dir

    monkeypatch.setattr(sys, "argv", ["grasp_eval.py", *argv])
    runpy.run_path(str(benchmarks_dir() / "grasp_eval.py"), run_name="__main__")


def test_the_imported_mode_runs_both_planners_over_the_imported_instances(
        tmp_path, monkeypatch, capsys):
    """``grasp_eval.py --imported``: every imported instance of the store goes through the
    benchmark with each planner, the learned ones included, reported per category and per
    instance; without an imported instance it says how to import one."""
    import json

    import trimesh

    from dfgrasp.bench.assets import import_scan
    from dfgrasp.bench.results import read_rows
    from tests.bench.hermetic import offline_env

    offline_env(monkeypatch, tmp_path)
    with pytest.raises(SystemExit, match="no imported instance in .*bench assets import"):
        _grasp_eval_script(monkeypatch, "--imported", "--out", str(tmp_path / "none"))
    mesh = tmp_path / "plum.ply"
    trimesh.creation.icosphere(subdivisions=4, radius=3.3).export(mesh)  # centimetres
    import_scan(mesh, "nectarine", mass_g=130, name="my-plum", root=tmp_path / "default-assets")
    _grasp_eval_script(monkeypatch, "--imported", "--scenes", "tabletop", "--out",
                       str(tmp_path / "runs"))
    out = capsys.readouterr().out
    assert "tabletop: oracle force, rates per instance (geometric / learned / ranked)" in out
    assert "| my-plum | 1 |" in out and "| round-fruits | 1 |" in out
    for planner in ("geometric", "learned", "ranked"):
        run_dir = tmp_path / "runs" / f"{planner}-tabletop"
        (row,) = read_rows(run_dir)
        assert (row.instance, row.source, row.method) == ("my-plum", "imported", "oracle")
        suite = json.loads((run_dir / "run.json").read_text())["suite"]
        assert suite["perception"]["grasp_planner"] == planner
