"""Benchmark suites: TOML files in ``dfgrasp/bench/suites/`` over defaults defined here.

A suite names the produce and instances per type (or named instances, or a manifest of scans),
models, methods, force laws, the calibration split, the per-category hit-rate tolerances, the
episode phases and how long and how often to try an LLM (``[llm]``: timeout, attempts, circuit
breaker). Unknown keys are errors.
"""

from __future__ import annotations

import dataclasses
import re
import typing
from collections.abc import Callable
from dataclasses import field
from pathlib import Path
from typing import Annotated, Literal

from pydantic import AfterValidator, Field

from dfgrasp.bench.run_folder import read_run_json
from dfgrasp.config import build, check_known, known, load_toml, override, settings
from dfgrasp.errors import ConfigError, UnknownNameError
from dfgrasp.methods import METHODS, MethodSettings
from dfgrasp.paths import suites_dir
from dfgrasp.perception.detection import DETECTORS
from dfgrasp.perception.grasp import GRASP_PLANNERS
from dfgrasp.perception.volume import ESTIMATORS
from dfgrasp.produce.catalog import CATEGORIES, catalog
from dfgrasp.produce.generate import TRAINING_SEED_BASE
from dfgrasp.reasoning.force_laws import FORCE_LAWS
from dfgrasp.reasoning.models import ClientSettings
from dfgrasp.reasoning.models.registry import spec_for, vision_models
from dfgrasp.sim import deformable
from dfgrasp.sim.camera import ImageHeight, ImageWidth
from dfgrasp.sim.scene import SCENES
from dfgrasp.types import ExecutionConfig


@settings
class Tolerance:
    """The paper's asymmetric hit-rate interval [(1 - lower) F_ref, (1 + upper) F_ref] (eq. 7):
    shares of F_min."""

    lower: Annotated[float, Field(ge=0, le=1)]
    upper: Annotated[float, Field(ge=0)]


Executor = Literal["process", "ray"]
EXECUTORS = typing.get_args(Executor)


@settings
class ExecutorSettings:
    """Where the episodes run: ``process`` (worker processes of this machine) or ``ray`` (a
    local Ray started for the run, or the cluster at ``address``). The rows are the same."""

    kind: Executor = "process"
    address: str = ""  # Ray only: HOST:PORT of a running cluster; empty starts a local Ray

    def __post_init__(self) -> None:
        if self.address and self.kind != "ray":
            raise ValueError(f"a Ray address ({self.address}) needs the ray executor "
                             f"(--executor ray, or kind = \"ray\" in a suite's [executor]), "
                             f"not {self.kind!r}")



@settings
class PerceptionSettings:
    detector: Annotated[str, known(DETECTORS.canonical)] = "segmentation"
    grasp_planner: Annotated[str, known(GRASP_PLANNERS.canonical)] = "geometric"
    noise: bool = True  # RealSense-like depth noise
    width: ImageWidth = 640  # at most the scenes' offscreen buffer, 1280 x 960
    height: ImageHeight = 480


# The paper does not publish its tolerances. Below F_ref a grasp slips, so the lower side is
# tight everywhere; the upper side is as wide as the category's crush margin allows.
DEFAULT_TOLERANCES = {
    "berries": Tolerance(0.1, 0.5),
    "round-fruits": Tolerance(0.1, 1.0),
    "elongated-fruits": Tolerance(0.1, 1.0),
    "elliptical-fruits": Tolerance(0.1, 1.0),
    "hollow-produce": Tolerance(0.1, 1.0),
    "leafy-vegetables": Tolerance(0.1, 1.0),
    "part-of-produce": Tolerance(0.1, 0.5),
    "mushroom-family": Tolerance(0.1, 0.5),
}

SUITE_NAME = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9._-]*")
# keys whose empty list would silently mean "all" (or nothing): a suite file must leave them out
NONEMPTY_KEYS = ("produce", "models", "methods")

# every method that runs with the offline models; the vision methods (vlm, paper-vlm) need a
# model that takes images, so a suite names them
ALL_METHODS = ("paper", "reasoning-only", "deligrasp", "learned", "fixed-force", "oracle")


def _suite_name(name: str) -> str:
    if not SUITE_NAME.fullmatch(name):
        raise ValueError(f"suite name {name!r} names the run folder: use letters, digits, '.', "
                         "'_' and '-' (not starting with '.')")
    return name


def _category(name: str) -> str:
    if name not in CATEGORIES:
        raise UnknownNameError(f"unknown category {name!r}; known: {', '.join(CATEGORIES)}")
    return name


def _tolerance_categories(tolerances: dict[str, Tolerance]) -> dict[str, Tolerance]:
    for name in tolerances:
        check_known(_category, name)
    return tolerances


def _estimator(method_settings: MethodSettings) -> MethodSettings:
    check_known(ESTIMATORS.canonical, method_settings.estimator)
    return method_settings


def names(canonical: Callable[[str], str]) -> object:
    """A tuple of names ``canonical`` knows, each named once (aliases count as their name)."""

    def once(given: tuple[str, ...]) -> tuple[str, ...]:
        spelled = [canonical(n) for n in given]
        repeated = sorted({n for n in spelled if spelled.count(n) > 1})
        if repeated:
            raise ValueError(f"names {', '.join(repeated)} more than once; name each once")
        return given

    return Annotated[tuple[Annotated[str, known(canonical)], ...], AfterValidator(once)]


ProduceNames = names(lambda n: catalog().canonical(n))
CategoryNames = names(_category)
InstanceNames = names(str)
ModelNames = names(lambda m: spec_for(m)[1])
MethodNames = names(METHODS.canonical)
ForceLawNames = names(FORCE_LAWS.canonical)


@settings
class Suite:
    name: Annotated[str, AfterValidator(_suite_name)] = "default"
    description: str = ""
    produce: ProduceNames = ()  # empty: every type (of `categories`)
    categories: CategoryNames = ()
    # per type, instance seeds 0 .. instances - 1; the seeds from TRAINING_SEED_BASE on are
    # the learned stages' training data, never scored
    instances: Annotated[int, Field(ge=1, le=TRAINING_SEED_BASE)] = 3
    # these instances (generated or imported, by name) instead of produce x instances
    instance_names: InstanceNames = ()
    # a scans manifest (CSV: file, type, mass_g, name, as `bench assets import --manifest`
    # reads): its rows are the instances, imported into the store on first use and reused
    # after; a relative path is the checkout's (`paths.scans_manifest`). instance_names then
    # picks rows by name.
    scans: str = ""
    models: ModelNames = ("table",)
    methods: MethodNames = ALL_METHODS
    force_laws: ForceLawNames = ()  # empty: each method's own law
    # episodes per (instance, model, method, law), each with its own seed
    repeats: Annotated[int, Field(ge=1)] = 1
    seed: Annotated[int, Field(ge=0)] = 0
    scene: Annotated[str, known(SCENES.canonical)] = "tabletop"
    deformable: bool = False
    # share of each type's instances that fits calibration
    calibration_fraction: Annotated[float, Field(ge=0, lt=1)] = 1 / 3
    execution: ExecutionConfig = field(default_factory=ExecutionConfig)
    # wall-clock limit of one episode's execution (its policy and the simulation; the LLM
    # calls before it have the [llm] timeouts): a policy that never returns ends as an error row
    episode_limit_s: Annotated[float, Field(gt=0)] = 300.0
    perception: PerceptionSettings = field(default_factory=PerceptionSettings)
    executor: ExecutorSettings = field(default_factory=ExecutorSettings)
    method_settings: Annotated[MethodSettings, AfterValidator(_estimator)] = field(
        default_factory=MethodSettings)
    llm: ClientSettings = field(default_factory=ClientSettings)
    tolerances: Annotated[dict[str, Tolerance], AfterValidator(_tolerance_categories)] = field(
        default_factory=lambda: dict(DEFAULT_TOLERANCES))

    def __post_init__(self) -> None:
        if self.produce and self.categories:
            raise ValueError("produce and categories both select the types; give one (produce "
                             "lists types, categories takes every type of each)")
        if self.scans and (self.produce or self.categories):
            raise ValueError(f"scans = {self.scans!r} selects the instances (the manifest's "
                             "rows): drop produce and categories (instance_names picks rows)")
        soft = ", ".join(n for n in catalog() if deformable.supports(n))
        rigid = [n for n in self.produce if not deformable.supports(n)] if self.deformable else []
        if rigid:
            has = "has" if len(rigid) == 1 else "have"
            raise ValueError(f"deformable = true: {', '.join(rigid)} {has} no deformable variant; "
                             f"those that do: {soft}")
        if self.deformable and not self.produce_types():
            raise ValueError(f"none of the suite's produce has a deformable variant; those that "
                             f"do: {soft}")
        if not self.models and any(METHODS.get(m).uses_model for m in self.methods):
            raise ValueError("the suite's LLM methods need at least one model")
        seeing = [m for m in self.methods if METHODS.get(m).sees]
        blind = [m for m in self.models if not spec_for(m)[0].vision]
        if seeing and blind:
            raise ValueError(
                f"{', '.join(seeing)} {'shows' if len(seeing) == 1 else 'show'} the model the "
                f"camera's image of the item, and "
                f"{', '.join(blind)} {'takes' if len(blind) == 1 else 'take'} no images; "
                f"models that do: {', '.join(vision_models())}")

    def produce_types(self) -> list[str]:
        """The suite's types; a deformable suite keeps those with a soft-body variant."""
        if self.produce:
            types = list(self.produce)
        else:
            types = [n for n in catalog() if not self.categories
                     or catalog().get(n).category in self.categories]
        return [t for t in types if deformable.supports(t)] if self.deformable else types

    def tolerance(self, category: str) -> Tolerance:
        return self.tolerances[category]

    def llm_models(self) -> list[str]:
        """The models the suite's episodes ask (none when no method asks an LLM)."""
        if not any(METHODS.get(m).uses_model for m in self.methods):
            return []
        return list(self.models)

    def replace(self, **changes: object) -> Suite:
        return override(self, f"suite {self.name}", **changes)


def suite_names() -> list[str]:
    return sorted(p.stem for p in suites_dir().glob("*.toml"))


def load_suite(name_or_path: str) -> Suite:
    """A suite by name (``dfgrasp/bench/suites/<name>.toml``) or by path to a TOML file."""
    path = Path(name_or_path)
    if path.suffix != ".toml":
        path = suites_dir() / f"{name_or_path}.toml"
        if not path.exists():
            raise UnknownNameError(
                f"unknown suite {name_or_path!r}; known: {', '.join(suite_names())}"
            )
    data = load_toml(path)
    empty = [k for k in NONEMPTY_KEYS if data.get(k) == []]
    if empty:
        raise ConfigError(f"{path}: {', '.join(empty)} = [] names nothing; list at least one "
                          "name, or leave the key out for the default")
    data.setdefault("name", path.stem)
    return suite_from_dict(data, where=str(path))


def suite_from_dict(data: dict, where: str) -> Suite:
    """A suite from a TOML table; tolerances a file leaves out keep their defaults, so the
    suite (and the run.json it is saved in) always holds every category's tolerance."""
    suite = build(Suite, data, where=where)
    tolerances = {**DEFAULT_TOLERANCES, **suite.tolerances}
    return dataclasses.replace(suite, tolerances=tolerances)


def suite_of_run(run_dir: Path) -> Suite:
    """The suite a run was started with, from its ``run.json``."""
    return suite_from_dict(read_run_json(run_dir)["suite"], where=f"{run_dir}/run.json")
