"""The `bench` command line: listings, refusals of unknown names, mesh import, view."""

from __future__ import annotations

import re

import numpy as np
import pytest
import trimesh

from dfgrasp.bench.command_args import narrowing
from dfgrasp.bench.suite import load_suite, suite_names
from dfgrasp.cli import _parser, main
from dfgrasp.methods import METHODS
from dfgrasp.perception import DETECTORS, ESTIMATORS
from dfgrasp.produce.catalog import CATEGORIES, catalog
from dfgrasp.produce.objio import write_obj
from dfgrasp.produce.store import load_instance
from dfgrasp.reasoning.force_laws import FORCE_LAWS
from dfgrasp.reasoning.models.registry import known_names
from dfgrasp.viz import view
from tests.bench.hermetic import offline_env


@pytest.fixture(autouse=True)
def env(monkeypatch, tmp_path):
    offline_env(monkeypatch, tmp_path)


def _bench(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _rows(out: str) -> dict[str, str]:
    """First cell -> whole line, for the lines of a text table or list."""
    return {line.split()[0]: line for line in out.splitlines() if line.strip()}


@pytest.mark.parametrize(("what", "names"), [
    ("produce", list(catalog())),
    ("models", known_names()),
    ("methods", METHODS.names()),
    ("suites", suite_names()),
    ("force-laws", FORCE_LAWS.names()),
    ("estimators", ESTIMATORS.names()),
    ("detectors", DETECTORS.names()),
])
def test_list_prints_one_line_per_name(capsys, what, names):
    code, out, _ = _bench(capsys, "list", what)
    assert code == 0
    rows = _rows(out)
    if what == "produce":  # the category comes first
        rows = {line.split()[1]: line for line in out.splitlines()[2:]}
        assert {line.split()[0] for line in out.splitlines()[2:]} == set(CATEGORIES)
    missing = [n for n in names if n not in rows]
    assert not missing, out
    assert len(names) >= 3 and len(out.splitlines()) <= len(names) + 2  # a header, no more


def test_list_models_says_which_are_ready_and_why_not(capsys, monkeypatch):
    out = _bench(capsys, "list", "models")[1]
    rows = _rows(out)
    assert "offline" in rows["table"] and "offline" in rows["naive"]
    images = out.splitlines()[0].index("images")  # the column saying which models see
    assert {n: rows[n][images:images + 3].strip() for n in ("gpt4o", "qwen2.5-vl-7b", "table",
                                                            "qwen14b")} == \
        {"gpt4o": "yes", "qwen2.5-vl-7b": "yes", "table": "no", "qwen14b": "no"}
    assert "no" in rows["gpt4o"].split() and "DFGRASP_GPT4O_API_KEY or OPENAI_API_KEY" in \
        rows["gpt4o"]
    monkeypatch.setenv("DFGRASP_CLAUDE_3_5_SONNET_API_KEY", "sk-ant-secret-123")
    out = _bench(capsys, "list", "models")[1]
    claude = _rows(out)["claude-3.5-sonnet"]
    assert "yes" in claude.split() and "key from DFGRASP_CLAUDE_3_5_SONNET_API_KEY" in claude
    assert "secret" not in out  # the key itself is never printed


def test_list_force_laws_shows_the_formulas(capsys):
    rows = _rows(_bench(capsys, "list", "force-laws")[1])
    assert "mu * m * g" in rows["paper"] and "m * g / mu" in rows["deligrasp"]
    assert "m * g / (2 * mu) * safety factor" in rows["coulomb"]


BAD_SUITE = "instances = 1\nworkerz = 3\n"


@pytest.mark.parametrize(("option", "bad", "message", "valid"), [
    ("--models", "gpt5", "unknown model 'gpt5'", known_names()),
    ("--methods", "magic", "unknown method 'magic'", METHODS.names()),
    ("--suite", "nosuch", "unknown suite 'nosuch'", suite_names()),
    ("--suite", "bad.toml", "workerz = 3: unknown key", ["instances", "models", "force_laws"]),
    ("--produce", "strawbery", "unknown produce type 'strawbery'", list(catalog())),
    ("--force-laws", "hooke", "unknown force law 'hooke'", FORCE_LAWS.names()),
])
def test_run_with_an_unknown_name_exits_2_listing_the_valid_ones(
        capsys, tmp_path, monkeypatch, option, bad, message, valid):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "bad.toml").write_text(BAD_SUITE)
    code, out, err = _bench(capsys, "run", option, bad, "--out", str(tmp_path / "runs"),
                            "--no-progress")
    assert code == 2 and not out
    assert err.startswith("bench: error: ") and message in err
    listed = err.split("known: ")[-1] if "known: " in err else err.split("valid keys: ")[-1]
    assert [v for v in valid if v not in re.split(r",\s*", listed.strip())] == []
    assert not (tmp_path / "runs").exists() and not (tmp_path / "default-assets").exists()


def test_assets_import_of_a_small_obj_makes_a_loadable_instance(capsys, tmp_path):
    mesh = trimesh.creation.icosphere(subdivisions=4)  # 2562 vertices, a 66 x 62 x 58 mm plum
    mesh.apply_scale(np.array([33.0, 31.0, 29.0]))  # millimetres, as scanners often write
    path = write_obj(tmp_path / "My Plum.obj", mesh)
    code, out, _ = _bench(capsys, "assets", "import", str(path), "--type", "nectarine",
                          "--mass-g", "120")
    assert code == 0
    name = out.strip().splitlines()[-1]
    assert name == "nectarine-import-my-plum"
    inst = load_instance(tmp_path / "default-assets" / "nectarine" / name)
    assert inst.name == name and inst.source == "imported" and inst.produce == "nectarine"
    assert inst.mass_kg == pytest.approx(0.120, rel=1e-5)  # mass from the rounded vertices
    assert inst.volume_m3 == pytest.approx(mesh.volume * 1e-9, rel=1e-3)  # mm^3 -> m^3
    assert inst.ref_force_n is not None and inst.ref_force_n > 0  # measured on import
    assert name in _rows(out) and "units: mm (assumed" in " ".join(inst.notes)
    assert "units: mm (assumed, closest to the catalog's nominal size); size 66.0 x 62.0 x 58.0 mm" in out


@pytest.mark.parametrize("episode", [None, "strawberry"], ids=["no-episode", "a-key"])
def test_view_on_a_run_without_recordings_explains(capsys, synthetic_run, episode):
    code, out, _ = _bench(capsys, "view", str(synthetic_run), *([episode] if episode else []))
    assert code == 1
    assert "no recording matches" in out and "bench run --record" in out


def test_view_without_an_episode_opens_the_only_recording_or_lists_them(
        capsys, synthetic_run, monkeypatch):
    monkeypatch.setattr(view, "viewer", lambda: None)  # no rerun viewer: it says where to get one
    folder = synthetic_run / view.RECORDINGS_DIR
    folder.mkdir()
    first = view.recording_path(folder, "apple-s0000|table|paper|paper|tabletop|s0|r0|rigid")
    first.write_bytes(b"rrd")
    code, out, _ = _bench(capsys, "view", str(synthetic_run))
    assert code == 0 and str(first) in out and "pip install rerun-sdk" in out
    view.recording_path(folder, "apple-s0001|table|paper|paper|tabletop|s1|r0|rigid") \
        .write_bytes(b"rrd")
    code, out, _ = _bench(capsys, "view", str(synthetic_run))
    assert code == 2 and "2 recordings match" in out and first.stem in out


def test_instance_table_summarises_f_min_against_coulomb():
    from types import SimpleNamespace

    from dfgrasp.bench.listing import instance_table

    def inst(name, ratio):
        coulomb = 0.1 * 9.81 / (2 * 0.5)
        return SimpleNamespace(name=name, category="round-fruits", volume_m3=1e-4, mass_kg=0.1,
                               friction=0.5, ref_force_n=ratio * coulomb, crush_force_n=20.0)

    text = instance_table([inst("a", 1.0), inst("b", 1.05), inst("c", 2.0)])
    assert text.splitlines()[-1] == ("F_min / (m g / 2 mu): median 1.05, 2 of 3 within 10%, "
                                     "range 1.00 to 2.00")


@pytest.mark.parametrize("flag, noise", [((), True), (("--no-depth-noise",), False)])
def test_perception_renders_with_the_d435_noise_unless_told_not_to(capsys, monkeypatch, tmp_path,
                                                                   flag, noise):
    """The issue's protocol (and every episode) is noise on; `--no-depth-noise` measures the
    estimators on exact depth."""
    from dfgrasp.bench import perception_report
    from dfgrasp.env import instances
    from dfgrasp.sim.depth_noise import D435

    seen = {}
    monkeypatch.setattr(instances, "ensure", lambda refs, **_: [])
    monkeypatch.setattr(perception_report, "perception_report",
                        lambda insts, out, depth_noise=None, **_: seen.setdefault("noise",
                                                                                   depth_noise))
    code, _, err = _bench(capsys, "perception", "--produce", "apple", "--out", str(tmp_path), *flag)
    assert code == 0, err
    assert seen["noise"] is (D435 if noise else None)


@pytest.mark.parametrize(("argv", "message"), [
    (["assets", "generate", "--instances", "0"], "--instances: must be an integer >= 1, got '0'"),
    (["perception", "--instances", "-1"], "--instances: must be an integer >= 1, got '-1'"),
    (["run", "--instances", "0"], "--instances: must be an integer >= 1"),
    (["run", "--workers", "0"], "--workers: must be an integer >= 1, got '0'"),
    (["run", "--limit", "-1"], "--limit: must be an integer >= 0, got '-1'"),
    (["run", "--seed", "-1"], "--seed: must be an integer >= 0, got '-1'"),
    (["run", "--llm-timeout", "nan"], "--llm-timeout: must be a number > 0, got 'nan'"),
    (["dataset", "volume", "--out", "d", "--seeds", "0"], "--seeds: must be an integer >= 1"),
    (["dataset", "volume", "--out", "d", "--placements", "0"], "--placements: must be an integer"),
    (["dataset", "grasp", "--out", "d", "--candidates", "0"], "--candidates: must be an integer"),
    (["dataset", "grasp", "--out", "d", "--seed-base", "-5"], "--seed-base: must be an integer"),
    (["train", "volume", "--data", "d", "--epochs", "0"], "--epochs: must be an integer >= 1"),
    (["assets", "import", "x.obj", "--type", "apple", "--mass-g", "-3"],
     "--mass-g: must be a number > 0"),
    (["perception", "--instance-names", "apple-000,apple-000"],
     "--instance-names: names apple-000 more than once; name each once"),
    (["run", "--methods", "oracle,oracle"], "--methods: names oracle more than once"),
])
def test_a_numeric_option_out_of_range_is_a_usage_error_naming_the_range(
        capsys, tmp_path, monkeypatch, argv, message):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert message in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []  # no run folder, no instance, no dataset


@pytest.mark.parametrize(("flags", "produce", "categories"), [
    (["--categories", "berries"], (), ("berries",)),  # the suite's own types give way
    (["--produce", "apple"], ("apple",), ()),  # and its categories to named types
    (["--instances", "1"], None, None),  # neither is touched
])
def test_produce_and_categories_flags_narrow_a_suite_in_run_and_perception(
        flags, produce, categories):
    smoke = load_suite("smoke")
    for command in ("run", "perception"):
        args = _parser().parse_args([command, "--suite", "smoke", *flags])
        suite = smoke.replace(**narrowing(args))
        assert suite.produce == (smoke.produce if produce is None else produce)
        assert suite.categories == (smoke.categories if categories is None else categories)


def test_both_produce_and_categories_is_refused_before_any_work(capsys, tmp_path):
    code = main(["run", "--produce", "apple", "--categories", "berries",
                 "--out", str(tmp_path / "runs")])
    assert code == 2 and "produce and categories both select the types; give one" in (
        capsys.readouterr().err)
    assert not (tmp_path / "runs").exists()
