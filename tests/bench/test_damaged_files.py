"""Damaged run files given to `bench run --resume` and `bench report`: one `bench: error:` line
naming the file, and run.json left as it was (issue 22)."""

from __future__ import annotations

import os

import pytest

from dfgrasp.bench.results import CALLS_FILE, EPISODES_FILE, read_calls
from dfgrasp.bench.run_folder import RUN_FILE
from dfgrasp.cli import main
from dfgrasp.errors import ConfigError
from tests.bench.conftest import synthetic_rows, write_run
from tests.bench.hermetic import offline_env


@pytest.fixture(autouse=True)
def env(monkeypatch, tmp_path):
    offline_env(monkeypatch, tmp_path)
    monkeypatch.chdir(tmp_path)


def test_resume_of_a_binary_episodes_file_is_refused_before_run_json_changes(tmp_path, capsys):
    synthetic_run = write_run(tmp_path / "run", synthetic_rows(models=("table",)))
    before = (synthetic_run / RUN_FILE).read_bytes()
    (synthetic_run / EPISODES_FILE).write_bytes(os.urandom(4000).replace(b"\n", b"\x00"))
    for command in (["run", "--resume", "run", "--no-progress"], ["report", "run"]):
        assert main(command) == 2
        err = capsys.readouterr().err
        assert "episode file run/episodes.jsonl is not a JSON lines file" in err, err
        assert "Traceback" not in err
    assert (synthetic_run / RUN_FILE).read_bytes() == before


def test_a_binary_call_log_is_named(synthetic_run):
    (synthetic_run / CALLS_FILE).write_bytes(b"\xff\xfe\x00binary")
    with pytest.raises(ConfigError, match="LLM call log run/llm_calls.jsonl is not a JSON lines"):
        read_calls(synthetic_run)
