"""The produce catalog: 26 types in 8 categories with their physical ranges.

The table ships in ``data/produce_properties.csv`` with its sources in ``data/SOURCES.md``
(copied from the project's reference material). Columns in millimetres and grams become SI
units here.
"""

from __future__ import annotations

import csv
from functools import cache
from importlib import resources

from dfgrasp.errors import UnknownNameError
from dfgrasp.registry import Registry
from dfgrasp.types import ProduceType, Range

# The paper's category order (Table A1).
CATEGORIES = (
    "berries",
    "round-fruits",
    "elongated-fruits",
    "elliptical-fruits",
    "hollow-produce",
    "leafy-vegetables",
    "part-of-produce",
    "mushroom-family",
)


def _range(row: dict[str, str], nominal: str, low: str, high: str, scale: float) -> Range:
    return Range(float(row[nominal]) * scale, float(row[low]) * scale, float(row[high]) * scale)


def _parse(row: dict[str, str]) -> ProduceType:
    return ProduceType(
        name=row["produce"],
        category=row["category"],
        dims_m=(
            float(row["length_mm"]) / 1000,
            float(row["width_mm"]) / 1000,
            float(row["height_mm"]) / 1000,
        ),
        mass_kg=_range(row, "mass_g", "mass_g_min", "mass_g_max", 1e-3),
        density_kg_m3=_range(row, "density_kg_m3", "density_min", "density_max", 1.0),
        density_kind=row["density_kind"],
        friction=_range(row, "friction_pad", "friction_min", "friction_max", 1.0),
        crush_force_n=_range(row, "crush_force_n", "crush_min_n", "crush_max_n", 1.0),
        shape=row["shape"],
        sources=row["sources"],
        confidence=row["confidence"],
    )


@cache
def catalog() -> Registry[ProduceType]:
    """All produce types, in the table's order."""
    reg: Registry[ProduceType] = Registry("produce type")
    text = resources.files("dfgrasp.produce").joinpath("data/produce_properties.csv").read_text()
    for row in csv.DictReader(text.splitlines()):
        ptype = _parse(row)
        if ptype.category not in CATEGORIES:
            raise ValueError(f"catalog row {ptype.name}: unknown category {ptype.category!r}")
        reg.add(ptype.name, ptype)
    return reg


def produce_type(name: str) -> ProduceType:
    return catalog().get(name)


def types_in(categories: tuple[str, ...] | list[str]) -> list[ProduceType]:
    for cat in categories:
        if cat not in CATEGORIES:
            raise UnknownNameError(f"unknown category {cat!r}; known: {', '.join(CATEGORIES)}")
    return [catalog().get(n) for n in catalog() if catalog().get(n).category in categories]


def label(name: str) -> str:
    """The semantic label a detector and the agents see: 'cherry tomato', 'king oyster mushroom'."""
    return name.replace("-", " ")
