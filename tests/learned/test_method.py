"""The ``learned`` method end to end through the runner, and an empty cloud as an error row."""

from __future__ import annotations

import pytest

from dfgrasp.bench.results import read_calls, read_rows
from dfgrasp.bench.runner import run
from dfgrasp.bench.suite import Suite
from dfgrasp.learned import estimator
from tests.bench.hermetic import copy_instances, offline_env

SUITE = Suite(name="learned", produce=("apple",), instances=1, models=("table",),
              methods=("learned", "paper"), force_laws=("coulomb",))


@pytest.fixture
def assets(two_instances, tmp_path, monkeypatch):
    offline_env(monkeypatch, tmp_path)
    root = tmp_path / "assets"
    copy_instances(two_instances, ["apple"], root)
    return root


def test_learned_method_plans_from_the_learned_volume_and_executes(assets, tmp_path):
    run(SUITE, tmp_path / "run", progress=False, asset_root=assets)
    rows = {r.method: r for r in read_rows(tmp_path / "run")}
    row = rows["learned"]
    assert row.outcome in ("success", "slip"), row.reason
    assert row.est_volume_m3 == row.volumes["learned"]  # no box, no factor
    assert row.correction_factor == 1.0
    assert row.est_mass_kg == pytest.approx(row.est_density_kg_m3 * row.est_volume_m3)
    assert row.est_density_kg_m3 == rows["paper"].est_density_kg_m3  # same DensityAgent
    agents = [c["agent"] for c in read_calls(tmp_path / "run", row.key)]
    assert sorted(agents) == ["density", "friction"]
    assert abs(row.est_volume_m3 / row.true_volume_m3 - 1) < 0.5


def test_an_empty_cloud_becomes_an_error_row_with_its_reason(assets, tmp_path, monkeypatch):
    real = estimator.learned_volume
    monkeypatch.setattr(estimator, "learned_volume",
                        lambda model, points, table_z_m: real(model, points[:0], table_z_m))
    run(SUITE.replace(methods=("learned",)), tmp_path / "run", progress=False, asset_root=assets)
    (row,) = read_rows(tmp_path / "run")
    assert row.outcome == "error"
    assert "PerceptionError" in row.reason and "has 0" in row.reason
