"""The CI regression of hit and success rates: the smoke suite and the real-scans suite's CI
subset (two of its nine scans), run end to end, must hold the committed baselines
``benchmarks/baselines/smoke.json`` and ``real-scans.json`` (written by `bench check --write`)."""

from __future__ import annotations

import json

from dfgrasp.bench.check import check_run
from dfgrasp.bench.results import read_rows
from dfgrasp.bench.runner import run
from dfgrasp.bench.suite import load_suite
from dfgrasp.paths import benchmarks_dir
from dfgrasp.produce.catalog import produce_type
from tests.bench.conftest import REAL_SCANS_SUBSET
from tests.bench.hermetic import copy_instances, offline_env

BASELINE = benchmarks_dir() / "baselines" / "smoke.json"
REAL_SCANS_BASELINE = benchmarks_dir() / "baselines" / "real-scans.json"
# (model, method, force law) as the report names them: "-" for no model or the method's own law
SERIES = {("table", "paper", "paper"), ("table", "paper", "coulomb"),
          ("table", "reasoning-only", "paper"), ("table", "reasoning-only", "coulomb"),
          ("table", "deligrasp", "deligrasp"), ("table", "learned", "paper"),
          ("table", "learned", "coulomb"), ("-", "fixed-force", "-"),
          ("-", "oracle", "paper"), ("-", "oracle", "coulomb")}


def test_baseline_holds_both_rates_per_series_and_category():
    suite = load_suite("smoke")
    doc = json.loads(BASELINE.read_text())
    assert doc["suite"] == "smoke" and doc["default_tolerance"] == 0.1
    categories = {produce_type(p).category for p in suite.produce} | {"all"}
    assert len(categories) == 9  # one produce type per category
    entries = {(e["model"], e["method"], e["force_law"], e["category"]): e
               for e in doc["entries"]}
    assert set(entries) == {(*s, c) for s in SERIES for c in categories}
    assert all(e["hit_rate"] is not None and e["success_rate"] is not None
               for e in entries.values())


def test_smoke_suite_holds_its_baseline(generated, tmp_path, monkeypatch):
    offline_env(monkeypatch, tmp_path)
    suite = load_suite("smoke")
    assets = tmp_path / "assets"
    copy_instances(generated, list(suite.produce), assets)  # seed 0; seed 1 is generated
    outcome = run(suite, tmp_path / "run", workers=2, progress=False, asset_root=assets)
    rows = read_rows(tmp_path / "run")
    assert outcome.written == len(rows) == 16 * len(SERIES)  # 8 types x 2 instances
    failed = [(r.key, r.reason) for r in rows if r.outcome in ("error", "no_grasp")]
    assert not failed, failed
    result = check_run(tmp_path / "run", BASELINE)
    assert result.passed, result.text



def test_the_real_scans_subset_holds_its_baseline(real_scans_run):
    _, run_dir, _ = real_scans_run
    doc = json.loads(REAL_SCANS_BASELINE.read_text())
    assert doc["suite"] == "real-scans" and doc["default_tolerance"] == 0.1
    series = {("table", m, law) for m in ("paper", "reasoning-only", "learned")
              for law in ("coulomb", "deligrasp")} | {("table", "deligrasp", "deligrasp"),
                                                      ("-", "fixed-force", "-"),
                                                      ("-", "oracle", "coulomb"),
                                                      ("-", "oracle", "deligrasp")}
    categories = {"berries", "elliptical-fruits", "all"}  # the strawberry and the pear
    assert {(e["model"], e["method"], e["force_law"], e["category"])
            for e in doc["entries"]} == {(*s, c) for s in series for c in categories}
    rows = read_rows(run_dir)
    assert len(rows) == len(REAL_SCANS_SUBSET) * len(series)
    assert {r.instance for r in rows} == set(REAL_SCANS_SUBSET)
    failed = [(r.key, r.reason) for r in rows if r.outcome in ("error", "no_grasp")]
    assert not failed, failed
    result = check_run(run_dir, REAL_SCANS_BASELINE)
    assert result.passed, result.text
