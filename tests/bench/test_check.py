"""The CI regression check: a run passes its own baseline; a drop beyond tolerance fails."""

from __future__ import annotations

import dataclasses
import json

import pytest

from dfgrasp.bench.check import check_run, write_baseline
from dfgrasp.errors import ConfigError

from .conftest import synthetic_rows, write_run


def _crush_berries(rows):
    """Every berry grasp crushes: the berries success rate falls to 0."""
    return [dataclasses.replace(r, outcome="crush") if r.category == "berries" else r
            for r in rows]


@pytest.fixture
def baseline(synthetic_run, tmp_path):
    return write_baseline(synthetic_run, tmp_path / "baselines" / "smoke.json")


def test_run_equal_to_its_baseline_passes(synthetic_run, baseline):
    doc = json.loads(baseline.read_text())
    assert doc["schema_version"] == 1 and doc["default_tolerance"] == 0.1
    assert {"model", "method", "force_law", "category", "hit_rate", "success_rate"} == \
        set(doc["entries"][0])
    result = check_run(synthetic_run, baseline)
    assert result.passed, result.text
    assert "passed" in result.text


def test_category_drop_beyond_tolerance_fails_and_is_named(synthetic_run, baseline, tmp_path):
    worse = write_run(tmp_path / "worse", _crush_berries(synthetic_rows()))
    result = check_run(worse, baseline)
    assert not result.passed
    assert {d.key[3] for d in result.drops} == {"berries", "all"}
    assert {d.metric for d in result.drops} == {"success_rate"}
    assert "FAILED" in result.text and "berries" in result.text and "success_rate" in result.text


def test_entry_tolerance_overrides_default_and_survives_rewrite(synthetic_run, baseline, tmp_path):
    doc = json.loads(baseline.read_text())
    for entry in doc["entries"]:
        if entry["category"] in ("berries", "all"):
            entry["tolerance"] = 1.0
    baseline.write_text(json.dumps(doc))
    worse = write_run(tmp_path / "worse", _crush_berries(synthetic_rows()))
    assert check_run(worse, baseline).passed
    write_baseline(synthetic_run, baseline)
    rewritten = json.loads(baseline.read_text())["entries"]
    assert all(e.get("tolerance") == 1.0 for e in rewritten if e["category"] == "berries")


def test_missing_entries_fail(baseline, tmp_path):
    fewer = write_run(tmp_path / "fewer", [r for r in synthetic_rows() if r.method != "oracle"])
    result = check_run(fewer, baseline)
    assert not result.passed and not result.drops
    assert all(key[1] == "oracle" for key in result.missing)
    assert "not in the run" in result.text and "oracle" in result.text


def test_bad_baselines_are_config_errors(synthetic_run, tmp_path):
    with pytest.raises(ConfigError, match="--write"):
        check_run(synthetic_run, tmp_path / "none.json")
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"schema_version": 1, "entries": [{"model": "x", "speed": 1}]}))
    with pytest.raises(ConfigError, match="unknown: speed"):
        check_run(synthetic_run, bad)


def test_baseline_records_the_mujoco_release_and_another_release_is_not_a_regression(
        synthetic_run, baseline, tmp_path, capsys):
    import mujoco

    from dfgrasp.cli import main

    doc = json.loads(baseline.read_text())
    assert doc["mujoco"] == mujoco.__version__  # the release the run was made with
    worse = write_run(tmp_path / "worse", _crush_berries(synthetic_rows()))
    assert not check_run(worse, baseline).passed  # same release: the drop is a regression
    doc["mujoco"] = "3.9.9"
    baseline.write_text(json.dumps(doc))
    result = check_run(worse, baseline)
    assert not result.comparable and not result.drops and not result.missing
    assert "NOT COMPARABLE" in result.text and "MuJoCo 3.9.9" in result.text
    assert f"MuJoCo {mujoco.__version__}" in result.text and "regression" in result.text
    assert main(["check", str(worse), "--baseline", str(baseline)]) == 3
    assert "NOT COMPARABLE" in capsys.readouterr().out


def _edited(baseline, tmp_path, edit):
    doc = json.loads(baseline.read_text())
    edit(doc)
    path = tmp_path / "edited.json"
    path.write_text(json.dumps(doc))
    return path


def test_a_repeated_entry_is_refused_naming_both(synthetic_run, baseline, tmp_path):
    def repeat(doc, **change):
        doc["entries"].append({**doc["entries"][0], **change})

    same = _edited(baseline, tmp_path, repeat)
    last = len(json.loads(same.read_text())["entries"]) - 1
    with pytest.raises(ConfigError, match=f"entries 0 and {last} are both") as same_err:
        check_run(synthetic_run, same)
    assert "contradict" not in str(same_err.value)
    contradicting = _edited(baseline, tmp_path, lambda d: repeat(d, success_rate=0.0))
    with pytest.raises(ConfigError, match="contradict each other"):
        check_run(synthetic_run, contradicting)


@pytest.mark.parametrize("release", [None, "", 4.1])
def test_a_baseline_without_its_mujoco_release_is_refused(synthetic_run, baseline, tmp_path,
                                                          release):
    def drop(doc):
        if release is None:
            del doc["mujoco"]
        else:
            doc["mujoco"] = release

    with pytest.raises(ConfigError, match="does not name the MuJoCo release.*--write"):
        check_run(synthetic_run, _edited(baseline, tmp_path, drop))


def test_a_run_without_its_mujoco_release_is_not_comparable(baseline, tmp_path):
    run = write_run(tmp_path / "old", synthetic_rows())
    meta = json.loads((run / "run.json").read_text())
    del meta["versions"]["mujoco"]
    (run / "run.json").write_text(json.dumps(meta))
    result = check_run(run, baseline)
    assert not result.comparable and not result.passed
    assert "does not record" in result.text
