"""Scans: repaired (mm units, split seams, a hole) and imported; hopeless ones refused with a reason."""

from __future__ import annotations

import re

import numpy as np
import pytest
import trimesh

from dfgrasp.errors import MeshImportError
from dfgrasp.produce import store
from dfgrasp.produce.importer import import_mesh
from dfgrasp.produce.objio import read_obj, write_obj
from dfgrasp.produce.shapes.mesh import check_solid


@pytest.fixture(scope="module")
def apple(generated):
    return generated["apple"]


def _scan_in_mm_with_seams_and_hole(body: trimesh.Trimesh) -> trimesh.Trimesh:
    """The body in millimetres, cut into three pieces that share no vertices, one face fan missing."""
    mm = trimesh.Trimesh(body.vertices * 1000, body.faces, process=False)
    x = mm.triangles_center[:, 0]
    pieces = []
    for sel in (x < -10, (x >= -10) & (x < 15), x >= 15):
        used, faces = np.unique(mm.faces[sel], return_inverse=True)
        pieces.append(trimesh.Trimesh(mm.vertices[used], faces.reshape(-1, 3), process=False))
    middle = pieces[1]
    hole_at = middle.faces[len(middle.faces) // 2, 0]
    pieces[1] = trimesh.Trimesh(
        middle.vertices, middle.faces[~(middle.faces == hole_at).any(axis=1)], process=False
    )
    return trimesh.util.concatenate(pieces)


def test_repairs_and_imports_a_messy_scan(apple, tmp_path):
    body = read_obj(apple.body_mesh)
    scan = _scan_in_mm_with_seams_and_hole(body)
    assert not scan.is_watertight and len(scan.split(only_watertight=False)) == 3
    path = write_obj(tmp_path / "Apple Scan.obj", scan)
    inst = import_mesh(path, "apple", mass_g=180.0, root=tmp_path / "root")
    assert inst.name == "apple-import-apple-scan" and inst.source == "imported" and inst.seed is None
    loaded = store.load_instance(inst.directory)
    assert loaded == inst
    check_solid(read_obj(inst.body_mesh), "imported body")
    assert inst.volume_m3 == pytest.approx(body.volume, rel=1e-3)
    assert inst.mass_kg == pytest.approx(0.180, rel=1e-6)
    notes = " ".join(inst.notes)
    assert "units: mm (assumed" in notes and "merged" in notes and "closed 1 hole" in notes
    lo, hi = read_obj(inst.body_mesh).bounds
    assert lo[2] == pytest.approx(0.0, abs=1e-9) and np.abs(lo[:2] + hi[:2]).max() <= 2e-6
    with pytest.raises(MeshImportError, match="already exists"):
        import_mesh(path, "apple", root=tmp_path / "root")
    other = import_mesh(path, "apple", name="apple-second-scan", root=tmp_path / "root")
    assert other.density_kg_m3 == pytest.approx(865.0)  # catalog nominal without a mass


def test_refuses_an_open_bowl(tmp_path):
    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.04)
    bowl = trimesh.Trimesh(ball.vertices, ball.faces[ball.triangles_center[:, 2] < 0.01])
    bowl.export(tmp_path / "bowl.stl")
    with pytest.raises(MeshImportError, match="hopelessly open"):
        import_mesh(tmp_path / "bowl.stl", "apple", root=tmp_path)


def _nan_ball() -> trimesh.Trimesh:
    ball = trimesh.creation.icosphere(radius=0.04)
    vertices = ball.vertices.copy()
    vertices[0] = np.nan
    return trimesh.Trimesh(vertices, ball.faces, process=False)


@pytest.mark.parametrize(("scan", "message"), [
    (lambda: trimesh.creation.box((0.08, 0.07, 0.0001)),
     "flat or thin: its smallest extent is 0.1 mm, 0.0014x the apple's smallest nominal "
     "dimension (72 mm); at least 1/3 of it (24.0 mm) is accepted"),
    (lambda: trimesh.creation.box((0.08, 0.07, 0.002)).apply_transform(
        trimesh.transformations.rotation_matrix(0.7, [1, 1, 0])), "smallest extent is 2 mm"),
    (lambda: trimesh.Trimesh([[0, 0, 0], [.08, 0, 0], [.08, .08, 0], [0, .08, 0]],
                             [[0, 1, 2], [0, 2, 3]]), "smallest extent is 0 mm"),
    (_nan_ball, "has 1 vertices with a coordinate that is not a finite number"),
])
def test_refuses_flat_thin_and_non_finite_meshes(tmp_path, scan, message):
    scan().export(tmp_path / "scan.obj")
    with pytest.raises(MeshImportError, match=re.escape(message)):
        import_mesh(tmp_path / "scan.obj", "apple", root=tmp_path / "root")
    assert not (tmp_path / "root").exists() or not store.list_instances(tmp_path / "root")


def test_refuses_a_point_cloud(apple, tmp_path):
    trimesh.PointCloud(read_obj(apple.body_mesh).vertices).export(tmp_path / "cloud.ply")
    with pytest.raises(MeshImportError, match="point cloud"):
        import_mesh(tmp_path / "cloud.ply", "apple", root=tmp_path)


def test_refuses_an_absurd_size(apple, tmp_path):
    body = read_obj(apple.body_mesh)
    trimesh.Trimesh(body.vertices * 1e6, body.faces).export(tmp_path / "huge.stl")
    with pytest.raises(MeshImportError, match="size implausible"):
        import_mesh(tmp_path / "huge.stl", "apple", root=tmp_path)


def test_refuses_empty_and_missing_files_and_implausible_mass(apple, tmp_path):
    (tmp_path / "empty.obj").write_text("")
    with pytest.raises(MeshImportError, match="no triangles"):
        import_mesh(tmp_path / "empty.obj", "apple", root=tmp_path)
    with pytest.raises(MeshImportError, match="does not exist"):
        import_mesh(tmp_path / "nothing.obj", "apple", root=tmp_path)
    with pytest.raises(MeshImportError, match="implausible"):
        import_mesh(apple.body_mesh, "apple", mass_g=2000.0, root=tmp_path)


def test_decimates_a_dense_scan(apple, tmp_path):
    dense = read_obj(apple.body_mesh).subdivide()  # about 4x the vertices, same surface
    assert len(dense.vertices) > 15_000
    write_obj(tmp_path / "dense.obj", dense)
    inst = import_mesh(tmp_path / "dense.obj", "apple", root=tmp_path / "root")
    assert len(read_obj(inst.body_mesh).vertices) <= 12_000
    assert any("decimated" in n for n in inst.notes)


@pytest.mark.parametrize("bad", ["../../x", "sub/dir", "..", ".hidden", "a b", "", "x" * 65])
def test_names_are_single_safe_path_components(apple, tmp_path, bad):
    path = write_obj(tmp_path / "scan.obj", read_obj(apple.body_mesh))
    with pytest.raises(MeshImportError, match="invalid instance name"):
        import_mesh(path, "apple", name=bad, root=tmp_path / "root")
    assert not (tmp_path / "x").exists() and not (tmp_path / "root").exists()


def test_generated_names_are_reserved(apple, tmp_path):
    path = write_obj(tmp_path / "scan.obj", read_obj(apple.body_mesh))
    with pytest.raises(MeshImportError, match="reserved for generated instances"):
        import_mesh(path, "apple", name="apple-007", root=tmp_path / "root")


def test_an_earlier_import_is_replaced_only_with_force(apple, tmp_path):
    body = read_obj(apple.body_mesh)
    path = write_obj(tmp_path / "scan.obj", body)
    first = import_mesh(path, "apple", name="mine", root=tmp_path / "root")
    with pytest.raises(MeshImportError, match="already exists.*--force"):
        import_mesh(path, "apple", name="mine", root=tmp_path / "root")
    assert store.load_instance(first.directory) == first  # untouched
    pear = import_mesh(path, "nectarine", name="mine", root=tmp_path / "root", force=True)
    assert [d.name for d in store.list_instances(tmp_path / "root")] == ["mine"]
    assert pear.produce == "nectarine" and not first.directory.exists()


def test_inches_read_as_centimetres_are_warned_and_units_can_be_given(apple, tmp_path):
    body = read_obj(apple.body_mesh)
    inches = write_obj(tmp_path / "inches.obj",
                       trimesh.Trimesh(body.vertices / 0.0254, body.faces, process=False))
    guessed = import_mesh(inches, "apple", root=tmp_path / "root")
    info = store.read_meta(guessed.directory)["import"]
    assert info["units"] == "cm" and re.search(r"= 0\.3\dx the nominal apple", info["size"])
    assert len(info["warnings"]) == 1 and "edge of the plausible range" in info["warnings"][0]
    assert "--units" in info["warnings"][0]
    given = import_mesh(inches, "apple", root=tmp_path / "root", units="in", force=True)
    info = store.read_meta(given.directory)["import"]
    assert info["units"] == "in" and "(given)" in info["size"] and info["warnings"] == []
    assert given.volume_m3 == pytest.approx(body.volume, rel=1e-3)
