"""Procedural produce instances: (type, seed) -> a folder of meshes and meta.json.

Dimensions and density are the primary inputs (the catalog's columns conflict, see
``data/SOURCES.md``); the mass follows from density x mesh volume. Where that mass falls
outside the catalog's mass range, the density first moves within its own range and only then
is the whole item scaled isotropically by the smallest factor that brings the mass inside; the
instance's notes say so (``data/DECISIONS.md`` sums this up).
"""

from __future__ import annotations

import logging
import tempfile
import zlib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
from tqdm import tqdm

from dfgrasp.errors import AssetError
from dfgrasp.jobs.executor import iter_jobs, jobs_executor
from dfgrasp.jobs.pack import InstancePack, pack_instance
from dfgrasp.produce import store
from dfgrasp.produce.build import GENERATOR_VERSION, Physical, write_instance
from dfgrasp.produce.catalog import produce_type
from dfgrasp.produce.sampling import around_nominal, truncated_normal
from dfgrasp.produce.shapes import shape_spec
from dfgrasp.produce.shapes.parts import Shape
from dfgrasp.types import ProduceInstance, ProduceType

# Generated instances from this seed on are training data (the learned stages' datasets); the
# benchmark's suites run seeds below it, so no model is trained on an instance it is scored on.
TRAINING_SEED_BASE = 1000
log = logging.getLogger(__name__)
OVERALL_SIGMA, OVERALL_LIMIT = 0.04, 0.10  # whole-item size: sigma and truncation, as fractions
AXIS_SIGMA, AXIS_LIMIT = 0.025, 0.06  # per-axis proportions on top of it
PROPERTY_SPREAD = 0.25  # density, friction, crush force: sigma as a fraction of the catalog range
RESCALE_MARGIN = 1e-3  # land this far inside the mass range so rounding cannot push it out


@dataclass(frozen=True)
class Plan:
    """Everything drawn for one instance, before anything is written."""

    ptype: ProduceType
    seed: int
    shape: Shape
    physical: Physical
    dims_drawn_m: tuple[float, float, float]
    scales_drawn: dict[str, object]  # overall and per-axis factors on the catalog's nominal dimensions
    mass_before_kg: float  # density x volume of the mesh at the drawn dimensions
    rescale: float  # isotropic factor applied to bring the mass into range (1 = none)
    coacd_seed: int
    notes: tuple[str, ...]


def instance_name(type_name: str, seed: int) -> str:
    return f"{type_name}-{seed:03d}"


def instance_rng(type_name: str, seed: int) -> np.random.Generator:
    return np.random.default_rng([seed, zlib.crc32(type_name.encode())])


def plan_instance(type_name: str, seed: int) -> Plan:
    """Draw dimensions, properties and shape details for (type, seed); build the design-pose meshes."""
    ptype = produce_type(type_name)
    spec = shape_spec(ptype.name)
    # separate streams: a change in one family's draws leaves the property draws untouched
    prop_rng, shape_rng, misc_rng = instance_rng(ptype.name, seed).spawn(3)
    overall = truncated_normal(prop_rng, 1.0, OVERALL_SIGMA, 1 - OVERALL_LIMIT, 1 + OVERALL_LIMIT)
    axes = [truncated_normal(prop_rng, 1.0, AXIS_SIGMA, 1 - AXIS_LIMIT, 1 + AXIS_LIMIT) for _ in range(3)]
    dims = np.asarray(ptype.dims_m) * overall * np.asarray(axes)
    physical = Physical(
        density_kg_m3=around_nominal(prop_rng, ptype.density_kg_m3, PROPERTY_SPREAD),
        friction=around_nominal(prop_rng, ptype.friction, PROPERTY_SPREAD),
        crush_force_n=around_nominal(prop_rng, ptype.crush_force_n, PROPERTY_SPREAD),
    )
    shape = spec.build(dims, shape_rng)
    physical, scale, mass, notes = _fit_mass(ptype, shape.body.volume, physical)
    if scale != 1.0:
        shape = shape.with_meshes([_scaled(m, scale) for m in shape.meshes()])
    scales = {"overall": overall, "per_axis": axes, "overall_sigma": OVERALL_SIGMA, "axis_sigma": AXIS_SIGMA}
    return Plan(
        ptype,
        seed,
        shape,
        physical,
        tuple(float(d) for d in dims),
        scales,
        float(mass),
        scale,
        int(misc_rng.integers(2**31 - 1)),
        tuple(notes),
    )


def _fit_mass(ptype: ProduceType, volume_m3: float,
              physical: Physical) -> tuple[Physical, float, float, list[str]]:
    """Bring density x volume into the catalog's mass range with the least change.

    Dimensions and density are primary. Where their mass falls outside the range, the density
    first moves within its own catalog range towards the value that fits; only what that cannot
    cover is taken up by an isotropic rescale of the item. Returns the properties, the scale,
    the mass before any change and the notes that record it.
    """
    rho = physical.density_kg_m3
    mass = rho * volume_m3
    low, high = ptype.mass_kg.low, ptype.mass_kg.high
    if low <= mass <= high:
        return physical, 1.0, float(mass), []
    target = float(np.clip(mass, low * (1 + RESCALE_MARGIN), high * (1 - RESCALE_MARGIN)))
    fitted = float(np.clip(target / volume_m3, ptype.density_kg_m3.low, ptype.density_kg_m3.high))
    scale = float(np.cbrt(target / (fitted * volume_m3)))
    scale = 1.0 if abs(scale - 1.0) < 1e-12 else scale
    notes = [f"mass {mass * 1e3:.1f} g from density x volume at the drawn dimensions is outside the "
             f"catalog range {low * 1e3:g}-{high * 1e3:g} g"]
    if fitted != rho:
        notes.append(f"density moved within its catalog range from {rho:.1f} to {fitted:.1f} kg/m^3")
    if scale != 1.0:
        notes.append(f"then scaled isotropically by {scale:.4f}")
    return replace(physical, density_kg_m3=fitted), scale, float(mass), notes


def _scaled(mesh: trimesh.Trimesh, factor: float) -> trimesh.Trimesh:
    return trimesh.Trimesh(mesh.vertices * factor, mesh.faces, process=False)


def generate_instance(type_name: str, seed: int, root: Path | None = None) -> ProduceInstance:
    """Generate (type, seed) into ``<root>/<type>/<type>-<seed:03d>/`` and return it as loaded."""
    plan = plan_instance(type_name, seed)
    spec = shape_spec(plan.ptype.name)
    directory = store.instance_dir(instance_name(plan.ptype.name, seed), plan.ptype.name, root)
    extra: dict[str, Any] = {
        "family": spec.family,
        "shape_params": plan.shape.params,
        "dims_drawn_m": list(plan.dims_drawn_m),
        "scales_drawn": plan.scales_drawn,
        "property_spread": PROPERTY_SPREAD,
        "mass_before_fit_kg": plan.mass_before_kg,
        "rescale": plan.rescale,
        "design": {"dims": spec.dims, "pose": spec.pose},
    }
    return write_instance(
        directory,
        ptype=plan.ptype,
        source="generated",
        seed=seed,
        shape=plan.shape,
        physical=plan.physical,
        decompose=spec.decompose,
        coacd_seed=plan.coacd_seed,
        keep_design_pose=True,
        notes=plan.notes,
        extra=extra,
    )


def _current(directory: Path) -> bool:
    """An instance folder written by this generator version (so a resumed run can skip it)."""
    try:
        return store.read_meta(directory).get("generator_version") == GENERATOR_VERSION
    except AssetError:
        return False


def _generate_pack(job: tuple[str, int]) -> InstancePack:
    """Generate (type, seed) in a temporary folder and return its files: the caller alone
    writes the store (the worker that generated it may be another machine's)."""
    type_name, seed = job
    with tempfile.TemporaryDirectory(prefix="dfgrasp-generate-") as tmp:
        return pack_instance(generate_instance(type_name, seed, Path(tmp)).directory)


def generate_set(
    type_names: list[str], seeds: list[int], root: Path | None = None, workers: int = 1,
    progress: bool = True, cluster=None,
) -> list[ProduceInstance]:
    """Every (type, seed) pair, skipping instances already present from this generator version."""
    names = [produce_type(t).name for t in type_names]
    return generate_jobs([(t, s) for t in names for s in seeds], root, workers, progress, cluster)


def generate_jobs(
    jobs: list[tuple[str, int]], root: Path | None = None, workers: int = 1, progress: bool = True,
    cluster=None,
) -> list[ProduceInstance]:
    """The (type, seed) instances in ``jobs``, generating those missing or from another version,
    on ``workers`` worker processes or the Ray ``cluster`` (``dfgrasp.jobs``); this process
    writes each into the store as it comes, so a stopped generation keeps what was made."""
    dirs = {job: store.instance_dir(instance_name(*job), job[0], root) for job in jobs}
    todo = [job for job in dict.fromkeys(jobs) if not _current(dirs[job])]
    if todo:
        log.info("generating %d instance(s): %s", len(todo),
                 ", ".join(instance_name(*job) for job in todo))
    bar = tqdm(
        total=len(dirs), initial=len(dirs) - len(todo), desc="produce", unit="inst", disable=not progress
    )
    for k, pack in iter_jobs(_generate_pack, todo, jobs_executor(workers, len(todo), cluster), bar):
        pack.write(dirs[todo[k]].parent.parent)
    return [store.load_instance(dirs[job]) for job in jobs]
