"""Every generated type: closed meshes in budget, catalog ranges, the mesh-frame convention."""

from __future__ import annotations

import numpy as np
import pytest

from dfgrasp.produce import store
from dfgrasp.produce.catalog import produce_type
from dfgrasp.produce.generate import plan_instance
from dfgrasp.produce.objio import read_obj
from dfgrasp.produce.shapes import shapes
from dfgrasp.produce.shapes.mesh import check_solid
from tests.conftest import TYPES

MAX_VERTICES = 15_000
MIN_CONTACT_VERTICES = 2_500  # shape detail for cameras and pads (docs/physics_recipe.md, faceting)


def test_every_catalog_type_has_a_shape():
    assert list(shapes()) == TYPES and len(TYPES) == 26


@pytest.mark.parametrize("name", TYPES)
def test_meshes_are_closed_solids(generated, name):
    inst = generated[name]
    check_solid(read_obj(inst.body_mesh), f"{name} body")
    for path in inst.collision_meshes:
        part = read_obj(path)
        check_solid(part, f"{name} {path.name}")
        if path != inst.body_mesh:  # a body used for collision is hulled by MuJoCo; parts must be convex
            assert part.convex_hull.volume == pytest.approx(part.volume, rel=1e-6), (
                f"{path.name} is not convex"
            )
    for part in inst.visual_parts:
        for piece in read_obj(part.mesh).split(only_watertight=False):
            assert piece.is_watertight, f"{part.mesh.name} has an open piece"


@pytest.mark.parametrize("name", TYPES)
def test_vertex_counts_in_budget(generated, name):
    inst = generated[name]
    meta = store.read_meta(inst.directory)
    body = len(read_obj(inst.body_mesh).vertices)
    assert body <= MAX_VERTICES
    if "convex hull" not in meta["mass_model"]["volume_from"]:  # a bunch's hull is its own polytope
        assert body >= MIN_CONTACT_VERTICES
    assert all(len(read_obj(p).vertices) <= MAX_VERTICES for p in inst.collision_meshes)


@pytest.mark.parametrize("name", TYPES)
def test_properties_inside_catalog_ranges(generated, name):
    inst, ptype = generated[name], produce_type(name)
    assert ptype.mass_kg.contains(inst.mass_kg)
    low, high = ptype.mass_kg.low / ptype.density_kg_m3.high, ptype.mass_kg.high / ptype.density_kg_m3.low
    assert low <= inst.volume_m3 <= high
    assert ptype.density_kg_m3.contains(inst.density_kg_m3)
    assert ptype.friction.contains(inst.friction)
    assert ptype.crush_force_n.contains(inst.crush_force_n)
    assert inst.mass_kg == pytest.approx(inst.density_kg_m3 * inst.volume_m3, rel=1e-6)
    assert inst.volume_m3 == pytest.approx(read_obj(inst.body_mesh).volume, rel=1e-6)
    assert inst.ref_force_n is None and inst.source == "generated" and inst.name == f"{name}-000"


@pytest.mark.parametrize("name", TYPES)
def test_planned_masses_inside_range_for_more_seeds(name):
    ptype = produce_type(name)
    for seed in (1, 2):
        plan = plan_instance(name, seed)
        assert ptype.mass_kg.contains(plan.physical.density_kg_m3 * plan.shape.body.volume)


@pytest.mark.parametrize("name", TYPES)
def test_mesh_frame_convention(generated, name):
    inst = generated[name]
    body = read_obj(inst.body_mesh)
    lo, hi = body.bounds
    assert lo[2] == pytest.approx(0.0, abs=1e-9), "lowest point at z = 0"
    assert np.abs(lo[:2] + hi[:2]).max() <= 2e-6, "centred in x/y on the box"
    assert hi[0] - lo[0] >= hi[1] - lo[1], "x along the long horizontal axis"
    assert np.allclose(inst.dims_m, hi - lo)
    nominal = np.asarray(produce_type(name).dims_m)
    assert 0.5 < max(inst.dims_m) / nominal.max() < 2.0, "metres, of the catalog's size"
    assert inst.mass.com_m[2] > 0
    for part in inst.visual_parts:  # visual-only sepals or leaves may touch the table, not sink into it
        assert read_obj(part.mesh).bounds[0][2] > -1.5e-3, part.mesh.name


def test_bell_pepper_inertia_comes_from_its_wall(generated):
    from dfgrasp.produce.massprops import mass_properties

    inst = generated["bell-pepper"]
    body, cavity = read_obj(inst.body_mesh), read_obj(inst.directory / "cavity.obj")
    wall = (body.vertices - cavity.vertices)[:, None] @ body.vertex_normals[:, :, None]
    assert 4.0e-3 < np.median(wall) < 5.5e-3  # S82: walls 4.1-5.4 mm
    again = mass_properties(body, inst.mass_kg, cavity)  # meta.json holds 9 significant digits
    assert np.allclose(again.com_m, inst.mass.com_m, rtol=1e-7, atol=1e-12)
    assert np.allclose(again.inertia_kg_m2, inst.mass.inertia_kg_m2, rtol=1e-7, atol=1e-15)
    solid = mass_properties(body, inst.mass_kg)
    assert inst.mass.inertia_kg_m2[2] > 1.2 * solid.inertia_kg_m2[2]  # a shell's mass sits further out
