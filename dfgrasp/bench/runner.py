"""`bench run`: expand a suite into episodes, run them over worker processes, resume, report.

Work is split by instance (one scene, one observation, many episodes). Workers send rows back
and only the parent writes ``episodes.jsonl``, one durable line per episode, so Ctrl-C or a
kill at any moment loses no finished episode and ``--resume`` runs only what is missing.
"""

from __future__ import annotations

import multiprocessing as mp
import queue
import signal
from collections import defaultdict
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

from tqdm import tqdm

from dfgrasp.bench.assets import ensure_instances
from dfgrasp.bench.episodes import InstanceTask, episode_seed, error_row, iter_instance
from dfgrasp.bench.results import EpisodeWriter, drop_orphan_calls, read_rows, write_run_json
from dfgrasp.bench.suite import Suite
from dfgrasp.methods import METHODS
from dfgrasp.produce.store import load_instance
from dfgrasp.reasoning.models import check_ready
from dfgrasp.types import EpisodeSpec, ProduceInstance
from dfgrasp.viz.view import RECORDINGS_DIR

NO_MODEL = "-"  # the model column of methods that ask no LLM


@dataclass(frozen=True)
class RunOutcome:
    run_dir: Path
    written: int
    skipped: int  # already in episodes.jsonl (resume)
    interrupted: bool


def episode_specs(suite: Suite, instances: list[ProduceInstance]) -> list[EpisodeSpec]:
    """Every episode of the suite, in a stable order."""
    specs = []
    for inst in instances:
        for method_name in suite.methods:
            method = METHODS.get(method_name)
            models = suite.models if method.uses_model else (NO_MODEL,)
            if method.default_force_law is None or method.own_law:
                laws: tuple[str | None, ...] = (method.default_force_law,)
            else:
                laws = suite.force_laws or (method.default_force_law,)
            for model in models:
                for law in laws:
                    for repeat in range(suite.repeats):
                        specs.append(EpisodeSpec(
                            instance=inst.name, model=model, method=method_name, force_law=law,
                            seed=episode_seed(suite.seed, inst.name, repeat), scene=suite.scene,
                            repeat=repeat, deformable=suite.deformable,
                        ))
    return specs


def splits(instances: list[ProduceInstance], fraction: float) -> dict[str, str]:
    """Per type, the first round(fraction * n) instances (by seed) fit calibration factors.

    At least one when the fraction is positive, and always at least one test instance when
    the type has two or more (0.34 of 3 is one calibration instance, not two).
    """
    by_type: dict[str, list[ProduceInstance]] = defaultdict(list)
    for inst in instances:
        by_type[inst.produce].append(inst)
    out = {}
    for group in by_type.values():
        group.sort(key=lambda i: (i.seed is None, i.seed, i.name))
        n_cal = max(1, round(fraction * len(group))) if fraction > 0 else 0
        n_cal = min(n_cal, len(group) - 1) if len(group) > 1 else 0
        for k, inst in enumerate(group):
            out[inst.name] = "calibration" if k < n_cal else "test"
    return out


_ROWS = None  # worker side of the row queue


def _init_worker(rows) -> None:
    global _ROWS
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when workers stop
    _ROWS = rows


def _run_task(task: InstanceTask) -> None:
    for row in iter_instance(task):
        _ROWS.put(row)


def _parallel(tasks: list[InstanceTask], workers: int, sink) -> None:
    """Run tasks in worker processes; ``sink`` gets each row as soon as its episode ends."""
    ctx = mp.get_context("spawn")  # fresh interpreters: no inherited GL or HTTP state
    rows = ctx.Queue()
    pool = ProcessPoolExecutor(workers, mp_context=ctx, initializer=_init_worker,
                               initargs=(rows,))
    try:
        futures = {pool.submit(_run_task, t): t for t in tasks}
        while True:
            try:
                sink(rows.get(timeout=0.2))
                continue
            except queue.Empty:
                pass
            if all(f.done() for f in futures):
                break
        while not rows.empty():
            sink(rows.get())
        for future, task in futures.items():
            if future.exception() is not None:  # a worker died (e.g. a crash in native code)
                exc = future.exception()
                inst = load_instance(task.instance_dir)
                for spec in task.specs:
                    sink(error_row(spec, inst, task.split,
                                   f"worker failed: {type(exc).__name__}: {exc}"), missing_only=True)
        pool.shutdown()
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        for proc in list(getattr(pool, "_processes", {}).values()):  # 3.11 has no terminate API
            proc.terminate()
        raise


def new_run_dir(base: Path, suite: Suite) -> Path:
    stamp = datetime.now(timezone.utc).strftime("%Y%m%d-%H%M%S")
    return base / f"{stamp}-{suite.name}"


def run(suite: Suite, run_dir: Path, workers: int = 1, limit: int | None = None,
        record: bool = False, progress: bool = True, asset_root: Path | None = None) -> RunOutcome:
    models = [m for m in suite.models
              if any(METHODS.get(x).uses_model for x in suite.methods)]
    check_ready(models)  # a missing key fails here, before any work
    run_dir.mkdir(parents=True, exist_ok=True)
    write_run_json(run_dir, suite)
    instances = ensure_instances(suite.produce_types(), suite.instances, root=asset_root,
                                 workers=workers, progress=progress, deformable=suite.deformable)
    split_of = splits(instances, suite.calibration_fraction)
    specs = episode_specs(suite, instances)
    done = {row["key"] for row in read_rows(run_dir)}
    drop_orphan_calls(run_dir, done)  # pending episodes log their calls again
    pending = [s for s in specs if s.key not in done]
    if limit is not None:
        pending = pending[:limit]
    by_instance: dict[str, list[EpisodeSpec]] = defaultdict(list)
    for spec in pending:
        by_instance[spec.instance].append(spec)
    dirs = {i.name: i.directory for i in instances}
    record_dir = run_dir / RECORDINGS_DIR if record else None
    tasks = [
        InstanceTask(dirs[name], split_of[name], tuple(group), suite,
                     distractor_dirs=tuple(d for n, d in dirs.items() if n != name),
                     record_dir=record_dir)
        for name, group in by_instance.items()
    ]
    writer = EpisodeWriter(run_dir)
    written: set[str] = set()
    bar = tqdm(total=len(pending), desc="episodes", unit="ep", disable=not progress)

    def sink(row, missing_only: bool = False) -> None:
        if missing_only and row.key in written:
            return
        writer.write(row)
        written.add(row.key)
        bar.update()

    interrupted = False
    try:
        if workers > 1 and len(tasks) > 1:
            _parallel(tasks, workers, sink)
        else:
            for task in tasks:
                for row in iter_instance(task):
                    sink(row)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        bar.close()
        writer.close()
    return RunOutcome(run_dir, len(written), len(done & {s.key for s in specs}), interrupted)
