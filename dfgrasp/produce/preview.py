"""Look at instances: a minimal MuJoCo model of one instance, and contact sheets rendered offscreen.

``instance_mjcf`` is the smallest valid model of an instance (a free body colliding through its
collision meshes with the inertial from meta.json, dropped on a plane); the tests compile and
step it. ``python -m dfgrasp.produce.preview OUT.png TYPE...`` renders a contact sheet (set
``MUJOCO_GL=egl`` on a machine without a display).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from dfgrasp.produce.generate import generate_set
from dfgrasp.types import ProduceInstance


def instance_mjcf(inst: ProduceInstance, drop_m: float = 0.002, elevation_deg: float = 40.0) -> str:
    """MJCF of ``inst`` as a free body ``drop_m`` above a plane, with a camera framing it."""
    assets, geoms = [], []
    for i, path in enumerate(inst.collision_meshes):
        assets.append(f'<mesh name="col{i}" file="{path}"/>')
        geoms.append(f'<geom type="mesh" mesh="col{i}" group="3" rgba="0 0 0 0"/>')
    for i, part in enumerate(inst.visual_parts):
        assets.append(f'<mesh name="vis{i}" file="{part.mesh}"/>')
        rgba = " ".join(f"{c:g}" for c in part.rgba)
        geoms.append(f'<geom type="mesh" mesh="vis{i}" contype="0" conaffinity="0" mass="0" rgba="{rgba}"/>')
    m = inst.mass
    inertia = " ".join(f"{x:.9g}" for x in m.inertia_kg_m2)
    size = max(inst.dims_m)
    elev = np.radians(elevation_deg)
    forward, up = np.array([0, np.cos(elev), -np.sin(elev)]), np.array([0, np.sin(elev), np.cos(elev)])
    eye = np.array([0, 0, inst.dims_m[2] / 2]) - 2.6 * size * forward
    return f"""<mujoco model="{inst.name}">
  <compiler inertiafromgeom="false"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <visual><headlight ambient="0.45 0.45 0.45" diffuse="0.6 0.6 0.6"/><quality shadowsize="2048"/></visual>
  <asset>{"".join(assets)}</asset>
  <worldbody>
    <light pos="{size} {-size} {4 * size}" dir="-1 1 -4" diffuse="0.5 0.5 0.5"/>
    <geom type="plane" size="1 1 0.01" rgba="0.82 0.8 0.76 1" friction="{inst.friction:.6g}"/>
    <camera name="view" pos="{" ".join(f"{x:.4f}" for x in eye)}"
            xyaxes="1 0 0 {" ".join(f"{x:.4f}" for x in up)}" fovy="30"/>
    <body name="item" pos="0 0 {drop_m}">
      <freejoint/>
      <inertial pos="{" ".join(f"{x:.9g}" for x in m.com_m)}" mass="{m.mass_kg:.9g}" fullinertia="{inertia}"/>
      {"".join(geoms)}
    </body>
  </worldbody>
</mujoco>"""


def render(inst: ProduceInstance, size_px: int = 320, elevation_deg: float = 40.0) -> np.ndarray:
    """(size_px, size_px, 3) uint8 view of ``inst`` resting on the plane."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(instance_mjcf(inst, 0.0, elevation_deg))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    with mujoco.Renderer(model, size_px, size_px) as renderer:
        renderer.update_scene(data, camera="view")
        return renderer.render()


def contact_sheet(
    instances: list[ProduceInstance],
    path: Path,
    columns: int = 5,
    size_px: int = 320,
    elevation_deg: float = 40.0,
) -> Path:
    """Tile renders of ``instances`` with their names into one PNG."""
    from PIL import Image, ImageDraw

    rows = -(-len(instances) // columns)
    sheet = Image.new("RGB", (columns * size_px, rows * size_px), "white")
    draw = ImageDraw.Draw(sheet)
    for k, inst in enumerate(instances):
        x, y = (k % columns) * size_px, (k // columns) * size_px
        sheet.paste(Image.fromarray(render(inst, size_px, elevation_deg)), (x, y))
        label = f"{inst.name}  {inst.mass_kg * 1e3:.0f} g  {max(inst.dims_m) * 1e3:.0f} mm"
        draw.text((x + 6, y + 6), label, fill="black")
    sheet.save(path)
    return Path(path)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("types", nargs="+")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--root", type=Path, default=None)
    parser.add_argument("--columns", type=int, default=5)
    parser.add_argument("--elevation", type=float, default=40.0, help="camera elevation, degrees")
    args = parser.parse_args(argv)
    instances = generate_set(args.types, args.seeds, args.root)
    print(contact_sheet(instances, args.out, args.columns, elevation_deg=args.elevation))


if __name__ == "__main__":
    main()
