"""Deformation limits of deformable produce: how far an item may be indented and strained.

The catalog's damage datum is a force: the crush force F_c of a two-pad (parallel-plate)
squeeze. A limit on deformation must say the same thing in the canonical pinch, so each limit is
the deformation a pinch at F_c causes, from Hertz contact of the item's curved side against a
flat pad, scaled by the simulator's measured ratio to Hertz:

- indentation  d_lim = k_d * (9 F_c^2 / (16 E*^2 R))^(1/3)   (Hertz approach of the pad)
- strain       e_lim = k_e * a / R,  a = (3 F_c R / (4 E*))^(1/3)   (Hertz contact radius)

with E* = E / (1 - nu^2) (a rigid pad) and R the item's radius of curvature where a pinch across
its narrowest horizontal extent touches it (u h / w for half-extents w along the pinch, u across
it, h vertical: exact for an ellipsoid). k_d and k_e are the ratios of the flex model, at its
chosen resolution, to these formulas in that pinch, measured per produce type by
`bench calibrate damage` into ``scoring/data/model_ratios.json`` (docs/damage_model.md has the
figures): so an item pinched at
its crush force sits at its limits, and at twice the force (indentation x 1.59, strain x 1.26 by
Hertz scaling) it is past them. The deformation rule then adds what the force rule cannot see: a
pinch on a tip, an edge or a small cap concentrates the same force and is crushed sooner.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dfgrasp.errors import ConfigError, UnknownNameError
from dfgrasp.produce import elastic
from dfgrasp.readers import read_json
from dfgrasp.scoring.outcome import DamageLimits
from dfgrasp.types import ProduceInstance


@dataclass(frozen=True)
class ModelRatio:
    """Flex model over Hertz in the canonical pinch at the crush force."""

    indentation: float  # k_d
    strain: float  # k_e


RATIOS_FILE = Path(__file__).parent / "data" / "model_ratios.json"


def read_ratios(path: Path = RATIOS_FILE) -> dict[str, ModelRatio]:
    """The ratios of ``path`` (written by `bench calibrate damage`), per produce type.

    Per type, the median over generated instances (seeds 0 to 2) pinched at their own crush
    force at deformable.RESOLUTION, each pinch turned 0, 22.5 and 45 degrees against the flex
    grid: nine pinches a type. A grasp meets the grid at any turn, and the turn moves a reading
    as much as the seed does (a pinch square to the grid mostly reads least: apple strain 0.11
    at 0 degrees, 0.50 at 45); the median follows no one outlier. The ratio depends on the
    type: the grid resolves a contact well when the Hertz patch is large against a cell, and a
    small, stiff item's is not. Spreads: docs/damage_model.md.
    """
    doc = read_json(path, "damage ratio file")
    try:
        return {name: ModelRatio(float(r["indentation"]), float(r["strain"]))
                for name, r in doc["ratios"].items()}
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise ConfigError(f"damage ratio file {path} must map each produce type to its "
                          f"indentation and strain ratios under \"ratios\" ({exc!r}); rebuild "
                          "it with `bench calibrate damage`") from None


MODEL_RATIOS = read_ratios()


@dataclass(frozen=True)
class HertzPinch:
    """Hertz contact of the pinch at a force: the analytic part of the limits."""

    radius_m: float  # R
    indentation_m: float  # approach of the pad
    contact_radius_m: float  # a

    @property
    def strain(self) -> float:
        return self.contact_radius_m / self.radius_m


def pinch_radius_m(dims_m: tuple[float, float, float]) -> float:
    """R = u h / w: the radius of curvature where a pinch across the narrowest extent touches."""
    w, u = sorted(dims_m[:2])
    return (u / 2) * (dims_m[2] / 2) / (w / 2)


def hertz_pinch(force_n: float, young_pa: float, poisson: float,
                dims_m: tuple[float, float, float]) -> HertzPinch:
    radius = pinch_radius_m(dims_m)
    e_star = young_pa / (1 - poisson**2)
    indentation = float(np.cbrt(9 * force_n**2 / (16 * e_star**2 * radius)))
    contact = float(np.cbrt(3 * force_n * radius / (4 * e_star)))
    return HertzPinch(radius, indentation, contact)


def model_ratio(produce: str) -> ModelRatio:
    try:
        return MODEL_RATIOS[produce]
    except KeyError:
        raise UnknownNameError(f"no deformation limits for produce type {produce!r}; "
                               f"types with them: {', '.join(MODEL_RATIOS)}") from None


def crush_pinch(instance: ProduceInstance) -> HertzPinch:
    """Hertz contact of a deformable instance pinched at its own crush force, with its own
    modulus and size; raises UnknownNameError for types without a deformable variant."""
    return hertz_pinch(instance.crush_force_n, elastic.young_modulus_pa(instance),
                       elastic.elasticity(instance.produce).poisson, instance.dims_m)


def limits_for(instance: ProduceInstance) -> DamageLimits:
    """Indentation and strain limits of a deformable instance, from its own crush force,
    modulus and size; raises UnknownNameError for types without a deformable variant."""
    hertz = crush_pinch(instance)
    ratio = model_ratio(instance.produce)
    return DamageLimits(indentation_m=ratio.indentation * hertz.indentation_m,
                        strain=ratio.strain * hertz.strain)
