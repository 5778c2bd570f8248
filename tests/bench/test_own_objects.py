"""The user's own objects in every command: batch import, `bench list instances`, runs and
perception by instance name or `--imported`, compare and check on them, and `--limit` / resume
preparing only the instances their episodes need."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from PIL import Image

from dfgrasp.bench import runner
from dfgrasp.env.instances import named_refs
from dfgrasp.bench.results import read_rows
from dfgrasp.bench.suite import Suite, load_suite
from dfgrasp.cli import main
from dfgrasp.errors import UnknownNameError
from dfgrasp.produce.store import list_instances, load_instance, read_meta
from tests.bench.hermetic import offline_env


@pytest.fixture(autouse=True)
def env(monkeypatch, tmp_path):
    offline_env(monkeypatch, tmp_path)
    monkeypatch.chdir(tmp_path)


def _bench(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _coloured_sphere(radius: float) -> trimesh.Trimesh:
    """A sphere in a red and green 3D checkerboard of cells radius / 2.5 wide (vertex colours),
    so that every view of it shows both colours."""
    mesh = trimesh.creation.icosphere(subdivisions=4, radius=radius)
    cell = np.floor(mesh.vertices / (radius / 2.5)).sum(axis=1) % 2 == 0
    rgba = np.where(cell[:, None], [[210, 30, 30, 255]], [[30, 190, 40, 255]])
    mesh.visual = trimesh.visual.ColorVisuals(mesh, vertex_colors=rgba.astype(np.uint8))
    return mesh


def _textured_capsule() -> trimesh.Trimesh:
    """A banana-sized capsule in metres with a yellow-to-brown texture along its length."""
    mesh = trimesh.creation.capsule(height=0.12, radius=0.018, count=[48, 48])
    uv = np.column_stack([mesh.vertices[:, 2] / 0.16 + 0.5, np.full(len(mesh.vertices), 0.5)])
    ramp = np.linspace(0, 1, 32)[None, :, None]
    image = (np.array([230, 200, 40]) * (1 - ramp) + np.array([110, 60, 20]) * ramp)
    image = Image.fromarray(np.repeat(image, 8, axis=0).astype(np.uint8))
    return trimesh.Trimesh(mesh.vertices, mesh.faces, process=False,
                           visual=trimesh.visual.TextureVisuals(uv=uv, image=image))


@pytest.fixture
def scans(tmp_path):
    """A folder of scans in four formats and a manifest with two scans that are refused (a
    flat one and one too large for its type) among them."""
    folder = tmp_path / "scans"
    folder.mkdir()
    _coloured_sphere(3.8).export(folder / "apple one.ply")  # centimetres, vertex colours
    _textured_capsule().export(folder / "banana.glb")  # metres, texture
    trimesh.creation.icosphere(subdivisions=4, radius=40.0).export(folder / "orange.stl")  # mm
    _coloured_sphere(0.013).export(folder / "grape.obj")  # metres, vertex colours in the OBJ
    trimesh.creation.box((0.08, 0.07, 0.0001)).export(folder / "flat.stl")  # 0.1 mm thick
    (folder / "scans.csv").write_text(
        "file,type,mass_g,name\n"
        "apple one.ply,apple,180,my-apple\n"
        "banana.glb,banana,,\n"
        "flat.stl,apple,,\n"
        "orange.stl,orange,,\n"
        "grape.obj,grape,,\n"
        "orange.stl,grape,,huge-grape\n"
    )
    return folder


def test_batch_import_reports_every_row_and_goes_on_past_failures(capsys, scans, tmp_path):
    code, out, _ = _bench(capsys, "assets", "import", str(scans), "--manifest",
                          str(scans / "scans.csv"))
    assert code == 1  # some rows were refused
    lines = out.splitlines()
    assert "imported: apple one.ply (line 2) as my-apple" in lines
    assert "imported: banana.glb (line 3) as banana-import-banana" in lines
    assert any(line.startswith("refused: flat.stl (line 4): the mesh is flat or thin: its "
                               "smallest extent is 0.1 mm") for line in lines)
    assert "imported: orange.stl (line 5) as orange-import-orange" in lines
    assert "imported: grape.obj (line 6) as grape-import-grape" in lines
    assert any(line.startswith("refused: orange.stl (line 7): size implausible for grape")
               for line in lines)
    assert "4 imported, 2 refused, of 6 rows" in out
    assert "my-apple: units: cm (assumed" in out and "units: mm (assumed" in out
    names = {d.name for d in list_instances(tmp_path / "default-assets")}
    assert names == {"my-apple", "banana-import-banana", "orange-import-orange",
                     "grape-import-grape"}
    apple = load_instance(tmp_path / "default-assets" / "apple" / "my-apple")
    assert apple.mass_kg == pytest.approx(0.180, rel=1e-5) and apple.ref_force_n > 0


def test_a_hostile_manifest_lists_every_bad_row_and_imports_nothing(capsys, scans, tmp_path):
    outside = tmp_path / "outside.stl"
    trimesh.creation.icosphere(radius=0.04).export(outside)
    (scans / "bad.csv").write_text(
        "file,type,mass_g,name\n"
        "apple one.ply,apple,180,my-apple\n"  # good, but not imported: the manifest is bad
        "../outside.stl,apple,,\n"
        f"{outside},apple,,abs\n"
        ",apple,,\n"
        "missing.obj,apple,,\n"
        "orange.stl,oragne,,typo\n"
        "grape.obj,grape,heavy,\n"
        "banana.glb,banana,,my-apple\n"
    )
    code, out, err = _bench(capsys, "assets", "import", "scans", "--manifest", "scans/bad.csv")
    assert code == 2 and len(err.splitlines()) == 1, err
    assert err.startswith("bench: error: manifest scans/bad.csv has 7 bad row(s), so nothing "
                          "was imported: line 3: file '../outside.stl' lies outside the folder "
                          "scans; ")
    for part in ("line 4: file '/", "outside.stl' lies outside the folder scans; name the scans",
                 "line 5: the file cell is empty", "line 6: file 'missing.obj' does not exist in scans",
                 "line 7: unknown produce type 'oragne'",
                 "line 8: mass_g 'heavy' is not a positive number of grams",
                 "line 9: the name 'my-apple' is line 2's too"):
        assert part in err, (part, err)
    assert not list_instances(tmp_path / "default-assets")


def test_a_manifest_saved_with_a_byte_order_mark_reads_its_columns(capsys, scans, tmp_path):
    (scans / "bom.csv").write_text("file,type\ngrape.obj,grape\n", encoding="utf-8-sig")
    code, out, err = _bench(capsys, "assets", "import", "scans", "--manifest", "scans/bom.csv")
    assert code == 0, err
    assert "imported: grape.obj (line 2) as grape-import-grape" in out


def test_scan_colours_reach_the_instance_the_camera_and_the_recording(capsys, scans, tmp_path):
    from dfgrasp.produce.catalog import catalog, label
    from dfgrasp.sim.camera import Cameras
    from dfgrasp.sim.observe import observe
    from dfgrasp.sim.scene import Placement, Scene
    from dfgrasp.viz.geometry import load_part

    _bench(capsys, "assets", "import", str(scans), "--manifest", str(scans / "scans.csv"))
    root = tmp_path / "default-assets"
    apple = load_instance(root / "apple" / "my-apple")
    banana = load_instance(root / "banana" / "banana-import-banana")
    orange = load_instance(root / "orange" / "orange-import-orange")
    assert apple.visual_parts[0].texture is not None and banana.visual_parts[0].texture is not None
    assert orange.visual_parts[0].texture is None  # an STL has no colours: the type's own
    assert "texture" in read_meta(banana.directory)["import"]["colour"]

    drawn = load_part(apple.visual_parts[0]).vertex_rgba  # the recording's colours
    red = (drawn[:, 0] > 0.7) & (drawn[:, 1] < 0.2)
    green = (drawn[:, 1] > 0.6) & (drawn[:, 0] < 0.2)
    assert red.mean() > 0.25 and green.mean() > 0.25

    scene = Scene("tabletop", [Placement(apple, (0.0, 0.0), 0.0)])
    scene.settle()
    with Cameras(scene, 320, 240) as cams:
        obs = observe(scene, cams, tuple(label(n) for n in catalog()), depth_noise=None,
                      rng=np.random.default_rng(0))
    pixels = np.concatenate([f.rgb[f.segmentation == 1] for f in obs.frames]).astype(int)
    shades = {"red": (pixels[:, 0] > pixels[:, 1] + 60).mean(),
              "green": (pixels[:, 1] > pixels[:, 0] + 60).mean()}
    assert shades["red"] > 0.2 and shades["green"] > 0.2, shades  # both halves, not one flat colour

    banana_px = load_part(banana.visual_parts[0]).vertex_rgba
    assert np.ptp(banana_px[:, 1]) > 0.3  # yellow to brown along the texture, not one colour


def test_list_instances_shows_source_and_why_a_window_is_empty(capsys, tmp_path):
    wide = tmp_path / "wide.stl"
    trimesh.creation.box((0.26, 0.23, 0.10)).export(wide)  # wider than the 200 mm opening
    code, out, _ = _bench(capsys, "assets", "import", str(wide), "--type", "chinese-cabbage")
    assert code == 0
    assert "empty safe window: chinese-cabbage-import-wide: no holding force found" in out
    assert "the gripper opens 200 mm" in out
    code, out, _ = _bench(capsys, "list", "instances")
    assert code == 0
    row = next(line for line in out.splitlines() if line.startswith("chinese-cabbage-import-wide"))
    assert "imported" in row and "empty" in row and "gripper opens 200 mm" in row
    assert "1 instances (1 imported)" in out


@pytest.fixture
def imported(tmp_path):
    from dfgrasp.bench.assets import import_scan

    root = tmp_path / "default-assets"
    path = tmp_path / "plum.ply"
    _coloured_sphere(3.3).export(path)
    return import_scan(path, "nectarine", mass_g=130, name="my-plum", root=root)


def test_run_by_name_mixes_imported_and_generated_and_marks_imported_rows(
        capsys, imported, tmp_path):
    code, out, err = _bench(capsys, "run", "--instance-names", "my-plum,cherry-001",
                            "--methods", "oracle", "--no-progress", "--workers", "1",
                            "--record", "--out", str(tmp_path / "runs"))
    assert code == 0, err
    run_dir = next((tmp_path / "runs").iterdir())
    recorded = {p.name for p in (run_dir / "recordings").glob("*.rrd")}
    assert any("my-plum" in n for n in recorded) and any("cherry-001" in n for n in recorded)
    rows = read_rows(run_dir)
    assert {(r.instance, r.source) for r in rows} == {("my-plum", "imported"),
                                                      ("cherry-001", "generated")}
    summary = (run_dir / "report" / "summary.md").read_text()
    assert "## Imported instances" in summary and "| my-plum (imported) | nectarine |" in summary
    assert "cherry-001 (imported)" not in summary
    suite = json.loads((run_dir / "run.json").read_text())["suite"]
    assert suite["instance_names"] == ["my-plum", "cherry-001"]  # so --resume runs the same

    code, out, _ = _bench(capsys, "run", "--imported", "--methods", "oracle", "--no-progress",
                          "--workers", "1", "--out", str(tmp_path / "runs2"))
    assert code == 0
    run2 = next((tmp_path / "runs2").iterdir())
    assert {r.instance for r in read_rows(run2)} == {"my-plum"}
    code, out, _ = _bench(capsys, "compare", str(run_dir), str(run2))
    assert code == 0 and "oracle" in out
    baseline = tmp_path / "imported.json"
    assert _bench(capsys, "check", str(run2), "--baseline", str(baseline), "--write")[0] == 0
    code, out, _ = _bench(capsys, "check", str(run2), "--baseline", str(baseline))
    assert code == 0 and "passed" in out


def test_perception_on_imported_instances(capsys, imported, tmp_path):
    code, out, err = _bench(capsys, "perception", "--imported", "--out", str(tmp_path / "per"),
                            "--yaws", "2")
    assert code == 0, err
    assert "| my-plum (imported) | nectarine | carved | 2 |" in out  # one row over its 2 yaws
    csv = (tmp_path / "per" / "perception_volumes.csv").read_text()
    assert csv.count("my-plum,nectarine,round-fruits,imported,carved") == 2


def test_unknown_instance_names_list_close_matches_before_any_work(capsys, imported, tmp_path):
    code, out, err = _bench(capsys, "run", "--instance-names", "my-plumm", "--methods", "oracle",
                            "--out", str(tmp_path / "runs"))
    assert code == 2 and not out
    assert "unknown instance name(s) 'my-plumm' (close: my-plum)" in err
    assert not (tmp_path / "runs").exists()
    with pytest.raises(UnknownNameError, match="close: my-plum"):
        named_refs(["my-plun"], tmp_path / "default-assets")
    # a generated name in another spelling is pointed to its generated form, stored or not
    with pytest.raises(UnknownNameError, match=r"'apple-s0003' \(close: apple-003\)"):
        named_refs(["apple-s0003"], tmp_path / "default-assets")
    code, _, err = _bench(capsys, "run", "--imported", "--produce", "apple")
    assert code == 2 and "drop --produce" in err


def test_imported_without_imports_says_how_to_import(capsys, tmp_path):
    code, _, err = _bench(capsys, "run", "--imported", "--out", str(tmp_path / "runs"))
    assert code == 2 and "no imported instance" in err and "bench assets import" in err


def test_suite_file_may_name_instances(imported, tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text('instance_names = ["my-plum", "grape-002"]\nmethods = ["oracle"]\n')
    suite = load_suite(str(path))
    assert suite.instance_names == ("my-plum", "grape-002")
    refs = named_refs(suite.instance_names, tmp_path / "default-assets")
    assert [(r.name, r.source, r.seed) for r in refs] == [("my-plum", "imported", None),
                                                         ("grape-002", "generated", 2)]


def test_limit_and_resume_prepare_only_the_instances_they_run(tmp_path):
    root = tmp_path / "assets"
    suite = Suite(produce=("grape", "cherry"), instances=3, methods=("oracle",))
    run_dir = tmp_path / "run"
    first = runner.run(suite, run_dir, limit=2, progress=False, asset_root=root)
    assert first.written == 2
    assert [d.name for d in list_instances(root)] == ["grape-000", "grape-001"]
    again = runner.run(suite, run_dir, limit=1, progress=False, asset_root=root)
    assert again.written == 1 and again.skipped == 2
    assert [d.name for d in list_instances(root)] == ["grape-000", "grape-001", "grape-002"]
    assert {r.instance for r in read_rows(run_dir)} == {"grape-000", "grape-001", "grape-002"}
