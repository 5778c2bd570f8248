"""The learned grasp stage: a GG-CNN over a depth crop, its training maps, training and checkpoint.

``GGCNN`` is Morrison et al.'s generative grasping CNN (three strided convolutions, three
transposed ones, four 1 x 1 heads: per-pixel quality, cos 2 theta, sin 2 theta and opening) on a
``NET_PX`` square: the ``CROP_PX`` depth crop inpainted and resized by
``grasp_crop.preprocess``. Its widths are GG-CNN's (32, 16, 8) but for the last
transposed convolution, which widens to ``head_width`` (8) instead of 32 channels: at the full
output resolution that layer was 9 of the 13 ms the forward pass took on one core
(``benchmarks/grasp_inference.py``). Training maps follow
GG-CNN: each positive rectangle paints quality 1, its angle and its opening over its middle
third along the opening; negatives leave quality 0. Augmentation as GG-CNN's (``augment``): each
crop and its rectangles are rotated by a random angle, zoomed, shifted and mirrored together.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dfgrasp.errors import ConfigError
from dfgrasp.geometry import wrap_half_turn
from dfgrasp.learned.checkpoint_file import env_or_packaged, read_checked, refuser
from dfgrasp.learned.grasp_crop import (CROP_PX, HEIGHT_SCALE_M, NET_PX, SCALE, WIDTH_NORM_PX,
                                        best_rect, preprocess, run_net)
from dfgrasp.learned.grasp_data import GraspDataset, cornell_corners, load_grasp_dataset
from dfgrasp.learned.train import held_out_seeds
from dfgrasp.learned.volume_model import deterministic

CHECKPOINT_FORMAT = 3  # 2: the last transposed convolution's width is the config's head_width;
# 3: the input is the height above the table (was depth below the crop's median)
PACKAGED = Path(__file__).parent / "data" / "grasp.pt"
ENV = "DFGRASP_GRASP_CHECKPOINT"
REBUILD = (
    "bench dataset grasp --out data/grasp3 && bench train grasp --data data/grasp3")


@dataclass(frozen=True)
class GraspTrainConfig:
    epochs: int = 50
    batch_size: int = 8
    lr: float = 1e-3
    filters: tuple[int, int, int] = (32, 16, 8)
    head_width: int = 8  # channels of the last transposed convolution (GG-CNN: 32)
    test_fraction: float = 0.2  # of the instance seeds (of 3 to 7 seeds: the last one)
    threads: int = 1
    seed: int = 0
    zoom: float = 0.1  # augmentation: scale in [1 - zoom, 1 + zoom]
    shift_px: float = 10.0  # augmentation: shift in crop pixels, each axis


def build_ggcnn(cfg: GraspTrainConfig):
    import torch
    from torch import nn

    (a, b, c), head_width = cfg.filters, cfg.head_width

    class GGCNN(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.encode = nn.Sequential(
                nn.Conv2d(1, a, 9, stride=3, padding=3), nn.ReLU(),
                nn.Conv2d(a, b, 5, stride=2, padding=2), nn.ReLU(),
                nn.Conv2d(b, c, 3, stride=2, padding=1), nn.ReLU(),
                nn.ConvTranspose2d(c, c, 3, stride=2, padding=1), nn.ReLU(),
                nn.ConvTranspose2d(c, b, 5, stride=2, padding=2, output_padding=1), nn.ReLU(),
                nn.ConvTranspose2d(b, head_width, 9, stride=3, padding=3), nn.ReLU(),
            )
            self.heads = nn.Conv2d(head_width, 4, 1)

        def forward(self, depth: torch.Tensor) -> torch.Tensor:
            """(B, 1, NET_PX, NET_PX) -> (B, 4, NET_PX, NET_PX): quality, cos 2t, sin 2t, width."""
            return self.heads(self.encode(depth))

    return GGCNN()


def training_maps(positives: np.ndarray) -> np.ndarray:
    """(4, NET_PX, NET_PX) float32 targets from (C, 5) crop-pixel positive rectangles."""
    import cv2


    maps = np.zeros((4, NET_PX, NET_PX), np.float32)
    maps[1] = 1.0  # cos 2 theta of an empty pixel: theta 0
    for rect in positives:
        x, y, theta, h, w = (float(v) for v in rect)
        inner = np.array([x, y, theta, h, w / 3]) * np.array([SCALE, SCALE, 1, SCALE, SCALE])
        poly = np.round(cornell_corners(inner)).astype(np.int32)
        canvas = np.zeros((NET_PX, NET_PX), np.uint8)
        cv2.fillPoly(canvas, [poly], 1)
        on = canvas.astype(bool)
        maps[0][on] = 1.0
        maps[1][on] = np.cos(2 * theta)
        maps[2][on] = np.sin(2 * theta)
        maps[3][on] = min(w / WIDTH_NORM_PX, 1.0)
    return maps


def dataset_tensors(ds: GraspDataset) -> tuple[np.ndarray, list[np.ndarray]]:
    """(K, 1, NET_PX, NET_PX) network inputs and each crop's (C, 5) positive rectangles."""
    x = np.stack([preprocess(d, ds.view(i))[None] for i, d in enumerate(ds.depth)])
    return x, [ds.rects[(ds.owner == i) & ds.labels] for i in range(len(ds))]


def augment(x: np.ndarray, positives: np.ndarray, cfg: GraspTrainConfig,
            rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """GG-CNN's augmentation of one crop: a random rotation (any angle), zoom, shift and mirror
    of the (1, NET_PX, NET_PX) input (OpenCV ``warpAffine``, the table's height 0 outside) and of
    its positive rectangles together; returns the input and the rectangles' training maps."""
    import cv2


    a = rng.uniform(-np.pi, np.pi)
    lin = rng.uniform(1 - cfg.zoom, 1 + cfg.zoom) * np.array([[np.cos(a), -np.sin(a)],
                                                             [np.sin(a), np.cos(a)]])
    if rng.integers(2):
        lin = lin @ np.diag([-1.0, 1.0])
    centre = np.full(2, CROP_PX / 2)
    offset = centre + rng.uniform(-cfg.shift_px, cfg.shift_px, 2) - lin @ centre  # crop pixels
    net = np.hstack([lin, SCALE * offset[:, None]])  # the maps' pixel is SCALE x the crop's
    img = cv2.warpAffine(x[0], net, (NET_PX, NET_PX), flags=cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)
    rects = np.array(positives, np.float64).reshape(-1, 5)
    if len(rects):
        axes = np.stack([np.cos(rects[:, 2]), np.sin(rects[:, 2])], axis=1) @ lin.T
        rects[:, :2] = rects[:, :2] @ lin.T + offset
        rects[:, 2] = [wrap_half_turn(float(t)) for t in np.arctan2(axes[:, 1], axes[:, 0])]
        rects[:, 3:] *= abs(np.linalg.det(lin)) ** 0.5
    return img[None], training_maps(rects)


TABLE_WEIGHT = 0.1  # the quality loss's weight on the table's pixels; 1 on everything standing
OBJECT_HEIGHT_M = 0.005  # a pixel this far above the table stands on it
QUALITY_GAIN = 10.0  # the quality term's weight against the angle and width terms
# The first loss weighted positive pixels 20 to 1 instead: a pixel that half the pinches over
# it hold then has the optimum 20 p / (19 p + 1) = 0.95, so every pixel of the produce came out
# near 0.8 and the best one was anywhere on it (benchmarks/grasp_maps.py drew it).


def map_loss(out, target, net_input):
    """Quality MSE over the pixels standing above the table (the table's own weighted
    ``TABLE_WEIGHT``), so a pixel's optimum is the share of the pinches over it that hold;
    angle and width MSE on the positive pixels only (elsewhere they mean nothing)."""
    import torch


    positive = (target[:, 0] > 0).float()
    standing = (net_input[:, 0] > OBJECT_HEIGHT_M / HEIGHT_SCALE_M).float()
    weight = TABLE_WEIGHT + (1.0 - TABLE_WEIGHT) * torch.maximum(standing, positive)
    quality = (weight * (out[:, 0] - target[:, 0]) ** 2).sum() / weight.sum()
    count = positive.sum().clamp(min=1.0)
    rest = ((out[:, 1:] - target[:, 1:]) ** 2).sum(dim=1)
    return QUALITY_GAIN * quality + (positive * rest).sum() / count


def fit(x: np.ndarray, positives: list[np.ndarray], cfg: GraspTrainConfig, epochs: int):
    """Seeded Adam on ``map_loss`` (GG-CNN's per-map MSE, weighted) over ``augment``-ed crops
    (each crop's (C, 5) positive rectangles); returns (model, losses)."""
    import torch


    deterministic(cfg.threads)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    model = build_ggcnn(cfg)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    losses = []
    for _ in range(epochs):
        order = rng.permutation(len(x))
        total = 0.0
        for start in range(0, len(x), cfg.batch_size):
            idx = order[start:start + cfg.batch_size]
            xb, yb = zip(*(augment(x[i], positives[i], cfg, rng) for i in idx))
            xb = torch.from_numpy(np.stack(xb))
            loss = map_loss(model(xb), torch.from_numpy(np.stack(yb)), xb)
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(idx)
        losses.append(total / len(x))
    return model.eval(), losses


def rect_iou(a: np.ndarray, b: np.ndarray) -> float:
    """IoU of two (x, y, theta, h, w) rectangles (OpenCV's rotated-rectangle intersection)."""
    import cv2

    def rr(r):
        return ((float(r[0]), float(r[1])), (float(r[4]), float(r[3])), float(np.degrees(r[2])))

    kind, pts = cv2.rotatedRectangleIntersection(rr(a), rr(b))
    if kind == cv2.INTERSECT_NONE or pts is None:
        return 0.0
    inter = cv2.contourArea(cv2.convexHull(pts))
    return float(inter / (a[3] * a[4] + b[3] * b[4] - inter))


def angle_gap(a: float, b: float) -> float:
    """Difference of two pinch-axis angles modulo a half turn, in [0, pi/2]."""
    d = abs(a - b) % np.pi
    return float(min(d, np.pi - d))


def rect_correct(pred: np.ndarray, positives: np.ndarray) -> bool:
    """The Cornell metric: IoU over 25 % and angle within 30 degrees of some positive."""
    return any(rect_iou(pred, p) > 0.25 and angle_gap(pred[2], p[2]) < np.radians(30)
               for p in positives)


def evaluate(model, ds: GraspDataset, x: np.ndarray, keep: np.ndarray) -> list[dict[str, Any]]:
    """Per observation in ``keep``: the best rectangle inside the target mask, and whether it
    meets the Cornell metric against the simulator's positives."""

    rows = []
    jaw_px = float(np.median(ds.rects[:, 3]))  # the gripper's jaw in the image, not a label
    for i in np.flatnonzero(keep):
        maps = run_net(model, x[i, 0])
        pred = best_rect(maps, ds.mask[i], jaw_px)
        pos = ds.rects[(ds.owner == i) & ds.labels]
        rows.append(dict(produce=str(ds.produce[i]), category=str(ds.category[i]),
                         scene=str(ds.scene[i]), seed=int(ds.seed[i]), positives=len(pos),
                         correct=bool(pred is not None and len(pos) and rect_correct(pred[0], pos))))
    return rows


def metric_table(rows: list[dict[str, Any]], title: str, key: str = "category") -> str:
    groups = sorted(set(r[key] for r in rows))
    lines = [title, "", f"| {key} | observations | with positives | rectangle metric % |",
             "|---|---|---|---|"]
    for g in groups + ["all"]:
        sel = [r for r in rows if g in ("all", r[key])]
        has = [r for r in sel if r["positives"]]
        pct = 100 * np.mean([r["correct"] for r in has]) if has else float("nan")
        lines.append(f"| {g} | {len(sel)} | {len(has)} | {pct:.0f} |")
    return "\n".join(lines)


def checkpoint_path() -> Path:
    return env_or_packaged(ENV, PACKAGED)


refuse = refuser("learned grasp", REBUILD, ENV)


def input_spec() -> dict[str, Any]:
    return {"crop_px": CROP_PX, "net_px": NET_PX, "height_scale_m": HEIGHT_SCALE_M,
            "width_norm_px": WIDTH_NORM_PX}


def save(path: Path, model, cfg: GraspTrainConfig, extra: dict[str, Any]) -> Path:
    import torch

    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"format": CHECKPOINT_FORMAT, "torch": str(torch.__version__), "input": input_spec(),
                "config": asdict(cfg), "state": model.state_dict(), **extra}, path)
    return path


def load(path: Path | None = None):
    """(model in eval mode, payload with its config as ``cfg``); a missing or foreign
    checkpoint is refused."""

    path = checkpoint_path() if path is None else Path(path)
    payload = read_checked(path, CHECKPOINT_FORMAT, input_spec(), refuse)
    config = payload["config"]
    cfg = GraspTrainConfig(**{**config, "filters": tuple(config["filters"])})
    model = build_ggcnn(cfg)
    try:
        model.load_state_dict(payload["state"])
    except RuntimeError as exc:
        raise refuse(path, f"does not fit the network: {exc}") from None
    return model.eval(), {**payload, "cfg": cfg}


def loco_dir(checkpoint: Path) -> Path:
    """Where ``bench train grasp --loco --out CHECKPOINT`` writes its split checkpoints, one
    per category left out (``CATEGORY.pt``)."""
    return checkpoint.parent / f"{checkpoint.stem}-loco"


def train_grasp_command(data_dir: Path, out: Path | None = None, epochs: int | None = None,
                        seed: int = 0, loco: bool = False, progress=print) -> str:
    """Train on the training seeds and score the held-out seeds (and with ``loco`` each
    left-out category, its split's checkpoint in ``loco_dir(out)``); the checkpoint is the model of the held-out split, so its figures are
    its own (the benchmark's instance seeds are apart from the dataset's). Returns the report."""

    cfg = GraspTrainConfig(seed=seed, **({} if epochs is None else {"epochs": epochs}))
    if loco and out is None:
        raise ConfigError("--loco writes its eight split checkpoints beside the checkpoint: give "
                          "--out outside the package (e.g. --out data/grasp3_loco.pt)")
    if cfg.epochs < 1:
        raise ConfigError(f"epochs must be at least 1, got {cfg.epochs}")
    ds = load_grasp_dataset(data_dir)
    x, pos = dataset_tensors(ds)
    test_seeds = held_out_seeds(sorted(set(ds.seed.tolist())), cfg.test_fraction)
    test = np.isin(ds.seed, test_seeds)
    t0 = time.perf_counter()
    model, losses = fit(x[~test], [p for p, t in zip(pos, test) if not t], cfg, cfg.epochs)
    train_s = time.perf_counter() - t0
    held = evaluate(model, ds, x, test)
    progress(f"trained in {train_s:.0f} s")
    text = [metric_table(held, f"Held-out seeds {test_seeds} ({int(test.sum())} crops)"),
            metric_table(held, "Held-out seeds by scene", key="scene")]
    metrics: dict[str, Any] = {"held_out": held}
    command = (f"bench train grasp --data {data_dir} --seed {seed}"
               + (f" --epochs {epochs}" if epochs is not None else "")
               + (f" --out {out}" if out is not None else "") + (" --loco" if loco else ""))
    if loco:
        rows = []
        for cat in sorted(set(ds.category.tolist())):
            out_cat = ds.category == cat
            m, split_losses = fit(x[~out_cat], [p for p, o in zip(pos, out_cat) if not o], cfg,
                                  cfg.epochs)
            split = evaluate(m, ds, x, out_cat)
            rows += split
            save(loco_dir(Path(out)) / f"{cat}.pt", m, cfg, {
                "command": command, "left_out": cat,
                "data": {"dir": str(data_dir), "crops": int((~out_cat).sum()),
                         "train_seeds": sorted(set(ds.seed.tolist())),
                         "test_seeds": sorted(set(ds.seed.tolist()))},
                "losses": split_losses, "metrics": {"loco": split}})
            progress(f"left out {cat}")
        metrics["loco"] = rows
        text.append(metric_table(rows, "Leave one category out (trained on the other seven)"))
    train_seeds = sorted(set(ds.seed[~test].tolist()))
    path = save(PACKAGED if out is None else Path(out), model, cfg, {
        "command": command, "data": {"dir": str(data_dir), "crops": len(ds),
                                     "train_seeds": train_seeds, "test_seeds": test_seeds},
        "losses": losses, "metrics": metrics, "train_s": train_s})
    text.append(f"trained on seeds {train_seeds} ({int((~test).sum())} crops) in {train_s:.0f} s, "
                f"loss {losses[0]:.4f} -> {losses[-1]:.4f}\ncheckpoint: {path}")
    return "\n\n".join(text)
