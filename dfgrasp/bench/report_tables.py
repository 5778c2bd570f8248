"""The tables of a run's report (`bench.report` lays them out in sections): the paper's
layouts beside the paper's numbers, the executed outcomes, imported items, force laws and
vision methods compared, damage and volume.
"""

from __future__ import annotations

from collections import defaultdict

from dfgrasp.bench.paper import PAPER_MASS_PARADIGM, paper_force, paper_mass, paper_models
from dfgrasp.bench.run_folder import refused_scans
from dfgrasp.bench.run_metrics import Key, RunMetrics, category_rank
from dfgrasp.methods import METHODS
from dfgrasp.records import Outcome
from dfgrasp.tables import MISSING, Table, num, pct, rate

MAX_REASON = 200  # characters of an error message shown
ABSENT = "absent"  # the paper has no row for this category (hollow produce)
OUTCOMES = tuple(o.value for o in Outcome)
MASS_METHOD_ORDER = tuple(PAPER_MASS_PARADIGM)  # reasoning-only, then perception fusion
# Our method "paper" is the paper's perception-fusion pipeline; naming it so keeps its columns
# apart from the columns of the paper's own numbers.
METHOD_LABEL = {"paper": "perception-fusion"}
PAPER_ALL_NOTE = ("The paper's `all` is the unweighted mean of its 7 categories; ours pools every "
                  "episode, hollow produce included.")


def _law(law: str) -> str:
    return "own" if law == "-" else law


def headline(rm: RunMetrics) -> Table:
    """Per series, pooled over categories: the numbers a run is judged by."""
    rows = []
    for model, method, law in rm.series:
        key = (model, method, law, "all")
        rows.append((model, method, _law(law), str(rm.outcomes[key].n),
                     rate(rm.success_rate(key)), rate(rm.hit_rate(key)), pct(rm.mass_mape(key))))
    return Table(("model", "method", "force law", "episodes", "success", "hit rate",
                  "mass MAPE %"), tuple(rows))


def _mass_methods(rm: RunMetrics) -> list[str]:
    present = {method for _, method, _ in rm.mass}
    return [m for m in MASS_METHOD_ORDER if m in present] + sorted(present - set(MASS_METHOD_ORDER))


def _paper_mass_cells(model: str, category: str) -> tuple[str, ...]:
    if model not in paper_models():
        return (MISSING,) * 4
    cells: tuple[str, ...] = ()
    for method in MASS_METHOD_ORDER:
        ref = paper_mass(model, method, category)
        cells += (pct(ref.mape), pct(ref.std)) if ref else (ABSENT, ABSENT)
    return cells


def mass_table(rm: RunMetrics, categories: list[str]) -> Table:
    """Table 1 (categories ["all"]) or Tables B1/B2 (every category) with the paper's beside."""
    methods = _mass_methods(rm)
    models = sorted({model for model, _, _ in rm.mass})
    columns = ["model", "category"]
    for method in methods:
        label = METHOD_LABEL.get(method, method)
        columns += [f"{label} n", f"{label} MAPE %", f"{label} STD"]
    columns += ["paper's reasoning-only MAPE %", "paper's reasoning-only STD",
                "paper's perception-fusion MAPE %", "paper's perception-fusion STD"]
    rows = []
    for model in models:
        for cat in categories:
            cells: tuple[str, ...] = (model, cat)
            for method in methods:
                m = rm.mass.get((model, method, cat))
                cells += (str(m.n), pct(m.mape), pct(m.std)) if m else (MISSING,) * 3
            rows.append(cells + _paper_mass_cells(model, cat))
    return Table(tuple(columns), tuple(rows))


def paper_model_note(rm: RunMetrics) -> str:
    ours = sorted({model for model, _, _ in rm.mass})
    unmatched = [m for m in ours if m not in paper_models()]
    note = (f"The paper's columns are its Tables 1, B1 and B2 for the same model; `{ABSENT}`: the "
            "paper has no row for the category (hollow produce).")
    if unmatched:
        note += (f" No paper counterpart (`{MISSING}`): {', '.join(unmatched)}; the paper did "
                 "not run these models (the offline ones are this benchmark's own).")
    if "qwen14b" in unmatched:
        note += (" The paper's `qwen14b-finetuned` is its fine-tuned Qwen-2.5-14B, not the base "
                 "model `qwen14b` runs.")
    return f"{note} {PAPER_ALL_NOTE}"


def force_table(rm: RunMetrics) -> Table:
    """Table 3 per (model, method, force law, category), DeliGrasp's and the paper's beside."""
    rows = []
    for (model, method, law, cat), f in rm.force.items():
        ref = paper_force(method, cat)
        if ref:
            paper_cells = (rate(ref.hit_rate), num(ref.force_mape, 3), num(ref.factor, 3))
        elif paper_force(method, "all"):
            paper_cells = (ABSENT,) * 3
        else:
            paper_cells = (MISSING,) * 3
        rows.append((model, method, _law(law), cat, str(f.n_calibration), str(f.n_test),
                     rate(f.hit_rate), num(f.force_mape, 3), num(f.factor, 3),
                     rate(f.hit_rate_raw), num(f.force_mape_raw, 3)) + paper_cells)
    return Table(("model", "method", "force law", "category", "n calibration", "n test",
                  "hit rate", "force MAPE", "factor", "raw hit rate", "raw force MAPE",
                  "paper's hit rate", "paper's force MAPE", "paper's factor"), tuple(rows))


def outcome_table(rm: RunMetrics) -> Table:
    rows = []
    for key, o in rm.outcomes.items():
        force = rm.force.get(key)
        rows.append((key[0], key[1], _law(key[2]), key[3], str(o.n),
                     *(rate(o.rate(x)) for x in OUTCOMES),
                     rate(force.safe_window_rate if force else None)))
    return Table(("model", "method", "force law", "category", "episodes", *OUTCOMES,
                  "safe window"), tuple(rows))


def _imported_rows(rm: RunMetrics) -> list:
    """The episodes on imported instances, item by item (category, then name), each item's in
    the order they ran: the same order whichever worker finished first."""
    return sorted((r for r in rm.rows if r.source == "imported"),
                  key=lambda r: (category_rank(r.category), r.instance))


def imported_table(rm: RunMetrics) -> Table | None:
    """One line per episode on an imported scan (marked), or None when the run has none."""
    rows = [(f"{r.instance} (imported)", r.produce, r.split, r.model, r.method,
             _law(r.force_law or "-"), r.outcome, num(r.predicted_force_n), num(r.ref_force_n),
             num(r.crush_force_n, 1), num(None if r.est_mass_kg is None else r.est_mass_kg * 1e3, 1),
             num(r.true_mass_kg * 1e3, 1))
            for r in _imported_rows(rm)]
    if not rows:
        return None
    return Table(("instance", "produce", "split", "model", "method", "force law", "outcome",
                  "planned N", "F_min N", "F_crush N", "est. mass g", "mass g"), tuple(rows))


def _window(row) -> str:
    """Whether an item's safe window [F_min, F_crush] is empty, and why."""
    if row.ref_force_n is None:
        return "empty: no holding force found"
    if row.ref_force_n > row.crush_force_n:
        return "empty: F_min above F_crush"
    return "ok"


def item_table(rm: RunMetrics) -> Table | None:
    """One line per imported item (truth, F_min, F_crush, the safe window, each method's mass
    estimate, successes), then one per scan refused on import with its reason; None when the
    run has neither."""
    rows = _imported_rows(rm)
    refused = refused_scans(rm.meta)
    if not rows and not refused:
        return None
    estimates = list(dict.fromkeys((r.model, r.method) for r in rows if r.est_mass_kg is not None))
    one_model = len({model for model, _ in estimates}) <= 1
    by_item: dict[str, list] = defaultdict(list)
    for r in rows:
        by_item[r.instance].append(r)
    lines = []
    for name, group in by_item.items():
        first = group[0]
        mass = {(r.model, r.method): r.est_mass_kg * 1e3 for r in reversed(group)
                if r.est_mass_kg is not None}
        lines.append((name, first.produce, num(first.true_mass_kg * 1e3, 1),
                      num(first.ref_force_n), num(first.crush_force_n, 1), _window(first),
                      *(num(mass.get(k), 1) for k in estimates),
                      f"{sum(r.outcome == Outcome.SUCCESS.value for r in group)} of {len(group)}"))
    for scan in refused:
        lines.append((scan.get("name", "?"), scan.get("produce", "?"), MISSING, MISSING, MISSING,
                      f"refused on import: {str(scan.get('reason', ''))[:MAX_REASON]}",
                      *(MISSING,) * len(estimates), MISSING))
    labels = [f"{method if one_model else f'{model} {method}'} est. g"
              for model, method in estimates]
    return Table(("item", "produce", "mass g", "F_min N", "F_crush N", "safe window", *labels,
                  "success"), tuple(lines))


def law_table(rm: RunMetrics) -> Table | None:
    """The same method and model under each force law, on executed outcomes."""
    laws: dict[tuple[str, str], list[str]] = {}
    for model, method, law in rm.series:
        laws.setdefault((model, method), []).append(law)
    compared = {k: v for k, v in laws.items() if len(v) > 1}
    all_laws = sorted({law for v in compared.values() for law in v})
    if not compared:
        return None
    columns = ["model", "method", "category"]
    for law in all_laws:
        columns += [f"{law} success", f"{law} slip", f"{law} crush"]
    rows = []
    for (model, method), method_laws in compared.items():
        for cat in rm.categories:
            cells: tuple[str, ...] = (model, method, cat)
            for law in all_laws:
                o = rm.outcomes.get((model, method, law, cat)) if law in method_laws else None
                cells += tuple(rate(o.rate(x)) if o else MISSING
                               for x in ("success", "slip", "crush"))
            rows.append(cells)
    return Table(tuple(columns), tuple(rows))


def vision_table(rm: RunMetrics) -> Table | None:
    """Each seeing method beside its text-only counterpart (``paper-vlm`` and ``paper``,
    ``vlm`` and ``deligrasp``) for the same model, force law and category, or None when the
    run has no such pair."""
    counterpart = {n: m.text_counterpart for n, m in METHODS.items() if m.text_counterpart}
    rows = []
    for (model, method, law, cat), seen in rm.outcomes.items():
        text_key: Key = (model, counterpart.get(method, ""), law, cat)
        if text_key not in rm.outcomes:
            continue
        cells: tuple[str, ...] = (model, text_key[1], method, _law(law), cat,
                                  str(rm.outcomes[text_key].n), str(seen.n))
        for key in (text_key, (model, method, law, cat)):
            cells += (rate(rm.success_rate(key)),)
        for key in (text_key, (model, method, law, cat)):
            cells += (rate(rm.hit_rate(key)),)
        for key in (text_key, (model, method, law, cat)):
            cells += (pct(rm.mass_mape(key)),)
        rows.append(cells)
    if not rows:
        return None
    return Table(("model", "text method", "vision method", "force law", "category", "text n",
                  "vision n", "text success", "vision success", "text hit rate",
                  "vision hit rate", "text mass MAPE %", "vision mass MAPE %"), tuple(rows))


def damage_table(rm: RunMetrics) -> Table:
    rows = tuple((k[0], k[1], _law(k[2]), k[3], str(d.n), rate(d.crush_by_force),
                  rate(d.crush_by_deformation), num(d.indentation_ratio),
                  num(d.max_indentation_ratio), num(d.strain_ratio))
                 for k, d in rm.damage.items())
    return Table(("model", "method", "force law", "category", "episodes", "crush by force",
                  "crush by deformation", "indentation / limit", "max indentation / limit",
                  "strain / limit"), rows)


def volume_table(rm: RunMetrics) -> Table:
    return Table(("estimator", "category", "instances", "volume MAPE %", "median estimated/true"),
                 tuple((v.estimator, v.category, str(v.n), pct(v.mape), num(v.median_ratio))
                       for v in rm.volumes.values()))
