"""A missing or incompatible checkpoint is refused with the commands that rebuild it."""

from __future__ import annotations

import pytest
import torch

from dfgrasp.cli import main
from dfgrasp.errors import ConfigError
from dfgrasp.learned.checkpoint import ENV, PACKAGED, load_checkpoint

REBUILD = "bench train volume --data"


def _altered(src, dst, change) -> None:
    payload = torch.load(src, weights_only=True)
    change(payload)
    torch.save(payload, dst)


def test_the_packaged_checkpoint_is_small_and_loads():
    assert PACKAGED.stat().st_size < 5e6
    loaded = load_checkpoint(PACKAGED)
    assert set(loaded.models) == {"learned", "learned-fused", "features"}
    assert {"held_out", "loco"} <= set(loaded.payload["metrics"])
    assert loaded.payload["data"]["test_seeds"]  # it was scored on seeds it never saw


def test_a_missing_checkpoint_names_the_rebuild_command(tmp_path):
    with pytest.raises(ConfigError, match=f"does not exist; rebuild it with `.*{REBUILD}"):
        load_checkpoint(tmp_path / "none.pt")


@pytest.mark.parametrize("change, why", [
    (lambda p: p.update(format=99), "is format 99, this code reads format 2"),
    (lambda p: p.update(format=1), "is format 1, this code reads format 2"),  # no head features
    (lambda p: p["input"].update(points=512), "was made for inputs"),
    (lambda p: p["input"]["hand_features"].pop(), "was made for inputs"),
    (lambda p: p["config"].update(widths=[16, 32, 64]), "does not fit model 'learned'"),
    (lambda p: p["models"].pop("learned-fused"), "has no model 'learned-fused'"),
])
def test_an_incompatible_checkpoint_is_refused(tiny_checkpoint, tmp_path, change, why):
    bad = tmp_path / "bad.pt"
    _altered(tiny_checkpoint[0], bad, change)
    with pytest.raises(ConfigError, match=why) as err:
        load_checkpoint(bad)
    assert REBUILD in str(err.value)


def test_a_file_that_is_no_checkpoint_is_refused(tmp_path):
    bad = tmp_path / "bad.pt"
    bad.write_text("not a checkpoint")
    with pytest.raises(ConfigError, match=f"(?s)cannot be read.*{REBUILD}"):
        load_checkpoint(bad)


@pytest.mark.parametrize("command", [["run", "--suite", "smoke"], ["perception", "--produce", "apple"]])
def test_the_cli_refuses_before_any_work(command, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv(ENV, str(tmp_path / "gone.pt"))
    monkeypatch.setenv("DFGRASP_ASSETS_DIR", str(tmp_path / "assets"))
    assert main([*command, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("bench: error: learned volume checkpoint") and REBUILD in err
    assert not (tmp_path / "out").exists() and not (tmp_path / "assets").exists()
