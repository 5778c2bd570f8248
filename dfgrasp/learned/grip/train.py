"""`bench train grip`: the grip controller trained with stable-baselines3's PPO.

Training runs on generated instances of every type (``seeds_per_type`` each, seeds from
``TRAINING_SEED_BASE`` on: never an instance a suite scores), made and their F_min measured up
front on ``workers`` processes, then ``workers`` training environments (SB3's
``SubprocVecEnv``, one process each) each draw an instance per episode. Seeded and single-threaded, a
training is the same on one machine each time it runs with the same command (the number of
workers included: it is the number of environments). The checkpoint records the command, the
seed, the steps, the versions, the metrics and the learning curve (`checkpoint`); the curve is
also drawn as a PNG.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import asdict
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import Field
from tqdm import tqdm

from dfgrasp.config import settings
from dfgrasp.env.instances import InstanceRef, ensure, generated_ref
from dfgrasp.env.settings import ProduceName
from dfgrasp.learned.grip.checkpoint import (PACKAGED, policy_kwargs, save_checkpoint, sb3)
from dfgrasp.learned.grip.env import GripTrainEnv, training_instances
from dfgrasp.produce.catalog import catalog
from dfgrasp.produce.generate import TRAINING_SEED_BASE
from dfgrasp.provenance import versions

Count = Annotated[int, Field(ge=1)]
CURVE_WINDOW = 100  # episodes per point of the learning curve
COMMAND_FLAGS = ("steps", "seed", "workers", "seeds_per_type")  # bench train grip's, and --produce


@settings
class GripTrainConfig:
    """PPO and the training set (``bench train grip``'s flags set the first five)."""

    steps: Count = 400_000  # decisions of 50 ms, all environments together
    seed: Annotated[int, Field(ge=0)] = 0
    workers: Count = 2  # training environments, one process each
    seeds_per_type: Count = 3
    produce: tuple[ProduceName, ...] = ()  # empty: all 26 types
    rollout: Count = 2048  # decisions per PPO update, all environments together
    batch_size: Count = 256
    epochs: Count = 10
    lr: Annotated[float, Field(gt=0)] = 3e-4
    gamma: Annotated[float, Field(gt=0, le=1)] = 0.99
    gae_lambda: Annotated[float, Field(gt=0, le=1)] = 0.95
    ent_coef: Annotated[float, Field(ge=0)] = 0.0
    net: tuple[int, ...] = (64, 64)
    log_std_init: float = -2.0  # exploration: a std of 0.14 is x1.7 on the force scale

    def command(self) -> str:
        """The `bench train grip` command of this configuration (its flags that differ from
        the defaults)."""
        default = GripTrainConfig()
        flags = [f"--{name.replace('_', '-')} {getattr(self, name)}" for name in COMMAND_FLAGS
                 if getattr(self, name) != getattr(default, name)]
        if self.produce:
            flags.append("--produce " + ",".join(self.produce))
        return " ".join(["bench train grip", *flags])


def training_refs(cfg: GripTrainConfig, root: Path | None = None):
    types = [catalog().get(t).name for t in cfg.produce] or list(catalog().names())
    seeds = range(TRAINING_SEED_BASE, TRAINING_SEED_BASE + cfg.seeds_per_type)
    return [generated_ref(t, s, root) for t in types for s in seeds]


def _env(instances: list[InstanceRef], root: Path | None) -> GripTrainEnv:
    import torch  # deferred: a worker process's own torch, single-threaded like the learner's

    torch.set_num_threads(1)
    return GripTrainEnv(instances, root)


class _Progress:
    """SB3 callback (built by `callback`): a progress bar, every episode's end, the losses."""

    def __init__(self, total: int, show: bool) -> None:
        self.bar = tqdm(total=total, desc="grip training", unit="step", disable=not show)
        self.episodes: list[dict[str, Any]] = []
        self.losses: list[float] = []
        self.t0 = time.perf_counter()


def callback(progress: _Progress):
    from stable_baselines3.common.callbacks import BaseCallback

    class Callback(BaseCallback):
        def _on_rollout_start(self) -> None:
            loss = self.model.logger.name_to_value.get("train/loss")
            if loss is not None:
                progress.losses.append(float(loss))

        def _on_step(self) -> bool:
            progress.bar.update(self.training_env.num_envs)
            for done, info in zip(self.locals["dones"], self.locals["infos"]):
                if done:
                    progress.episodes.append({
                        "step": int(self.num_timesteps), "return": float(info["episode"]["r"]),
                        "outcome": info["outcome"], "instance": info["instance"],
                        "peak_over_crush": float(info["peak_over_crush"]),
                        "wall_s": time.perf_counter() - progress.t0})
            recent = progress.episodes[-CURVE_WINDOW:]
            if recent and self.n_calls % 50 == 0:
                progress.bar.set_postfix(success=f"{_share(recent, 'success'):.2f}",
                                         crush=f"{_share(recent, 'crush'):.2f}")
            return True

    return Callback()


def _share(episodes: list[dict[str, Any]], outcome: str) -> float:
    return sum(e["outcome"] == outcome for e in episodes) / max(len(episodes), 1)


def curve(episodes: list[dict[str, Any]]) -> dict[str, list[float]]:
    """The learning curve: per window of ``CURVE_WINDOW`` episodes, the step it ended at, the
    shares of success, slip and crush and the mean return."""
    out: dict[str, list[float]] = {"step": [], "success": [], "slip": [], "crush": [],
                                   "return": []}
    for k in range(0, len(episodes) - CURVE_WINDOW + 1, CURVE_WINDOW // 2):
        window = episodes[k:k + CURVE_WINDOW]
        out["step"].append(window[-1]["step"])
        for name in ("success", "slip", "crush"):
            out[name].append(_share(window, name))
        out["return"].append(float(np.mean([e["return"] for e in window])))
    return out


def plot_curve(points: dict[str, list[float]], path: Path, title: str) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    for name, colour in (("success", "tab:green"), ("slip", "tab:orange"),
                         ("crush", "tab:red")):
        top.plot(points["step"], points[name], label=name, color=colour)
    top.set_ylabel(f"share of the last {CURVE_WINDOW} episodes")
    top.set_ylim(-0.02, 1.02)
    top.legend(loc="center right")
    top.set_title(title, fontsize=10, wrap=True)  # a long --produce list wraps at its spaces
    bottom.plot(points["step"], points["return"], color="tab:blue")
    bottom.set_ylabel("mean episode return")
    bottom.set_xlabel("training steps (decisions of 50 ms, all environments)")
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _metrics(track: _Progress, cfg: GripTrainConfig, prepare_s: float, train_s: float,
             wall_s: float) -> dict[str, Any]:
    """What the checkpoint records of its training: the last episodes' outcomes and return,
    the losses, and the times."""
    episodes = track.episodes
    last = episodes[-CURVE_WINDOW:]
    half = [e for e in episodes if e["step"] >= cfg.steps // 2]
    steady = ((half[-1]["step"] - half[0]["step"]) / (half[-1]["wall_s"] - half[0]["wall_s"])
              if len(half) > 1 and half[-1]["wall_s"] > half[0]["wall_s"] else None)
    return {
        "episodes": len(episodes),
        "last_episodes": len(last),
        "last_success": _share(last, "success"), "last_slip": _share(last, "slip"),
        "last_crush": _share(last, "crush"),
        "last_return": float(np.mean([e["return"] for e in last])) if last else None,
        "final_loss": track.losses[-1] if track.losses else None,
        "losses_finite": bool(all(math.isfinite(x) for x in track.losses)),
        "updates": len(track.losses),
        "prepare_s": prepare_s, "train_s": train_s,
        "steps_per_s": cfg.steps / train_s, "steady_steps_per_s": steady, "wall_s": wall_s,
    }


def train(cfg: GripTrainConfig, out: Path | None = None, curve_png: Path | None = None,
          root: Path | None = None, progress: bool = True) -> dict[str, Any]:
    """Prepare the training instances, train, write the checkpoint (and the curve's PNG);
    returns the checkpoint's payload with its path."""
    sb = sb3()
    import gymnasium
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import SubprocVecEnv, VecMonitor

    t_start = time.perf_counter()
    refs = training_refs(cfg, root)
    instances = training_instances(refs)  # refuses a suite's seed before any work
    ensure(refs, root, workers=cfg.workers, progress=progress)
    prepare_s = time.perf_counter() - t_start
    torch.set_num_threads(1)
    set_random_seed(cfg.seed)
    fns = [functools.partial(_env, instances, root) for _ in range(cfg.workers)]
    # worker processes even for one: making a scene in this process would draw from the
    # learner's torch generator (perception builds the learned volume models once)
    vec = VecMonitor(SubprocVecEnv(fns))
    model = PPO("MlpPolicy", vec, learning_rate=cfg.lr, n_steps=max(cfg.rollout // cfg.workers, 2),
                batch_size=cfg.batch_size, n_epochs=cfg.epochs, gamma=cfg.gamma,
                gae_lambda=cfg.gae_lambda, ent_coef=cfg.ent_coef, seed=cfg.seed, device="cpu",
                policy_kwargs=policy_kwargs(list(cfg.net), cfg.log_std_init), verbose=0)
    track = _Progress(cfg.steps, progress)
    t0 = time.perf_counter()
    try:
        model.learn(cfg.steps, callback=callback(track))
    finally:
        track.bar.close()
        vec.close()
    train_s = time.perf_counter() - t0
    loss = model.logger.name_to_value.get("train/loss")
    if loss is not None:
        track.losses.append(float(loss))
    payload = {
        "command": cfg.command(), "config": asdict(cfg), "steps": int(model.num_timesteps),
        "instances": {"types": sorted({r.produce for r in refs}),
                      "seeds": sorted({r.seed for r in refs}), "count": len(refs)},
        "versions": {**versions(), "torch": str(torch.__version__),
                     "stable_baselines3": sb.__version__,
                     "gymnasium": gymnasium.__version__},
        "metrics": _metrics(track, cfg, prepare_s, train_s, time.perf_counter() - t_start),
        "losses": track.losses,
        "curve": curve(track.episodes),
    }
    path = save_checkpoint(PACKAGED if out is None else Path(out), model.policy, list(cfg.net),
                           cfg.log_std_init, payload)
    if curve_png is not None:
        m = payload["metrics"]
        plot_curve(payload["curve"], curve_png,
                   f"{cfg.command().replace(',', ', ')}: {m['episodes']} episodes, "
                   f"{len(refs)} training instances, {m['train_s'] / 60:.0f} min")
    return {**payload, "path": path, "curve_png": curve_png}


def train_grip_command(cfg: GripTrainConfig, out: Path | None = None,
                       curve_png: Path | None = None, progress: bool = True) -> str:
    """`bench train grip`: train, and the report as text."""
    result = train(cfg, out, curve_png, progress=progress)
    m = result["metrics"]
    lines = [
        f"checkpoint: {result['path']} ({result['steps']} steps, {m['episodes']} episodes on "
        f"{result['instances']['count']} training instances of "
        f"{len(result['instances']['types'])} types, seeds "
        f"{result['instances']['seeds'][0]}..{result['instances']['seeds'][-1]})",
        f"last {m['last_episodes']} training episodes: success {m['last_success']:.3f}, slip "
        f"{m['last_slip']:.3f}, crush {m['last_crush']:.3f}, return "
        f"{m['last_return'] if m['last_return'] is None else round(m['last_return'], 3)}",
        f"time: instances {m['prepare_s']:.0f} s, training {m['train_s']:.0f} s "
        f"({m['steps_per_s']:.0f} steps/s"
        + (f", {m['steady_steps_per_s']:.0f} in its second half" if m["steady_steps_per_s"]
           else "") + f", {cfg.workers} worker(s)), {m['wall_s']:.0f} s in all",
    ]
    if result["curve_png"] is not None:
        lines.append(f"learning curve: {result['curve_png']}")
    return "\n".join(lines)
