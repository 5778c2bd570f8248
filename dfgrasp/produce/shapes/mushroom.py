"""Cap on a stipe: button, shiitake and king oyster mushrooms.

The body is one solid of revolution whose profile climbs the stipe, runs out along the gills,
round the cap margin (curled under for an inrolled shiitake margin) and over the top; a little
random lumpiness displaces it along its normal. The cap and the stipe are drawn as two closed
parts built from the same profile points, so each has its own colour and both coincide with
the body wherever they are visible. No boolean operation is needed (a union leaves sub-micron
slivers along the seam that the 1 um written precision turns into zero-area faces).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from dfgrasp.produce.shapes.mesh import place, revolve
from dfgrasp.produce.shapes.parts import RGBA, Part, Shape


@dataclass(frozen=True)
class Mushroom:
    cap_rgba: tuple[RGBA, ...]
    stem_rgba: RGBA
    gill_rgba: RGBA = (0.88, 0.82, 0.68, 1.0)
    lying: bool = False  # king oyster: the long stipe lies on the table
    cap_height: tuple[float, float] = (0.5, 0.6)  # cap dome height / cap radius
    margin_deg: tuple[float, float] = (100.0, 110.0)  # how far the cap surface wraps round (90 = flat rim)
    lip: float = 0.12  # margin thickness / cap radius
    inroll: float = 0.0  # how far the margin curls back under, / cap radius
    dip: float = 0.0  # depressed cap centre (king oyster), fraction of the cap height
    flesh: float = 0.5  # cap thickness over the stipe, fraction of the cap height
    stem_radius: tuple[float, float] = (0.33, 0.38)  # / cap radius
    stem_flare: tuple[float, float] = (0.0, 0.1)  # base radius gain (king oyster: thickens to base)
    stem_height: float = 0.3  # stipe visible below the cap margin / total height (axis length when lying)
    lean_deg: float = 0.0  # set down leaning: a thin stipe under a wide cap tips onto the margin
    cap_down: bool = False  # set down on the cap, gills down and stipe up
    n_around: int = 64


def _lumps(rng: np.random.Generator, amplitude_m: float, n_around: int) -> np.ndarray:
    """Random low-order lumpiness around the axis (metres along the normal), one value per angle."""
    phi = 2 * np.pi * np.arange(n_around) / n_around
    k = np.arange(2, 6)
    amp, phase = amplitude_m * rng.normal(size=4) / k, rng.uniform(0, 2 * np.pi, 4)
    return sum(a * np.cos(kk * phi + ph) for a, kk, ph in zip(amp, k, phase, strict=True))


def _cap(rc: float, hc: float, margin: float, lip: float, inroll: float, dip: float, flesh: float):
    """Cap profile as (r, z) pieces ordered bottom to top: gills (axis outwards), lip, top (margin to apex)."""
    theta = np.linspace(margin, 0, 40)
    top_r = rc * np.sin(theta)
    top_z = hc * np.cos(theta) - dip * hc * np.exp(-((theta / 0.5) ** 2))
    rim_r, rim_z = top_r[0], top_z[0]
    a = np.linspace(np.pi, 0, 9)[1:-1]  # a half turn round the margin, from under it up to the rim
    lip_r = rim_r + 0.3 * lip * np.sin(a) - inroll * (1 - np.cos(a)) / 2
    lip_z = rim_z - lip * (1 - np.cos(a)) / 2
    start_r, start_z = rim_r - inroll, rim_z - lip
    centre_z = (1 - dip) * hc - flesh * hc
    g = np.linspace(0, 1, 30)  # 0 on the axis, 1 under the margin
    gill_r = start_r * g
    gill_z = start_z + (centre_z - start_z) * (1 - g**2)  # a shallow concave gill surface
    return (gill_r, gill_z), (lip_r, lip_z), (top_r, top_z)


def _stem(rs: float, flare: float, top_z: float, n: int = 24):
    """Stipe profile from the base centre up: flat cut base with a rounded edge, thicker at the base."""
    s = np.linspace(0, 1, n)
    edge = 0.08 * rs
    r = rs * (1 + flare * (1 - s) ** 2)
    z = 2 * edge + s * (top_z - 2 * edge)
    return np.concatenate([[0.0, 0.6 * r[0], r[0] - edge], r]), np.concatenate([[0.0, 0.0, 0.3 * edge], z])


def _gill_sheet(gills, rc: float, cap_lumps: np.ndarray, n_around: int) -> trimesh.Trimesh:
    """The gills' colour: a thin sheet just outside the cap's underside, out along it and back
    inside; the inner pass is lumped with the opposite sign so both faces move the same way."""
    gill_r = np.concatenate([gills[0], gills[0][::-1]])
    gill_z = np.concatenate([gills[1] - 0.25e-3, gills[1][::-1] + 0.35e-3])
    gill_relief = np.concatenate(
        [(gills[0] / rc)[:, None] * cap_lumps, -(gills[0][::-1] / rc)[:, None] * cap_lumps]
    )
    return revolve(gill_r, gill_z, n_around, gill_relief)


def build(dims_m: np.ndarray, rng: np.random.Generator, p: Mushroom) -> Shape:
    length, width, height = dims_m
    across, total = ((width + height) / 2, length) if p.lying else ((length + width) / 2, height)
    rc = across / 2
    hc = rc * float(rng.uniform(*p.cap_height))
    margin = np.radians(float(rng.uniform(*p.margin_deg)))
    rs = rc * float(rng.uniform(*p.stem_radius))
    flare = float(rng.uniform(*p.stem_flare))
    gills, lip, top = _cap(rc, hc, margin, p.lip * rc, p.inroll * rc, p.dip, p.flesh)
    lift = total * p.stem_height - min(lip[1].min(), gills[1][-1])  # margin clears the table by the stipe
    gills, lip, top = [(r, z + lift) for r, z in (gills, lip, top)]
    stem_r, stem_z = _stem(rs, flare, gills[1][0] + 0.5 * p.flesh * hc)
    cap_lumps, stem_lumps = _lumps(rng, 0.04 * rc, p.n_around), _lumps(rng, 0.03 * rc, p.n_around)

    def solid(pieces, lumps):
        r = np.concatenate([x for x, _ in pieces])
        z = np.concatenate([x for _, x in pieces])
        # lumps fade towards the axis so the poles stay smooth
        relief = np.concatenate(
            [(x / rc)[:, None] * lm[None] for (x, _), lm in zip(pieces, lumps, strict=True)]
        )
        return revolve(r, z, p.n_around, relief)

    # the body climbs the stipe to where it meets the gills, then follows the cap outwards
    junction = int(np.searchsorted(gills[0], stem_r[-1]))
    z_join = np.interp(stem_r[-1], gills[0], gills[1])
    below = stem_z < z_join
    body = solid(
        [(stem_r[below], stem_z[below]), (gills[0][junction:], gills[1][junction:]), lip, top],
        [stem_lumps, cap_lumps, cap_lumps, cap_lumps],
    )
    cap = solid([gills, lip, top], [cap_lumps] * 3)
    stem = solid([(stem_r, stem_z), (np.array([0.0]), stem_z[-1:])], [stem_lumps, stem_lumps])
    gill_sheet = _gill_sheet(gills, rc, cap_lumps, p.n_around)
    body, cap, stem, gill_sheet = place([body, cap, stem, gill_sheet], dims_m, p.lying)
    rgba = p.cap_rgba[int(rng.integers(len(p.cap_rgba)))]
    params = {
        "cap_height": hc / rc,
        "margin_deg": float(np.degrees(margin)),
        "stem_radius": rs / rc,
        "stem_flare": flare,
        "cap_rgba": list(rgba),
    }
    # the cap's hull fills the gill hollow, which no pad can reach, and every outer surface stays
    # exact (coacd needs 30-60 parts and 40-120 s to follow the gills at threshold 0.05)
    hulls = tuple(trimesh.convex.convex_hull(m.vertices) for m in (cap, stem))
    return Shape(
        body,
        (Part("cap", cap, rgba), Part("gills", gill_sheet, p.gill_rgba), Part("stem", stem, p.stem_rgba)),
        convex_parts=hulls,
        down=(0.0, 0.0, 1.0) if p.cap_down
        else (np.sin(np.radians(p.lean_deg)), 0.0, -np.cos(np.radians(p.lean_deg))),
        collision_note="hull of the cap (filling the gills) and hull of the stipe",
        params=params,
    )
