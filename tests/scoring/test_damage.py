"""Damage limits of deformable produce and their use in the episode outcome."""

from __future__ import annotations

import re
from dataclasses import replace
from importlib import resources

import numpy as np
import pytest

from dfgrasp.errors import UnknownNameError
from dfgrasp.produce import elastic
from dfgrasp.produce.catalog import catalog
from dfgrasp.records import DeformationRecord, ExecutionTrace, Outcome
from dfgrasp.scoring.damage import MODEL_RATIOS, hertz_pinch, limits_for, pinch_radius_m
from dfgrasp.scoring.outcome import DamageLimits, score_episode
from dfgrasp.types import MassProperties, ProduceInstance


def _instance(produce: str = "strawberry", crush_n: float | None = None,
              young_pa: float | None = None) -> ProduceInstance:
    """A stand-in with the type's nominal size and crush force (no files: limits need none)."""
    ptype = catalog().get(produce)
    return ProduceInstance(
        name=f"{produce}-t", produce=produce, category=ptype.category, source="generated",
        seed=0, directory=None, body_mesh=None, visual_parts=(), collision_meshes=(),
        volume_m3=1.9e-5, density_kg_m3=1000.0,
        mass=MassProperties(0.019, (0.0, 0.0, 0.016), (1e-6, 1e-6, 1e-6, 0.0, 0.0, 0.0)),
        friction=0.6, crush_force_n=ptype.crush_force_n.nominal if crush_n is None else crush_n,
        dims_m=ptype.dims_m, ref_force_n=0.17,
        elastic_modulus_pa=young_pa,
    )


def _trace(peak_force_n: float, deformation: DeformationRecord | None) -> ExecutionTrace:
    empty = np.zeros((0, 3))
    return ExecutionTrace(
        time_s=np.zeros(0), pad_force_n=np.zeros((0, 2)), command_n=np.zeros(0),
        object_pos_m=empty, object_quat_wxyz=np.zeros((0, 4)), palm_pos_m=empty,
        finger_travel_m=np.zeros((0, 2)), palm_yaw_rad=0.0, phases=(),
        peak_force_n=peak_force_n, peak_force_closing_n=peak_force_n, contact=True, approach_blocked=False,
        lift_height_m=0.1, slip_m=0.0, dropped=False, final_force_n=peak_force_n,
        deformation=deformation,
    )


def test_hertz_pinch_of_a_sphere():
    # sphere of radius 20 mm, E* = 1 MPa, 1 N: a = (3 F R / 4 E*)^(1/3), d = a^2 / R
    hertz = hertz_pinch(1.0, 1e6 * (1 - 0.3**2), 0.3, (0.04, 0.04, 0.04))
    assert hertz.radius_m == pytest.approx(0.02)
    assert hertz.contact_radius_m == pytest.approx((3 * 0.02 / 4e6) ** (1 / 3))
    assert hertz.indentation_m == pytest.approx(hertz.contact_radius_m**2 / 0.02)


def test_pinch_radius_is_that_of_the_ellipsoid_at_the_narrow_side():
    # half-extents w = 10 (pinch), u = 20 (across), h = 15: radii u^2/w and h^2/w, mean u h / w
    assert pinch_radius_m((0.04, 0.02, 0.03)) == pytest.approx(0.02 * 0.015 / 0.01)


def test_limits_follow_crush_force_modulus_and_type():
    base = limits_for(_instance())
    stronger = limits_for(_instance(crush_n=8.0))
    stiffer = limits_for(_instance(young_pa=3 * elastic.young_modulus_pa(_instance())))
    assert stronger.indentation_m == pytest.approx(base.indentation_m * 2 ** (2 / 3))
    assert stronger.strain == pytest.approx(base.strain * 2 ** (1 / 3))
    assert stiffer.indentation_m < base.indentation_m and stiffer.strain < base.strain


def test_every_deformable_type_has_limits_and_nothing_else_does():
    assert set(MODEL_RATIOS) == set(elastic.deformable_types())
    for produce in elastic.deformable_types():
        limits = limits_for(_instance(produce))
        assert 0 < limits.indentation_m < 0.01 and 0 < limits.strain < 1
    with pytest.raises(UnknownNameError, match="strawberry"):
        limits_for(_instance("banana"))


def test_elastic_table_is_valid_and_sourced():
    sources = resources.files("dfgrasp.produce").joinpath("data/ELASTIC_SOURCES.md").read_text()
    defined = set(re.findall(r"^- \[(E\d+)\]", sources, flags=re.M))
    for produce, row in elastic.table().items():
        assert produce in catalog()
        assert set(row.sources.split()) <= defined, produce
        assert row.young_pa.low <= row.young_pa.nominal <= row.young_pa.high


@pytest.mark.parametrize("scale, crushed", [(2.0, True), (0.5, False)])
def test_deformation_past_either_limit_is_a_crush(scale, crushed):
    inst = _instance()
    limits = DamageLimits(indentation_m=1e-3, strain=0.05)
    records = (DeformationRecord(scale * 1e-3, 0.01, 5), DeformationRecord(1e-4, scale * 0.05, 5))
    for record in records:
        score = score_episode(_trace(1.0, record), inst, 1.0, 0.01, limits)
        assert (score.outcome is Outcome.CRUSH) is crushed
        assert score.crushed_by_deformation is crushed and not score.crushed_by_force
    assert score_episode(_trace(1.0, None), inst, 1.0, 0.01, limits).outcome is Outcome.SUCCESS
    forced = score_episode(_trace(5.0, DeformationRecord(1e-4, 0.01, 5)), inst, 5.0, 0.01, limits)
    assert forced.outcome is Outcome.CRUSH and forced.crushed_by_force


def test_limits_for_uses_the_instance_modulus_when_it_has_one():
    inst = _instance(young_pa=None)
    own = replace(inst, elastic_modulus_pa=2 * elastic.young_modulus_pa(inst))
    assert limits_for(own).indentation_m < limits_for(inst).indentation_m
