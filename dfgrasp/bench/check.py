"""CI regression check: a run's hit and success rates against a committed baseline.

`bench check RUN --baseline FILE` fails when any rate dropped by more than its tolerance, or
when a baseline entry is missing from the run; `--write` records a run as the baseline.

Baseline file (JSON)::

    {
      "schema_version": 1,
      "suite": "smoke",                  # the suite the baseline was written from
      "source_run": "20261214-...-smoke", # informational: the run folder's name
      "git_commit": "0e7ea7a...",        # and the commit it ran
      "mujoco": "4.1.0",                 # the MuJoCo release the run was made with
      "default_tolerance": 0.1,          # largest allowed drop, absolute (rates are 0..1)
      "entries": [
        {"model": "table", "method": "paper", "force_law": "paper", "category": "berries",
         "hit_rate": 0.5, "success_rate": 1.0},
        {"model": "-", "method": "oracle", "force_law": "-", "category": "all",
         "hit_rate": 1.0, "success_rate": 1.0, "tolerance": 0.0}
      ]
    }

An entry is one (model, method, force law, category) as the report names them ("-": no model,
or the method's own force; category "all" pools the series). ``hit_rate`` is the calibrated
test-split hit rate (Table 3), ``success_rate`` the executed success share; ``null`` means the
rate is undefined and is not checked. ``tolerance`` overrides the default for that entry.
Each key appears once: a repeated entry is refused, whether or not it agrees with the first.
Rewriting a baseline keeps the tolerances already set in it. Improvements never fail.

Contact physics differ between MuJoCo releases, so rates are compared only when the run was
made with the baseline's release; a baseline that names none is refused. When they differ, `bench check` prints one line saying so,
reports no regression and exits with status 3 (``NOT_COMPARABLE``): rerun on the baseline's
release, or accept the new one with ``--write``. Exit status: 0 passed, 1 a rate dropped or
an entry is missing, 2 bad input, 3 not comparable (another MuJoCo).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from dfgrasp.bench.run_metrics import Key, RunMetrics, load_run
from dfgrasp.tables import Table, delta, rate
from dfgrasp.errors import ConfigError
from dfgrasp.readers import read_json

BASELINE_SCHEMA = 1
DEFAULT_TOLERANCE = 0.1
METRICS = ("hit_rate", "success_rate")
KEY_FIELDS = ("model", "method", "force_law", "category")
ENTRY_FIELDS = {*KEY_FIELDS, *METRICS, "tolerance"}
EPS = 1e-9  # a drop exactly at the tolerance passes despite float rounding
NOT_COMPARABLE = 3  # `bench check`'s exit status when the baseline's MuJoCo is not the run's


@dataclass(frozen=True)
class Drop:
    key: Key
    metric: str
    baseline: float
    run: float | None  # None: the run has no value for this rate
    tolerance: float


@dataclass(frozen=True)
class CheckResult:
    passed: bool
    text: str
    drops: tuple[Drop, ...]
    missing: tuple[Key, ...]  # baseline entries the run does not have
    comparable: bool = True  # False: the run's MuJoCo release is not the baseline's (not checked)


def _rates(rm: RunMetrics, key: Key) -> dict[str, float | None]:
    def finite(value: float | None) -> float | None:
        return None if value is None or math.isnan(value) else round(value, 4)

    return {"hit_rate": finite(rm.hit_rate(key)), "success_rate": finite(rm.success_rate(key))}


def _check_share(path: Path, where: str, value: object, nullable: bool) -> None:
    if value is None and nullable:
        return
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not 0 <= value <= 1:  # NaN fails this too
        raise ConfigError(f"baseline {path} {where} must be a number in [0, 1]"
                          f"{' or null' if nullable else ''}, got {value!r}")


def read_baseline(path: Path) -> dict:
    if not Path(path).exists():
        raise ConfigError(f"baseline {path} does not exist; write one with "
                          f"`bench check RUN --baseline {path} --write`")
    doc = read_json(path, "baseline")
    if doc.get("schema_version") != BASELINE_SCHEMA:
        raise ConfigError(f"baseline {path} has schema_version {doc.get('schema_version')!r}; "
                          f"this dfgrasp reads {BASELINE_SCHEMA}")
    entries = doc.get("entries")
    if not isinstance(entries, list) or not entries:
        raise ConfigError(f"baseline {path} has no entries: a check against it would check "
                          f"nothing; write it from a run with --write")
    _check_share(path, "default_tolerance", doc.get("default_tolerance", DEFAULT_TOLERANCE),
                 nullable=False)
    first: dict[Key, int] = {}
    for i, entry in enumerate(entries):
        if not isinstance(entry, dict):
            raise ConfigError(f"baseline {path} entry {i} must be a JSON object, got {entry!r:.60}")
        unknown = set(entry) - ENTRY_FIELDS
        if unknown or not set(KEY_FIELDS) <= set(entry):
            raise ConfigError(f"baseline {path} entry {i}: needs {', '.join(KEY_FIELDS)}; "
                              f"may have {', '.join(sorted(ENTRY_FIELDS - set(KEY_FIELDS)))}; "
                              f"unknown: {', '.join(sorted(unknown)) or 'none'}")
        for f in KEY_FIELDS:
            if not isinstance(entry[f], str):
                raise ConfigError(f"baseline {path} entry {i}: {f} must be a string, "
                                  f"got {entry[f]!r}")
        for metric in METRICS:
            _check_share(path, f"entry {i} {metric}", entry.get(metric), nullable=True)
        if "tolerance" in entry:
            _check_share(path, f"entry {i} tolerance", entry["tolerance"], nullable=False)
        key = _key(entry)
        if key in first:
            same = entry == entries[first[key]]
            raise ConfigError(f"baseline {path} entries {first[key]} and {i} are both "
                              f"{' / '.join(key)}{'' if same else ' and contradict each other'}; "
                              "each (model, method, force law, category) may appear once")
        first[key] = i
    if all(e.get(m) is None for e in entries for m in METRICS):
        raise ConfigError(f"baseline {path}: every rate is null, a check would check nothing")
    return doc


def _key(entry: dict) -> Key:
    return tuple(entry[f] for f in KEY_FIELDS)  # type: ignore[return-value]


def write_baseline(run_dir: Path | str, baseline_path: Path | str) -> Path:
    rm = load_run(run_dir)
    if rm.gaps():
        raise ConfigError(f"{rm.run_dir} is not a complete run, so it cannot be a baseline: "
                          f"{'; '.join(rm.gaps())}")
    path = Path(baseline_path)
    old = read_baseline(path) if path.exists() else {}
    kept = {_key(e): e["tolerance"] for e in old.get("entries", []) if "tolerance" in e}
    entries = []
    for key in rm.outcomes:
        entry = {**dict(zip(KEY_FIELDS, key)), **_rates(rm, key)}
        if key in kept:
            entry["tolerance"] = kept[key]
        entries.append(entry)
    doc = {"schema_version": BASELINE_SCHEMA, "suite": rm.suite.name,
           "source_run": rm.run_dir.name, "git_commit": rm.meta.get("git_commit"),
           "mujoco": run_mujoco(rm),
           "default_tolerance": old.get("default_tolerance", DEFAULT_TOLERANCE),
           "entries": entries}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc, indent=2) + "\n")
    return path


def _compare(rm: RunMetrics, doc: dict) -> tuple[list[Drop], list[Key], int]:
    default = float(doc.get("default_tolerance", DEFAULT_TOLERANCE))
    drops, missing, checked = [], [], 0
    for entry in doc.get("entries", []):
        key = _key(entry)
        if key not in rm.outcomes:
            missing.append(key)
            continue
        tol = float(entry.get("tolerance", default))
        got = _rates(rm, key)
        for metric in METRICS:
            want = entry.get(metric)
            if want is None:
                continue
            checked += 1
            if got[metric] is None or want - got[metric] > tol + EPS:
                drops.append(Drop(key, metric, want, got[metric], tol))
    return drops, missing, checked


def run_mujoco(rm: RunMetrics) -> str | None:
    """The MuJoCo release a run was made with (the latest, when it was resumed)."""
    made = [rm.meta.get("versions", {}), *(r.get("versions", {}) for r in rm.meta.get("resumed", []))]
    releases = [v["mujoco"] for v in made if v.get("mujoco")]
    return releases[-1] if releases else None


def check_run(run_dir: Path | str, baseline_path: Path | str) -> CheckResult:
    rm = load_run(run_dir)
    doc = read_baseline(Path(baseline_path))
    if not isinstance(doc.get("mujoco"), str) or not doc["mujoco"]:
        raise ConfigError(f"baseline {baseline_path} does not name the MuJoCo release it was made "
                          f"with "
                          f"(\"mujoco\": {doc.get('mujoco')!r}); contact physics differ between "
                          f"releases, so rates without one compare nothing; rewrite it with "
                          f"`bench check RUN --baseline {baseline_path} --write`")
    want, got = doc["mujoco"], run_mujoco(rm)
    if want != got:
        made = f"MuJoCo {got}" if got else "a MuJoCo its run.json does not record"
        return CheckResult(False, (
            f"check {rm.run_dir} against {baseline_path}: NOT COMPARABLE, no regression "
            f"reported: the baseline was made with MuJoCo {want}, this run with {made}, "
            "and contact physics differ between releases; rerun with MuJoCo "
            f"{want}, or accept this release with --write"), (), (), comparable=False)
    drops, missing, checked = _compare(rm, doc)
    passed = not drops and not missing
    lines = [f"check {rm.run_dir} against {baseline_path}: "
             + ("passed" if passed else f"FAILED: {len(drops)} rate(s) dropped beyond "
                f"tolerance, {len(missing)} entr{'y' if len(missing) == 1 else 'ies'} missing"),
             f"{checked} rates in {len(doc.get('entries', [])) - len(missing)} entries checked"]
    if doc.get("suite") and doc["suite"] != rm.suite.name:
        lines.append(f"note: the baseline was written from suite {doc['suite']!r}, this run "
                     f"is suite {rm.suite.name!r}")
    if drops:
        table = Table(("model", "method", "force law", "category", "metric", "baseline", "run",
                       "change", "tolerance"),
                      tuple((*d.key, d.metric, rate(d.baseline), rate(d.run),
                             delta(None if d.run is None else d.run - d.baseline),
                             rate(d.tolerance)) for d in drops))
        lines += ["", "dropped beyond tolerance:", table.text()]
    if missing:
        lines += ["", "in the baseline, not in the run:",
                  Table(("model", "method", "force law", "category"), tuple(missing)).text()]
    return CheckResult(passed, "\n".join(lines), tuple(drops), tuple(missing))
