"""The benchmark's produce set: generate missing instances and measure their reference forces.

Generation is the produce stage's; the reference force is the simulator's. This module is
where the two meet: each instance's ``meta.json`` gets ``ref_force_n`` (F_min) and the details
of the search, and instances whose safe window ``[F_min, F_crush]`` is empty are reported.
"""

from __future__ import annotations

import dataclasses
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import mujoco
from tqdm import tqdm

from dfgrasp.errors import SimulationError
from dfgrasp.produce.generate import generate_set
from dfgrasp.produce.store import FLEX_REFERENCE_KEY, load_instance, read_meta, write_meta
from dfgrasp.sim.reference import FLEX_REFERENCE_VERSION, REFERENCE_VERSION, find_reference_force
from dfgrasp.types import ProduceInstance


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


def measure_reference(directory: Path, deformable: bool = False) -> ProduceInstance:
    """Bisect F_min for one instance (its flex variant with ``deformable``) and store it in its
    meta (idempotent). The rigid F_min is also the meta's ``ref_force_n``."""
    inst = load_instance(directory)
    key, version = _reference_key(deformable)
    try:
        ref = find_reference_force(inst, deformable=deformable)
    except SimulationError as exc:  # e.g. too wide for the gripper: recorded, not kept silently
        write_meta(inst, extra={key: {"force_n": None, "reason": str(exc), "version": version,
                                      "mujoco": mujoco.__version__}})
        return load_instance(directory)
    details = {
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
    updated = inst if deformable else dataclasses.replace(inst, ref_force_n=ref.force_n)
    write_meta(updated, extra={key: details})
    return load_instance(directory)


def _measure_flex_reference(directory: Path) -> ProduceInstance:
    return measure_reference(directory, deformable=True)


def _needs_reference(inst: ProduceInstance, deformable: bool = False) -> bool:
    key, version = _reference_key(deformable)
    return read_meta(inst.directory).get(key, {}).get("version") != version


def flex_reference(inst: ProduceInstance) -> ProduceInstance:
    """The instance with its flex variant's F_min as ``ref_force_n`` (the oracle's force and
    the safe window of a deformable episode refer to the body that is simulated)."""
    stored = read_meta(inst.directory).get(FLEX_REFERENCE_KEY, {})
    if stored.get("version") != FLEX_REFERENCE_VERSION:
        raise SimulationError(f"{inst.name} has no flex reference force of version "
                              f"{FLEX_REFERENCE_VERSION}; `ensure_instances(..., deformable=True)` "
                              "measures it")
    return dataclasses.replace(inst, ref_force_n=stored["force_n"])


def ensure_instances(types: list[str], count: int, root: Path | None = None, workers: int = 1,
                     progress: bool = True, deformable: bool = False) -> list[ProduceInstance]:
    """Instances ``<type>-000 .. <type>-<count-1>`` with reference forces, made where missing;
    with ``deformable`` their flex variants' F_min as well (returned as ``ref_force_n``)."""
    instances = generate_set(types, list(range(count)), root=root, workers=workers,
                             progress=progress)
    passes = [(False, measure_reference)] + ([(True, _measure_flex_reference)] if deformable else [])
    for flex, measure in passes:
        todo = [i.directory for i in instances if _needs_reference(i, flex)]
        if not todo:
            continue
        done: dict[Path, ProduceInstance] = {}
        bar = tqdm(total=len(todo), desc="flex reference forces" if flex else "reference forces",
                   unit="inst", disable=not progress)
        if workers > 1:
            with ProcessPoolExecutor(workers) as pool:
                for directory, inst in zip(todo, pool.map(measure, todo)):
                    done[directory] = inst
                    bar.update()
        else:
            for directory in todo:
                done[directory] = measure(directory)
                bar.update()
        bar.close()
        instances = [done.get(i.directory, i) for i in instances]
    return [flex_reference(i) for i in instances] if deformable else instances


def empty_windows(instances: list[ProduceInstance]) -> list[WindowReport]:
    out = []
    for inst in instances:
        if inst.ref_force_n is None:
            reason = read_meta(inst.directory).get("reference_force", {}).get("reason", "")
            out.append(WindowReport(inst.name, None, inst.crush_force_n,
                                    f"no holding force found ({reason})"))
        elif inst.ref_force_n > inst.crush_force_n:
            out.append(WindowReport(inst.name, inst.ref_force_n, inst.crush_force_n,
                                    "F_min exceeds the crush force"))
    return out
