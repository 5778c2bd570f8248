"""`bench train volume`: seeded training of the learned-volume models, and their evaluation.

Protocol: (1) held-out seeds: the last ``test_fraction`` of the dataset's instance seeds of
every type are kept out of training and scored; (2) with ``loco``, leave one category out: for
each of the eight categories, train on the other seven and score that one. Scores are the
perception report's: MAPE, STD and median APE of the volume per category.

Training is deterministic on one machine: seeded generators, a fixed thread count and
``torch.use_deterministic_algorithms``. The PointNet sees a random subset of each stored cloud
and a random turn about the vertical axis every epoch; the hand-feature MLP is fitted in full
batches.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dfgrasp.errors import ConfigError
from dfgrasp.jobs.executor import iter_jobs, jobs_executor
from dfgrasp.learned.checkpoint import PACKAGED, save_checkpoint
from dfgrasp.learned.dataset import VolumeDataset, dataset_meta, load_dataset
from dfgrasp.learned.features import MODEL_POINTS, centred, model_view, shape_features
from dfgrasp.learned.volume_model import Standard, build_model, deterministic, log_volume, predict
from dfgrasp.scoring.volume import SummaryRow, VolumeRow, summarise
from dfgrasp.tables import Table, pct

@dataclass(frozen=True)
class TrainConfig:
    epochs: int = 80  # 40 read 6.3% held-out, 80 5.8% (benchmarks/learned_volume_ablation.py)
    loco_epochs: int = 30  # each of the eight leave-one-category-out trainings (time on 2 cores)
    batch_size: int = 32
    lr: float = 2e-3
    widths: tuple[int, ...] = (32, 64, 128)
    head: tuple[int, ...] = (64, 32)
    normalise: bool = True  # scale-normalised clouds, a residual over the scale's cube (models)
    head_features: bool = True  # the head also sees the cloud's hand features over its scale
    jitter_dm: float = 0.0  # std of the Gaussian jitter added to every training point (dm)
    feature_hidden: int = 32
    feature_epochs: int = 300
    test_fraction: float = 0.25
    threads: int = 1  # more threads spin on a loaded 2-core machine (25x slower here)
    seed: int = 0


def fit_pointnet(clouds: np.ndarray, features: np.ndarray, log_v: np.ndarray, cfg: TrainConfig,
                 epochs: int, seed: int) -> tuple[Any, Standard, Standard | None, list[float]]:
    """PointNet on (K, P, 3) centred clouds and, with ``cfg.head_features``, the (K, F) shape
    features of their inference subsets (``features.shape_features``); returns the model, the target scaler, the feature
    scaler (None without head features) and the mean L1 loss (standardised log volume) of
    every epoch."""
    import torch

    torch.manual_seed(seed)
    gen = torch.Generator().manual_seed(seed)
    target = Standard.of(log_v)
    scale = Standard.of(features) if cfg.head_features else None
    x_all = torch.from_numpy(clouds)
    f_all = None if scale is None else torch.from_numpy(scale.apply(features))
    y_all = torch.from_numpy(target.apply(log_v))
    model = build_model("pointnet", asdict(cfg))
    if cfg.normalise:
        model.target_std.fill_(float(target.std))
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    steps = epochs * math.ceil(len(x_all) / cfg.batch_size)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=cfg.lr, total_steps=steps)
    losses = []
    for _ in range(epochs):
        model.train()
        total = 0.0
        for batch in torch.randperm(len(x_all), generator=gen).split(cfg.batch_size):
            x = x_all[batch]
            pick = torch.rand(x.shape[:2], generator=gen).argsort(dim=1)[:, :MODEL_POINTS]
            x = torch.gather(x, 1, pick[..., None].expand(-1, -1, 3))
            theta = torch.rand(len(x), generator=gen) * 2 * math.pi
            c, s = torch.cos(theta)[:, None], torch.sin(theta)[:, None]
            x = torch.stack([c * x[..., 0] - s * x[..., 1], s * x[..., 0] + c * x[..., 1],
                             x[..., 2]], dim=-1)
            if cfg.jitter_dm:
                x = x + cfg.jitter_dm * torch.randn(x.shape, generator=gen)
            out = model(x) if f_all is None else model(x, f_all[batch])
            loss = torch.nn.functional.l1_loss(out, y_all[batch])
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            total += loss.item() * len(batch)
        losses.append(total / len(x_all))
    return model.eval(), target, scale, losses


def fit_features(features: np.ndarray, log_v: np.ndarray, cfg: TrainConfig,
                 seed: int) -> tuple[Any, Standard, Standard, list[float]]:
    import torch

    from dfgrasp.learned.models import FeatureMLP

    torch.manual_seed(seed)
    scale, target = Standard.of(features), Standard.of(log_v)
    x, y = torch.from_numpy(scale.apply(features)), torch.from_numpy(target.apply(log_v))
    model = FeatureMLP(features.shape[1], cfg.feature_hidden)
    opt = torch.optim.Adam(model.parameters(), lr=1e-2)
    losses = []
    for _ in range(cfg.feature_epochs):
        loss = torch.nn.functional.l1_loss(model(x), y)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    return model.eval(), scale, target, losses


@dataclass(frozen=True)
class Inputs:
    """Model inputs of a dataset, computed once."""

    primary: np.ndarray  # (K, P, 3) centred, every stored point (training draws subsets)
    fused: np.ndarray
    primary_eval: np.ndarray  # (K, MODEL_POINTS, 3), the inference subset
    fused_eval: np.ndarray
    features: np.ndarray  # (K, F) hand features of the primary view's inference subset (the MLP's)
    primary_head: np.ndarray  # (K, F) their shape features (the primary PointNet's head)
    fused_head: np.ndarray  # (K, F) the shape features of the fused cloud's inference subset
    log_v: np.ndarray


def model_inputs(ds: VolumeDataset) -> Inputs:
    primary = [model_view(p, z) for p, z in zip(ds.primary, ds.table_z)]
    fused = [model_view(p, z) for p, z in zip(ds.fused, ds.table_z)]
    primary_eval, fused_eval = np.stack([c for c, _ in primary]), np.stack([c for c, _ in fused])
    features = np.stack([f for _, f in primary])
    return Inputs(
        primary=centred(ds.primary, ds.table_z), fused=centred(ds.fused, ds.table_z),
        primary_eval=primary_eval, fused_eval=fused_eval, features=features,
        primary_head=shape_features(primary_eval, features),
        fused_head=shape_features(fused_eval, np.stack([f for _, f in fused])),
        log_v=log_volume(ds.volume),
    )


def held_out_seeds(seeds: list[int], fraction: float) -> list[int]:
    """The last ``fraction`` of the instance seeds (at least one, never all)."""
    seeds = sorted(seeds)
    count = min(max(1, round(fraction * len(seeds))), len(seeds) - 1)
    if count < 1:
        raise ConfigError(f"a held-out split needs at least two seeds per type, the data has "
                          f"{len(seeds)}")
    return seeds[-count:]


@dataclass
class Trained:
    """The three models of one training, with their scalers and loss curves."""

    models: dict[str, Any]
    targets: dict[str, Standard]
    scales: dict[str, Standard | None]  # each model's hand-feature scaler (None: no features)
    losses: dict[str, list[float]]

    def volumes(self, inputs: Inputs, keep: np.ndarray) -> dict[str, np.ndarray]:
        """Each model's volumes, and the visible hull's for reference, on rows ``keep``."""
        seen = {"learned": (inputs.primary_eval, inputs.primary_head),
                "learned-fused": (inputs.fused_eval, inputs.fused_head),
                "features": (None, inputs.features)}
        out = {}
        for name, (clouds, features) in seen.items():
            if name in self.models:
                scale = self.scales[name]
                out[name] = predict(self.models[name], self.targets[name],
                                    None if clouds is None else clouds[keep],
                                    None if scale is None else features[keep], scale)
        out["hull"] = np.exp(inputs.features[keep, -1])
        return out


def train_all(inputs: Inputs, keep: np.ndarray, cfg: TrainConfig, epochs: int,
              fused: bool = True) -> Trained:
    y = inputs.log_v[keep]
    models, targets, scales, losses = {}, {}, {}, {}
    views = {"learned": (inputs.primary, inputs.primary_head, cfg.seed)}
    if fused:
        views["learned-fused"] = (inputs.fused, inputs.fused_head, cfg.seed + 1)
    for name, (clouds, features, seed) in views.items():
        models[name], targets[name], scales[name], losses[name] = fit_pointnet(
            clouds[keep], features[keep], y, cfg, epochs, seed)
    models["features"], scales["features"], targets["features"], losses["features"] = \
        fit_features(inputs.features[keep], y, cfg, cfg.seed + 2)
    return Trained(models, targets, scales, losses)


def score(ds: VolumeDataset, keep: np.ndarray, volumes: dict[str, np.ndarray],
          by_produce: bool = False) -> list[SummaryRow]:
    """The perception report's summary (MAPE, STD, median per category, or per produce type
    with ``by_produce``) of each estimator."""
    idx = np.flatnonzero(keep)
    groups = ds.produce if by_produce else ds.category
    rows = [VolumeRow(instance=f"{ds.produce[i]}-{ds.seed[i]:03d}/{ds.placement[i]}",
                      produce=str(ds.produce[i]), category=str(groups[i]),
                      source="generated", estimator=name,
                      true_volume_m3=float(ds.volume[i]), volume_m3=float(v[j]),
                      ratio=float(v[j] / ds.volume[i]), occupancy=None, box_to_true_box=None)
            for name, v in volumes.items() for j, i in enumerate(idx)]
    return summarise(rows)


def summary_table(rows: list[dict[str, Any]], title: str) -> str:
    """``rows`` as ``_rows`` gives them (the checkpoint's metrics)."""
    table = Table(("group", "estimator", "n", "MAPE %", "STD %", "median APE %"), tuple(
        (r["group"], r["estimator"], str(r["n"]), pct(r["mape_pct"]), pct(r["std_pct"]),
         pct(r["median_ape_pct"])) for r in rows))
    return f"{title}\n\n{table.markdown()}"


def _rows(summary: list[SummaryRow]) -> list[dict[str, Any]]:
    return [{k: v for k, v in asdict(s).items() if k in
             ("group", "estimator", "n", "mape_pct", "std_pct", "median_ape_pct")}
            for s in summary]


@dataclass(frozen=True)
class TrainJob:
    """One training: on the held-out split (``left_out`` None) or without one category."""

    data_dir: Path
    cfg: TrainConfig
    left_out: str | None = None


def run_job(job: TrainJob) -> dict[str, Any]:
    """Train and score one job; in a worker process, so it loads its own inputs."""
    deterministic(job.cfg.threads)
    t0 = time.perf_counter()
    ds = load_dataset(job.data_dir)
    inputs = model_inputs(ds)
    if job.left_out is None:
        test_seeds = held_out_seeds(sorted(set(ds.seed.tolist())), job.cfg.test_fraction)
        test = np.isin(ds.seed, test_seeds)
        trained = train_all(inputs, ~test, job.cfg, job.cfg.epochs)
        rows = _rows(score(ds, test, trained.volumes(inputs, test)))
        return {"trained": trained, "rows": rows, "test_seeds": test_seeds,
                "train_seeds": sorted(set(ds.seed[~test].tolist())), "n_test": int(test.sum()),
                "observations": len(ds), "train_s": time.perf_counter() - t0}
    test = ds.category == job.left_out
    trained = train_all(inputs, ~test, job.cfg, job.cfg.loco_epochs, fused=False)
    volumes = trained.volumes(inputs, test)
    rows = [{**r, "left_out": job.left_out} for r in _rows(score(ds, test, volumes))
            if r["group"] == job.left_out]
    produce = [{**r, "left_out": job.left_out} for r in _rows(score(ds, test, volumes, True))
               if r["group"] != "all"]
    return {"rows": rows, "produce_rows": produce, "train_s": time.perf_counter() - t0}


def train_jobs(jobs: list[TrainJob], workers: int, progress) -> list[dict[str, Any]]:
    """Every job's result, in order, ``workers`` at a time on the project's executor (worker
    processes of one thread each); ``progress`` hears of each as it ends."""
    results = {}
    for k, result in iter_jobs(run_job, jobs, jobs_executor(workers, len(jobs))):
        progress(f"{jobs[k].left_out or 'held-out split'}: {result['train_s']:.0f} s")
        results[k] = result
    return [results[k] for k in range(len(jobs))]


def train_command(data_dir: Path, out: Path | None = None, epochs: int | None = None,
                  seed: int = 0, loco: bool = False, workers: int = 1, progress=print) -> str:
    """Train on ``data_dir``'s training seeds, score the held-out seeds (and, with ``loco``,
    each left-out category: eight more trainings, ``workers`` at a time), write the
    checkpoint; returns the report as markdown."""
    cfg = TrainConfig(seed=seed, **({} if epochs is None else {"epochs": epochs}))
    if cfg.epochs < 1:
        raise ConfigError(f"epochs must be at least 1, got {cfg.epochs}")
    meta = dataset_meta(data_dir)
    cats = sorted(set(load_dataset(data_dir).category.tolist())) if loco else []
    t0 = time.perf_counter()
    held, *left = train_jobs([TrainJob(Path(data_dir), cfg)]
                             + [TrainJob(Path(data_dir), cfg, c) for c in cats], workers, progress)
    wall_s = time.perf_counter() - t0
    trained: Trained = held["trained"]
    metrics: dict[str, Any] = {"held_out": held["rows"]}
    if loco:
        metrics["loco"] = [r for result in left for r in result["rows"]]
        metrics["loco_produce"] = [r for result in left for r in result["produce_rows"]]
    kinds = {"learned": "pointnet", "learned-fused": "pointnet", "features": "mlp"}
    path = save_checkpoint(PACKAGED if out is None else Path(out), {
        "config": asdict(cfg),
        "command": f"bench train volume --data {data_dir} --seed {seed}"
                   + (f" --epochs {epochs}" if epochs is not None else "")
                   + (" --loco" if loco else ""),
        "data": {"dir": str(data_dir), "spec": meta["spec"], "observations": held["observations"],
                 "train_seeds": held["train_seeds"], "test_seeds": held["test_seeds"]},
        "models": {name: {"kind": kinds[name], "state": trained.models[name].state_dict(),
                          "target": trained.targets[name].state(),
                          **({"features": trained.scales[name].state()}
                             if trained.scales[name] is not None else {})}
                   for name in kinds},
        "losses": trained.losses,
        "metrics": metrics,
        "train_s": held["train_s"],
        "loco_train_s": [r["train_s"] for r in left],
        "wall_s": wall_s,
    })
    text = [summary_table(held["rows"], f"Held-out seeds {held['test_seeds']} of every type "
                          f"({held['n_test']} observations)")]
    if loco:
        text.append(loco_table(metrics["loco"]))
        text.append(summary_table(metrics["loco_produce"], "Leave one category out, per produce "
                                  "type of the left-out category"))
    text.append(f"checkpoint: {path} (held-out training {held['train_s']:.0f} s, "
                f"all trainings {wall_s:.0f} s wall)")
    return "\n\n".join(text)


def loco_table(rows: list[dict[str, Any]]) -> str:
    names = list(dict.fromkeys(r["estimator"] for r in rows))
    cats = list(dict.fromkeys(r["left_out"] for r in rows))
    by = {(r["left_out"], r["estimator"]): r for r in rows}
    cells = [(cat, *(f"{pct(by[cat, n]['mape_pct'])} +- {pct(by[cat, n]['std_pct'])} "
                     f"({pct(by[cat, n]['median_ape_pct'])})" for n in names)) for cat in cats]
    means = [float(np.mean([by[c, n]["mape_pct"] for c in cats])) for n in names]
    cells.append((f"mean of {len(cats)}", *(pct(m) for m in means)))
    table = Table(("left out", *names), tuple(cells))
    return ("Leave one category out (train on seven, test on the eighth; MAPE % +- STD, median "
            f"APE in brackets)\n\n{table.markdown()}")
