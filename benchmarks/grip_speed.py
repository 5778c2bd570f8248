"""Speed of the learned grip controller: training steps per second on 1 and 2 workers, and the
packaged policy's inference time per decision and per control step of an episode.

Training: short `bench train grip` runs (``--steps`` each, checkpoints in a temporary folder)
on a few training instances, so that the figure is the steady state of PPO and the physics,
not the making of scenes (the full training makes 78 on each worker; its own figure is in its
checkpoint's metrics). Inference: the packaged policy's actor over one episode of each type
given, timed per call.

    python benchmarks/grip_speed.py [--workers 1,2] [--steps 6000] [--produce apple,lemon,lettuce]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from dfgrasp.env import make, run_policy
from dfgrasp.learned.grip.checkpoint import load_policy
from dfgrasp.learned.grip.controller import DECISION_STEPS, GripPolicy
from dfgrasp.learned.grip.method import actor
from dfgrasp.learned.grip.train import GripTrainConfig, train


def training_rate(workers: int, steps: int, produce: tuple[str, ...]) -> dict:
    cfg = GripTrainConfig(steps=steps, workers=workers, seeds_per_type=1, produce=produce)
    with tempfile.TemporaryDirectory() as tmp:
        m = train(cfg, Path(tmp) / "grip.pt", progress=False)["metrics"]
    return m


def inference(produce: tuple[str, ...]) -> tuple[float, float, int]:
    """Seconds per actor call and per control step (the actor every DECISION_STEPS), and
    the calls timed."""
    act = actor()
    timed: list[float] = []

    def timed_act(x):
        t0 = time.perf_counter()
        out = act(x)
        timed.append(time.perf_counter() - t0)
        return out

    steps = 0
    for name in produce:
        env = make(name, record=False)
        policy = GripPolicy(timed_act, env.setup.perception.box)
        run_policy(env, policy)
        steps += policy.calls
    return float(np.median(timed)), float(np.sum(timed)) / steps, len(timed)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--workers", default="1,2")
    ap.add_argument("--steps", type=int, default=6000)
    ap.add_argument("--produce", default="apple,lemon,lettuce")
    args = ap.parse_args()
    produce = tuple(args.produce.split(","))
    load = os.getloadavg()
    print(f"{os.cpu_count()} cores, load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} "
          "before this run")
    policy, payload = load_policy()
    print(f"packaged checkpoint: {payload['command']}, {payload['steps']} steps, "
          f"{payload['metrics']['train_s'] / 60:.1f} min training at "
          f"{payload['metrics']['steps_per_s']:.0f} steps/s on {payload['config']['workers']} "
          f"workers, {payload['metrics']['wall_s'] / 60:.1f} min in all")
    for workers in (int(w) for w in args.workers.split(",")):
        m = training_rate(workers, args.steps, produce)
        print(f"training, {workers} worker(s), {len(produce)} instances: "
              f"{m['steps_per_s']:.0f} steps/s over {args.steps} steps"
              + (f", {m['steady_steps_per_s']:.0f} in the second half"
                 if m["steady_steps_per_s"] else ""))
    call, per_step, n = inference(produce)
    print(f"inference: {call * 1e6:.0f} us per decision (median of {n}), "
          f"{per_step * 1e6:.0f} us per control step (a decision every {DECISION_STEPS})")


if __name__ == "__main__":
    main()
