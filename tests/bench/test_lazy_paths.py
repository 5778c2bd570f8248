"""The lazy paths of `bench run` from an empty store: `--limit`, `--resume` and named
instances make exactly the instances their episodes load, in every scene (a regression:
`bench run --limit 2` on an empty store handed every instance of the run to each task as a
distractor, also on the tabletop, and every episode ended as an error)."""

from __future__ import annotations

import pytest

from dfgrasp.bench.results import read_rows
from dfgrasp.bench.runner import run
from dfgrasp.bench.suite import Suite
from dfgrasp.produce.store import list_instances, read_meta
from dfgrasp.sim.scene import SCENES
from tests.bench.hermetic import offline_env

LAZY = dict(produce=("strawberry", "grape", "cherry-tomato"), instances=2, models=("table",),
            methods=("fixed-force",), force_laws=("coulomb",))


def _made(assets) -> dict[str, bool]:
    """Each instance in the store, and whether its F_min was measured."""
    return {d.name: "reference_force" in read_meta(d) for d in list_instances(assets)}


@pytest.mark.parametrize("scene", SCENES.names())
def test_limit_then_resume_from_an_empty_store_make_what_their_episodes_load(
        tmp_path, monkeypatch, scene):
    offline_env(monkeypatch, tmp_path)
    suite = Suite(name="lazy", scene=scene, **LAZY)
    assets = tmp_path / "assets"
    first = run(suite, tmp_path / "run", limit=2, progress=False, asset_root=assets)
    rows = read_rows(tmp_path / "run")
    assert first.written == len(rows) == 2
    assert all(r.outcome != "error" for r in rows), [r.reason for r in rows]
    made = _made(assets)
    targets = {r.instance for r in rows}
    assert {n for n, measured in made.items() if measured} == targets  # F_min: targets only
    if SCENES.get(scene).distractors:  # the targets' neighbours: every instance of the run
        assert len(made) == len(LAZY["produce"]) * LAZY["instances"]
    else:
        assert set(made) == targets
    again = run(suite, tmp_path / "run", progress=False, asset_root=assets)
    rows = read_rows(tmp_path / "run")
    assert (again.skipped, len(rows)) == (2, 6)
    assert all(r.outcome != "error" for r in rows), [r.reason for r in rows]


def test_named_instances_make_only_themselves(tmp_path, monkeypatch):
    offline_env(monkeypatch, tmp_path)
    suite = Suite(name="named", instance_names=("grape-004",), **LAZY)
    outcome = run(suite, tmp_path / "run", progress=False, asset_root=tmp_path / "assets")
    assert outcome.written == 1 and read_rows(tmp_path / "run")[0].outcome != "error"
    assert _made(tmp_path / "assets") == {"grape-004": True}
