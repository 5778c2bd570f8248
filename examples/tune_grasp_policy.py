"""Tune a two-parameter grip policy with the cross-entropy method, then benchmark it.

The policy guesses the item's weight from what perception saw (the perceived box volume at
water's density, times the share of its box an ellipsoid fills), grips with ``a`` times that
weight and, while holding, adds ``b`` times its first grip each time the pads feel slip
(at most every 0.1 s). The cross-entropy method samples (a, b), runs one episode per training
item through `dfgrasp.env`, keeps the best fifth by mean reward and refits a Gaussian. The
tuned parameters go to a JSON file; `make_policy` reads them from ``$DFGRASP_EXAMPLE_POLICY``
(or uses the defaults below), so the same file runs in the benchmark:

    python examples/tune_grasp_policy.py --produce apple,banana,strawberry --iterations 4
    # then it runs itself:
    # bench run --policy examples/tune_grasp_policy.py:make_policy --produce ... --instances 1
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

DEFAULT = {"a": 2.0, "b": 0.3}
ELLIPSOID_SHARE = np.pi / 6  # an ellipsoid fills this much of its bounding box
WATER_KG_M3 = 1000.0
G = 9.81


class WeightGuessPolicy:
    def __init__(self, volume_m3: float, a: float, b: float, max_force_n: float = 100.0):
        weight = WATER_KG_M3 * ELLIPSOID_SHARE * volume_m3 * G
        self.force = self.first = float(np.clip(a * weight, 0.05, max_force_n))
        self.step, self.max_force = b * self.first, max_force_n
        self.last = -np.inf

    def __call__(self, obs):
        from dfgrasp.env.policies import ADAPT_COOLDOWN_S, HOLDING_PHASES

        t = float(obs["time"][0])
        if (int(obs["phase"]) in HOLDING_PHASES and obs["slip_speed"][0] > 0.01
                and t - self.last >= ADAPT_COOLDOWN_S - 1e-6):
            self.force, self.last = min(self.force + self.step, self.max_force), t
        return np.array([self.force])


def _params() -> dict:
    path = os.environ.get("DFGRASP_EXAMPLE_POLICY")
    return json.loads(Path(path).read_text()) if path else DEFAULT


def make_policy(label, perception):
    """The factory `bench run --policy` calls once per episode."""
    p = _params()
    return WeightGuessPolicy(perception.box.volume_m3, p["a"], p["b"])


def mean_reward(envs, a: float, b: float) -> float:
    from dfgrasp.env import run_policy

    total = 0.0
    for env in envs:
        run_policy(env, WeightGuessPolicy(env.setup.perception.box.volume_m3, a, b))
        total += {"success": 1.0, "crush": -1.0}.get(env.score.outcome.value, 0.0)
    return total / len(envs)


def tune(envs, iterations: int, population: int, rng: np.random.Generator) -> dict:
    mean, std = np.array([DEFAULT["a"], DEFAULT["b"]]), np.array([1.0, 0.2])
    elite_n = max(1, population // 5)
    for it in range(iterations):
        samples = np.abs(rng.normal(mean, std, size=(population, 2)))
        scores = np.array([mean_reward(envs, a, b) for a, b in samples])
        elite = samples[np.argsort(-scores)[:elite_n]]
        mean, std = elite.mean(axis=0), elite.std(axis=0) + 0.05
        print(f"iteration {it + 1}: best reward {scores.max():.2f}, mean {scores.mean():.2f}, "
              f"a {mean[0]:.2f} b {mean[1]:.2f}")
    return {"a": float(mean[0]), "b": float(mean[1])}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--produce", default="apple,banana,strawberry,tomato")
    ap.add_argument("--iterations", type=int, default=4)
    ap.add_argument("--population", type=int, default=10)
    ap.add_argument("--instances", type=int, default=1, help="benchmark instances per type")
    ap.add_argument("--out", type=Path, default=Path("runs"))
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    from dfgrasp.env import make

    types = args.produce.split(",")
    # Train on instance 0 of each type; the benchmark below runs the suite's own placements.
    envs = [make(t, instance=0, seed=args.seed, record=False) for t in types]
    params = tune(envs, args.iterations, args.population, np.random.default_rng(args.seed))
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "tuned_policy.json"
    path.write_text(json.dumps(params, indent=1))
    print(f"tuned {params} -> {path}")
    bench = [sys.executable, "-m", "dfgrasp.cli", "run", "--suite", "smoke", "--policy",
             f"{Path(__file__).resolve()}:make_policy", "--produce", args.produce,
             "--instances", str(args.instances), "--workers", "1", "--out", str(args.out),
             "--no-progress"]
    print("$", " ".join(bench))
    return subprocess.call(bench, env={**os.environ, "DFGRASP_EXAMPLE_POLICY": str(path)})


if __name__ == "__main__":
    sys.exit(main())
