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
from dfgrasp.readers import read_json
from dfgrasp.types import MassProperties, ProduceInstance, VisualPart
from dfgrasp.writers import write_atomic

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


def _visual_meta(part: VisualPart) -> dict[str, Any]:
    meta = {"mesh": part.mesh.name, "rgba": list(part.rgba)}
    if part.texture is not None:
        meta["texture"] = part.texture.name
    return meta


def to_meta(inst: ProduceInstance, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    meta = {
        "schema_version": META_SCHEMA_VERSION,
        "name": inst.name,
        "produce": inst.produce,
        "category": inst.category,
        "source": inst.source,
        "seed": inst.seed,
        "body_mesh": inst.body_mesh.name,
        "visual_parts": [_visual_meta(v) for v in inst.visual_parts],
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
    return write_atomic(path, text)


def read_meta(directory: Path) -> dict[str, Any]:
    path = Path(directory) / META_FILE
    if not path.exists():
        raise AssetError(f"{path} does not exist; generate assets with `bench assets generate`")
    return read_json(path, "instance file", AssetError)


NUMBER = (int, float)
# meta.json values a loaded instance relies on, with their JSON types
_META_TYPES: dict[str, type | tuple[type, ...]] = {
    "name": str, "produce": str, "category": str, "source": str, "seed": (int, type(None)),
    "body_mesh": str, "visual_parts": list, "collision_meshes": list, "volume_m3": NUMBER,
    "density_kg_m3": NUMBER, "mass_kg": NUMBER, "com_m": list, "inertia_kg_m2": list,
    "friction": NUMBER, "crush_force_n": NUMBER, "dims_m": list,
    "ref_force_n": (*NUMBER, type(None)), "elastic_modulus_pa": (*NUMBER, type(None)),
    "notes": list,
}


def _check_types(meta: dict[str, Any], path: Path) -> None:
    for key, kind in _META_TYPES.items():
        value = meta.get(key)
        if key in meta and (not isinstance(value, kind) or isinstance(value, bool)):
            raise AssetError(f"{path}: {key} has the wrong type ({value!r:.40}); "
                             "regenerate the instance")


def load_instance(directory: Path) -> ProduceInstance:
    directory = Path(directory)
    meta = read_meta(directory)
    if meta.get("schema_version") != META_SCHEMA_VERSION:
        raise AssetError(
            f"{directory / META_FILE} has schema_version {meta.get('schema_version')!r}, "
            f"this dfgrasp reads {META_SCHEMA_VERSION}; regenerate with `bench assets generate`"
        )
    _check_types(meta, directory / META_FILE)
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
                VisualPart(directory / v["mesh"], tuple(v["rgba"]),
                           directory / v["texture"] if v.get("texture") else None)
                for v in meta["visual_parts"]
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
    except (TypeError, ValueError) as exc:  # list items of the wrong shape
        raise AssetError(f"{directory / META_FILE} is malformed ({exc}); regenerate the instance")
    textures = [v.texture for v in inst.visual_parts if v.texture is not None]
    for mesh in (inst.body_mesh, *(v.mesh for v in inst.visual_parts), *textures,
                 *inst.collision_meshes):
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
