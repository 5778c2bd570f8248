"""The report of a synthetic run: its files, the paper's numbers beside ours, empty runs."""

from __future__ import annotations

import csv
import dataclasses

import pytest

from dfgrasp.bench.report import sections, write_report
from dfgrasp.bench.report_tables import vision_table
from dfgrasp.bench.run_metrics import load_run
from dfgrasp.tables import MISSING, Table

from .conftest import suite_for, synthetic_rows, write_run


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    return write_report(write_run(tmp_path_factory.mktemp("run") / "run", synthetic_rows()))


def _csv(report, name: str) -> list[dict[str, str]]:
    return list(csv.DictReader((report.directory / f"{name}.csv").read_text().splitlines()))


def test_writes_markdown_tables_and_plots(report):
    md = report.markdown.read_text()
    for name in ("summary", "mass", "mass_by_category", "force", "outcomes", "force_laws",
                 "volumes"):
        assert (report.directory / f"{name}.csv").stat().st_size > 0
        assert f"({name}.csv)" in md
    assert {p.name for p in report.plots} == {"hit_rate.png", "outcomes.png",
                                             "force_vs_reference.png", "volume_error.png"}
    for png in report.plots:
        assert png.read_bytes()[:4] == b"\x89PNG" and f"]({png.name})" in md


def test_the_header_says_the_scene_and_the_grasp_planner(tmp_path, report):
    md = report.markdown.read_text()
    assert ("scene tabletop, rigid produce; perception: segmentation detector, geometric grasp "
            "planner") in md
    rows = synthetic_rows(instances=1, models=("table",), categories=("berries",))
    suite = suite_for(rows)
    learned = suite.replace(scene="clutter", perception=dataclasses.replace(
        suite.perception, grasp_planner="learned"))
    other = write_report(write_run(tmp_path / "run", rows, learned)).markdown.read_text()
    assert "scene clutter, rigid produce; perception: segmentation detector, learned" in other


def test_paper_numbers_beside_matching_models_only(report):
    rows = {(r["model"], r["category"]): r for r in _csv(report, "mass_by_category")}
    gpt = rows[("gpt4o", "all")]
    assert gpt["paper's perception-fusion MAPE %"] == "88.3"  # Table 1
    assert gpt["paper's reasoning-only STD"] == "1022.9"
    assert rows[("gpt4o", "hollow-produce")]["paper's reasoning-only MAPE %"] == "absent"
    assert rows[("table", "berries")]["paper's perception-fusion MAPE %"] == ""  # no counterpart
    assert "No paper counterpart" in report.markdown.read_text()


def test_force_table_matches_metrics_and_table_3(report):
    rm = load_run(report.directory.parent)
    rows = {(r["model"], r["method"], r["force law"], r["category"]): r
            for r in _csv(report, "force")}
    ours = rm.force[("gpt4o", "paper", "coulomb", "berries")]
    row = rows[("gpt4o", "paper", "coulomb", "berries")]
    assert float(row["hit rate"]) == pytest.approx(ours.hit_rate, abs=5e-4)
    assert float(row["factor"]) == pytest.approx(ours.factor, abs=5e-4)
    assert row["paper's hit rate"] == "0.800"  # the paper's framework, berries
    assert rows[("gpt4o", "deligrasp", "deligrasp", "all")]["paper's hit rate"] == "0.606"
    assert rows[("table", "deligrasp", "deligrasp", "hollow-produce")]["paper's factor"] == \
        "absent"
    assert rows[("-", "oracle", "own", "berries")]["paper's hit rate"] == ""


def test_outcomes_and_law_comparison(report):
    outcomes = {(r["model"], r["method"], r["force law"], r["category"]): r
                for r in _csv(report, "outcomes")}
    assert float(outcomes[("-", "oracle", "own", "all")]["success"]) == 1.0
    laws = _csv(report, "force_laws")
    assert {r["method"] for r in laws} == {"paper", "reasoning-only"}  # the ones with two laws
    assert {"paper success", "coulomb crush"} <= set(laws[0])


def test_summary_text_has_every_series(report):
    text = report.summary_text
    for series in ("paper  ", "reasoning-only", "deligrasp", "fixed-force", "oracle"):
        assert series in text
    assert "mass MAPE" in text and "success" in text and "hit rate" in text


def test_run_without_forces_or_estimates(tmp_path):
    failed = [dataclasses.replace(r, outcome="error", reason="boom", predicted_force_n=None,
                                  est_mass_kg=None, volumes={})
              for r in synthetic_rows(instances=2, categories=("berries",))]
    report = write_report(write_run(tmp_path / "run", failed))
    assert [p.name for p in report.plots] == ["outcomes.png"]
    assert "error" in report.markdown.read_text()


def test_series_without_some_categories(tmp_path):
    rows = [r for r in synthetic_rows(instances=2, models=("table",),
                                      categories=("berries", "round-fruits"))
            if r.method != "deligrasp" or r.category == "berries"]
    report = write_report(write_run(tmp_path / "run", rows))
    assert len(report.plots) == 4
    force = {(r["method"], r["category"]) for r in _csv(report, "force")}
    assert ("deligrasp", "berries") in force and ("deligrasp", "round-fruits") not in force


def test_empty_run(tmp_path):
    report = write_report(write_run(tmp_path / "run", [], suite=None))
    assert "No episodes yet" in report.markdown.read_text()


def test_table_renderings():
    t = Table(("a", "b|c"), (("1", MISSING),))
    assert t.markdown().splitlines()[0] == "| a | b\\|c |"
    assert t.csv() == "a,b|c\n1,\n"
    assert t.text().splitlines()[2] == "1  —"
    with pytest.raises(ValueError):
        Table(("a",), (("1", "2"),))


def test_deformable_runs_report_what_crushed_them(tmp_path, report):
    assert not (report.directory / "damage.csv").exists()  # rigid runs have no damage table
    rows = []
    for r in synthetic_rows(instances=2, models=("table",), categories=("berries",)):
        if r.method != "fixed-force":
            continue
        squeezed = r.instance.endswith("0000")  # one berry past its indentation limit
        rows.append(dataclasses.replace(
            r, deformable=True, outcome="crush" if squeezed else "success",
            crushed_by_force=False, crushed_by_deformation=squeezed,
            peak_indentation_m=1.5e-3 if squeezed else 0.5e-3, indentation_limit_m=1e-3,
            peak_strain=0.05, strain_limit=0.1))
    damage = write_report(write_run(tmp_path / "run", rows))
    by_cat = {r["category"]: r for r in _csv(damage, "damage")}
    assert set(by_cat) == {"berries", "all"}
    assert by_cat["all"]["episodes"] == "2"
    assert by_cat["all"]["crush by force"] == "0.000"
    assert by_cat["all"]["crush by deformation"] == "0.500"
    assert by_cat["all"]["indentation / limit"] == "1.00"  # median of 1.5 and 0.5
    assert by_cat["all"]["max indentation / limit"] == "1.50"
    assert by_cat["all"]["strain / limit"] == "0.50"
    assert "## Damage from deformation" in damage.markdown.read_text()


def test_each_vision_method_stands_beside_its_text_counterpart(tmp_path):
    """`paper-vlm` beside `paper` under each law, `vlm` beside `deligrasp` under deligrasp's;
    `vlm` under a law deligrasp never ran under has no pair. The cells are the run's metrics."""
    text = [r for r in synthetic_rows(instances=3, models=("gpt4o",),
                                      categories=("berries", "round-fruits"))
            if r.method in ("paper", "deligrasp")]
    seeing = {"paper": "paper-vlm", "deligrasp": "vlm"}

    def sighted(r, law):  # the same episode, seen: a better mass, so a hit where it was a slip
        key = r.key.replace(f"|{r.method}|{r.force_law}|", f"|{seeing[r.method]}|{law}|")
        return dataclasses.replace(r, key=key, method=seeing[r.method], force_law=law,
                                   est_mass_kg=r.true_mass_kg * 1.05,
                                   outcome="success" if r.outcome == "slip" else r.outcome)

    rows = text + [sighted(r, r.force_law) for r in text]
    rows += [sighted(r, "coulomb") for r in text if r.method == "deligrasp"]
    suite = dataclasses.replace(suite_for(rows), models=("gpt4o",),
                                methods=("paper", "paper-vlm", "deligrasp", "vlm"),
                                force_laws=("paper", "coulomb", "deligrasp"))
    rm = load_run(write_run(tmp_path / "run", rows, suite))
    (section,) = [s for s in sections(rm) if s.name == "vision"]
    assert section.title == "What seeing adds"
    table = list(csv.DictReader(section.table.csv().splitlines()))
    pairs = {(r["text method"], r["vision method"], r["force law"]) for r in table}
    assert pairs == {("paper", "paper-vlm", "paper"), ("paper", "paper-vlm", "coulomb"),
                     ("deligrasp", "vlm", "deligrasp")}
    assert len(table) == len(pairs) * 3  # two categories and "all"
    for r in table:
        cat = r["category"]
        text_key = ("gpt4o", r["text method"], r["force law"], cat)
        seen_key = ("gpt4o", r["vision method"], r["force law"], cat)
        assert r["text n"] == str(rm.outcomes[text_key].n) == r["vision n"]
        assert r["text success"] == f"{rm.success_rate(text_key):.3f}"
        assert r["vision success"] == f"{rm.success_rate(seen_key):.3f}"
        assert float(r["vision mass MAPE %"]) == pytest.approx(5.0, abs=0.06)
        assert float(r["text mass MAPE %"]) == pytest.approx(rm.mass_mape(text_key), abs=0.06)
    assert vision_table(load_run(write_run(tmp_path / "text", text, suite_for(text)))) is None


def test_the_per_item_table_says_which_safe_windows_are_empty_and_lists_refused_scans(tmp_path):
    from dfgrasp.bench.run_folder import set_refused

    empty = {"strawberry-s0000": None, "strawberry-s0001": 9.0}  # no F_min; F_min above F_crush
    rows = [dataclasses.replace(r, source="imported", ref_force_n=empty.get(r.instance,
                                                                           r.ref_force_n))
            for r in synthetic_rows(instances=3, models=("table",), categories=("berries",))]
    run_dir = write_run(tmp_path / "run", rows)
    set_refused(run_dir, [{"name": "bad-scan", "produce": "apple", "file": "bad.obj", "line": 3,
                           "reason": "bad.obj holds no triangles"}])
    report = write_report(run_dir)
    items = {r["item"]: r for r in _csv(report, "items")}
    assert list(items) == ["strawberry-s0000", "strawberry-s0001", "strawberry-s0002", "bad-scan"]
    assert items["strawberry-s0000"]["safe window"] == "empty: no holding force found"
    assert items["strawberry-s0000"]["F_min N"] == ""  # absent, not zero
    assert items["strawberry-s0001"]["safe window"] == "empty: F_min above F_crush"
    assert items["strawberry-s0002"]["safe window"] == "ok"
    third = [r for r in rows if r.instance == "strawberry-s0002"]
    paper = next(r for r in third if r.method == "paper")
    assert items["strawberry-s0002"]["paper est. g"] == f"{paper.est_mass_kg * 1e3:.1f}"
    assert items["strawberry-s0002"]["mass g"] == f"{paper.true_mass_kg * 1e3:.1f}"
    wins = sum(r.outcome == "success" for r in third)
    assert items["strawberry-s0002"]["success"] == f"{wins} of {len(third)}"
    assert items["bad-scan"]["safe window"] == "refused on import: bad.obj holds no triangles"
    assert items["bad-scan"]["success"] == "" and items["bad-scan"]["mass g"] == ""
    assert "REFUSED: 1 scan(s)" in report.summary_text
    assert "bad-scan (bad.obj, line 3): bad.obj holds no triangles" in report.summary_text
