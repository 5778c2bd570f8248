"""The learned estimators on perception's clouds: in the perception report, deterministic,
and an empty cloud refused with its reason."""

from __future__ import annotations

import numpy as np
import pytest

from dfgrasp.bench.perception_report import perception_report
from dfgrasp.errors import PerceptionError
from dfgrasp.perception.volume import ESTIMATORS, TargetClouds
from dfgrasp.sim.depth_noise import D435


@pytest.fixture(scope="module")
def report(two_instances, tmp_path_factory):
    out = tmp_path_factory.mktemp("perception")
    insts = [two_instances[t] for t in ("apple", "banana")]
    return perception_report(insts, out, depth_noise=D435), out


def test_the_learned_estimators_are_in_the_perception_report(report):
    rep, out = report
    rows = {(r.instance, r.estimator): r for r in rep.rows}
    for inst in ("apple-000", "banana-000"):
        for name in ("learned", "learned-fused"):
            r = rows[inst, name]
            assert r.volume_m3 > 0 and 0.3 < r.ratio < 3, (inst, name, r.ratio)
    groups = {(s.group, s.estimator) for s in rep.summary}
    assert {("all", "learned"), ("all", "learned-fused"), ("round-fruits", "learned")} <= groups
    text = (out / "perception_report.md").read_text()
    assert "| all | learned |" in text and "| all | learned-fused |" in text


def _clouds(primary: np.ndarray, fused: np.ndarray) -> TargetClouds:
    return TargetClouds(primary, fused, 0.0, ())


def test_the_same_cloud_gives_the_same_volume():
    rng = np.random.default_rng(0)
    cloud = rng.normal(scale=0.03, size=(800, 3)) + [0, 0, 0.04]
    first = ESTIMATORS.get("learned")(_clouds(cloud, cloud)).volume_m3
    assert ESTIMATORS.get("learned")(_clouds(cloud.copy(), cloud)).volume_m3 == first
    assert first > 0


@pytest.mark.parametrize("name, which", [("learned", "primary-view"), ("learned-fused", "fused")])
def test_an_empty_cloud_is_refused_with_its_reason(name, which):
    empty, some = np.empty((0, 3)), np.ones((50, 3))
    clouds = _clouds(empty, some) if which == "primary-view" else _clouds(some, empty)
    with pytest.raises(PerceptionError, match=f"at least 4 points; the {which} cloud has 0"):
        ESTIMATORS.get(name)(clouds)
