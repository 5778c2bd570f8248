"""Benchmark throughput: the default suite end to end, episodes per second at 1 and 2 workers,
on the process pool and (``--executors process,ray``) on a local Ray of as many CPUs.

The produce instances and their reference forces are prepared first and timed apart (they are
made once and reused by every later run). Each timed run then starts from an empty run folder
and goes through ``dfgrasp.bench.runner.run`` as `bench run` does, with the LLM answers
cached: offline models (the default `table`) need no cache; with a remote model an untimed
first pass fills the response cache. The rows of the timed runs are checked to be identical.

    python benchmarks/run_throughput.py [--produce apple,banana] [--instances 3]
        [--workers 1,2] [--models table] [--suite default] [--root DIR]
        [--executors process,ray]

The whole default suite (26 types x 3 instances) on both executors at 2 CPUs, in one command:

    python benchmarks/run_throughput.py --suite default --produce all --workers 2 \
        --executors process,ray

With Ray, the local Ray is started once before the timed runs (its start-up, printed apart,
is paid once per `bench run`) and each run connects to it. Per-task overhead is what a task
costs beyond its own work: (wall x workers - the seconds the workers spent in the instances'
setup, perception and episodes) / tasks, the same formula for both executors.

``--produce`` defaults to the smoke suite's eight types (one per category); ``--produce all``
keeps the suite's own.

The README lists the figures it printed on the development machine.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import os
import shutil
import statistics
import tempfile
import time
from collections import Counter
from pathlib import Path


def _rows(run_dir: Path) -> dict:
    from dfgrasp.bench.results import read_rows

    return {r.key: dataclasses.replace(r, timings_s={}) for r in read_rows(run_dir)}


def _median_timings(run_dir: Path) -> dict[str, float]:
    from dfgrasp.bench.results import read_rows

    rows = read_rows(run_dir)
    per_instance = {r.instance: r.timings_s for r in rows}  # setup is once per instance
    out = {k: statistics.median(r.timings_s.get(k, 0.0) for r in rows)
           for k in ("plan_s", "execute_s")}
    out["setup_s per instance"] = statistics.median(t.get("setup_s", 0.0)
                                                    for t in per_instance.values())
    return out


def _task_overhead_s(run_dir: Path, wall_s: float, workers: int) -> float:
    """Seconds per instance task spent outside its own work (transport, scheduling, idle)."""
    from dfgrasp.bench.results import read_rows

    rows = read_rows(run_dir)
    per_instance = {r.instance: r.timings_s for r in rows}
    busy = sum(t.get("plan_s", 0.0) + t.get("execute_s", 0.0) for t in
               (r.timings_s for r in rows))
    busy += sum(t.get("setup_s", 0.0) + t.get("perceive_s", 0.0) for t in per_instance.values())
    return (wall_s * workers - busy) / len(per_instance)


def _suite(args):
    from dfgrasp.bench.suite import load_suite

    changes: dict[str, object] = {}
    if args.produce != "all":
        changes.update(produce=tuple((args.produce or ",".join(load_suite("smoke").produce))
                                     .split(",")), categories=())
    if args.instances:
        changes["instances"] = args.instances
    if args.models:
        changes["models"] = tuple(args.models.split(","))
    return load_suite(args.suite).replace(**changes)


def _timed_run(kind: str, w: int, suite, root: Path, assets: Path) -> tuple[int, float]:
    """One run of ``suite`` on ``w`` workers of ``kind``: (episodes written, wall seconds)."""
    from dfgrasp.bench.runner import run

    with contextlib.ExitStack() as stack:
        if kind == "ray":  # a local Ray of w CPUs, which the run connects to
            from dfgrasp.jobs.ray import RayCluster

            t0 = time.perf_counter()
            stack.enter_context(RayCluster(num_cpus=w)).start()
            print(f"local Ray of {w} CPUs started in {time.perf_counter() - t0:.1f} s "
                  "(once per run, not in the run's time below)")
        run_dir = root / f"{kind}-{w}"
        shutil.rmtree(run_dir, ignore_errors=True)  # a reused --root must not resume
        t0 = time.perf_counter()
        outcome = run(suite, run_dir, workers=w, progress=False, asset_root=assets,
                      executor=kind)
        wall = time.perf_counter() - t0
    outcomes = Counter(r.outcome for r in _rows(run_dir).values())
    medians = ", ".join(f"{k} {v:.3f}" for k, v in _median_timings(run_dir).items())
    print(f"{kind} workers {w}: {outcome.written} episodes in {wall:.1f} s = "
          f"{outcome.written / wall:.2f} episodes/s  ({json.dumps(dict(outcomes))}; "
          f"median s: {medians}; overhead per instance task "
          f"{_task_overhead_s(run_dir, wall, w):.2f} s)", flush=True)
    return outcome.written, wall


def _print_scaling(results: dict, executors: list[str], workers: list[int]) -> None:
    for kind in executors:
        if (kind, 1) in results and len(workers) > 1:
            base = results[kind, 1][0] / results[kind, 1][1]
            for w in workers:
                if w != 1:
                    n, wall = results[kind, w]
                    print(f"{kind} scaling {w} workers / 1 worker: {n / wall / base:.2f}x "
                          f"(ideal {min(w, os.cpu_count() or 1)}x on {os.cpu_count()} cores)")
    if "process" in executors and "ray" in executors:
        for w in workers:
            (n_p, wall_p), (n_r, wall_r) = results["process", w], results["ray", w]
            ratio = (n_r / wall_r) / (n_p / wall_p)
            print(f"ray / process at {w} workers: {ratio:.2f}x episodes/s (process "
                  f"{n_p / wall_p:.2f}, ray {n_r / wall_r:.2f}); within the 15% target: "
                  f"{'yes' if ratio >= 0.85 else 'no'}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--suite", default="default")
    ap.add_argument("--produce", help="comma-separated types, or 'all' (default: the smoke suite's)")
    ap.add_argument("--instances", type=int, help="instances per type (default: the suite's)")
    ap.add_argument("--models", help="comma-separated models (default: the suite's)")
    ap.add_argument("--workers", default="1,2", help="worker counts to time, comma-separated")
    ap.add_argument("--root", type=Path, help="folder for instances, cache and runs (default: temp)")
    ap.add_argument("--executors", default="process", help="process, ray or both, comma-separated")
    args = ap.parse_args()
    root = args.root or Path(tempfile.mkdtemp(prefix="dfgrasp-throughput-"))
    os.environ.setdefault("DFGRASP_CACHE_DIR", str(root / "cache"))  # workers inherit it

    from dfgrasp.bench.runner import run
    from dfgrasp.env.instances import ensure_instances
    from dfgrasp.reasoning.models.registry import spec_for

    suite = _suite(args)
    workers = [int(w) for w in args.workers.split(",")]
    assets = root / "assets"
    t0 = time.perf_counter()
    instances = ensure_instances(suite.produce_types(), suite.instances, root=assets,
                                 workers=max(workers), progress=False)
    print(f"suite {suite.name}: {len(suite.produce_types())} types x {suite.instances} instances, "
          f"models {','.join(suite.models)}, laws {','.join(suite.force_laws) or 'own'}")
    print(f"instances ready in {time.perf_counter() - t0:.1f} s ({len(instances)} instances, "
          f"{root})")
    if any(not spec_for(m)[0].offline for m in suite.models):
        t0 = time.perf_counter()
        run(suite, root / "cache-fill", workers=max(workers), progress=False, asset_root=assets)
        print(f"response cache filled in {time.perf_counter() - t0:.1f} s (untimed pass)")
    executors = args.executors.split(",")
    results = {(kind, w): _timed_run(kind, w, suite, root, assets)
               for kind in executors for w in workers}
    rows = [_rows(root / f"{kind}-{w}") for kind, w in results]
    print("rows identical across executors and worker counts:",
          all(r == rows[0] for r in rows[1:]))
    _print_scaling(results, executors, workers)


if __name__ == "__main__":
    main()
