"""What a large study costs: episodes, CPU time, workers for a one-hour run, LLM calls and cost.

The per-episode figures are read from a finished rigid run (``--run``, any `bench run` of the
LLM methods: its rows' timings, its calls' prompts and replies); the deformable episode time
is ``--deformable-episode-s`` (docs/damage_model.md: `benchmarks/deformable_speed.py --parts
speed` measured 16.7 s at resolution 5). Tokens are counted as characters / 4 (English text
in the GPT and Claude tokenisers is close to 4 characters a token); a real model writes
longer replies than the offline table model's JSON, so output tokens per call are
``--reply-tokens`` (the measured table replies are printed as the floor).

    python benchmarks/study_estimate.py --run runs/<smoke run> [--models 10] [--types 26]
        [--instances 20] [--laws paper,coulomb,deligrasp] [--hours 1]
"""

from __future__ import annotations

import argparse
import math
import statistics
from collections import defaultdict
from pathlib import Path
from types import SimpleNamespace

CHARS_PER_TOKEN = 4


def _per_run(run_dir: Path) -> SimpleNamespace:
    from dfgrasp.bench.results import read_calls, read_rows

    rows = read_rows(run_dir)
    calls = read_calls(run_dir)
    per_instance = {r.instance: r.timings_s for r in rows}
    episode_s = statistics.mean(r.timings_s.get("plan_s", 0.0) + r.timings_s.get(
        "execute_s", 0.0) for r in rows)
    setup_s = statistics.mean(t.get("setup_s", 0.0) + t.get("perceive_s", 0.0)
                              for t in per_instance.values())
    by_method: dict[str, list[int]] = defaultdict(list)
    for r in rows:
        by_method[r.method].append(r.llm_calls)
    prompt = [sum(len(m["content"]) for m in c["messages"]) for c in calls]
    reply = [len(c["raw_reply"]) for c in calls]
    return SimpleNamespace(
        episodes=len(rows), episode_s=episode_s, setup_s=setup_s,
        calls_per_episode={m: statistics.mean(v) for m, v in by_method.items()},
        input_tokens=statistics.mean(prompt) / CHARS_PER_TOKEN if prompt else 0.0,
        reply_tokens=statistics.mean(reply) / CHARS_PER_TOKEN if reply else 0.0)


def _specs(models: int, types: int, instances: int, laws: tuple[str, ...], deformable: bool):
    from dfgrasp.bench.runner import episode_specs
    from dfgrasp.bench.suite import ALL_METHODS, Suite
    from dfgrasp.produce.catalog import catalog
    from dfgrasp.produce.elastic import deformable_types
    from dfgrasp.reasoning.models.registry import known_names

    names = [n.replace("<model-id>", "study") for n in known_names()][:models]
    produce = list(catalog())[:types]
    if deformable:  # the deformable half: the types that have a flex variant
        produce = [t for t in produce if t in deformable_types()]
    suite = Suite(produce=tuple(produce), instances=instances,
                  models=tuple(names), methods=ALL_METHODS, force_laws=laws,
                  deformable=deformable)
    fake = [SimpleNamespace(name=f"{t}-{k:03d}") for t in suite.produce_types()
            for k in range(instances)]
    return episode_specs(suite, fake), len(fake), names


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--run", type=Path, required=True, help="a finished rigid run folder")
    ap.add_argument("--models", type=int, default=10)
    ap.add_argument("--types", type=int, default=26)
    ap.add_argument("--instances", type=int, default=20)
    ap.add_argument("--laws", default="paper,coulomb,deligrasp")
    ap.add_argument("--hours", type=float, default=1.0, help="wall time the study should take")
    ap.add_argument("--deformable-episode-s", type=float, default=16.7)
    ap.add_argument("--reply-tokens", type=float, default=300.0, help="output tokens per call")
    ap.add_argument("--latency-s", type=float, default=3.0, help="seconds per LLM request")
    ap.add_argument("--concurrency", type=int, default=4, help="requests in flight per model")
    args = ap.parse_args()

    from dfgrasp.methods import METHODS
    from dfgrasp.reasoning.models.registry import spec_for

    m = _per_run(args.run)
    print(f"measured in {args.run} ({m.episodes} episodes): {m.episode_s:.3f} s an episode "
          f"(plan + execute), {m.setup_s:.2f} s an instance (scene, observation, perception); "
          f"{m.input_tokens:.0f} prompt tokens a call, replies {m.reply_tokens:.0f} tokens "
          f"(table model; --reply-tokens {args.reply_tokens:g} used below)")
    print("LLM calls an episode: " + ", ".join(f"{k} {v:.1f}"
                                                for k, v in m.calls_per_episode.items()))
    laws = tuple(args.laws.split(","))
    total_cpu = 0.0
    llm_calls: dict[str, float] = defaultdict(float)
    llm_episodes: dict[str, int] = defaultdict(int)
    for deformable in (False, True):
        specs, tasks, names = _specs(args.models, args.types, args.instances, laws, deformable)
        per_episode = args.deformable_episode_s if deformable else m.episode_s
        cpu = len(specs) * per_episode + tasks * m.setup_s
        total_cpu += cpu
        for s in specs:
            if METHODS.get(s.method).uses_model:
                llm_calls[s.model] += m.calls_per_episode.get(s.method, 0.0)
                llm_episodes[s.model] += 1
        kind = "deformable" if deformable else "rigid"
        print(f"{kind}: {len(specs)} episodes over {tasks} instances, "
              f"{cpu / 3600:.1f} CPU-hours ({per_episode:g} s an episode)")
    workers = math.ceil(total_cpu / (args.hours * 3600))
    print(f"total {total_cpu / 3600:.1f} CPU-hours: {workers} worker CPUs for a "
          f"{args.hours:g} h run (one task per CPU, as `bench run --executor ray` schedules)")
    cost = 0.0
    for name, calls in llm_calls.items():
        spec = spec_for(name)[0]
        if spec.offline:
            continue
        usd = calls * (m.input_tokens * spec.price_input_usd_per_mtok
                       + args.reply_tokens * spec.price_output_usd_per_mtok) / 1e6
        hours = calls * args.latency_s / args.concurrency / 3600
        cost += usd
        per_1000 = usd / llm_episodes[name] * 1000
        print(f"  {name}: {calls:.0f} calls, ${usd:.2f} first run (about ${per_1000:.2f} per "
              f"1,000 LLM episodes), at least {hours:.2f} h at {args.concurrency} in flight x "
              f"{args.latency_s:g} s")
    print(f"LLM cost of the first run ${cost:.2f}; a rerun answered from the cache $0")


if __name__ == "__main__":
    main()
