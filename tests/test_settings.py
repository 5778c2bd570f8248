"""One validation layer (dfgrasp.config.settings): the Python API refuses what a suite file does."""

from __future__ import annotations

import dataclasses

import pytest

from dfgrasp.bench.suite import ExecutorSettings, PerceptionSettings, Suite, Tolerance, load_suite
from dfgrasp.config import build
from dfgrasp.errors import ConfigError, UnknownNameError
from dfgrasp.learned.grasp_data import GraspDatasetSpec
from dfgrasp.methods import MethodSettings
from dfgrasp.reasoning.models import ClientSettings
from dfgrasp.types import ExecutionConfig


@pytest.mark.parametrize(("make", "message"), [
    (lambda: ExecutionConfig(timestep_s=0), "ExecutionConfig: timestep_s = 0: must be > 0"),
    (lambda: ExecutionConfig(slip_tolerance_m=-1), "slip_tolerance_m = -1: must be > 0"),
    (lambda: ExecutionConfig(close_force_fraction=1.5),
     "close_force_fraction = 1.5: must be > 0 and <= 1"),
    (lambda: ExecutionConfig(shake_cycles=2.5), "shake_cycles = 2.5: must be an integer >= 0"),
    (lambda: ExecutionConfig(release=1), "release = 1: must be true or false"),
    (lambda: ExecutionConfig(timestep_s=float("nan")), "timestep_s = nan: must be a finite number"),
    (lambda: dataclasses.replace(ExecutionConfig(), hold_s=-1), "hold_s = -1: must be >= 0"),
    (lambda: ExecutionConfig(lift=0.1),
     "lift = 0.1: unknown key; valid keys: approach_clearance_m"),
    (lambda: ClientSettings(timeout_s=0), "ClientSettings: timeout_s = 0: must be > 0"),
    (lambda: Tolerance(0.1, -1), "Tolerance: upper = -1: must be >= 0"),
    (lambda: Suite(calibration_fraction=1.0), "calibration_fraction = 1.0: must be >= 0 and < 1"),
    (lambda: Suite(repeats=0), "Suite: repeats = 0: must be >= 1"),
    (lambda: Suite(produce=("apple",), categories=("berries",)),
     "produce and categories both select the types; give one"),
    (lambda: Suite(instances=1001), "Suite: instances = 1001: must be >= 1 and <= 1000"),
    (lambda: GraspDatasetSpec(types=("apple",), seeds=(1000,), candidates=0),
     "GraspDatasetSpec: candidates = 0: must be >= 1"),
    (lambda: ExecutorSettings("process", "h:1"), "a Ray address (h:1) needs the ray executor"),
    (lambda: PerceptionSettings(width=2000),
     "PerceptionSettings: width = 2000: must be >= 1 and <= 1280"),
    (lambda: PerceptionSettings(height=0), "height = 0: must be >= 1 and <= 960"),
    (lambda: MethodSettings(image_px=5), "MethodSettings: image_px = 5: must be >= 64 and <= 2048"),
    (lambda: MethodSettings(samples=0), "samples = 0: must be >= 1 and <= 64"),
    (lambda: MethodSettings(temperature=-1.0), "temperature = -1.0: must be >= 0 and <= 2"),
    (lambda: MethodSettings(fixed_force_n=-5.0), "fixed_force_n = -5.0: must be > 0"),
    (lambda: MethodSettings(deligrasp_max_factor=0.5), "deligrasp_max_factor = 0.5: must be >= 1"),
])
def test_a_setting_made_in_python_is_refused_like_one_from_a_file(make, message):
    with pytest.raises(ConfigError) as exc:
        make()
    assert message in str(exc.value)


def test_unknown_names_are_unknown_name_errors_listing_the_known_ones():
    with pytest.raises(UnknownNameError, match="kind = \"rya\": unknown name; known: process, ray"):
        ExecutorSettings("rya")
    with pytest.raises(UnknownNameError, match="detector = \"eyes\": unknown detector 'eyes'"):
        PerceptionSettings(detector="eyes")


def test_several_problems_give_one_line_each():
    with pytest.raises(ConfigError) as exc:
        build(Suite, {"instances": 0, "seed": -1, "execution": {"lift_m": -0.5}}, "my.toml")
    assert str(exc.value).splitlines() == [
        "my.toml: instances = 0: must be >= 1 and <= 1000",
        "my.toml: seed = -1: must be >= 0",
        "my.toml: [execution] lift_m = -0.5: must be >= 0",
    ]


def test_every_shipped_suite_and_the_defaults_are_valid_and_round_trip():
    for name in ("default", "smoke", "deformable", "clutter", "fusion"):
        suite = load_suite(name)
        assert build(Suite, dataclasses.asdict(suite), "run.json") == suite
    assert ExecutionConfig().timestep_s == 0.002  # the defaults pass their own ranges
