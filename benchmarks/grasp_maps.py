"""What the learned grasp network predicts on a grasp dataset's crops, as PNG sheets to look at.

Per crop, two panels side by side: the network's input (height above the table, 0 to
``HEIGHT_SCALE_M``) with the
simulator's positive rectangles (green), negative ones (red) and the network's best rectangle
inside the target mask (blue); and the smoothed quality map (0 black, 1 white) with the target
mask's outline (yellow) and its best quality printed. One sheet per scene, with a line per crop
on stdout (best quality, whether it meets the Cornell metric, how far the best pixel lies from
the nearest positive's centre).

    python benchmarks/grasp_maps.py --data data/grasp2 --seeds 1002 --out data/maps
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from dfgrasp.errors import DfgraspError
from dfgrasp.learned.grasp_data import cornell_corners, load_grasp_dataset
from dfgrasp.learned.grasp_net import load, rect_correct
from dfgrasp.learned.grasp_crop import NET_PX, SCALE, best_rect, preprocess, run_net

PANEL = 2 * NET_PX  # pixels per panel on the sheet


def _draw_rect(img: np.ndarray, rect: np.ndarray, colour: tuple[int, int, int], thick: int) -> None:
    import cv2

    scale = PANEL / (NET_PX / SCALE)
    pts = np.round(cornell_corners(np.asarray(rect) * [scale, scale, 1, scale, scale]))
    cv2.polylines(img, [pts.astype(np.int32)], True, colour, thick)


def panels(model, net_in: np.ndarray, mask: np.ndarray, rects: np.ndarray, labels: np.ndarray,
           jaw_px: float) -> tuple[np.ndarray, dict]:
    """(PANEL, 2 PANEL, 3) uint8 image of one crop (its network input) and its figures."""
    import cv2

    maps = run_net(model, net_in)
    best = best_rect(maps, mask, jaw_px)
    height = cv2.resize((np.clip(net_in, 0, 1) * 255).astype(np.uint8), (PANEL, PANEL))
    left = cv2.applyColorMap(height, cv2.COLORMAP_VIRIDIS)
    for rect, ok in zip(rects, labels):
        _draw_rect(left, rect, (0, 200, 0) if ok else (0, 0, 220), 2 if ok else 1)
    q = cv2.resize(np.clip(maps[0], 0, 1), (PANEL, PANEL))
    right = cv2.cvtColor((q * 255).astype(np.uint8), cv2.COLOR_GRAY2BGR)
    outline = cv2.resize(mask.astype(np.uint8), (PANEL, PANEL), interpolation=cv2.INTER_NEAREST)
    contours, _ = cv2.findContours(outline, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    cv2.drawContours(right, contours, -1, (0, 220, 220), 1)
    info = dict(quality=np.nan, correct=False, miss_px=np.nan)
    if best is not None:
        rect, quality = best
        _draw_rect(left, rect, (255, 80, 0), 2)
        _draw_rect(right, rect, (255, 80, 0), 2)
        pos = rects[labels]
        info = dict(quality=quality, correct=bool(len(pos) and rect_correct(rect, pos)),
                    miss_px=float(np.min(np.hypot(*(pos[:, :2] - rect[:2]).T))) if len(pos)
                    else np.nan)
        cv2.putText(right, f"q {quality:.2f}", (4, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.5,
                    (255, 80, 0), 1)
    return np.hstack([left, right]), info


def main() -> None:
    import cv2

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, required=True, help="a grasp dataset")
    ap.add_argument("--seeds", default="", help="seeds, comma-separated (default: the "
                                                "checkpoint's held-out seeds)")
    ap.add_argument("--checkpoint", type=Path, help="default: the packaged one")
    ap.add_argument("--columns", type=int, default=4, help="crops per sheet row")
    ap.add_argument("--out", type=Path, default=Path("runs/grasp-maps"))
    args = ap.parse_args()
    if args.columns < 1:
        raise DfgraspError(f"--columns must be at least 1, got {args.columns}")
    model, payload = load(args.checkpoint)
    seeds = ([int(s) for s in args.seeds.split(",")] if args.seeds
             else payload["data"]["test_seeds"])
    ds = load_grasp_dataset(args.data)
    jaw_px = float(np.median(ds.rects[:, 3]))
    args.out.mkdir(parents=True, exist_ok=True)
    print("| scene | produce | positives | best quality | Cornell | px to nearest positive |")
    print("|---|---|---|---|---|---|")
    for scene in sorted(set(ds.scene.tolist()), reverse=True):
        tiles = []
        for i in np.flatnonzero(np.isin(ds.seed, seeds) & (ds.scene == scene)):
            own = ds.owner == i
            tile, info = panels(model, preprocess(ds.depth[i], ds.view(i)), ds.mask[i],
                                ds.rects[own], ds.labels[own], jaw_px)
            cv2.putText(tile, f"{ds.produce[i]} {ds.seed[i]}", (4, PANEL - 6),
                        cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1)
            tiles.append(tile)
            print(f"| {scene} | {ds.produce[i]} | {int(ds.labels[own].sum())} | "
                  f"{info['quality']:.2f} | {'yes' if info['correct'] else 'no'} | "
                  f"{info['miss_px']:.0f} |")
        if not tiles:
            continue
        while len(tiles) % args.columns:
            tiles.append(np.zeros_like(tiles[0]))
        rows = [np.hstack(tiles[r:r + args.columns]) for r in range(0, len(tiles), args.columns)]
        path = args.out / f"maps-{scene}.png"
        cv2.imwrite(str(path), np.vstack(rows))
        print(f"\n{path}")


if __name__ == "__main__":
    try:
        main()
    except DfgraspError as exc:
        sys.exit(f"grasp_maps: error: {exc}")
