from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dfgrasp.errors import ConfigError
from dfgrasp.learned.dataset import (SEED_BASE, build_dataset, dataset_meta, load_dataset,
                                     suite_seeds)
from tests.learned.conftest import TINY


def test_dataset_holds_clouds_labels_and_truth(tiny_data):
    root, data = tiny_data
    assert len(data) == 4
    assert data.primary.shape == data.fused.shape == (4, TINY.points, 3)
    assert sorted(set(data.produce.tolist())) == ["apple", "banana"]
    assert (data.fused_count > data.primary_count).all()  # three views see more than one
    assert (data.volume > 0).all() and (data.mass > 0).all() and (data.occupancy > 0).all()
    # the clouds sit on the table, where the instances were placed
    assert (data.primary[..., 2].min(axis=1) >= data.table_z - 0.005).all()
    assert dataset_meta(root)["spec"]["seeds"] == [1000, 1001]


def test_the_same_spec_builds_the_same_arrays(tiny_data, tmp_path):
    _, first = tiny_data
    spec = dataclasses.replace(TINY, types=("banana",))
    again, _ = build_dataset(tmp_path, spec, progress=False)
    keep = first.produce == "banana"
    for name, value in dataclasses.asdict(again).items():
        np.testing.assert_array_equal(value, getattr(first, name)[keep], err_msg=name)


def test_dataset_seeds_never_meet_the_suites_instance_seeds():
    assert SEED_BASE > max(suite_seeds())
    with pytest.raises(ConfigError, match="benchmark instance seeds"):
        dataclasses.replace(TINY, seeds=(0, 1000)).validate()


def test_a_folder_without_a_dataset_names_the_command(tmp_path):
    with pytest.raises(ConfigError, match="bench dataset volume --out"):
        load_dataset(tmp_path)
