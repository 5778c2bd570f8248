"""What a shape family returns: the solid body, the coloured parts a camera sees, and extras.

Meshes here are in the family's design pose (z up, roughly resting); the instance builder
settles them into the exact resting pose and writes them.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import trimesh

RGBA = tuple[float, float, float, float]


@dataclass(frozen=True, eq=False)
class Colours:
    """Colours sampled on a part's surface (a scan's vertex colours or texture)."""

    points: np.ndarray  # (N, 3) in the part's frame
    rgba: np.ndarray  # (N, 4) in [0, 1]

    def moved(self, transform: np.ndarray) -> Colours:
        return Colours(trimesh.transform_points(self.points, transform), self.rgba)


@dataclass(frozen=True)
class Part:
    """A rendered piece (skin, calyx, stem ...): a closed mesh and its colour, or the colours
    sampled on its surface (drawn through a texture; ``rgba`` is then their mean)."""

    name: str
    mesh: trimesh.Trimesh
    rgba: RGBA
    colours: Colours | None = None


@dataclass(frozen=True)
class Shape:
    """One generated or imported item before it is written.

    ``body`` is the watertight solid whose volume times the density is the mass. For hollow
    produce ``cavity`` is the enclosed air: it does not change the (apparent) volume, but the
    inertia comes from the wall between ``body`` and ``cavity``. ``convex_parts`` is a family's
    own collision geometry, used instead of coacd: the convex pieces an item is made of (a
    mushroom's cap and stipe), or tiles of a thickened proxy where the real item is too thin
    for pads to hold (a lettuce leaf).
    """

    body: trimesh.Trimesh
    visuals: tuple[Part, ...]
    cavity: trimesh.Trimesh | None = None
    convex_parts: tuple[trimesh.Trimesh, ...] = ()
    down: tuple[float, float, float] = (0.0, 0.0, -1.0)  # design-frame direction it is set down along
    volume_from: str = "body mesh"  # what the volume (and so the mass) is measured on
    collision_note: str = ""  # why the collision geometry is what it is, when it is not obvious
    params: dict[str, Any] = field(default_factory=dict)  # the drawn shape parameters, for meta

    def meshes(self) -> list[trimesh.Trimesh]:
        """Every mesh in a fixed order: body, visuals, cavity, convex parts."""
        cavity = [self.cavity] if self.cavity is not None else []
        return [self.body, *(p.mesh for p in self.visuals), *cavity, *self.convex_parts]

    def with_meshes(self, meshes: list[trimesh.Trimesh]) -> Shape:
        """The same shape with every mesh replaced, in :meth:`meshes` order (e.g. after a transform)."""
        rest = list(meshes)
        body = rest.pop(0)
        visuals = tuple(replace(p, mesh=rest.pop(0)) for p in self.visuals)
        cavity = rest.pop(0) if self.cavity is not None else None
        return replace(self, body=body, visuals=visuals, cavity=cavity, convex_parts=tuple(rest))
