"""The real-scans suite: the repository's scans (data/scans) imported on first use and reused
by later runs, a refused row reported with its reason, and a missing scans folder named with
its fix before any work."""

from __future__ import annotations

import shutil

import pytest

from dfgrasp import paths
from dfgrasp.bench import assets
from dfgrasp.bench.assets import suite_refs
from dfgrasp.bench.listing import list_suites
from dfgrasp.bench.report import write_report
from dfgrasp.bench.results import read_rows
from dfgrasp.bench.run_folder import read_run_json
from dfgrasp.bench.runner import run
from dfgrasp.bench.suite import ALL_METHODS, Suite, load_suite
from dfgrasp.cli import main
from dfgrasp.errors import AssetError, ConfigError, UnknownNameError
from dfgrasp.produce.manifest import read_manifest
from tests.bench.conftest import REAL_SCANS_SUBSET
from tests.bench.hermetic import by_key, offline_env

SCANS = paths.REPO_ROOT / "data" / "scans"
ORACLE = dict(methods=("oracle",), force_laws=("coulomb",))


@pytest.fixture(autouse=True)
def env(monkeypatch, tmp_path):
    offline_env(monkeypatch, tmp_path)


def test_the_suite_is_every_shipped_scan_under_coulomb_and_deligrasp():
    suite = load_suite("real-scans")
    assert paths.scans_manifest(suite.scans) == SCANS / "scans.csv"
    rows = {r.name: r.type_name for r in read_manifest(SCANS / "scans.csv", SCANS)}
    assert rows == {"ycb-banana": "banana", "ycb-strawberry": "strawberry", "ycb-apple": "apple",
                    "ycb-lemon": "lemon", "ycb-peach": "nectarine", "ycb-pear": "avocado",
                    "ycb-orange": "orange", "ycb-plum": "nectarine",
                    "drake-bell-pepper": "bell-pepper"}
    assert suite.methods == ALL_METHODS and suite.force_laws == ("coulomb", "deligrasp")
    assert suite.models == ("table",) and suite.calibration_fraction == 0
    for shipped in ("README.md", "ycb/LICENSE.md", "drake/LICENSE"):  # sources and licences
        assert (SCANS / shipped).is_file(), shipped
    listed = next(line for line in list_suites().splitlines() if line.startswith("real-scans"))
    assert listed.split()[1:3] == ["scans", "-"]  # no types x instances


def test_the_first_run_imports_each_scan_once_and_a_second_reuses_them(real_scans_run, tmp_path,
                                                                        monkeypatch):
    store, first, imported = real_scans_run
    assert imported == list(REAL_SCANS_SUBSET)
    assert sorted(d.name for d in store.glob("*/*")) == sorted(REAL_SCANS_SUBSET)
    calls = []
    monkeypatch.setattr(assets, "import_mesh", lambda *a, **k: calls.append(a))
    suite = load_suite("real-scans").replace(instance_names=REAL_SCANS_SUBSET[:1], **ORACLE)
    outcome = run(suite, tmp_path / "again", workers=1, progress=False, asset_root=store)
    assert not calls and outcome.refused == () and outcome.written == 1
    again = by_key(read_rows(tmp_path / "again"))
    assert again == {k: v for k, v in by_key(read_rows(first)).items() if k in again}


def test_a_refused_scan_is_in_the_report_with_its_reason(real_scans_run, tmp_path):
    store, _, _ = real_scans_run
    folder = tmp_path / "scans"
    shutil.copytree(SCANS / "ycb" / "012_strawberry", folder / "strawberry")
    (folder / "broken.obj").write_text("not a mesh\n")
    (folder / "scans.csv").write_text(
        "file,type,mass_g,name\n"
        "strawberry/textured.obj,strawberry,,ycb-strawberry\n"  # the store's import: reused
        "broken.obj,apple,,broken-apple\n"
        "strawberry/textured.obj,avocado,,ycb-pear\n")  # the store's ycb-pear is another file
    suite = Suite(name="my-scans", scans=str(folder / "scans.csv"), **ORACLE)
    outcome = run(suite, tmp_path / "run", workers=1, progress=False, asset_root=store)
    assert [(r.name, r.file, r.line) for r in outcome.refused] == [
        ("broken-apple", "broken.obj", 3), ("ycb-pear", "strawberry/textured.obj", 4)]
    broken, other = (r.reason for r in outcome.refused)
    assert "broken.obj holds no triangles" in broken
    assert other.startswith("the store's ycb-pear (") and "another file (its SHA-256 differs)" \
        in other and "--force" in other
    assert {r.instance for r in read_rows(tmp_path / "run")} == {"ycb-strawberry"}
    assert [r["name"] for r in read_run_json(tmp_path / "run")["scans_refused"]] == [
        "broken-apple", "ycb-pear"]
    report = write_report(tmp_path / "run")
    summary = report.markdown.read_text()
    assert "REFUSED: 2 scan(s) of the suite's manifest could not be imported" in summary
    assert f"broken-apple (broken.obj, line 3): {broken}" in report.summary_text
    assert "| broken-apple | apple | — | — | — | refused on import: " in summary
    assert "| ycb-strawberry | strawberry | 48.3 | 0.46 | 4.0 | ok | 1 of 1 |" in summary


def test_rows_are_picked_by_name_and_the_suite_selects_its_own_instances(tmp_path):
    suite = load_suite("real-scans")
    with pytest.raises(UnknownNameError, match="ycb-kiwi: not a row of the scans manifest "
                       ".*; its rows: ycb-banana, ycb-strawberry, "):
        suite_refs(suite.replace(instance_names=("ycb-kiwi",)), tmp_path)
    with pytest.raises(ConfigError, match="selects the instances .*drop produce and categories"):
        suite.replace(produce=("apple",))
    with pytest.raises(ConfigError, match="deformable variant; ycb-banana, ycb-lemon"):
        suite_refs(suite.replace(instance_names=("ycb-apple", "ycb-banana", "ycb-lemon"),
                                 deformable=True), tmp_path)
    assert not list(tmp_path.glob("*/*"))  # nothing imported


def test_a_missing_scans_folder_is_named_with_its_fix_before_any_work(tmp_path, monkeypatch):
    gone = load_suite("real-scans").replace(scans="data/moved/scans.csv")
    with pytest.raises(AssetError, match=r"data/moved/scans.csv does not exist \(its folder "
                       r".*data/moved holds it beside the scans\); restore it \(`git checkout"):
        suite_refs(gone, tmp_path)
    monkeypatch.setattr(paths, "in_checkout", lambda: False)  # an installed wheel
    with pytest.raises(AssetError, match="the scans manifest data/scans/scans.csv is in the "
                       "dfgrasp repository, not in the installed package; clone the repository"):
        run(load_suite("real-scans"), out=tmp_path / "runs", progress=False)
    assert not (tmp_path / "runs").exists()


def test_perception_measures_a_suites_scans_and_refuses_a_second_selection(real_scans_run,
                                                                          capsys, monkeypatch,
                                                                          tmp_path):
    store, _, _ = real_scans_run
    monkeypatch.setenv("DFGRASP_ASSETS_DIR", str(store))
    code = main(["perception", "--suite", "real-scans", "--produce", "apple"])
    assert code == 2 and ("scans = 'data/scans/scans.csv' selects the instances (the "
                          "manifest's rows): drop produce") in capsys.readouterr().err
    code = main(["perception", "--suite", "real-scans", "--instance-names", "ycb-strawberry",
                 "--out", str(tmp_path / "per")])
    out = capsys.readouterr().out
    assert code == 0 and "| ycb-strawberry (imported) | strawberry | learned |" in out
    assert sorted(d.name for d in store.glob("*/*")) == sorted(REAL_SCANS_SUBSET)  # reused
