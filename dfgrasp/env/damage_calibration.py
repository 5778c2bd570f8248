"""The damage calibration: the flex model's deformation over Hertz, per deformable type.

Each generated instance (seeds 0 .. n - 1 of a type) is pinched at its own crush force at the
benchmark's flex resolution, the pinch turned 0, 22.5 and 45 degrees against the flex grid
(a grasp meets the grid at any turn). Each pinch's peak indentation and strain over the Hertz
values of the same pinch (``scoring.damage.crush_pinch``) is one reading; a type's ratio is the
median of its readings. `bench calibrate damage` writes them to the file the scoring reads
(``scoring/data/model_ratios.json``); `benchmarks/deformable_accuracy.py` prints their spread.
"""

from __future__ import annotations

import json
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np
from tqdm import tqdm

from dfgrasp.env.flex_probes import SQUEEZE, squeeze
from dfgrasp.errors import ConfigError, SimulationError
from dfgrasp.jobs.executor import jobs_executor, run_jobs
from dfgrasp.produce import elastic
from dfgrasp.produce.generate import generate_instance
from dfgrasp.provenance import git_commit
from dfgrasp.readers import read_json
from dfgrasp.scoring.damage import RATIOS_FILE, ModelRatio, crush_pinch
from dfgrasp.sim.deformable import RESOLUTION
from dfgrasp.tables import Table
from dfgrasp.types import ExecutionConfig, ProduceInstance
from dfgrasp.writers import write_atomic

YAW_OFFSETS_RAD = (0.0, np.pi / 8, np.pi / 4)
DIGITS = 2  # the turns alone move a reading by 10-80% (docs/damage_model.md): finer is noise


class Pinches(NamedTuple):
    """The turned pinches of one instance: peak indentation (mm) and strain, (turns, 2), or
    why they failed."""

    values: np.ndarray | None
    cpu_s: float  # CPU seconds per pinch
    failed: tuple[str, ...] = ()


def pinches(inst: ProduceInstance, cfg: ExecutionConfig = SQUEEZE, resolution: int = RESOLUTION,
            disableflags: int = 0) -> Pinches:
    """``inst`` pinched at its crush force, turned by each of :data:`YAW_OFFSETS_RAD`."""
    t0 = time.thread_time()
    try:
        traces = [squeeze(inst, inst.crush_force_n, resolution, yaw, cfg, disableflags)
                  for yaw in YAW_OFFSETS_RAD]
    except SimulationError as exc:  # e.g. a flex that does not settle
        return Pinches(None, time.thread_time() - t0, (str(exc),))
    cpu = (time.thread_time() - t0) / len(traces)
    failed = tuple(t.error or "no contact" for t in traces if t.error or not t.contact)
    values = None if failed else np.array(
        [[t.deformation.peak_indentation_m * 1e3, t.deformation.peak_strain] for t in traces])
    return Pinches(values, cpu, failed)


@dataclass(frozen=True)
class Reading:
    """One generated instance's pinches over Hertz: (turns, 2) of (k_d, k_e), or the failure."""

    produce: str
    seed: int
    name: str
    ratios: np.ndarray | None
    failed: tuple[str, ...] = ()


def read_instance(job: tuple[str, int]) -> Reading:
    """Generate (type, seed) in a scratch folder and read its turned pinches over Hertz."""
    produce, seed = job
    with tempfile.TemporaryDirectory(prefix="dfgrasp-calibration-") as tmp:
        inst = generate_instance(produce, seed, Path(tmp))
        result = pinches(inst)
    if result.values is None:
        return Reading(produce, seed, inst.name, None, result.failed)
    hertz = crush_pinch(inst)
    return Reading(produce, seed, inst.name,
                   result.values / [hertz.indentation_m * 1e3, hertz.strain])


def check_types(types: tuple[str, ...] | None) -> None:
    """Refuse names without a deformable variant, naming those with one."""
    soft = elastic.deformable_types()
    unknown = [t for t in types or () if t not in soft]
    if unknown:
        raise ConfigError(f"{', '.join(unknown)}: no deformable variant to calibrate; those "
                          f"with one: {', '.join(soft)}")


def calibrate(types: list[str] | None = None, seeds: int = 3, workers: int = 1,
              progress: bool = True) -> list[Reading]:
    """The readings of seeds 0 .. ``seeds`` - 1 of every deformable type (or ``types``)."""
    types = elastic.deformable_types() if types is None else types
    jobs = [(t, s) for t in types for s in range(seeds)]
    bar = tqdm(total=len(jobs), desc="pinched instances", unit="inst", disable=not progress)
    with bar:
        return run_jobs(read_instance, jobs, jobs_executor(workers, len(jobs)), bar)


def medians(readings: list[Reading]) -> dict[str, tuple[float, float]]:
    """Per type, the median (k_d, k_e) over every pinch of its readings that did not fail."""
    by_type: dict[str, list[np.ndarray]] = {}
    for r in readings:
        if r.ratios is not None:
            by_type.setdefault(r.produce, []).append(r.ratios)
    return {t: tuple(float(v) for v in np.median(np.concatenate(k), axis=0))
            for t, k in by_type.items()}


def summary(readings: list[Reading], before: dict[str, ModelRatio]) -> str:
    """The readings that failed, then each type's ratios before and now."""
    def was(produce: str, field: str) -> str:
        return f"{getattr(before[produce], field):.2f}" if produce in before else "—"

    failed = [f"{r.name}: not read ({'; '.join(r.failed)})" for r in readings if r.ratios is None]
    table = Table(("type", "k_d before", "k_d", "k_e before", "k_e"), tuple(
        (t, was(t, "indentation"), f"{k_d:.2f}", was(t, "strain"), f"{k_e:.2f}")
        for t, (k_d, k_e) in medians(readings).items()))
    return "\n".join([*failed, table.text()])


def write_ratios(readings: list[Reading], seeds: int, path: Path = RATIOS_FILE) -> Path:
    """Write the types' medians to ``path``, keeping the types this calibration did not pinch
    (a partial calibration updates the types it names)."""
    doc = read_json(path, "damage ratio file") if path.exists() else {"ratios": {}}
    ratios = dict(doc.get("ratios", {}))
    for produce, (k_d, k_e) in medians(readings).items():
        ratios[produce] = {"indentation": round(k_d, DIGITS), "strain": round(k_e, DIGITS)}
    order = elastic.deformable_types()
    doc = {**doc,
           "about": "Flex model over Hertz in the canonical pinch at the crush force, per produce "
                    "type: the median over generated instances pinched at their own crush force, "
                    "each pinch turned against the flex grid (dfgrasp.env.damage_calibration; "
                    "docs/damage_model.md).",
           "command": f"bench calibrate damage --seeds {seeds}",
           "resolution": RESOLUTION, "seeds": list(range(seeds)),
           "turns_deg": [round(float(np.degrees(y)), 2) for y in YAW_OFFSETS_RAD],
           "git_commit": git_commit(),
           "ratios": {t: ratios[t] for t in sorted(ratios, key=lambda t: (
               order.index(t) if t in order else len(order), t))}}
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_atomic(path, json.dumps(doc, indent=2) + "\n")

