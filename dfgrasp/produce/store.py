"""Instance folders on disk: ``<root>/<type>/<instance>/meta.json`` beside its meshes.

``meta.json`` is the ground truth of one instance. It is written with sorted keys and fixed
float formatting so that the same seed gives byte-identical files.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from dfgrasp.errors import AssetError, UnknownNameError
from dfgrasp.paths import produce_dir
from dfgrasp.types import MassProperties, ProduceInstance, VisualPart

META_SCHEMA_VERSION = 1
META_FILE = "meta.json"
# The flex variant's own F_min and its search (deformable runs), beside the rigid "reference_force"
FLEX_REFERENCE_KEY = "flex_reference_force"


def _round(value: Any) -> Any:
    """Floats to 9 significant digits so that meta files are stable across platforms."""
    if isinstance(value, float):
        return float(f"{value:.9g}") if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _round(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_round(v) for v in value]
    return value


def to_meta(inst: ProduceInstance, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    meta = {
        "schema_version": META_SCHEMA_VERSION,
        "name": inst.name,
        "produce": inst.produce,
        "category": inst.category,
        "source": inst.source,
        "seed": inst.seed,
        "body_mesh": inst.body_mesh.name,
        "visual_parts": [{"mesh": v.mesh.name, "rgba": list(v.rgba)} for v in inst.visual_parts],
        "collision_meshes": [p.name for p in inst.collision_meshes],
        "volume_m3": inst.volume_m3,
        "density_kg_m3": inst.density_kg_m3,
        "mass_kg": inst.mass.mass_kg,
        "com_m": list(inst.mass.com_m),
        "inertia_kg_m2": list(inst.mass.inertia_kg_m2),
        "friction": inst.friction,
        "crush_force_n": inst.crush_force_n,
        "dims_m": list(inst.dims_m),
        "ref_force_n": inst.ref_force_n,
        "elastic_modulus_pa": inst.elastic_modulus_pa,
        "notes": list(inst.notes),
    }
    if extra:
        meta.update(extra)
    return meta


def write_meta(inst: ProduceInstance, extra: dict[str, Any] | None = None) -> Path:
    """Write ``meta.json``, keeping keys of an existing file that ``extra`` does not replace."""
    path = inst.directory / META_FILE
    previous = read_meta(inst.directory) if path.exists() else {}
    known = set(to_meta(inst))
    kept = {k: v for k, v in previous.items() if k not in known}
    meta = {**kept, **to_meta(inst, extra)}
    text = json.dumps(_round(meta), indent=2, sort_keys=True) + "\n"
    tmp = path.with_suffix(".tmp")
    tmp.write_text(text)
    tmp.replace(path)
    return path


def read_meta(directory: Path) -> dict[str, Any]:
    path = Path(directory) / META_FILE
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise AssetError(f"{path} does not exist; generate assets with `bench assets generate`")
    except json.JSONDecodeError as exc:
        raise AssetError(f"{path} is not valid JSON ({exc}); regenerate the instance")


def load_instance(directory: Path) -> ProduceInstance:
    directory = Path(directory)
    meta = read_meta(directory)
    if meta.get("schema_version") != META_SCHEMA_VERSION:
        raise AssetError(
            f"{directory / META_FILE} has schema_version {meta.get('schema_version')!r}, "
            f"this dfgrasp reads {META_SCHEMA_VERSION}; regenerate with `bench assets generate`"
        )
    try:
        inst = ProduceInstance(
            name=meta["name"],
            produce=meta["produce"],
            category=meta["category"],
            source=meta["source"],
            seed=meta["seed"],
            directory=directory,
            body_mesh=directory / meta["body_mesh"],
            visual_parts=tuple(
                VisualPart(directory / v["mesh"], tuple(v["rgba"])) for v in meta["visual_parts"]
            ),
            collision_meshes=tuple(directory / p for p in meta["collision_meshes"]),
            volume_m3=meta["volume_m3"],
            density_kg_m3=meta["density_kg_m3"],
            mass=MassProperties(
                meta["mass_kg"], tuple(meta["com_m"]), tuple(meta["inertia_kg_m2"])
            ),
            friction=meta["friction"],
            crush_force_n=meta["crush_force_n"],
            dims_m=tuple(meta["dims_m"]),
            ref_force_n=meta.get("ref_force_n"),
            elastic_modulus_pa=meta.get("elastic_modulus_pa"),
            notes=tuple(meta.get("notes", ())),
        )
    except KeyError as exc:
        raise AssetError(f"{directory / META_FILE} lacks key {exc}; regenerate the instance")
    for mesh in (inst.body_mesh, *(v.mesh for v in inst.visual_parts), *inst.collision_meshes):
        if not mesh.exists():
            raise AssetError(f"{mesh} named in {directory / META_FILE} does not exist")
    return inst


def instance_dir(name: str, produce: str, root: Path | None = None) -> Path:
    return (root or produce_dir()) / produce / name


def list_instances(root: Path | None = None, produce: str | None = None) -> list[Path]:
    """Instance folders under ``root`` (optionally one type), sorted by name."""
    root = root or produce_dir()
    pattern = f"{produce}/*/{META_FILE}" if produce else f"*/*/{META_FILE}"
    return sorted(p.parent for p in root.glob(pattern))


def find_instance(name: str, root: Path | None = None) -> ProduceInstance:
    for directory in list_instances(root):
        if directory.name == name:
            return load_instance(directory)
    known = [d.name for d in list_instances(root)]
    shown = ", ".join(known[:20]) + (" ..." if len(known) > 20 else "")
    raise UnknownNameError(
        f"no produce instance {name!r} under {root or produce_dir()}; "
        f"known: {shown or 'none (run `bench assets generate`)'}"
    )
