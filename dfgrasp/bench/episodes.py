"""One instance's episodes, wired stage by stage; this runs inside a worker process.

The scene is built, settled, observed and perceived once per instance; every (model, method,
force law) episode of that instance plans from the same observation and executes from the same
settled state. Any failure becomes a row with its reason: nothing here raises past the runner.
"""

from __future__ import annotations

import time
import traceback
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from dfgrasp.bench.ray_models import ServedClient
from dfgrasp.bench.suite import Suite
from dfgrasp.env import EpisodeSetup, GraspEnvironment, prepare_scene, run_policy
from dfgrasp.env.instances import flex_reference
from dfgrasp.errors import DfgraspError, NoGraspError, ReplyParseError
from dfgrasp.jobs.deadline import deadline
from dfgrasp.methods import METHODS, MethodContext
from dfgrasp.perception import PerceptionConfig, perceive
from dfgrasp.produce.store import load_instance
from dfgrasp.reasoning.models import serve_clients, shared_client
from dfgrasp.records import EpisodeResult, ExecutionTrace, Outcome
from dfgrasp.scoring.damage import limits_for
from dfgrasp.scoring.outcome import score_episode
from dfgrasp.types import EpisodeSpec, GraspPlan, Observation, ProduceInstance


@dataclass(frozen=True)
class InstanceTask:
    """One instance's pending episodes: a :class:`dfgrasp.jobs.executor.Task`.

    ``served``: model -> (name, Ray actor) of the models a Ray worker asks through the run's
    one client per model (``bench.ray_models``); empty elsewhere.
    """

    instance_dir: Path
    split: str
    specs: tuple[EpisodeSpec, ...]
    suite: Suite
    distractor_dirs: tuple[Path, ...] = ()
    record_dir: Path | None = None
    served: dict[str, tuple[str, Any]] = field(default_factory=dict)

    @property
    def folders(self) -> tuple[Path, ...]:
        return (self.instance_dir, *self.distractor_dirs)

    def at(self, folders: tuple[Path, ...]) -> InstanceTask:
        return replace(self, instance_dir=folders[0], distractor_dirs=folders[1:])

    def remaining(self, done: set[str]) -> InstanceTask:
        return replace(self, specs=tuple(s for s in self.specs if s.key not in done))

    def run(self) -> Iterator[EpisodeResult]:
        if self.served:
            serve_clients({model: ServedClient(name, actor)
                           for model, (name, actor) in self.served.items()})
        yield from iter_instance(self)


def episode_seed(suite_seed: int, instance: str, repeat: int) -> int:
    return int(np.random.default_rng([suite_seed, zlib.crc32(instance.encode()), repeat])
               .integers(2**31))


def _base_row(spec: EpisodeSpec, inst: ProduceInstance, split: str) -> dict:
    return dict(
        key=spec.key, instance=inst.name, produce=inst.produce, category=inst.category,
        source=inst.source,
        model=spec.model, method=spec.method, force_law=spec.force_law, seed=spec.seed,
        repeat=spec.repeat, split=split, deformable=spec.deformable,
        true_volume_m3=inst.volume_m3, true_mass_kg=inst.mass_kg,
        true_density_kg_m3=inst.density_kg_m3, true_friction=inst.friction,
        ref_force_n=inst.ref_force_n, crush_force_n=inst.crush_force_n,
    )


def _plan_fields(plan: GraspPlan) -> dict:
    out: dict = {"predicted_force_n": plan.force_n}
    est = plan.estimate
    if est is not None and plan.method != "oracle":
        samples = est.mass_samples_kg
        out.update(
            est_mass_kg=est.mass_kg, est_density_kg_m3=est.density_kg_m3,
            est_friction=est.friction, correction_factor=est.correction_factor,
            est_volume_m3=(est.volume_m3 * est.correction_factor
                           if est.volume_m3 is not None and est.correction_factor is not None
                           else None),
            est_mass_std_kg=float(np.std(samples, ddof=1)) if len(samples) > 1 else None,
            input_tokens=sum(c.input_tokens for c in est.calls),
            output_tokens=sum(c.output_tokens for c in est.calls),
            cost_usd=sum(c.cost_usd for c in est.calls),
            llm_calls=len(est.calls),
            calls=est.calls,
        )
    if plan.perception is not None:
        out["volumes"] = {v.estimator: v.volume_m3 for v in plan.perception.volumes}
    return out


def _trace_fields(trace: ExecutionTrace, executed_n: float) -> dict:
    out = dict(executed_force_n=executed_n, peak_force_n=trace.peak_force_n,
               slip_m=trace.slip_m, lift_height_m=trace.lift_height_m)
    if trace.deformation is not None:
        out.update(peak_indentation_m=trace.deformation.peak_indentation_m,
                   peak_strain=trace.deformation.peak_strain)
    return out


def run_episode(spec: EpisodeSpec, inst: ProduceInstance, split: str, env: GraspEnvironment,
                obs: Observation, perceive_once, suite: Suite, recorder=None) -> EpisodeResult:
    row = _base_row(spec, inst, split)
    timings: dict[str, float] = {}
    plan = trace = None
    try:
        method = METHODS.get(spec.method)
        ctx = MethodContext(
            model=spec.model, client=shared_client(spec.model, suite.llm) if method.uses_model
            else None,
            perceive=perceive_once, force_law=spec.force_law, settings=suite.method_settings,
            seed=spec.seed, truth=inst if method.needs_truth else None,
        )
        t0 = time.perf_counter()
        plan = method.run(obs, ctx)
        timings["plan_s"] = time.perf_counter() - t0
        row.update(_plan_fields(plan))
        env.aim(plan.pose)
        with deadline(suite.episode_limit_s, f"episode {spec.key}",
                      "raise the suite's episode_limit_s if its policy needs longer"):
            trace = run_policy(env, method.policy(plan, obs.gripper))
        timings["execute_s"] = trace.wall_s
        planned = plan.force_n
        if np.isfinite(planned):
            executed = min(planned, obs.gripper.max_force_n)
        else:  # a user policy plans no force: its rows carry the grip it ended with
            planned = executed = trace.final_force_n
            row["predicted_force_n"] = planned
        row.update(_trace_fields(trace, executed))
        limits = limits_for(inst) if env.setup.scene.flex is not None else None
        score = score_episode(trace, inst, planned, suite.execution.slip_tolerance_m, limits)
        row.update(outcome=score.outcome.value, reason=score.reason,
                   in_safe_window=score.in_safe_window,
                   crushed_by_force=score.crushed_by_force,
                   crushed_by_deformation=score.crushed_by_deformation)
        if limits is not None:
            row.update(indentation_limit_m=limits.indentation_m, strain_limit=limits.strain)
        if score.outcome is Outcome.ERROR:
            row["error"] = score.reason
    except NoGraspError as exc:
        row.update(outcome=Outcome.NO_GRASP.value, reason=str(exc))
    except ReplyParseError as exc:
        talk = "\n".join(f"[{m.role}] {m.content}"
                         + "".join(f" [image sha256 {i.sha256}]" for i in m.images)
                         for m in exc.messages)
        row.update(outcome=Outcome.ERROR.value, reason=f"unparseable reply: {exc}",
                   error=f"{exc}\n--- conversation ---\n{talk}\n--- raw reply ---\n{exc.raw_reply}")
    except DfgraspError as exc:
        row.update(outcome=Outcome.ERROR.value, reason=f"{type(exc).__name__}: {exc}",
                   error=str(exc))
    except Exception as exc:  # a bug must not take the run down; the row keeps the traceback
        row.update(outcome=Outcome.ERROR.value, reason=f"internal error: {type(exc).__name__}: "
                   f"{exc}", error=traceback.format_exc(limit=8))
    result = EpisodeResult(**row, timings_s=timings)
    if recorder is not None:
        recorder(spec, obs, plan, trace, result)
    return result


def iter_instance(task: InstanceTask) -> Iterator[EpisodeResult]:
    """Every pending episode of one instance, each row as soon as it is done."""
    suite = task.suite
    inst = load_instance(task.instance_dir)
    try:
        if suite.deformable:  # F_min of the flex that is simulated
            inst = flex_reference(inst)
        t0 = time.perf_counter()
        seed = episode_seed(suite.seed, inst.name, 0)
        rng = np.random.default_rng(seed)
        distractors = [load_instance(d) for d in task.distractor_dirs]
        p = suite.perception
        scene, start, obs = prepare_scene(inst, suite.scene, distractors, rng, suite.deformable,
                                          p.width, p.height, p.noise)
        setup_s = time.perf_counter() - t0
    except Exception as exc:  # the instance cannot be set up: every episode records why
        reason = f"scene setup failed: {type(exc).__name__}: {exc}"
        for spec in task.specs:
            yield error_row(spec, inst, task.split, reason, traceback.format_exc(limit=8))
        return

    cache: dict[str, object] = {}

    def perceive_once(observation: Observation):
        if "p" not in cache:
            t = time.perf_counter()
            cache["p"] = perceive(observation, detector=suite.perception.detector,
                                  config=PerceptionConfig(
                                      grasp_planner=suite.perception.grasp_planner))
            cache["t"] = time.perf_counter() - t
        return cache["p"]

    recorder = None
    if task.record_dir is not None:
        from dfgrasp.viz.recording import episode_recorder

        recorder = episode_recorder(task.record_dir, scene, inst)
    # One environment per scene, aimed at each plan's grasp; the perceived summary stays out
    # of its observations (a user policy is handed the perception itself).
    env = GraspEnvironment(EpisodeSetup(scene, start, None, obs.target_label, inst),
                           suite.execution, perceived=False)
    for spec in task.specs:
        result = run_episode(spec, inst, task.split, env, obs, perceive_once, suite, recorder)
        timings = {**result.timings_s, "setup_s": setup_s, "perceive_s": cache.get("t", 0.0)}
        yield replace(result, timings_s=timings)


def error_row(spec: EpisodeSpec, inst: ProduceInstance, split: str, reason: str,
              detail: str = "") -> EpisodeResult:
    return EpisodeResult(**_base_row(spec, inst, split), outcome=Outcome.ERROR.value,
                         reason=reason, error=detail or reason)
