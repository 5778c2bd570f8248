"""Damaged dataset files given to `bench train`: one `bench: error:` line naming the file and
what was expected, never a traceback (issue 22)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dfgrasp.cli import main
from dfgrasp.learned.dataset import DATASET_VERSION, DatasetSpec, _observe_instance, _part_path
from dfgrasp.learned.grasp_data import GRASP_DATASET_VERSION


def _train(capsys, what: str, data) -> tuple[int, str]:
    code = main(["train", what, "--data", str(data), "--epochs", "1"])
    return code, capsys.readouterr().err


def test_a_dataset_json_holding_a_list_is_named(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "dataset.json").write_text("[]")
    code, err = _train(capsys, "volume", "data")
    assert code == 2
    assert "volume dataset file data/dataset.json must hold a JSON object, got list" in err
    assert "Traceback" not in err


@pytest.mark.parametrize(("what", "meta", "data", "version"), [
    ("volume", "dataset.json", "volume.npz", DATASET_VERSION),
    ("grasp", "grasp_dataset.json", "grasp.npz", GRASP_DATASET_VERSION),
])
def test_a_truncated_npz_is_named(tmp_path, capsys, monkeypatch, what, meta, data, version):
    monkeypatch.chdir(tmp_path)
    folder = tmp_path / "data"
    folder.mkdir()
    (folder / meta).write_text(json.dumps({"version": version, "spec": {}}))
    np.savez_compressed(folder / data, depth=np.zeros((50, 8, 8)))
    whole = (folder / data).read_bytes()
    (folder / data).write_bytes(whole[: len(whole) // 2])
    code, err = _train(capsys, what, "data")
    assert code == 2, err
    assert f"dataset data/{data} is not a readable NumPy .npz archive (truncated?)" in err
    np.savez_compressed(folder / data, depth=np.zeros((50, 8, 8)))  # whole, lacking arrays
    code, err = _train(capsys, what, "data")
    assert code == 2 and f"dataset data/{data} lacks array(s) " in err, err


def test_a_truncated_dataset_part_is_named(tmp_path, monkeypatch):
    from dfgrasp.errors import DfgraspError

    monkeypatch.chdir(tmp_path)
    spec = DatasetSpec(types=("apple",), seeds=(1000,))
    part = _part_path(tmp_path, spec, "apple", 1000)
    part.parent.mkdir(parents=True)
    part.write_bytes(b"\x80\x04\x95\x10\x00\x00")  # the head of a pickle, cut short
    with pytest.raises(DfgraspError, match=r"dataset part parts/apple-1000-\w+\.pkl cannot be "
                                           r"read \(truncated\?\)"):
        _observe_instance(("apple", 1000, spec, tmp_path))
