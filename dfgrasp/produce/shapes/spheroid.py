"""Round fruit: superquadric spheroids with the surface details that make each one recognisable.

One parametrisation covers apple, tomato, citrus, stone fruit, berries, kiwi, avocado and
dragon fruit (and the outer skins of the bell pepper and the leafy heads). In the fruit frame
the fruit's axis (blossom end to stem) is +z; the base surface is a superellipsoid whose
cross-section is modulated along the axis (egg, pear, shoulder), then

* radial relief: lobes (tomato, apple base), a suture groove (nectarine, cherry), rind dimples
  or bumps (citrus, Hass avocado);
* axial relief near the poles: stem cavity, calyx basin, a lemon's nipple, a blueberry's crown.
  Shifting points only along the axis near a pole keeps the surface a height field about that
  pole, so cavities cannot fold over themselves.

Lying fruit are built the same way and turned so the axis lies along x.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from dfgrasp.produce.shapes import appendage
from dfgrasp.produce.shapes.mesh import place, radial_solid, superellipsoid_radius, unit_directions
from dfgrasp.produce.shapes.parts import RGBA, Part, Shape
from dfgrasp.produce.shapes.sheet import leaf_outline


@dataclass(frozen=True)
class Spheroid:
    """Shape parameters of one round-fruit type. Pairs ``(lo, hi)`` are drawn uniformly per instance."""

    skin: tuple[RGBA, ...]  # colour choices
    lying: bool = False  # axis horizontal (along x) in the resting pose
    power: tuple[float, float] = (2.0, 2.0)  # superellipsoid exponent: 2 ellipsoid, >2 boxier
    taper: tuple[float, float] = (0.0, 0.0)  # cross-section grows by this fraction towards the top
    neck: tuple[float, float] = (0.0, 0.0)  # pear waist depth (fraction of the radius) ...
    neck_at: float = 0.55  # ... at this axial position (-1 bottom, 1 top)
    lobes: tuple[int, ...] = (0,)  # lobe count choices
    lobe_depth: tuple[float, float] = (0.0, 0.0)  # fraction of the radius
    lobe_at: tuple[float, float] = (0.5, 0.5)  # latitude band (polar angle / pi) and its width
    groove: tuple[float, float] = (0.0, 0.0)  # suture depth, fraction of the radius
    texture: int = 0  # number of dimples (or bumps) on the skin
    texture_depth: tuple[float, float] = (0.0, 0.0)  # metres, positive = dimple, negative = bump
    texture_size: float = 0.1  # angular radius of a dimple (rad)
    top_cavity: tuple[float, float] = (0.0, 0.0)  # stem cavity depth, fraction of the half-height
    top_cavity_width: float = 0.3  # rad
    bottom_cavity: tuple[float, float] = (0.0, 0.0)
    bottom_cavity_width: float = 0.25
    nipple: tuple[float, float] = (0.0, 0.0)  # top protrusion, fraction of the half-height
    neck_tip: tuple[float, float] = (0.0, 0.0)  # bottom protrusion (lemon's stem end)
    crown: tuple[float, float] = (0.0, 0.0)  # blueberry crown rim height, fraction of the half-height
    stem: tuple[float, float] = (0.0, 0.0)  # stem length (m); 0 = none
    stem_radius: float = 0.0
    stem_rgba: RGBA = (0.35, 0.25, 0.12, 1.0)
    sepals: tuple[int, ...] = (0,)  # calyx sepal count choices
    sepal_length: float = 0.5  # rad of polar angle
    calyx_rgba: RGBA = (0.25, 0.45, 0.15, 1.0)
    bracts: tuple[int, int] = (0, 0)  # dragon fruit bract count range: raised scales on the body
    bract_rgba: RGBA = (0.55, 0.7, 0.2, 1.0)
    resolution: tuple[int, int] = (48, 80)  # rings, points around


def _draw(rng: np.random.Generator, pair: tuple[float, float]) -> float:
    return float(rng.uniform(*pair)) if pair[1] > pair[0] else float(pair[0])


def semi_axes(dims_m, lying: bool) -> tuple[float, float, float]:
    """Fruit-frame semi-axes (across, across, along the axis) from the resting pose's box."""
    length, width, height = dims_m
    return (width / 2, height / 2, length / 2) if lying else (length / 2, width / 2, height / 2)


# the details each fruit draws from its type's ranges, in the order it draws them
DRAWN = ("power", "taper", "neck", "lobe_depth", "groove", "texture_depth", "top_cavity",
         "bottom_cavity", "nipple", "neck_tip", "crown", "stem")


def fruit_surface(abc: tuple[float, float, float], p: Spheroid, rng: np.random.Generator):
    """Draw one fruit's details; return its surface ``(u, v) -> (..., 3)`` and the drawn values."""
    a, b, c = abc
    q = {k: _draw(rng, getattr(p, k)) for k in DRAWN}  # in this order: the rng's draws
    q["lobes"] = int(rng.choice(p.lobes))
    q["lobe_phase"] = float(rng.uniform(0, 2 * np.pi))
    dimples = rng.normal(size=(p.texture, 3))
    dimples /= np.linalg.norm(dimples, axis=1, keepdims=True) + 1e-12
    q["bract_layout"] = _bract_layout(rng, p, a)

    def surface(u, v):
        d = unit_directions(u, v)
        rho = superellipsoid_radius(d, abc, q["power"])
        pt = d * rho[..., None]
        zeta = np.clip(pt[..., 2] / c, -1, 1)
        lateral = 1 + q["taper"] * zeta - q["neck"] * np.exp(-(((zeta - p.neck_at) / 0.3) ** 2))
        relief = np.ones_like(u)
        if q["lobes"]:
            band = np.exp(-(((u / np.pi - p.lobe_at[0]) / p.lobe_at[1]) ** 2))
            relief -= q["lobe_depth"] * band * (1 - np.cos(q["lobes"] * (v - q["lobe_phase"]))) / 2
        if q["groove"]:
            relief -= q["groove"] * np.exp(-((d[..., 1] / 0.12) ** 2)) * (d[..., 0] > 0) * np.sin(u)
        if p.texture:
            near = np.exp(-2 * (1 - d @ dimples.T) / p.texture_size**2)
            relief -= near.sum(-1) * q["texture_depth"] / np.maximum(rho, 1e-6)
        pt = pt * relief[..., None]
        pt[..., :2] *= lateral[..., None]
        for u0, u1, v0, half_width, rise in q["bract_layout"]:
            pt += (
                d
                * _bract_rise(u, v, u0, u1, v0, half_width / (a * np.maximum(np.sin(u), 0.05)), rise)[
                    ..., None
                ]
            )
        top, bottom = np.pi - u, u  # angle from each pole
        crown = np.exp(-(((top - 0.42) / 0.12) ** 2)) * (1 + 0.6 * np.cos(5 * v)) - 1.6 * np.exp(
            -((top / 0.25) ** 2)
        )
        pt[..., 2] += c * (
            -q["top_cavity"] * np.exp(-((top / p.top_cavity_width) ** 2))
            + q["nipple"] * np.exp(-((top / 0.22) ** 2))
            + q["crown"] * crown
            + q["bottom_cavity"] * np.exp(-((bottom / p.bottom_cavity_width) ** 2))
            - q["neck_tip"] * np.exp(-((bottom / 0.3) ** 2))
        )
        return pt

    return surface, q


def top_stem(surface, q: dict, p: Spheroid, rng: np.random.Generator) -> trimesh.Trimesh:
    """A stem rising from the top pole (sunk into the cavity), tilted and bent at random."""
    top = surface(np.array([np.pi]), np.array([0.0]))[0]
    tilt = rng.normal(0, 0.15, 3) * [1, 1, 0]
    return appendage.stem(
        top - [0, 0, 0.3 * q["stem"]],
        np.array([0, 0, 1.0]) + tilt,
        1.3 * q["stem"],
        p.stem_radius,
        bend_rad=float(rng.uniform(0.2, 0.8)),
        bend_towards=rng.normal(size=3) * [1, 1, 0] + [1e-3, 0, 0],
        flare=0.5,
    )


def build(dims_m: np.ndarray, rng: np.random.Generator, p: Spheroid) -> Shape:
    """A fruit whose body box is ``dims_m`` (x, y, z of the resting pose)."""
    abc = semi_axes(dims_m, p.lying)
    surface, q = fruit_surface(abc, p, rng)
    skin = radial_solid(surface, *p.resolution)
    parts: list[tuple[str, trimesh.Trimesh, RGBA]] = []
    rgba = p.skin[int(rng.integers(len(p.skin)))]
    if q["stem"] > 0:
        parts.append(("stem", top_stem(surface, q, p, rng), p.stem_rgba))
    sepals = int(rng.choice(p.sepals))
    if sepals:
        calyx = appendage.sepal_ring(
            surface,
            rng,
            sepals,
            p.sepal_length,
            half_width_m=0.12 * abc[0],
            thickness_m=0.7e-3,
            curl_m=0.06 * abc[2],
        )
        parts.append(("calyx", calyx, p.calyx_rgba))
    if q["bract_layout"]:
        parts.append(("bracts", _bract_skins(surface, q["bract_layout"]), p.bract_rgba))
    q["skin_rgba"] = list(rgba)
    skin, *rest = place([skin, *(m for _, m, _ in parts)], dims_m, p.lying)
    visuals = (Part("skin", skin, rgba), *(Part(n, m, c) for (n, _, c), m in zip(parts, rest, strict=True)))
    return Shape(skin, visuals, params=q)


def _bract_layout(rng: np.random.Generator, p: Spheroid, radius: float) -> list[list[float]]:
    """Dragon fruit bracts on a golden-angle spiral from base to apex: [u0, u1, v0, half-width (m), rise (m)]."""
    if not p.bracts[1]:
        return []
    count = int(rng.integers(p.bracts[0], p.bracts[1] + 1))
    golden = np.pi * (3 - np.sqrt(5))
    layout = []
    for i in range(count):
        u0 = 0.3 + 2.1 * (i + 0.5) / count
        layout.append(
            [
                u0,
                min(u0 + float(rng.uniform(0.6, 0.85)), np.pi - 0.05),
                i * golden + float(rng.normal(0, 0.1)),
                radius * float(rng.uniform(0.2, 0.28)),
                radius * float(rng.uniform(0.1, 0.16)),
            ]
        )
    return layout


def _bract_rise(u, v, u0, u1, v0, half_width_rad, rise):
    """Height of one bract over the skin: rising to its tip, then dropping steeply (a height field)."""
    t = (u - u0) / (u1 - u0)
    s = ((v - v0 + np.pi) % (2 * np.pi) - np.pi) / (
        half_width_rad * np.maximum(leaf_outline(t, 0.45, 0.7), 1e-3)
    )
    drop = np.clip((1 - t) / 0.1, 0, 1)
    return rise * np.clip(t, 0, 1) ** 1.5 * np.clip(1 - s**2, 0, 1) * drop * (t > 0)


def _bract_skins(surface, layout: list[list[float]]) -> trimesh.Trimesh:
    """The green skin of each bract, a thin sheet lying on its raised scale."""
    return trimesh.util.concatenate(
        [
            appendage.surface_leaf(
                surface,
                (u0, u1),
                v0,
                half_width,
                lift_m=lambda t, s: 0.25e-3 + 0 * t,
                thickness_m=lambda t: 0.4e-3 + 0 * t,
                outline=(0.45, 0.7),
                n_along=16,
                n_across=12,
            )
            for u0, u1, v0, half_width, _ in layout
        ]
    )
