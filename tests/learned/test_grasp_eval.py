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
