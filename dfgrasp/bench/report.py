"""`bench report DIR`: a run's metrics in the paper's table layouts, beside the paper's numbers,
then what the paper could not measure (executed outcomes, damage from deformation, force laws
compared on them).

Writes ``DIR/report/``: ``summary.md`` (every table and plot), one CSV per table and the PNGs
of ``plots.py``. The runner calls ``write_report`` at the end of every run and prints
``summary_text``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from dfgrasp.bench import plots
from dfgrasp.bench.report_tables import (MAX_REASON, OUTCOMES, PAPER_ALL_NOTE, damage_table,
                                         force_table, headline, imported_table, item_table,
                                         law_table, mass_table, outcome_table, paper_model_note,
                                         vision_table, volume_table)
from dfgrasp.bench.results import EPISODES_FILE
from dfgrasp.bench.run_folder import refused_scans
from dfgrasp.bench.run_metrics import MAX_LISTED, RunMetrics, line_list, load_run
from dfgrasp.methods import METHODS
from dfgrasp.produce.catalog import CATEGORIES
from dfgrasp.records import Outcome
from dfgrasp.tables import Table

REPORT_DIR = "report"


@dataclass(frozen=True)
class Section:
    title: str
    name: str  # the CSV file stem
    text: str  # what the table shows and how to read it
    table: Table


@dataclass(frozen=True)
class Report:
    directory: Path
    markdown: Path
    csvs: tuple[Path, ...]
    plots: tuple[Path, ...]
    summary_text: str
    errors: int  # episodes with outcome "error"


def _tolerance_text(rm: RunMetrics) -> str:
    cats = [c for c in CATEGORIES if c in rm.categories]
    parts = [f"{c} [-{rm.suite.tolerance(c).lower:g}, +{rm.suite.tolerance(c).upper:g}]"
             for c in cats]
    return "Tolerances (share of F_min below and above): " + "; ".join(parts) + "."


# (title, CSV stem, text, table of a run or None when the run has nothing for it)
OPTIONAL_SECTIONS = (
    ("Damage from deformation (deformable episodes)", "damage",
     "Soft produce as flex bodies: the share crushed by the peak pad force and by indentation "
     "or strain under the pads past their limits (docs/damage_model.md), and the median peak "
     "indentation and strain over their limits (1 is the limit).",
     lambda rm: damage_table(rm) if rm.damage else None),
    ("Force laws compared on executed outcomes", "force_laws",
     "Each method and model that ran under more than one force law, side by side per "
     "category.", law_table),
    ("What seeing adds", "vision",
     "Each vision method beside the same method without the image (`paper-vlm` beside "
     "`paper`, `vlm` beside `deligrasp`), same model, force law and category; the metrics are "
     "those above.", vision_table),
    ("Per item", "items",
     "One line per imported item: its true mass (the scan's volume times its type's density, "
     "unless a mass was given), F_min and F_crush, whether the safe window [F_min, F_crush] is "
     "empty, each method's mass estimate and how many of the item's episodes succeeded; a scan "
     "refused on import ran no episode and is listed with the reason. The planned force and "
     "outcome of every episode are in the next table.", item_table),
    ("Imported instances, per episode", "imported",
     "Every episode on a scan brought in with `bench assets import` or a suite's scans (marked "
     "`(imported)`); they are pooled with the generated instances of their category in the "
     "tables above.", imported_table),
    ("Volume estimation", "volumes",
     "Each perception volume estimator against the true volume, one estimate per instance.",
     lambda rm: volume_table(rm) if rm.volumes else None),
)


def sections(rm: RunMetrics) -> list[Section]:
    out = [
        Section("Summary", "summary", "Pooled over categories. Hit rate: calibrated, test "
                "split (the paper's Table 3); mass MAPE: the method's mass estimate.",
                headline(rm)),
        Section("Mass estimation (Table 1 layout)", "mass", paper_model_note(rm),
                mass_table(rm, ["all"])),
        Section("Mass estimation per category (Tables B1/B2 layout)", "mass_by_category",
                "MAPE and STD of the absolute percentage errors (eq. 5, 6), one estimate per "
                "instance, model and method.", mass_table(rm, rm.categories)),
        Section("Force hit rate (Table 3 layout)", "force",
                "Hit rate within [(1 - d-) F_min, (1 + d+) F_min] after the per-(model, "
                "category) factor fitted on the calibration split, on the test split; raw: "
                "uncalibrated, every split. The paper's columns are its Table 3 (its framework "
                f"for `paper`, DeliGrasp for `deligrasp`). {PAPER_ALL_NOTE} "
                f"{_tolerance_text(rm)}",
                force_table(rm)),
        Section("Executed outcomes (not measured in the paper)", "outcomes",
                "Share of episodes per outcome as executed in the simulator. Safe window: the "
                "planned force within [F_min, F_crush].", outcome_table(rm)),
    ]
    for title, name, text, table_of in OPTIONAL_SECTIONS:
        table = table_of(rm)
        if table is not None:
            out.append(Section(title, name, text, table))
    return out


def health(rm: RunMetrics) -> list[str]:
    """What a reader must know before trusting the tables: missing, unreadable and repeated
    rows, and the episodes that ended as error with their first distinct messages."""
    gaps = rm.gaps()
    if gaps:
        lines = [f"INCOMPLETE: {'; '.join(gaps)}; continue with "
                 f"`bench run --resume {rm.run_dir}`"]
    else:
        lines = [f"complete: {len(rm.rows)} of {len(rm.expected)} expected episodes"]
    if rm.scan.repeated:
        lines.append(f"REPEATED: line {line_list(rm.scan.repeated)} of {EPISODES_FILE} repeat "
                     "an episode of an earlier line; only the first is counted")
    refused = refused_scans(rm.meta)
    if refused:
        lines.append(f"REFUSED: {len(refused)} scan(s) of the suite's manifest could not be "
                     "imported and ran no episode:")
        lines += [f"  {r.get('name', '?')} ({r.get('file', '?')}, line {r.get('line', '?')}): "
                  f"{str(r.get('reason', ''))[:MAX_REASON]}" for r in refused]
    errors = [r for r in rm.rows if r.outcome == Outcome.ERROR.value]
    if errors:
        reasons = list(dict.fromkeys(r.reason.splitlines()[0][:MAX_REASON] if r.reason else "?"
                                     for r in errors))
        lines.append(f"ERRORS: {len(errors)} episode(s) ended as error; "
                     f"{len(reasons)} distinct message(s), the first:")
        lines += [f"  {reason}" for reason in reasons[:MAX_LISTED]]
    return lines


def _setting(suite) -> str:
    """Where the episodes ran and what perceived them: what a run's rows do not say."""
    p = suite.perception
    body = ("soft produce as flex bodies" if suite.deformable else "rigid produce")
    text = (f"scene {suite.scene}, {body}; perception: {p.detector} detector, "
            f"{p.grasp_planner} grasp planner, {p.width} x {p.height} RGB-D "
            f"{'with' if p.noise else 'without'} depth noise")
    if any(m in METHODS.names() and METHODS.get(m).sees for m in suite.methods):
        text += (f"; vision methods shown the target's RGB crop at "
                 f"{suite.method_settings.image_px} px on its long side")
    return text


def _header(rm: RunMetrics) -> str:
    meta, suite = rm.meta, rm.suite
    counts = {o: sum(r.outcome == o for r in rm.rows) for o in OUTCOMES}
    lines = [f"# dfgrasp report: {rm.run_dir.name}", "",
             f"- suite: `{suite.name}` {suite.description}".rstrip(),
             f"- created {meta.get('created', '?')}, commit {meta.get('git_commit') or 'unknown'}",
             f"- {len(rm.rows)} episodes: " + ", ".join(f"{n} {o}" for o, n in counts.items()),
             f"- models {', '.join(suite.models)}; methods {', '.join(suite.methods)}; "
             f"force laws {', '.join(suite.force_laws) or 'each method its own'}",
             f"- {_setting(suite)}"]
    lines += [f"  - {line.strip()}" if line.startswith(" ") else f"- {line}"
              for line in health(rm)]
    return "\n".join(lines)


def write_report(run_dir: Path | str) -> Report:
    rm = load_run(run_dir)
    out_dir = rm.run_dir / REPORT_DIR
    out_dir.mkdir(exist_ok=True)
    md = out_dir / "summary.md"
    status = "\n".join(health(rm))
    errors = sum(r.outcome == Outcome.ERROR.value for r in rm.rows)
    if not rm.rows:
        md.write_text(_header(rm) + "\n\nNo episodes yet.\n")
        return Report(out_dir, md, (), (), f"{rm.run_dir}: no episodes\n{status}", errors)
    parts, csvs = [_header(rm)], []
    for section in sections(rm):
        csv_path = out_dir / f"{section.name}.csv"
        csv_path.write_text(section.table.csv())
        csvs.append(csv_path)
        parts.append(f"## {section.title}\n\n{section.text} ([csv]({csv_path.name}))\n\n"
                     f"{section.table.markdown()}")
    figures = plots.write_plots(rm, out_dir)
    if figures:
        parts.append("## Plots\n\n" + "\n\n".join(f"### {f.title}\n\n{f.caption}\n\n"
                                                  f"![{f.title}]({f.path.name})" for f in figures))
    md.write_text("\n\n".join(parts) + "\n")
    summary = f"{rm.run_dir.name}: {len(rm.rows)} episodes\n{headline(rm).text()}\n{status}"
    return Report(out_dir, md, tuple(csvs), tuple(f.path for f in figures), summary, errors)
