"""Bring your own produce: turn an OBJ, PLY, STL or GLB scan into an instance.

Scans are rarely simulation-ready. Vertices split at texture seams are merged; degenerate and
duplicate faces and loose debris are dropped; small holes are closed with a fan from their
centroid; winding is made consistent and outward; dense scans are decimated to the simulation
budget; the units are taken from the catalog's nominal size (metres, centimetres or
millimetres, whichever makes the item closest to it, unless ``units`` is given) and a size
more than :data:`SIZE_EDGE` times off the nominal is warned about; and the item is put in the
resting pose convention (its lowest-energy stable pose). A scan's vertex colours or texture are
sampled onto its surface and drawn (:class:`~dfgrasp.produce.shapes.parts.Colours`). What cannot
be repaired is refused with a :class:`MeshImportError` saying why. The result goes through the
same instance builder as generated produce (:func:`dfgrasp.produce.build.write_instance`).

Names are single path components (:data:`NAME_PATTERN`); the ``<type>-<NNN>`` names of
generated instances are reserved, and an earlier import is replaced only with ``force``.
"""

from __future__ import annotations

import hashlib
import re
import shutil
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from dfgrasp.errors import MeshImportError
from dfgrasp.paths import ASSETS_VAR, produce_dir, writable
from dfgrasp.produce import store
from dfgrasp.produce.build import Physical, write_instance
from dfgrasp.produce.catalog import produce_type
from dfgrasp.produce.generate import instance_name
from dfgrasp.produce.shapes import shape_spec
from dfgrasp.produce.shapes.parts import Colours, Part, Shape
from dfgrasp.types import ProduceInstance, ProduceType

UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}  # detected from the size
GIVEN_UNITS = {**UNITS, "in": 0.0254}  # may be named with ``units``
SIZE_TOLERANCE = 3.0  # the largest extent may be this many times off the catalog's nominal
SIZE_EDGE = 1.5  # further off than this is accepted with a warning (inches read as cm: 0.39x)
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]{0,63}")
MAX_VERTICES = 12_000  # decimation target ceiling: dense enough for pads, fast enough to simulate
DECIMATE_TO = 10_000
MAX_HOLE_FRACTION = 0.10  # holes may add at most this share of the surface when closed
MAX_DEBRIS_FRACTION = 0.05  # loose pieces smaller than this share of the area are dropped
HULL_RATIO_DECOMPOSE = 1.10  # hull 10% larger than the item: collide through coacd parts
DENSITY_TOLERANCE = 4.0  # a --mass-g density this far outside the catalog range is refused


def _load(path: Path) -> trimesh.Trimesh:
    if not path.is_file():
        raise MeshImportError(f"{path} does not exist")
    try:
        loaded = trimesh.load(path, process=False)
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise MeshImportError(f"{path} could not be read as a mesh (OBJ, PLY, STL or GLB): {exc}") from exc
    if isinstance(loaded, trimesh.PointCloud):
        raise MeshImportError(
            f"{path} is a point cloud ({len(loaded.vertices)} points, no faces); "
            "reconstruct a surface mesh first"
        )
    if isinstance(loaded, trimesh.Scene):  # several objects in one file: one mesh of them all
        loaded = loaded.to_mesh() if loaded.geometry else None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise MeshImportError(f"{path} holds no triangles (empty or not a surface mesh)")
    bad = int((~np.isfinite(loaded.vertices).all(axis=1)).sum())
    if bad:
        raise MeshImportError(f"{path} has {bad} vertices with a coordinate that is not a finite "
                              "number (NaN or infinite); every coordinate must be finite")
    return loaded


def _check_bulk(mesh: trimesh.Trimesh, ptype: ProduceType) -> None:
    """Refuse a flat or thin mesh (its smallest principal extent more than SIZE_TOLERANCE
    times below the type's smallest nominal dimension) or one enclosing a sliver of the type's
    nominal volume (the ellipsoid of its dimensions, SIZE_TOLERANCE cubed times off at most)."""
    points = mesh.vertices - mesh.vertices.mean(axis=0)
    axes = np.linalg.eigh(points.T @ points)[1]  # principal axes: any orientation of a slab
    thinnest, least = float(np.ptp(points @ axes, axis=0).min()), min(ptype.dims_m)
    if thinnest < least / SIZE_TOLERANCE:
        raise MeshImportError(
            f"the mesh is flat or thin: its smallest extent is {thinnest * 1e3:.3g} mm, "
            f"{thinnest / least:.2g}x the {ptype.name}'s smallest nominal dimension "
            f"({least * 1e3:.0f} mm); at least 1/{SIZE_TOLERANCE:g} of it "
            f"({least / SIZE_TOLERANCE * 1e3:.1f} mm) is accepted"
        )
    nominal = np.pi / 6 * float(np.prod(ptype.dims_m))
    if mesh.is_volume and mesh.volume < nominal / SIZE_TOLERANCE**3:
        raise MeshImportError(
            f"the mesh encloses {mesh.volume * 1e6:.3g} cm^3, {mesh.volume / nominal:.2g}x the "
            f"nominal {ptype.name}'s {nominal * 1e6:.3g} cm^3; at least "
            f"1/{SIZE_TOLERANCE ** 3:g} of it is accepted"
        )


def _units(mesh: trimesh.Trimesh, ptype: ProduceType,
           given: str | None = None) -> tuple[str, float, str, list[str]]:
    """The unit (given, else the one that brings the largest extent closest to the type's
    nominal largest dimension), its scale, a line saying what was assumed and the size it
    gives, and warnings when that size is at the edge of the plausible range."""
    extents = np.ptp(mesh.vertices, axis=0)
    extent, nominal = float(extents.max()), max(ptype.dims_m)
    if given is not None:
        if given not in GIVEN_UNITS:
            raise MeshImportError(f"unknown units {given!r}; valid: {', '.join(GIVEN_UNITS)}")
        unit = given
    else:
        unit = min(UNITS, key=lambda u: abs(np.log(extent * UNITS[u] / nominal)))
    scale = GIVEN_UNITS[unit]
    ratio = extent * scale / nominal
    if not 1 / SIZE_TOLERANCE <= ratio <= SIZE_TOLERANCE:
        sizes = ", ".join(f"{extent * s:.3g} m in {u}" for u, s in GIVEN_UNITS.items())
        raise MeshImportError(
            f"size implausible for {ptype.name}: largest extent {extent:.4g} file units ({sizes}); "
            f"the catalog's nominal is {nominal:.3g} m and up to {SIZE_TOLERANCE:g}x off is accepted"
        )
    how = "given" if given is not None else "assumed, closest to the catalog's nominal size"
    line = (f"units: {unit} ({how}); size {' x '.join(f'{e * scale * 1e3:.1f}' for e in extents)} mm, "
            f"largest {extent * scale * 1e3:.1f} mm = {ratio:.2f}x the nominal {ptype.name} "
            f"({nominal * 1e3:.0f} mm)")
    warnings = []
    if not 1 / SIZE_EDGE <= ratio <= SIZE_EDGE:
        warnings.append(
            f"size at the edge of the plausible range: read as {unit}, the item is {ratio:.2f}x "
            f"the nominal {ptype.name} (accepted up to {SIZE_TOLERANCE:g}x); if the file is in "
            f"other units, import it again with --units ({', '.join(GIVEN_UNITS)}) and --force"
        )
    return unit, scale, line, warnings


def _boundary_loops(mesh: trimesh.Trimesh) -> list[list[int]]:
    """Holes as loops of vertices, following each boundary edge in its face's direction."""
    edges = mesh.edges  # directed, three per face
    boundary = edges[trimesh.grouping.group_rows(np.sort(edges, axis=1), require_count=1)]
    following: dict[int, int] = {}
    for a, b in boundary:
        if a in following:
            raise MeshImportError(
                "the mesh's open boundary touches itself (not a simple hole); cannot close it"
            )
        following[int(a)] = int(b)
    loops = []
    while following:
        start = next(iter(following))
        loop, v = [start], following.pop(start)
        while v != start:
            if v not in following:
                raise MeshImportError("the mesh's open boundary does not close into loops; cannot repair it")
            loop.append(v)
            v = following.pop(v)
        loops.append(loop)
    return loops


def _close_holes(mesh: trimesh.Trimesh) -> tuple[trimesh.Trimesh, list[str]]:
    """Close every hole with a fan from its centroid, refusing meshes that are mostly hole."""
    loops = _boundary_loops(mesh)
    if not loops:
        return mesh, []
    verts, faces = [mesh.vertices], [mesh.faces]
    n = len(mesh.vertices)
    for k, loop in enumerate(loops):
        centre = n + k
        verts.append(mesh.vertices[loop].mean(axis=0)[None])
        # a boundary edge a -> b runs with its face; the patch must run b -> a
        faces.append(np.column_stack([np.roll(loop, -1), loop, np.full(len(loop), centre)]))
    closed = trimesh.Trimesh(np.vstack(verts), np.vstack(faces), process=False)
    added = closed.area - mesh.area
    if added > MAX_HOLE_FRACTION * closed.area:
        raise MeshImportError(
            f"the mesh is hopelessly open: closing its {len(loops)} hole(s) would make "
            f"{added / closed.area:.0%} of the surface (at most {MAX_HOLE_FRACTION:.0%} is repaired)"
        )
    return closed, [f"closed {len(loops)} hole(s), {added / closed.area:.2%} of the surface"]


def _repair(mesh: trimesh.Trimesh) -> tuple[trimesh.Trimesh, list[str]]:
    notes = []
    before = len(mesh.vertices)
    mesh = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)  # drop UVs: seams split by them
    mesh.merge_vertices(digits_vertex=7)  # 0.1 um in metres
    if len(mesh.vertices) < before:
        notes.append(f"merged {before - len(mesh.vertices)} duplicated vertices (split seams)")
    keep = mesh.nondegenerate_faces() & mesh.unique_faces()
    if not keep.all():
        notes.append(f"dropped {int((~keep).sum())} degenerate or duplicate faces")
        mesh.update_faces(keep)
    mesh.remove_unreferenced_vertices()
    pieces = mesh.split(only_watertight=False)
    if len(pieces) > 1:
        pieces = sorted(pieces, key=lambda m: -m.area)
        if pieces[1].area > MAX_DEBRIS_FRACTION * mesh.area:
            raise MeshImportError(
                f"the mesh holds {len(pieces)} separate pieces and the second is "
                f"{pieces[1].area / mesh.area:.0%} of the surface: import one item at a time"
            )
        notes.append(f"dropped {len(pieces) - 1} loose piece(s) of debris")
        mesh = trimesh.Trimesh(pieces[0].vertices, pieces[0].faces, process=False)
    mesh, closed = _close_holes(mesh)
    notes += closed
    trimesh.repair.fix_winding(mesh)
    if mesh.volume < 0:
        mesh.invert()
        notes.append("turned the normals outward")
    if not (mesh.is_watertight and mesh.is_winding_consistent) or mesh.volume <= 0:
        raise MeshImportError("the mesh is not a closed surface after repair (non-manifold edges?)")
    return mesh, notes


def _decimate(mesh: trimesh.Trimesh) -> tuple[trimesh.Trimesh, list[str]]:
    if len(mesh.vertices) <= MAX_VERTICES:
        return mesh, []
    import fast_simplification

    verts, faces = fast_simplification.simplify(
        mesh.vertices, mesh.faces, target_reduction=1 - DECIMATE_TO / len(mesh.vertices)
    )
    small = trimesh.Trimesh(verts, faces, process=False)
    if not small.is_watertight or small.volume <= 0:
        raise MeshImportError(
            f"decimating the {len(mesh.vertices)}-vertex mesh opened it; decimate it beforehand"
        )
    return small, [f"decimated from {len(mesh.vertices)} to {len(small.vertices)} vertices"]


def _scan_colours(loaded: trimesh.Trimesh, scale: float) -> tuple[Colours | None, str]:
    """The scan's colours at its vertices (a texture sampled at their UVs), in metres."""
    kind = loaded.visual.kind
    if kind not in ("vertex", "texture"):
        return None, "the type's default colour (the scan has neither vertex colours nor a texture)"
    try:
        rgba = np.asarray(loaded.visual.to_color().vertex_colors if kind == "texture"
                          else loaded.visual.vertex_colors, float) / 255
    except Exception as exc:  # a texture trimesh cannot sample (no image, odd material)
        return None, f"the type's default colour (the scan's texture could not be read: {exc})"
    if rgba.shape != (len(loaded.vertices), 4):
        return None, "the type's default colour (the scan's colours do not match its vertices)"
    what = "texture sampled at the vertices" if kind == "texture" else "vertex colours"
    return Colours(np.asarray(loaded.vertices, float) * scale, rgba), f"the scan's {what}"


def _surface_colours(colours: Colours, mesh: trimesh.Trimesh) -> Colours:
    """The scan's colours carried onto the repaired mesh: each vertex takes its nearest scan point's."""
    _, nearest = cKDTree(colours.points).query(mesh.vertices)
    return Colours(np.asarray(mesh.vertices, float), colours.rgba[nearest])


def check_name(name: str) -> str:
    """``name`` if it is a valid import name, else a :class:`MeshImportError` saying why."""
    if not NAME_PATTERN.fullmatch(name):
        raise MeshImportError(
            f"invalid instance name {name!r}: one path component of 1 to 64 letters, digits, "
            "'-' and '_', starting with a letter or digit (no '/', '..' or spaces)"
        )
    match = re.fullmatch(r"(.+)-(\d{3,})", name)
    if match and instance_name(match[1], int(match[2])) == name:
        raise MeshImportError(
            f"invalid instance name {name!r}: <type>-<number> names are reserved for generated "
            f"instances; add a word (e.g. {match[1]}-scan-{match[2]})"
        )
    return name


def scan_digest(path: Path) -> str:
    """The SHA-256 of a scan file: ``meta.json`` keeps it (``import.sha256``), so that a suite
    tells its own scan, already imported, from another file imported under the same name."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def default_name(path: Path, type_name: str) -> str:
    slug = re.sub(r"[^a-z0-9]+", "-", path.stem.lower()).strip("-") or "scan"
    return f"{type_name}-import-{slug}"[:64].rstrip("-")


def _replaced(name: str, root: Path | None, force: bool) -> Path | None:
    """The earlier import that ``name`` replaces (``force`` only), or None when there is none."""
    previous = {d.name: d for d in store.list_instances(root)}.get(name)
    if previous is not None:
        if not force:
            raise MeshImportError(
                f"an instance named {name!r} already exists ({previous}); pass another name, "
                "or --force to replace it"
            )
        if store.read_meta(previous).get("source") != "imported":
            raise MeshImportError(f"{name!r} is a generated instance ({previous}); --force "
                                  "replaces imports only, pass another name")
    return previous


def _density(ptype: ProduceType, mass_g: float | None, volume: float,
             unit: str) -> tuple[float, str]:
    """The density (from a weighed ``mass_g``, else the catalog's) and a note saying which."""
    if mass_g is None:
        return ptype.density_kg_m3.nominal, "catalog nominal density (no mass given)"
    density = mass_g / 1e3 / volume
    low, high = ptype.density_kg_m3.low, ptype.density_kg_m3.high
    if not low / DENSITY_TOLERANCE <= density <= high * DENSITY_TOLERANCE:
        raise MeshImportError(
            f"{mass_g:g} g over {volume * 1e6:.4g} cm^3 is {density:.4g} kg/m^3, implausible for "
            f"{ptype.name} (catalog {low:g}-{high:g}); check the mass and the mesh's units (read as {unit})"
        )
    return density, f"from the given mass {mass_g:g} g over the mesh volume"


def import_mesh(path: Path | str, type_name: str, mass_g: float | None = None,
                name: str | None = None, root: Path | None = None, units: str | None = None,
                force: bool = False) -> ProduceInstance:
    """Import a scan of one ``type_name`` item; ``mass_g`` (weighed) sets the density, else the catalog's.

    ``units`` (m, cm, mm, in) overrides the detected unit; ``force`` replaces an earlier import
    of the same name. The unit line and any size warnings are in ``meta.json`` under ``import``.
    """
    path = Path(path)
    ptype = produce_type(type_name)
    spec = shape_spec(ptype.name)
    name = check_name(default_name(path, ptype.name) if name is None else name)
    previous = _replaced(name, root, force)
    loaded = _load(path)
    unit, scale, unit_line, warnings = _units(loaded, ptype, units)
    scan_colours, colour_note = _scan_colours(loaded, scale)
    writable(root or produce_dir(), ASSETS_VAR)
    mesh = trimesh.Trimesh(loaded.vertices * scale, loaded.faces, process=False)
    _check_bulk(mesh, ptype)  # before repair: a flat mesh is no hole to close
    mesh, repairs = _repair(mesh)
    _check_bulk(mesh, ptype)
    mesh, decimated = _decimate(mesh)
    volume = float(mesh.volume)
    density, density_note = _density(ptype, mass_g, volume, unit)
    colours = None if scan_colours is None else _surface_colours(scan_colours, mesh)
    rgba = spec.rgba if colours is None else tuple(round(float(c), 4) for c in colours.rgba.mean(axis=0))
    hull_ratio = float(mesh.convex_hull.volume / volume)
    notes = (unit_line, *warnings, *repairs, *decimated, f"density: {density_note}")
    if len(mesh.vertices) < 2500:
        notes += (f"only {len(mesh.vertices)} vertices (generated produce has at least 2,500)",)
    target = store.instance_dir(name, ptype.name, root)
    inst = write_instance(
        target,
        ptype=ptype,
        source="imported",
        seed=None,
        shape=Shape(mesh, (Part("skin", mesh, rgba, colours),)),
        decompose=spec.decompose or hull_ratio > HULL_RATIO_DECOMPOSE,
        physical=Physical(density, ptype.friction.nominal, ptype.crush_force_n.nominal),
        coacd_seed=0,
        keep_design_pose=False,
        notes=notes,
        extra={"import": {"file": path.name, "sha256": scan_digest(path), "units": unit,
                          "size": unit_line, "warnings": warnings, "colour": colour_note,
                          "mass_g": mass_g}},
    )
    if previous is not None and previous != target:  # forced over an import of another type
        shutil.rmtree(previous)
    return inst
