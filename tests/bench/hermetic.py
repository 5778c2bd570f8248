"""Helpers of the end-to-end bench tests: an offline environment, instance copies, row comparison."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

from dfgrasp.bench.results import row_dict
from dfgrasp.produce.store import load_instance
from dfgrasp.reasoning.models.registry import models
from dfgrasp.records import EpisodeResult
from dfgrasp.types import ProduceInstance

WALL_TIME_FIELDS = ("timings_s",)  # row fields that measure wall time, not the episode
CALL_WALL_TIME_FIELDS = ("latency_s",)


def offline_env(mp: pytest.MonkeyPatch, root: Path) -> None:
    """No developer key, base URL, asset or cache directory leaks in; writes stay under ``root``."""
    for var in list(os.environ):
        if var.startswith("DFGRASP_"):
            mp.delenv(var)
    for _, spec in models().items():
        if spec.key_env:
            mp.delenv(spec.key_env, raising=False)
    mp.setenv("DFGRASP_ASSETS_DIR", str(root / "default-assets"))
    mp.setenv("DFGRASP_CACHE_DIR", str(root / "default-cache"))


def copy_instances(generated: dict[str, ProduceInstance], types: list[str],
                   root: Path) -> dict[str, ProduceInstance]:
    """Seed-0 instances of ``types`` from the session's generated set, copied into ``root``.

    Copies, because the runner writes each instance's reference force into its meta.json and
    the session set is shared with tests that expect none.
    """
    out = {}
    for t in types:
        src = generated[t].directory
        dst = root / t / src.name
        shutil.copytree(src, dst)
        out[t] = load_instance(dst)
    return out


def fresh_run(root: Path, generated: dict[str, ProduceInstance], suite, **options):
    """``suite`` run offline into ``root/fresh`` on copies of the session's seed-0 instances
    of its types (in ``root/assets``); returns the run's outcome."""
    from dfgrasp.bench.runner import run

    with pytest.MonkeyPatch.context() as mp:
        offline_env(mp, root)
        copy_instances(generated, list(suite.produce), root / "assets")
        return run(suite, root / "fresh", progress=False, asset_root=root / "assets", **options)


def without_wall_time(row: dict) -> dict:
    return {k: v for k, v in row.items() if k not in WALL_TIME_FIELDS}


def by_key(rows: list[EpisodeResult]) -> dict[str, dict]:
    """key -> the row as written, without its wall-clock timings."""
    out = {}
    for row in rows:
        assert row.key not in out, f"episode {row.key} written twice"
        out[row.key] = without_wall_time(row_dict(row))
    return out


def calls_by_episode(calls: list[dict]) -> dict[str, list[dict]]:
    out: dict[str, list[dict]] = {}
    for call in calls:
        out.setdefault(call["episode"], []).append(
            {k: v for k, v in call.items() if k not in CALL_WALL_TIME_FIELDS})
    return out
