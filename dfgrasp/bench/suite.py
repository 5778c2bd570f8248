"""Benchmark suites: TOML files in ``dfgrasp/bench/suites/`` over defaults defined here.

A suite names the produce, instances per type, models, methods, force laws, the calibration
split, the per-category hit-rate tolerances, the episode phases and how long and how often to
try an LLM (``[llm]``: timeout, attempts, circuit breaker). Unknown keys are errors.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from dfgrasp.config import build, load_toml
from dfgrasp.errors import ConfigError, UnknownNameError
from dfgrasp.methods import METHODS, MethodSettings
from dfgrasp.paths import suites_dir
from dfgrasp.produce.catalog import CATEGORIES, catalog
from dfgrasp.reasoning.force_laws import FORCE_LAWS
from dfgrasp.reasoning.models import ClientSettings
from dfgrasp.sim import deformable
from dfgrasp.sim.scene import SCENES
from dfgrasp.types import ExecutionConfig


@dataclass(frozen=True)
class Tolerance:
    """The paper's asymmetric hit-rate interval [(1 - lower) F_ref, (1 + upper) F_ref] (eq. 7)."""

    lower: float
    upper: float

    def validate(self, where: str) -> Tolerance:
        if not (0 <= self.lower <= 1 and 0 <= self.upper < math.inf):
            raise ConfigError(f"{where} must have 0 <= lower <= 1 and upper >= 0 (shares of "
                              f"F_min), got lower {self.lower}, upper {self.upper}")
        return self


EXECUTORS = ("process", "ray")


@dataclass(frozen=True)
class ExecutorSettings:
    """Where the episodes run: ``process`` (worker processes of this machine) or ``ray`` (a
    local Ray started for the run, or the cluster at ``address``). The rows are the same."""

    kind: str = "process"
    address: str = ""  # Ray only: HOST:PORT of a running cluster; empty starts a local Ray

    def validate(self) -> ExecutorSettings:
        if self.kind not in EXECUTORS:
            raise ConfigError(f"unknown executor {self.kind!r}; known: {', '.join(EXECUTORS)}")
        if self.address and self.kind != "ray":
            raise ConfigError(f"a Ray address ({self.address}) needs the ray executor, "
                              f"not {self.kind!r}")
        return self


@dataclass(frozen=True)
class PerceptionSettings:
    detector: str = "segmentation"
    grasp_planner: str = "geometric"  # perception.grasp.GRASP_PLANNERS
    noise: bool = True  # RealSense-like depth noise
    width: int = 640
    height: int = 480

    def validate(self) -> PerceptionSettings:
        from dfgrasp.perception.detection import DETECTORS
        from dfgrasp.perception.grasp import GRASP_PLANNERS

        DETECTORS.canonical(self.detector)
        GRASP_PLANNERS.canonical(self.grasp_planner)
        if self.width < 1 or self.height < 1:
            raise ConfigError(f"perception width and height must be at least 1 pixel, got "
                              f"{self.width} x {self.height}")
        return self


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

ALL_METHODS = ("paper", "reasoning-only", "deligrasp", "learned", "fixed-force", "oracle")


@dataclass(frozen=True)
class Suite:
    name: str = "default"
    description: str = ""
    produce: tuple[str, ...] = ()  # empty: every catalog type (or those of `categories`)
    categories: tuple[str, ...] = ()
    instances: int = 3  # per type, instance seeds 0 .. instances - 1
    # these instances (generated or imported, by name) instead of produce x instances
    instance_names: tuple[str, ...] = ()
    models: tuple[str, ...] = ("table",)
    methods: tuple[str, ...] = ALL_METHODS
    force_laws: tuple[str, ...] = ()  # empty: each method's own law
    repeats: int = 1  # episodes per (instance, model, method, law), each with its own seed
    seed: int = 0
    scene: str = "tabletop"
    deformable: bool = False
    calibration_fraction: float = 1 / 3  # share of each type's instances that fits calibration
    execution: ExecutionConfig = field(default_factory=ExecutionConfig)
    perception: PerceptionSettings = field(default_factory=PerceptionSettings)
    executor: ExecutorSettings = field(default_factory=ExecutorSettings)
    method_settings: MethodSettings = field(default_factory=MethodSettings)
    llm: ClientSettings = field(default_factory=ClientSettings)
    tolerances: dict[str, Tolerance] = field(default_factory=lambda: dict(DEFAULT_TOLERANCES))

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

    def validate(self) -> Suite:
        from dfgrasp.perception.volume import ESTIMATORS
        from dfgrasp.reasoning.models.registry import spec_for

        if not SUITE_NAME.fullmatch(self.name):
            raise ConfigError(f"suite name {self.name!r} names the run folder: use letters, "
                              "digits, '.', '_' and '-' (not starting with '.')")
        for cat in (*self.categories, *self.tolerances):
            if cat not in CATEGORIES:
                raise UnknownNameError(f"unknown category {cat!r}; known: {', '.join(CATEGORIES)}")
        for field_name, canonical in (("produce", catalog().canonical),
                                      ("categories", lambda c: c),
                                      ("models", lambda m: spec_for(m)[1]),
                                      ("methods", METHODS.canonical),
                                      ("force_laws", FORCE_LAWS.canonical)):
            names = [canonical(n) for n in getattr(self, field_name)]
            repeated = sorted({n for n in names if names.count(n) > 1})
            if repeated:
                raise ConfigError(f"{field_name} names {', '.join(repeated)} more than once; "
                                  "name each once")
        SCENES.canonical(self.scene)
        ESTIMATORS.canonical(self.method_settings.estimator)
        self.perception.validate()
        self.executor.validate()
        for cat, tol in self.tolerances.items():
            tol.validate(f"tolerances.{cat}")
        if self.instances < 1 or self.repeats < 1:
            raise ConfigError("instances and repeats must be at least 1")
        if self.seed < 0:
            raise ConfigError(f"seed must be 0 or more, got {self.seed}")
        if not 0 <= self.calibration_fraction < 1:
            raise ConfigError(f"calibration_fraction must be in [0, 1), got {self.calibration_fraction}")
        if self.deformable and not self.produce_types():
            raise ConfigError(
                "none of the suite's produce has a deformable variant; those that do: "
                + ", ".join(n for n in catalog() if deformable.supports(n))
            )
        if not self.models and any(METHODS.get(m).uses_model for m in self.methods):
            raise ConfigError("the suite's LLM methods need at least one model")
        self.llm.validate()
        return self

    def llm_models(self) -> list[str]:
        """The models the suite's episodes ask (none when no method asks an LLM)."""
        if not any(METHODS.get(m).uses_model for m in self.methods):
            return []
        return list(self.models)

    def replace(self, **changes: object) -> Suite:
        return dataclasses.replace(self, **changes).validate()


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
    return dataclasses.replace(suite, tolerances=tolerances).validate()


def suite_of_run(run_dir: Path) -> Suite:
    """The suite a run was started with, from its ``run.json``."""
    from dfgrasp.bench.results import read_run_json

    return suite_from_dict(read_run_json(run_dir)["suite"], where=f"{run_dir}/run.json")
