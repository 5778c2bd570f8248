"""A tiny volume dataset (two types, two seeds, two placements each), built once per session."""

from __future__ import annotations

import pytest

from dfgrasp.learned.dataset import DatasetSpec

TINY = DatasetSpec(types=("apple", "banana"), seeds=(1000, 1001), placements=2)


@pytest.fixture(scope="session")
def tiny_data(tmp_path_factory):
    from dfgrasp.learned.dataset import build_dataset

    root = tmp_path_factory.mktemp("volume-data")
    data, failures = build_dataset(root, TINY, progress=False)
    assert not failures
    return root, data


@pytest.fixture(scope="session")
def tiny_checkpoint(tiny_data, tmp_path_factory):
    """A checkpoint trained for two epochs on the tiny dataset, and the report it printed."""
    from dfgrasp.learned.train import train_command

    root, _ = tiny_data
    path = tmp_path_factory.mktemp("checkpoint") / "volume.pt"
    text = train_command(root, path, epochs=2, progress=lambda _: None)
    return path, text


@pytest.fixture(scope="session")
def two_instances(tmp_path_factory):
    """Seed-0 apple and banana (the session-wide set of all 26 types costs minutes more)."""
    from dfgrasp.produce.generate import generate_set

    root = tmp_path_factory.mktemp("produce-two")
    return {i.produce: i for i in generate_set(["apple", "banana"], [0], root, progress=False)}
