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
from dfgrasp.produce.store import load_instance, read_meta, write_meta
from dfgrasp.sim.reference import REFERENCE_VERSION, find_reference_force
from dfgrasp.types import ProduceInstance


@dataclass(frozen=True)
class WindowReport:
    instance: str
    ref_force_n: float | None
    crush_force_n: float
    problem: str  # why the safe window is empty


def reference_details(directory: Path) -> dict:
    """Bisect F_min for one instance: what ``meta.json`` keeps of the search. Reads only."""
    inst = load_instance(directory)
    try:
        ref = find_reference_force(inst)
    except SimulationError as exc:  # e.g. too wide for the gripper: recorded, not kept silently
        return {"force_n": None, "reason": str(exc), "version": REFERENCE_VERSION,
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
        "version": REFERENCE_VERSION,
        "mujoco": mujoco.__version__,
    }


def measure_reference(directory: Path, details: dict | None = None) -> ProduceInstance:
    """Store F_min (measured here, or ``details`` measured elsewhere) in the instance's meta."""
    details = reference_details(directory) if details is None else details
    inst = load_instance(directory)
    if details["force_n"] is not None:
        inst = dataclasses.replace(inst, ref_force_n=details["force_n"])
    write_meta(inst, extra={"reference_force": details})
    return load_instance(directory)


def _needs_reference(inst: ProduceInstance) -> bool:
    stored = read_meta(inst.directory).get("reference_force", {})
    return stored.get("version") != REFERENCE_VERSION


def ensure_instances(types: list[str], count: int, root: Path | None = None, workers: int = 1,
                     progress: bool = True, cluster=None) -> list[ProduceInstance]:
    """Instances ``<type>-000 .. <type>-<count-1>`` with reference forces, made where missing.

    With a :class:`~dfgrasp.bench.ray_executor.RayCluster` the forces are measured on its
    workers; this process writes them into the instances' meta."""
    instances = generate_set(types, list(range(count)), root=root, workers=workers,
                             progress=progress)
    todo = [i.directory for i in instances if _needs_reference(i)]
    if todo:
        done: dict[Path, ProduceInstance] = {}
        bar = tqdm(total=len(todo), desc="reference forces", unit="inst", disable=not progress)
        if cluster is not None:
            for directory, details in zip(todo, cluster.map_instances(reference_details, todo)):
                done[directory] = measure_reference(directory, details)
                bar.update()
        elif workers > 1:
            with ProcessPoolExecutor(workers) as pool:
                for directory, inst in zip(todo, pool.map(measure_reference, todo)):
                    done[directory] = inst
                    bar.update()
        else:
            for directory in todo:
                done[directory] = measure_reference(directory)
                bar.update()
        bar.close()
        instances = [done.get(i.directory, i) for i in instances]
    return instances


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
