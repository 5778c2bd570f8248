"""`bench run`: expand a suite into episodes, run them over worker processes, resume, report.

Work is split by instance (one scene, one observation, many episodes) and handed to an
executor (``executor.py``). Rows come back to this process, which alone writes
``episodes.jsonl``, one durable line per episode, so Ctrl-C, a kill or a full disk at any
moment loses no finished episode and ``--resume`` runs only what is missing. SIGINT and SIGTERM
stop the run: the executor is cancelled and the outcome says which signal came.
"""

from __future__ import annotations

import dataclasses
import functools
import signal
import threading
from collections import defaultdict
from collections.abc import Callable, Iterator
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from dfgrasp.bench import endpoints, identity
from dfgrasp.bench.assets import Refused, Selection, suite_refs
from dfgrasp.bench.episodes import InstanceTask, episode_seed, error_row
from dfgrasp.bench.ray_models import RayModels
from dfgrasp.bench.results import (EPISODES_FILE, SET_ASIDE_FILE, EpisodeWriter, drop_orphan_calls,
                                   drop_rows, read_rows, set_aside_unreadable)
from dfgrasp.bench.run_folder import (RUN_FILE, create_run_dir, locked, open_run_dir, read_run_json,
                                      set_expected, set_refused, write_run_json)
from dfgrasp.bench.suite import ExecutorSettings, Suite
from dfgrasp.env.instances import InstanceRef, ensure
from dfgrasp.errors import ConfigError, RunStoppedError
from dfgrasp.jobs.executor import Executor, InProcess, ProcessPool, TaskFailed
from dfgrasp.jobs.ray import RayCluster
from dfgrasp.methods import METHODS
from dfgrasp.produce.store import load_instance
from dfgrasp.reasoning.models import breaker, check_ready
from dfgrasp.reasoning.models.registry import spec_for
from dfgrasp.records import EpisodeResult
from dfgrasp.sim.scene import SCENES
from dfgrasp.types import EpisodeSpec
from dfgrasp.viz.view import RECORDINGS_DIR

NO_MODEL = "-"  # the model column of methods that ask no LLM


@dataclass(frozen=True)
class RunOutcome:
    run_dir: Path
    written: int
    skipped: int  # already in episodes.jsonl (resume)
    interrupted: int  # the signal that stopped the run (SIGINT, SIGTERM), 0 if none
    unreachable: dict[str, str] = field(default_factory=dict)  # model -> why its breaker opened
    refused: tuple[Refused, ...] = ()  # scans of the suite's manifest that could not be imported


def episode_specs(suite: Suite, instances: list[InstanceRef]) -> list[EpisodeSpec]:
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


def splits(instances: list[InstanceRef], fraction: float) -> dict[str, str]:
    """Per type, the first round(fraction * n) instances (by seed) fit calibration factors.

    At least one when the fraction is positive, and always at least one test instance when
    the type has two or more (0.34 of 3 is one calibration instance, not two).
    """
    by_type: dict[str, list[InstanceRef]] = defaultdict(list)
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


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextmanager
def _handling(handler, keep_ignored: bool) -> Iterator[None]:
    """``handler`` for the stop signals while inside (main thread only: elsewhere Python
    cannot set one); ``keep_ignored``: a signal the caller ignores (``nohup``) stays ignored."""
    old = {}
    if threading.current_thread() is threading.main_thread():
        for sig in STOP_SIGNALS:
            if not (keep_ignored and signal.getsignal(sig) is signal.SIG_IGN):
                old[sig] = signal.signal(sig, handler)
    try:
        yield
    finally:
        for sig, previous in old.items():
            signal.signal(sig, previous)


class _Stop:
    """SIGINT and SIGTERM raise KeyboardInterrupt (``signal`` says which came), except inside
    :meth:`held`, which they leave whole: it raises once it is done."""

    def __init__(self) -> None:
        self.signal = signal.SIGINT
        self._holding = False
        self._pending = False

    def __call__(self, signum, frame) -> None:
        self.signal = signum
        if self._holding:
            self._pending = True
            return
        raise KeyboardInterrupt

    @contextmanager
    def held(self) -> Iterator[None]:
        self._holding = True
        try:
            yield
        finally:
            self._holding = False
        if self._pending:
            raise KeyboardInterrupt


@contextmanager
def _stop_on_signals() -> Iterator[_Stop]:
    stop = _Stop()
    with _handling(stop, keep_ignored=True):
        yield stop


def instance_tasks(by_instance: dict[str, list[EpisodeSpec]], refs: list[InstanceRef],
                   split_of: dict[str, str], suite: Suite,
                   record_dir: Path | None) -> list[InstanceTask]:
    """One task per instance with pending episodes. A scene with distractors places every
    other instance of the run around the target; a scene without places none."""
    dirs = {r.name: r.directory for r in refs}
    around = SCENES.get(suite.scene).distractors > 0

    def distractors(name: str) -> tuple[Path, ...]:
        return tuple(d for n, d in dirs.items() if n != name) if around else ()

    return [InstanceTask(dirs[name], split_of[name], tuple(group), suite,
                         distractor_dirs=distractors(name), record_dir=record_dir)
            for name, group in by_instance.items()]


def _prepare(refs: list[InstanceRef], tasks: list[InstanceTask], suite: Suite,
             root: Path | None, workers: int, progress: bool, cluster) -> None:
    """Make exactly the instances the tasks load and measure the F_min of their targets (a
    distractor needs none), and no others (``--limit``, resume, named instances)."""
    loaded = {d for task in tasks for d in task.folders}
    targets = {task.instance_dir for task in tasks}
    needed = [r for r in refs if r.directory in loaded]
    if needed:
        ensure(needed, root, workers, progress, cluster=cluster, deformable=suite.deformable,
               measure={r.name for r in needed if r.directory in targets})


def _signals_ignored():
    """A second Ctrl-C while the run is stopping does not cut the clean-up short."""
    return _handling(signal.SIG_IGN, keep_ignored=False)


def executor_for(workers: int, tasks: int, remote_models: bool,
                 setup: Callable[[], object] | None = None) -> Executor:
    """Worker processes when there is more than one to use, or when an episode may wait on a
    server: this process then never blocks in an HTTP call and stops at once on Ctrl-C (the
    estimators' threads would hold it until the call times out). ``setup`` runs in each
    worker process first."""
    if (workers > 1 and tasks > 1) or (remote_models and tasks > 0):
        return ProcessPool(workers, setup)
    return InProcess()


def cluster_for(settings: ExecutorSettings, workers: int):
    """The Ray cluster ``settings`` name (not started yet), or None for worker processes."""
    if settings.kind != "ray":
        return None
    return RayCluster(settings.address or None, num_cpus=workers)


def run(suite: Suite, run_dir: Path | None = None, workers: int = 1, limit: int | None = None,
        record: bool = False, progress: bool = True, asset_root: Path | None = None,
        out: Path = Path("runs"), executor: str | None = None,
        ray_address: str | None = None, allow_endpoint_change: bool = False) -> RunOutcome:
    """Run ``suite`` into ``run_dir`` (resumed when it holds a run.json), or into a new folder
    under ``out``. Nothing is created before the settings, the models' keys, their endpoints
    (a resume against another one is refused unless ``allow_endpoint_change``) and, for remote
    models, their servers' reachability are checked.

    ``executor`` and ``ray_address`` replace the suite's ``[executor]`` settings: where the
    episodes run, not what they are (a resumed run may change them)."""
    settings = dataclasses.replace(suite.executor, kind=executor or suite.executor.kind,
                                   address=ray_address or suite.executor.address)
    if record and settings.address:
        raise ConfigError("--record writes recordings from the workers' own disks; record on "
                          "this machine (--executor process, or ray without --ray-address)")
    cluster = cluster_for(settings, workers)
    with cluster or nullcontext():
        return _run(suite, run_dir, workers, limit, record, progress, asset_root, out, cluster,
                    allow_endpoint_change)


def _run(suite: Suite, run_dir: Path | None, workers: int, limit: int | None, record: bool,
         progress: bool, asset_root: Path | None, out: Path, cluster,
         allow_endpoint_change: bool) -> RunOutcome:
    if workers < 1:
        raise ConfigError(f"--workers must be at least 1, got {workers}")
    if limit is not None and limit < 0:
        raise ConfigError(f"--limit must be 0 or more episodes, got {limit}")
    models = suite.llm_models()
    check_ready(models)  # a missing key fails here, before any work
    for name in suite.methods:  # and a missing checkpoint
        METHODS.get(name).ready()
    # a changed endpoint on resume or an unreachable server fails here too
    used_endpoints = endpoints.prepare(suite, run_dir, allow_endpoint_change)
    decided = identity.decisions(suite)
    resuming = run_dir is not None and (Path(run_dir) / RUN_FILE).exists()
    if resuming:  # another checkpoint, MuJoCo or an edited suite fails here
        identity.refuse_changes(run_dir, read_run_json(run_dir).get(identity.KEY), decided)
    # an unknown instance name fails here too; a suite's scans are imported where missing
    selection = suite_refs(suite, asset_root, progress)
    run_dir = open_run_dir(run_dir) if run_dir is not None else create_run_dir(out, suite.name)
    with locked(run_dir):
        write_run_json(run_dir, suite, endpoints=used_endpoints, decisions=decided)
        if suite.scans:
            set_refused(run_dir, selection.refused)
        return _run_locked(suite, run_dir, selection, workers, limit, record, progress,
                           asset_root, cluster,
                           remote=any(not spec_for(m)[0].offline for m in models))


def _run_locked(suite: Suite, run_dir: Path, selection: Selection, workers: int,
                limit: int | None, record: bool, progress: bool, asset_root: Path | None,
                cluster, remote: bool) -> RunOutcome:
    refs = selection.refs
    split_of = splits(refs, suite.calibration_fraction)
    specs = episode_specs(suite, refs)
    set_expected(run_dir, [s.key for s in specs])
    set_aside = set_aside_unreadable(run_dir)  # their episodes run again
    if set_aside:
        print(f"{len(set_aside)} unreadable line(s) of {EPISODES_FILE} moved to {SET_ASIDE_FILE}; "
              "their episodes run again")
    drop_rows(run_dir, lambda row: row.model_unreachable)  # a dead server's, run again
    done = {row.key for row in read_rows(run_dir)}
    skipped = len(done & {s.key for s in specs})  # already in episodes.jsonl
    drop_orphan_calls(run_dir, done)  # pending episodes log their calls again
    pending = [s for s in specs if s.key not in done]
    if limit is not None:
        pending = pending[:limit]
    by_instance: dict[str, list[EpisodeSpec]] = defaultdict(list)
    for spec in pending:
        by_instance[spec.instance].append(spec)
    record_dir = run_dir / RECORDINGS_DIR if record else None
    tasks = instance_tasks(by_instance, refs, split_of, suite, record_dir)
    with _stop_on_signals() as stop:
        try:
            _prepare(refs, tasks, suite, asset_root, workers, progress, cluster)
        except KeyboardInterrupt:  # the run folder exists: a resume makes what is missing
            return RunOutcome(run_dir, 0, skipped, stop.signal, refused=selection.refused)
    # The run's circuit breakers, shared by every process that talks to a model: once one
    # gives up on a dead server, the others stop sending to it.
    with breaker.run_scope() as breakers:
        setup = functools.partial(breaker.join, breakers.folder)
        ray_models = RayModels(cluster, setup) if cluster else nullcontext()
        with ray_models:
            executor = cluster.executor(ray_models.attach) if cluster else executor_for(
                workers, len(tasks),
                remote_models=remote, setup=setup)
            interrupted, written, write_error = _execute(executor, tasks, run_dir, len(pending),
                                                         progress)
        unreachable = breakers.opened()
    if write_error is not None:
        raise RunStoppedError(
            f"cannot write {run_dir / EPISODES_FILE}: {write_error.strerror or write_error}; "
            f"the {len(done) + len(written)} episodes written before are kept; make room and "
            f"continue with: bench run --resume {run_dir}")
    return RunOutcome(run_dir, len(written), skipped, interrupted, unreachable,
                      selection.refused)


def _execute(executor: Executor, tasks: list[InstanceTask], run_dir: Path, pending: int,
             progress: bool) -> tuple[int, set[str], OSError | None]:
    """Submit the tasks and write each row as it comes back; returns the signal that stopped
    the run (0 if none), the keys written and the error a full disk raised."""
    for task in tasks:
        executor.submit(task)
    writer = EpisodeWriter(run_dir)
    written: set[str] = set()
    bar = tqdm(total=pending, desc="episodes", unit="ep", disable=not progress)

    interrupted, write_error = 0, None
    try:
        with _stop_on_signals() as stop:

            def sink(row: EpisodeResult) -> None:
                with stop.held():  # a row written is a row counted, whenever a signal comes
                    try:
                        writer.write(row)
                    except OSError as exc:
                        raise _WriteFailed(exc) from exc
                    written.add(row.key)
                    bar.update()

            try:
                for item in executor.results():
                    if isinstance(item, TaskFailed):
                        inst = load_instance(item.task.instance_dir)
                        for spec in item.task.specs:
                            if spec.key not in written:
                                sink(error_row(spec, inst, item.task.split, item.reason))
                    else:
                        sink(item)
            except KeyboardInterrupt:
                interrupted = stop.signal
    except _WriteFailed as failed:
        write_error = failed.error
    finally:
        with _signals_ignored():
            executor.cancel()
            bar.close()
            writer.close(discard=write_error is not None)
    return interrupted, written, write_error


class _WriteFailed(Exception):
    def __init__(self, error: OSError) -> None:
        super().__init__(str(error))
        self.error = error
