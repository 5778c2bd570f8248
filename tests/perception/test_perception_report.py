"""The volume report: rows per instance and estimator, summaries, files."""

from __future__ import annotations

import csv

import pytest

from dfgrasp.bench.perception_report import ALL, PerceptionReport, perception_report
from dfgrasp.errors import ConfigError
from dfgrasp.scoring.volume import VolumeRow, summarise
from tests.primitives import instance


def test_report_on_two_primitives(assets, tmp_path):
    box = instance(assets, "report-box", "tomato", "box", (0.06, 0.05, 0.04))
    ball = instance(assets, "report-ball", "apple", "ellipsoid", (0.06, 0.06, 0.06))
    report = perception_report([box, ball], tmp_path, seed=1)
    assert not report.failures
    estimators = {r.estimator for r in report.rows}
    assert len(report.rows) == 2 * len(estimators)
    gravity = next(s for s in report.summary if s.group == ALL and s.estimator == "gravity-box-fused")
    assert gravity.n == 2 and gravity.occupancy_min < 0.6 < gravity.occupancy_max  # ball ~0.52, box 1
    assert gravity.box_ratio_min == pytest.approx(1.0, abs=0.05)
    assert report.best().mape_pct < 10
    with (tmp_path / "perception_volumes.csv").open() as fh:
        assert len(list(csv.DictReader(fh))) == len(report.rows)
    text = (tmp_path / "perception_report.md").read_text()
    assert "| all | carved |" in text and str(report).startswith("| group |")


def test_more_yaws_keep_the_fewer_yaws_and_add_to_them(assets, tmp_path):
    ball = instance(assets, "yaws-ball", "apple", "ellipsoid", (0.06, 0.05, 0.05))
    one = perception_report([ball], tmp_path / "one", seed=3)
    two = perception_report([ball], tmp_path / "two", seed=3, yaws=2)
    n = len({r.estimator for r in one.rows})
    assert len(two.rows) == 2 * len(one.rows) == 2 * n
    first, second = {r.yaw_deg for r in two.rows[:n]}, {r.yaw_deg for r in two.rows[n:]}
    assert len(first) == len(second) == 1  # each observation's rows at its own yaw
    assert {r.yaw_deg for r in one.rows} == first != second
    assert next(s for s in two.summary if s.group == ALL).n == 2
    assert "1 instances, 2 yaws each" in (tmp_path / "two" / "perception_report.md").read_text()


def test_a_yaw_count_below_one_is_refused_before_any_work(tmp_path):
    with pytest.raises(ConfigError, match="yaws must be a whole number >= 1"):
        perception_report([], tmp_path / "none", yaws=0)
    assert not (tmp_path / "none").exists()


def test_an_imported_instance_reads_once_per_estimator_over_its_yaws():
    def row(yaw: float, volume: float) -> VolumeRow:
        return VolumeRow(instance="scan", produce="apple", category="pome", source="imported",
                         estimator="hull", true_volume_m3=1e-4, volume_m3=volume,
                         ratio=volume / 1e-4, occupancy=None, box_to_true_box=None,
                         yaw_deg=yaw)

    rows = (row(10.0, 0.8e-4), row(200.0, 1.0e-4))
    text = PerceptionReport(rows, tuple(summarise(list(rows))), ()).markdown()
    assert "| scan (imported) | apple | hull | 2 | 100.0 | 90.0 | 0.90 (0.80-1.00) |" in text
    assert text.count("scan (imported)") == 1
