"""The documentation site's pictures, written into docs/images/.

    PYTHONPATH=. python benchmarks/doc_images.py                 # pipeline, episode trace, frame
    PYTHONPATH=. python benchmarks/doc_images.py --run runs/<stamp>-default   # + the safe window

- ``pipeline.png``: the benchmark's stages, from the produce instance to the scored outcome;
- ``episode_force.png``: the pad force of two apple episodes (seed 0) against the apple's
  measured F_min and crush force: one at the paper's law ``mu m g``, one at 1.5 x F_min;
- ``episode_frame.png``: the primary camera and a close view of the 1.5 x F_min episode
  during the hold, the frame a `--record` recording shows at that time;
- ``force_vs_reference.png`` (with ``--run``): the run report's safe-window plot, drawn again
  from the run's rows (`bench report DIR` draws the same into DIR/report/).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen; read when mujoco is first imported
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import FancyBboxPatch  # noqa: E402

from dfgrasp.bench.plots import force_plot  # noqa: E402
from dfgrasp.bench.run_metrics import load_run  # noqa: E402
from dfgrasp.env import make  # noqa: E402
from dfgrasp.sim.episode import PHASES  # noqa: E402

OUT = Path(__file__).resolve().parent.parent / "docs" / "images"
GRAVITY = 9.81
STAGES = (  # (title, what happens, colour)
    ("produce", "a generated or imported\ninstance: mesh, mass,\nfriction, crush force", "#e3f2fd"),
    ("scene", "placed on the table,\nsettled; F_min measured\nby bisection", "#e3f2fd"),
    ("cameras", "three RGB-D views\n640 x 480,\nD435 depth noise", "#e8f5e9"),
    ("perception", "mask, cloud, plane,\nDBSCAN, outliers;\nvolume; grasp pose", "#e8f5e9"),
    ("reasoning", "LLM agents: friction,\nvolume factor, density;\nm = rho k V", "#fff8e1"),
    ("force law", "paper mu m g,\ncoulomb m g / (2 mu) x 1.5,\ndeligrasp m g / mu", "#fff8e1"),
    ("execution", "approach, close, ramp,\nlift, hold, shake:\nforce-controlled gripper",
     "#fce4ec"),
    ("scoring", "success, slip, crush,\nno grasp; MAPE, hit\nrate, safe window", "#fce4ec"),
)


def pipeline(path: Path) -> None:
    fig, ax = plt.subplots(figsize=(12, 6.2))
    ax.set(xlim=(0, 4), ylim=(0, 2), aspect="equal")
    ax.axis("off")
    for i, (title, text, colour) in enumerate(STAGES):
        row, col = divmod(i, 4)
        x, y = col + 0.08, 1.08 - row
        ax.add_patch(FancyBboxPatch((x, y), 0.84, 0.8, boxstyle="round,pad=0.02",
                                    facecolor=colour, edgecolor="#455a64"))
        ax.text(x + 0.42, y + 0.68, title, ha="center", fontsize=12, weight="bold")
        ax.text(x + 0.42, y + 0.36, text, ha="center", va="center", fontsize=9)
        if col < 3:
            ax.annotate("", (x + 1.0, y + 0.4), (x + 0.86, y + 0.4),
                        arrowprops={"arrowstyle": "->", "color": "#455a64", "lw": 1.5})
    ax.plot([3.5, 3.5, 0.5, 0.5], [1.06, 0.98, 0.98, 0.94], color="#455a64", lw=1.5)
    ax.annotate("", (0.5, 0.9), (0.5, 0.95),
                arrowprops={"arrowstyle": "->", "color": "#455a64", "lw": 1.5})
    ax.text(2.0, 1.0, "the label, the perceived box and cloud, the grasp pose", ha="center",
            fontsize=9, color="#455a64")
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)


def _render(physics, camera: str | mujoco.MjvCamera, width: int, height: int) -> np.ndarray:
    with mujoco.Renderer(physics.model.ptr, height, width) as renderer:
        renderer.update_scene(physics.data.ptr, camera=camera)
        return renderer.render()


def _close_camera(physics) -> mujoco.MjvCamera:
    cam = mujoco.MjvCamera()
    cam.lookat[:] = physics.named.data.site_xpos["grasp_centre"]
    cam.distance, cam.azimuth, cam.elevation = 0.35, 40.0, -30.0
    return cam


def episode(env, force_n: float, frame_at_s: float | None = None):
    """One episode of ``env`` holding ``force_n``; the frames at ``frame_at_s`` into the hold."""
    step, frames = env.reset(), None
    hold_start = None
    while not step.last():
        step = env.step(np.array([force_n]))
        phase = PHASES[int(step.observation["phase"])]
        if phase == "hold" and hold_start is None:
            hold_start = float(step.observation["time"][0])
        if (frames is None and frame_at_s is not None and hold_start is not None
                and step.observation["time"][0] >= hold_start + frame_at_s):
            frames = (_render(env.physics, "primary", 640, 480),
                      _render(env.physics, _close_camera(env.physics), 640, 480))
    return env.trace(), env.extras(), frames


def force_figure(path: Path, runs: list[tuple[str, object, dict]]) -> None:
    truth = runs[0][2]
    fig, ax = plt.subplots(figsize=(9, 4.2), constrained_layout=True)
    trace = max((tr for _, tr, _ in runs), key=lambda tr: len(tr.phases))
    for (name, start), colour in zip(trace.phases, plt.cm.Pastel2.colors):
        end = min([t for _, t in trace.phases if t > start] + [trace.time_s[-1]])
        ax.axvspan(start, end, color=colour, alpha=0.5, lw=0)
        ax.text((start + end) / 2, 0.97, name, transform=ax.get_xaxis_transform(),
                ha="center", va="top", rotation=90, fontsize=8)
    for (label, tr, ext), colour in zip(runs, ("#f9a825", "#2e7d32")):
        ax.plot(tr.time_s, tr.pad_force_n.mean(axis=1), color=colour, lw=1.6,
                label=f"{label}: {ext['outcome']} (slip {ext['slip_m'] * 1000:.1f} mm)")
    ax.axhline(truth["ref_force_n"], color="#1565c0", ls="--",
               label=f"F_min {truth['ref_force_n']:.2f} N (measured)")
    ax.axhline(truth["crush_force_n"], color="#c62828", ls=":",
               label=f"crush {truth['crush_force_n']:.0f} N")
    ax.set(yscale="log", ylim=(0.1, 8 * truth["crush_force_n"]), xlabel="time (s)",
           ylabel="pad force, mean of the two pads (N)")
    ax.legend(fontsize=8, loc="lower right")
    fig.savefig(path, dpi=100)
    plt.close(fig)


def frame_figure(path: Path, frames: tuple[np.ndarray, np.ndarray], caption: str) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.7), constrained_layout=True)
    for ax, image, title in zip(axes, frames, ("primary camera", "close view")):
        ax.imshow(image)
        ax.set_title(title, fontsize=10)
        ax.axis("off")
    fig.suptitle(caption, fontsize=10)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def episode_figures(out: Path) -> None:
    env = make("apple", instance=0, seed=0)
    apple = env.setup.truth
    paper_n = apple.friction * apple.mass_kg * GRAVITY
    safe_n = 1.5 * apple.ref_force_n
    paper, paper_truth, _ = episode(env, paper_n)
    safe, safe_truth, frames = episode(env, safe_n, frame_at_s=0.2)
    force_figure(out / "episode_force.png",
                 [(f"paper law mu m g = {paper_n:.2f} N", paper, paper_truth),
                  (f"1.5 x F_min = {safe_n:.2f} N", safe, safe_truth)])
    frame_figure(out / "episode_frame.png", frames,
                 f"apple-000, seed 0, holding {safe_n:.2f} N, 0.2 s into the hold")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", type=Path, help="a finished run folder: draw its safe-window plot")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    pipeline(args.out / "pipeline.png")
    episode_figures(args.out)
    if args.run is not None:
        force_plot(load_run(args.run), args.out / "force_vs_reference.png")
    print(f"wrote the pictures into {args.out}")


if __name__ == "__main__":
    main()
