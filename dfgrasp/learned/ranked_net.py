"""The ranked planner's network, its training and its checkpoint (`bench train ranked`).

A small GQ-CNN-style ranker: three strided convolutions over the candidate-aligned height image
(``ranked_candidates.features``), their output beside the candidate's scalars through two hidden
layers to one logit, the probability that the pinch holds at the oracle's force. Trained with
binary cross-entropy (Adam, seeded, one torch thread, so the same command gives the same
weights) over the episode labels of `bench dataset ranked`; each batch is mirrored at random
about the pinch axis and across it (a mirrored shape pinched in the mirrored way holds alike).

The planner executes the most probable candidate, unless it is less than ``margin`` more probable
than the geometric planner's own pinch (candidate 0). The margin is chosen by leaving one
training seed out in turn: each seed's candidates are scored by a network trained on the other
seeds, every observation picks among its labelled candidates with each of
``RankedTrainConfig.margins``, and the margin with the most successes is kept (on a tie the
larger); the shipped network is then trained on every seed.
"""

from __future__ import annotations

import time
from collections import defaultdict
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dfgrasp.errors import ConfigError
from dfgrasp.learned.checkpoint_file import env_or_packaged, read_checked, refuser
from dfgrasp.learned.ranked_candidates import GRID_PX, SCALARS
from dfgrasp.learned.ranked_data import REBUILD as DATA_REBUILD
from dfgrasp.learned.ranked_data import load_ranked_dataset
from dfgrasp.learned.volume_model import deterministic
from dfgrasp.readers import shown

CHECKPOINT_FORMAT = 1
PACKAGED = Path(__file__).parent / "data" / "ranked.pt"
ENV = "DFGRASP_RANKED_CHECKPOINT"
REBUILD = f"{DATA_REBUILD} && bench train ranked --data data/ranked1"
FLIP_ALONG = (SCALARS.index("along"), SCALARS.index("sin2yaw"))  # negated by a mirror along
FLIP_ACROSS = (SCALARS.index("across"), SCALARS.index("sin2yaw"))  # and across the axis


@dataclass(frozen=True)
class RankedTrainConfig:
    epochs: int = 40
    batch_size: int = 64
    lr: float = 1e-3
    weight_decay: float = 1e-4
    channels: tuple[int, int, int] = (8, 16, 32)
    hidden: int = 64
    threads: int = 1
    seed: int = 0
    margins: tuple[float, ...] = (0.0, 0.05, 0.1, 0.2, 0.3, 0.5)


def build_ranker(cfg: RankedTrainConfig):
    import torch
    from torch import nn

    a, b, c = cfg.channels

    class Ranker(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.image = nn.Sequential(
                nn.Conv2d(2, a, 5, stride=2, padding=2), nn.ReLU(),
                nn.Conv2d(a, b, 3, stride=2, padding=1), nn.ReLU(),
                nn.Conv2d(b, c, 3, stride=2, padding=1), nn.ReLU(), nn.Flatten())
            flat = c * (GRID_PX // 8) ** 2
            self.head = nn.Sequential(
                nn.Linear(flat + len(SCALARS), cfg.hidden), nn.ReLU(),
                nn.Linear(cfg.hidden, cfg.hidden), nn.ReLU(), nn.Linear(cfg.hidden, 1))

        def forward(self, image: torch.Tensor, scalars: torch.Tensor) -> torch.Tensor:
            """(B, 2, GRID_PX, GRID_PX), (B, S) -> (B,) logits."""
            return self.head(torch.cat([self.image(image), scalars], dim=1))[:, 0]

    return Ranker()


def mirrored(image: np.ndarray, scalars: np.ndarray, along: np.ndarray, across: np.ndarray):
    """The batch with the rows flagged ``along`` mirrored along the pinch axis and those flagged
    ``across`` across it (the image's columns run along the axis, its rows across)."""
    image, scalars = image.copy(), scalars.copy()
    image[along] = image[along][..., ::-1]
    image[across] = image[across][..., ::-1, :]
    for flags, cols in ((along, FLIP_ALONG), (across, FLIP_ACROSS)):
        for col in cols:
            scalars[flags, col] *= -1
    return image, scalars


def fit(image: np.ndarray, scalars: np.ndarray, label: np.ndarray, cfg: RankedTrainConfig):
    """Seeded Adam on the binary cross-entropy; returns (model in eval mode, epoch losses)."""
    import torch

    deterministic(cfg.threads)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    model = build_ranker(cfg)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    loss_fn = torch.nn.BCEWithLogitsLoss()
    y = label.astype(np.float32)
    losses = []
    for _ in range(cfg.epochs):
        order = rng.permutation(len(y))
        total = 0.0
        for start in range(0, len(y), cfg.batch_size):
            idx = order[start:start + cfg.batch_size]
            flips = rng.integers(2, size=(2, len(idx))).astype(bool)
            img, num = mirrored(image[idx].astype(np.float32), scalars[idx], *flips)
            loss = loss_fn(model(torch.from_numpy(img), torch.from_numpy(num)),
                           torch.from_numpy(y[idx]))
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(idx)
        losses.append(total / len(y))
    return model.eval(), losses


def probabilities(model, image: np.ndarray, scalars: np.ndarray) -> np.ndarray:
    import torch

    with torch.no_grad():
        logits = model(torch.from_numpy(np.asarray(image, np.float32)),
                       torch.from_numpy(np.asarray(scalars, np.float32)))
    return torch.sigmoid(logits).numpy()


def choose(p: np.ndarray, geometric: np.ndarray, margin: float) -> int:
    """The candidate to execute: the most probable, unless the geometric planner's pinch (when
    there is one) is within ``margin`` of it."""
    best = int(np.argmax(p))
    if geometric.any():
        g = int(np.flatnonzero(geometric)[0])
        if p[best] - p[g] < margin:
            return g
    return best


def selections(ds: dict[str, np.ndarray], p: np.ndarray, keep: np.ndarray,
               margin: float) -> list[dict[str, Any]]:
    """Per observation in ``keep``: whether the ranked pick among its labelled candidates, the
    geometric planner's pinch and any of them hold."""
    rows = []
    for i in np.flatnonzero(keep):
        own = np.flatnonzero(ds["owner"] == i)
        pick = own[choose(p[own], ds["geometric"][own], margin)]
        geo = own[ds["geometric"][own]]
        rows.append(dict(category=str(ds["category"][i]), scene=str(ds["scene"][i]),
                         ranked=bool(ds["label"][pick]),
                         geometric=bool(len(geo) and ds["label"][geo[0]]),
                         any=bool(ds["label"][own].any()), moved=bool(not ds["geometric"][pick])))
    return rows


def selection_table(rows: list[dict[str, Any]], title: str) -> str:
    """Per scene and category: observations, success of the geometric pinch / the ranked pick,
    the share with some labelled success, the share where the pick is not the geometric."""
    by: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for r in rows:
        by[r["scene"], r["category"]].append(r)
        by[r["scene"], "all"].append(r)
    lines = [title, "", "| scene | category | n | geometric / ranked success | any labelled "
             "success | ranked moved |", "|---|---|---|---|---|---|"]
    for scene, cat in sorted(by, key=lambda k: (k[0], k[1] == "all", k[1])):
        sel = by[scene, cat]
        m = {k: np.mean([r[k] for r in sel]) for k in ("geometric", "ranked", "any", "moved")}
        lines.append(f"| {scene} | {cat} | {len(sel)} | {m['geometric']:.2f} / {m['ranked']:.2f} "
                     f"| {m['any']:.2f} | {m['moved']:.2f} |")
    return "\n".join(lines)


def checkpoint_path() -> Path:
    return env_or_packaged(ENV, PACKAGED)


refuse = refuser("ranked grasp", REBUILD, ENV)


def input_spec() -> dict[str, Any]:
    return {"grid_px": GRID_PX, "scalars": list(SCALARS)}


def save(path: Path, model, cfg: RankedTrainConfig, extra: dict[str, Any]) -> Path:
    import torch

    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"format": CHECKPOINT_FORMAT, "torch": str(torch.__version__),
                "input": input_spec(), "config": asdict(cfg), "state": model.state_dict(),
                **extra}, path)
    return path


def load(path: Path | None = None):
    """(model in eval mode, payload); a missing or foreign checkpoint is refused naming the
    commands that rebuild it."""
    path = checkpoint_path() if path is None else Path(path)
    payload = read_checked(path, CHECKPOINT_FORMAT, input_spec(), refuse)
    c = payload["config"]
    cfg = RankedTrainConfig(**{**c, "channels": tuple(c["channels"]), "margins": tuple(c["margins"])})
    model = build_ranker(cfg)
    try:
        model.load_state_dict(payload["state"])
    except RuntimeError as exc:
        raise refuse(path, f"does not fit the network: {exc}") from None
    if not isinstance(payload.get("margin"), float):
        raise refuse(path, "records no margin")
    return model.eval(), payload


def train_ranked_command(data_dir: Path, out: Path | None = None, epochs: int | None = None,
                         seed: int = 0, progress=print) -> str:
    """Choose the margin leaving one seed out in turn, then train on every seed and write the
    checkpoint (default: the packaged one). Returns the report."""
    cfg = RankedTrainConfig(seed=seed, **({} if epochs is None else {"epochs": epochs}))
    ds = load_ranked_dataset(data_dir)
    seeds = sorted(set(ds["seed"].tolist()))
    if len(seeds) < 2:
        raise ConfigError(f"{shown(data_dir)} holds seeds {seeds}; choosing the margin leaves "
                          f"one seed out in turn, so it needs two or more")
    t0 = time.perf_counter()
    p = np.zeros(len(ds["label"]), np.float32)  # each candidate scored by the fold without its seed
    for s in seeds:
        fold = (ds["seed"] == s)[ds["owner"]]
        m, _ = fit(ds["image"][~fold], ds["scalars"][~fold], ds["label"][~fold], cfg)
        p[fold] = probabilities(m, ds["image"][fold], ds["scalars"][fold])
    every = np.ones(len(ds["seed"]), bool)
    scores = {mg: float(np.mean([r["ranked"] for r in selections(ds, p, every, mg)]))
              for mg in cfg.margins}
    margin = max(cfg.margins, key=lambda mg: (scores[mg], mg))
    validation = selections(ds, p, every, margin)
    model, losses = fit(ds["image"], ds["scalars"], ds["label"], cfg)
    train_s = time.perf_counter() - t0
    progress(f"trained in {train_s:.0f} s")
    command = (f"bench train ranked --data {shown(data_dir)} --seed {seed}"
               + (f" --epochs {epochs}" if epochs is not None else "")
               + (f" --out {shown(out)}" if out is not None else ""))
    path = save(PACKAGED if out is None else Path(out), model, cfg, {
        "command": command, "margin": float(margin),
        "data": {"dir": shown(data_dir), "observations": int(len(ds["seed"])),
                 "candidates": int(len(ds["label"])), "positives": int(ds["label"].sum()),
                 "train_seeds": seeds},
        "losses": losses, "train_s": train_s,
        "metrics": {"validation_by_margin": scores, "validation": validation}})
    return "\n\n".join([
        selection_table(validation, f"Each seed of {seeds} scored by the network trained on "
                                    f"the others, margin {margin}"),
        "cross-validated success by margin: " + ", ".join(f"{k}: {v:.3f}" for k, v in scores.items()),
        f"trained on seeds {seeds} ({len(ds['label'])} candidates) in {train_s:.0f} s, loss "
        f"{losses[0]:.4f} -> {losses[-1]:.4f}\ncheckpoint: {shown(path)}"])
