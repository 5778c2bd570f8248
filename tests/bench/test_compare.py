"""`bench compare`: per-series differences of two runs, and what differs in their suites."""

from __future__ import annotations

import dataclasses

import pytest

from dfgrasp.bench.compare import compare_rows, compare_runs

from .conftest import suite_for, synthetic_rows, write_run


def test_identical_runs_show_no_change(synthetic_run):
    text = compare_runs(synthetic_run, synthetic_run)
    assert "same suite" in text
    assert "+0.000" in text and "-0." not in text.replace("-0.000", "")


def test_changes_and_suite_differences(synthetic_run, tmp_path):
    rows = [dataclasses.replace(r, outcome="success") if r.method == "fixed-force" else r
            for r in synthetic_rows()]
    other = write_run(tmp_path / "b", rows, dataclasses.replace(suite_for(rows), instances=5))
    text = compare_runs(synthetic_run, other)
    assert "instances: 3 -> 5" in text
    line = next(ln for ln in text.splitlines() if ln.startswith("-") and "fixed-force" in ln
                and " all " in ln)
    success_a, success_b, change = line.split()[4:7]
    assert success_b == "1.000" and change == f"{1 - float(success_a):+.3f}"


def test_series_only_in_one_run(synthetic_run, tmp_path):
    rows = [r for r in synthetic_rows() if r.method != "oracle"]
    text = compare_runs(write_run(tmp_path / "b", rows), synthetic_run)
    line = next(ln for ln in text.splitlines() if "oracle" in ln and " all " in ln)
    assert line.split()[4:7] == ["—", "1.000", "—"]


def test_rows_compared_episode_by_episode(synthetic_run, tmp_path, capsys):
    from dfgrasp.cli import main

    rows = synthetic_rows()
    first, second = [r for r in rows if r.method != "oracle"][:2]
    changed = {first.key: dataclasses.replace(
                   first, predicted_force_n=first.predicted_force_n * (1 + 1e-12)),
               second.key: dataclasses.replace(
                   second, outcome="crush" if second.outcome != "crush" else "slip")}
    only_a = rows[-1]
    other = write_run(tmp_path / "b", [changed.get(r.key, r) for r in rows if r is not only_a])
    n = len(rows)
    text = compare_rows(synthetic_run, other)
    lines = text.splitlines()
    assert lines[0] == f"rows: A {n}, B {n - 1}, both {n - 1} (only A 1, only B 0)"
    assert lines[1] == f"bit for bit: {n - 3}; equal to rel 1e-09: {n - 2}; differ: 1"
    assert "fields that differ: outcome 1" in text and second.key in text
    assert f"bit for bit: {n - 3}; equal to rel 0: {n - 3}; differ: 2" in \
        compare_rows(synthetic_run, other, rel=0.0)
    assert "differ: 0" in compare_rows(synthetic_run, other, methods=("oracle",))
    assert main(["compare", "--rows", str(synthetic_run), str(other), "--show", "0"]) == 0
    out = capsys.readouterr().out
    assert "differ: 1" in out and second.key not in out
    with pytest.raises(SystemExit):
        main(["compare", "--rows", str(synthetic_run), str(other), "--rel", "-1"])
    assert "must be a number >= 0" in capsys.readouterr().err
