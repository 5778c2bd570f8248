"""A run folder read back and scored once: the rows, its suite and every metric over them.

Reports, comparisons and regression checks all start here, so they agree on what a run's
hit rate or success rate is. Metrics are keyed by tuples: mass by (model, method, category),
force and outcomes by (model, method, force law, category); category "all" pools a series.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dfgrasp.bench.results import EPISODES_FILE, RowScan, scan_rows
from dfgrasp.bench.run_folder import EXPECTED_FILE, read_expected, read_run_json
from dfgrasp.bench.suite import Suite, suite_of_run
from dfgrasp.produce.catalog import CATEGORIES
from dfgrasp.records import EpisodeResult
from dfgrasp.scoring.metrics import (DamageMetrics, ForceMetrics, MassMetrics, OutcomeMetrics,
                                     VolumeMetrics, damage_metrics, force_metrics, mass_metrics,
                                     outcome_metrics, volume_metrics)

CATEGORY_ORDER = (*CATEGORIES, "all")  # the paper's order, then the pooled row
Series = tuple[str, str, str]  # (model, method, force law); "-" for a method's own force
Key = tuple[str, str, str, str]  # a series and a category


MAX_LISTED = 5  # line numbers shown before "and N more"


def line_list(numbers: tuple[int, ...]) -> str:
    shown = ", ".join(map(str, numbers[:MAX_LISTED]))
    return shown + (f" and {len(numbers) - MAX_LISTED} more" if len(numbers) > MAX_LISTED else "")


def category_rank(category: str) -> int:
    return CATEGORY_ORDER.index(category) if category in CATEGORY_ORDER else len(CATEGORY_ORDER)


def _keyed(items: list, key, order) -> dict:
    """Metrics keyed by ``key(item)``, sorted by ``order(key)``."""
    return {key(m): m for m in sorted(items, key=lambda m: order(key(m)))}


@dataclass(frozen=True)
class RunMetrics:
    run_dir: Path
    meta: dict[str, Any]  # run.json
    suite: Suite
    rows: tuple[EpisodeResult, ...]  # the expected episodes' rows
    scan: RowScan  # the lines of episodes.jsonl that gave no row
    expected: frozenset[str] | None  # keys of the complete run (None: an older dfgrasp's run)
    foreign: int  # rows of episodes the run does not expect (left out of every metric)
    mass: dict[tuple[str, str, str], MassMetrics]
    force: dict[Key, ForceMetrics]
    outcomes: dict[Key, OutcomeMetrics]
    volumes: dict[tuple[str, str], VolumeMetrics]  # (estimator, category)
    damage: dict[Key, DamageMetrics]  # deformable episodes only

    @property
    def series(self) -> list[Series]:
        """Every (model, method, force law) with episodes, in the suite's method order."""
        return list(dict.fromkeys(k[:3] for k in self.outcomes))

    @property
    def categories(self) -> list[str]:
        """Categories with episodes, in the paper's order, then "all"."""
        return sorted({k[-1] for k in self.outcomes}, key=category_rank)

    def gaps(self) -> list[str]:
        """Why the run is not complete: empty when every expected episode has a row and every
        line of episodes.jsonl is readable."""
        out = []
        if self.expected is None:
            out.append(f"which episodes it expects is not recorded (no {EXPECTED_FILE}: a run "
                       "of an older dfgrasp)")
        elif len(self.rows) < len(self.expected):
            out.append(f"{len(self.rows)} of {len(self.expected)} expected episodes, "
                       f"{len(self.expected) - len(self.rows)} missing")
        if self.foreign:
            out.append(f"{self.foreign} row(s) of episodes {EXPECTED_FILE} does not list "
                       "(another suite's?), left out")
        if self.scan.unreadable:
            out.append(f"{len(self.scan.unreadable)} unreadable line(s) of {EPISODES_FILE} "
                       f"(line {line_list(self.scan.unreadable)}), left out")
        return out

    def success_rate(self, key: Key) -> float | None:
        out = self.outcomes.get(key)
        return out.rate("success") if out else None

    def hit_rate(self, key: Key) -> float | None:
        force = self.force.get(key)
        return force.hit_rate if force else None

    def mass_mape(self, key: Key) -> float | None:
        """Mass MAPE of a (model, method, law, category); force laws share the estimate."""
        mass = self.mass.get((key[0], key[1], key[3]))
        return mass.mape if mass else None


def load_run(run_dir: Path | str) -> RunMetrics:
    run_dir = Path(run_dir)
    meta = read_run_json(run_dir)
    suite = suite_of_run(run_dir)
    scan = scan_rows(run_dir)
    expected = read_expected(run_dir)
    rows = tuple(r for r in scan.rows if expected is None or r.key in expected)
    tolerance = suite.tolerance
    methods = list(suite.methods)

    def method_rank(method: str) -> int:
        return methods.index(method) if method in methods else len(methods)

    def series_order(k: Key) -> tuple:
        model, method, law, cat = k
        return method_rank(method), method, model, law, category_rank(cat)

    def series_key(m: ForceMetrics | OutcomeMetrics | DamageMetrics) -> Key:
        return m.model, m.method, m.force_law, m.category

    return RunMetrics(
        run_dir=run_dir, meta=meta, suite=suite, rows=rows, scan=scan,
        expected=expected, foreign=len(scan.rows) - len(rows),
        mass=_keyed(mass_metrics(rows), lambda m: (m.model, m.method, m.category),
                    lambda k: (k[0], method_rank(k[1]), k[1], category_rank(k[2]))),
        force=_keyed(force_metrics(rows, lambda c: (tolerance(c).lower, tolerance(c).upper)),
                     series_key, series_order),
        outcomes=_keyed(outcome_metrics(rows), series_key, series_order),
        volumes=_keyed(volume_metrics(rows), lambda m: (m.estimator, m.category),
                       lambda k: (k[0], category_rank(k[1]))),
        damage=_keyed(damage_metrics(rows), series_key, series_order),
    )
