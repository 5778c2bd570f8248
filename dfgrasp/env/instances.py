"""Instances ready for an episode: made where missing, their reference force measured.

Generation is the produce stage's; the reference force F_min is measured here, through the
episode loop (:mod:`dfgrasp.env.reference`). Each instance's ``meta.json`` gets
``ref_force_n`` (F_min) and the details of the search, and instances whose safe window
``[F_min, F_crush]`` is empty are reported.

Instances are named either by type and count (``<type>-000 ..``, generated on demand) or by
name (:func:`named_refs`: imported scans and generated instances alike). Selecting is cheap
(:class:`InstanceRef`, nothing generated); :func:`ensure` then makes and measures only the
instances given to it, so ``bench run --limit 4`` prepares what its four episodes need, and
``dfgrasp.env.make`` what its one environment needs.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import logging
import re
from dataclasses import dataclass
from pathlib import Path

import mujoco
from tqdm import tqdm

from dfgrasp.env.reference import FLEX_REFERENCE_VERSION, REFERENCE_VERSION, find_reference_force
from dfgrasp.errors import SimulationError, UnknownNameError
from dfgrasp.jobs.executor import iter_jobs, jobs_executor
from dfgrasp.paths import ASSETS_VAR, produce_dir, writable
from dfgrasp.produce.catalog import catalog
from dfgrasp.produce.generate import generate_jobs, instance_name
from dfgrasp.produce.store import (FLEX_REFERENCE_KEY, META_FILE, instance_dir, list_instances,
                                   load_instance, read_meta, write_meta)
from dfgrasp.types import ProduceInstance

log = logging.getLogger(__name__)

@dataclass(frozen=True)
class WindowReport:
    instance: str
    ref_force_n: float | None
    crush_force_n: float
    problem: str  # why the safe window is empty


def _reference_key(deformable: bool) -> tuple[str, str]:
    """The meta key and version of the rigid or the flex F_min."""
    return ((FLEX_REFERENCE_KEY, FLEX_REFERENCE_VERSION) if deformable
            else ("reference_force", REFERENCE_VERSION))


def reference_details(directory: Path, deformable: bool = False) -> dict:
    """Bisect F_min for one instance (its flex variant with ``deformable``): what ``meta.json``
    keeps of the search. Reads only."""
    inst = load_instance(directory)
    version = _reference_key(deformable)[1]
    try:
        ref = find_reference_force(inst, deformable=deformable)
    except SimulationError as exc:  # e.g. too wide for the gripper: recorded, not kept silently
        return {"force_n": None, "reason": str(exc), "version": version,
                "mujoco": mujoco.__version__}
    return {
        "force_n": ref.force_n,
        "coulomb_n": ref.coulomb_n,
        "ratio_to_coulomb": ref.ratio,
        "evaluations": ref.evaluations,
        "rel_tol": ref.rel_tol,
        "confirmed_at_1_25x": ref.confirmed,
        "pose": {"position_m": list(ref.pose.position_m), "yaw_rad": ref.pose.yaw_rad,
                 "opening_m": ref.pose.opening_m, "width_m": ref.pose.width_m},
        "reason": ref.reason,
        "version": version,
        "mujoco": mujoco.__version__,
    }


def measure_reference(directory: Path, details: dict | None = None,
                      deformable: bool = False) -> ProduceInstance:
    """Store F_min (measured here, or ``details`` measured elsewhere) in the instance's meta
    (idempotent). The rigid F_min is also the meta's ``ref_force_n``; the flex one is kept
    under its own key (:func:`flex_reference`)."""
    details = reference_details(directory, deformable) if details is None else details
    inst = load_instance(directory)
    if details["force_n"] is not None and not deformable:
        inst = dataclasses.replace(inst, ref_force_n=details["force_n"])
    write_meta(inst, extra={_reference_key(deformable)[0]: details})
    return load_instance(directory)


def _needs_reference(inst: ProduceInstance, deformable: bool = False) -> bool:
    key, version = _reference_key(deformable)
    return read_meta(inst.directory).get(key, {}).get("version") != version


def flex_reference(inst: ProduceInstance) -> ProduceInstance:
    """The instance with its flex variant's F_min as ``ref_force_n`` (the oracle's force and
    the safe window of a deformable episode refer to the body that is simulated)."""
    stored = read_meta(inst.directory).get(FLEX_REFERENCE_KEY, {})
    if stored.get("version") != FLEX_REFERENCE_VERSION:
        raise SimulationError(f"{inst.name} has no flex reference force of version "
                              f"{FLEX_REFERENCE_VERSION}; `ensure(..., deformable=True)` "
                              "measures it")
    return dataclasses.replace(inst, ref_force_n=stored["force_n"])


@dataclass(frozen=True)
class InstanceRef:
    """An instance a run uses, before it is generated or loaded."""

    name: str
    produce: str
    seed: int | None
    directory: Path
    source: str  # "generated" or "imported"


_GENERATED = re.compile(r"(?P<type>[a-z0-9-]+?)-(?P<seed>\d{3,})")


def generated_name(name: str) -> tuple[str, int] | None:
    """``(type, seed)`` when ``name`` is a generated instance's (``apple-004``), else None."""
    match = _GENERATED.fullmatch(name)
    if match is None or match["type"] not in catalog():
        return None
    type_name, seed = catalog().get(match["type"]).name, int(match["seed"])
    return (type_name, seed) if instance_name(type_name, seed) == name else None


def _generated_guesses(name: str) -> list[str]:
    """The generated name ``name`` may have meant: a catalog type it starts with and the
    number in the rest (``apple-s0003`` -> ``apple-003``)."""
    types = [t for t in catalog() if name.lower().startswith(t)]
    if not types:
        return []
    longest = max(types, key=len)
    digits = re.sub(r"\D", "", name[len(longest):])
    return [instance_name(catalog().get(longest).name, int(digits))] if digits else []


def generated_ref(type_name: str, seed: int, root: Path | None = None) -> InstanceRef:
    """The generated instance ``<type>-<seed>``, whether or not it exists yet."""
    canonical = catalog().get(type_name).name
    name = instance_name(canonical, seed)
    return InstanceRef(name, canonical, seed, instance_dir(name, canonical, root), "generated")


def generated_refs(types: list[str], count: int, root: Path | None = None) -> list[InstanceRef]:
    """``<type>-000 .. <type>-<count-1>`` of each type, whether or not they exist yet."""
    return [generated_ref(t, seed, root) for t in types for seed in range(count)]


def stored_refs(root: Path | None = None) -> dict[str, InstanceRef]:
    """Every instance the store holds, by name."""
    out = {}
    for directory in list_instances(root):
        meta = read_meta(directory)
        out[directory.name] = InstanceRef(directory.name, meta["produce"], meta.get("seed"),
                                          directory, meta.get("source", "generated"))
    return out


def imported_names(root: Path | None = None) -> tuple[str, ...]:
    return tuple(n for n, r in stored_refs(root).items() if r.source == "imported")


def named_refs(names: tuple[str, ...] | list[str], root: Path | None = None) -> list[InstanceRef]:
    """The named instances: any the store holds, or generated names (made on demand).

    An unknown name is an error listing the closest known names.
    """
    stored = stored_refs(root)
    out, unknown = [], []
    for name in dict.fromkeys(names):
        if name in stored:
            out.append(stored[name])
        elif (parsed := generated_name(name)) is not None:
            out.append(InstanceRef(name, parsed[0], parsed[1],
                                   instance_dir(name, parsed[0], root), "generated"))
        else:
            unknown.append(name)
    if unknown:
        where = root or produce_dir()
        hints = []
        for name in unknown:
            close = [*_generated_guesses(name),
                     *difflib.get_close_matches(name, list(stored), n=5, cutoff=0.6)]
            hints.append(f"{name!r}" + (f" (close: {', '.join(close)})" if close else ""))
        raise UnknownNameError(
            f"unknown instance name(s) {'; '.join(hints)}: not in {where} ({len(stored)} "
            "instances; `bench list instances` lists them) and not a generated name like "
            "apple-004; import a scan with `bench assets import`"
        )
    return out


def ensure(refs: list[InstanceRef], root: Path | None = None, workers: int = 1,
           progress: bool = True, measure: set[str] | None = None,
           cluster=None, deformable: bool = False) -> list[ProduceInstance]:
    """The instances of ``refs``, generating those missing and measuring reference forces.

    ``measure``: the names whose F_min is needed (default: all); the others are only made
    (a clutter scene's distractors). ``deformable``: the flex variants' F_min too. Both run on
    the executor (``bench.executor``): ``workers`` worker processes, or the Ray ``cluster``'s
    workers (a :class:`~dfgrasp.jobs.ray.RayCluster`); this process alone writes the
    instances and their meta, each as its job ends, so Ctrl-C keeps what was done.
    """
    jobs = [(r.produce, r.seed) for r in refs if r.source == "generated"]
    if any(not (r.directory / META_FILE).exists() for r in refs if r.source == "generated"):
        writable(root or produce_dir(), ASSETS_VAR)
    made = {}
    if jobs:
        made = {i.name: i for i in generate_jobs(jobs, root, workers, progress, cluster)}
    instances = [made.get(r.name) or load_instance(r.directory) for r in refs]
    passes = [False, True] if deformable else [False]
    for flex in passes:
        todo = [i.directory for i in instances
                if (measure is None or i.name in measure) and _needs_reference(i, flex)]
        if todo:
            log.info("measuring the %sF_min of %d instance(s): %s", "flex " if flex else "",
                     len(todo), ", ".join(d.name for d in todo))
        bar = tqdm(total=len(todo), desc="flex reference forces" if flex else "reference forces",
                   unit="inst", disable=not progress or not todo)
        done: dict[Path, ProduceInstance] = {}
        for k, details in iter_jobs(functools.partial(reference_details, deformable=flex), todo,
                                    jobs_executor(workers, len(todo), cluster), bar, folder=True):
            done[todo[k]] = measure_reference(todo[k], details, deformable=flex)
        instances = [done.get(i.directory, i) for i in instances]
    return instances


def ensure_instances(types: list[str], count: int, root: Path | None = None, workers: int = 1,
                     progress: bool = True, cluster=None,
                     deformable: bool = False) -> list[ProduceInstance]:
    """Instances ``<type>-000 .. <type>-<count-1>`` with reference forces, made where missing;
    with ``deformable`` their flex variants' F_min as well (returned as ``ref_force_n``)."""
    instances = ensure(generated_refs(types, count, root), root, workers, progress,
                       cluster=cluster, deformable=deformable)
    return [flex_reference(i) for i in instances] if deformable else instances


def empty_windows(instances: list[ProduceInstance]) -> list[WindowReport]:
    out = []
    for inst in instances:
        if inst.ref_force_n is None:
            stored = read_meta(inst.directory).get("reference_force")
            if stored is None:  # not measured yet: nothing to say about its window
                continue
            reason = stored.get("reason", "")
            out.append(WindowReport(inst.name, None, inst.crush_force_n,
                                    f"no holding force found ({reason})"))
        elif inst.ref_force_n > inst.crush_force_n:
            out.append(WindowReport(inst.name, inst.ref_force_n, inst.crush_force_n,
                                    "F_min exceeds the crush force"))
    return out
