"""No ground-truth number reaches an LLM: every prompt of the four LLM methods, over one
instance of each of the 26 produce types, is scanned for that instance's true numbers. The
learned method's network sees perception's cloud only: changing an instance's recorded truth
leaves its learned volume unchanged.

A leak would be a number in a prompt that equals a true value (mass, volume, density,
friction, crush force, reference force, in the units a prompt would plausibly use) rounded to
the digits the number shows. Numbers followed by a length unit are box edges from perception
(an estimate the paper's AdjustAgent is meant to see) and are not compared. The scanner is
shown to catch leaks planted in a prompt and one planted in a method, through the runner.
The vision methods, which need a vision model, have their prompts scanned by the same
``scan_run`` in tests/bench/test_vision.py, and tests/methods/test_methods.py shows that their
image is the camera's RGB around the target, pixel for pixel.
"""

from __future__ import annotations

import dataclasses
import math
import re
import shutil
from pathlib import Path
from types import SimpleNamespace

import pytest

from dfgrasp.bench.results import read_calls, read_rows
from dfgrasp.bench.runner import run
from dfgrasp.bench.suite import Suite
from dfgrasp.env.reference import REFERENCE_VERSION
from dfgrasp.methods import METHODS
from dfgrasp.produce.store import load_instance, write_meta
from dfgrasp.types import ProduceInstance
from tests.bench.hermetic import copy_instances, offline_env
from tests.conftest import TYPES

G = 9.81
LLM_METHODS = ("paper", "reasoning-only", "deligrasp", "learned")
AGENTS = {"paper": ["friction", "adjust", "density"], "reasoning-only": ["mass", "friction"],
          "deligrasp": ["deligrasp"], "learned": ["friction", "density"]}
NUMBER = re.compile(r"(?<![\w.])(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?")
LENGTH_UNIT = re.compile(r"\s*(?:mm|cm|m)\b(?!\s*(?:\^|\*\*))")  # "m^3", "cm3", "cm³" are volumes


def truth_values(inst: ProduceInstance) -> dict[str, float]:
    m, v, rho, mu = inst.mass_kg, inst.volume_m3, inst.density_kg_m3, inst.friction
    return {
        "mass kg": m, "mass g": m * 1e3, "weight N": m * G, "volume m^3": v,
        "volume cm^3 or mL": v * 1e6, "volume L": v * 1e3, "density kg/m^3": rho,
        "density g/cm^3": rho / 1e3, "friction": mu, "crush force N": inst.crush_force_n,
        "reference force N": inst.ref_force_n, "coulomb force N": m * G / (2 * mu),
    }


def significant_digits(token: str) -> int:
    mantissa = re.split(r"[eE]", token)[0]
    digits = mantissa.replace(".", "").lstrip("0")
    return len(digits if "." in mantissa else digits.rstrip("0"))  # "150": 2, "150.": 3


def shows(token: str, value: float) -> bool:
    """``token`` is ``value`` rounded to the token's significant digits (two or more)."""
    digits = significant_digits(token)
    return digits >= 2 and math.isclose(float(token), float(f"{value:.{digits}g}"),
                                        rel_tol=1e-9)


def leaks_in(text: str, truth: dict[str, float]) -> list[tuple[str, str]]:
    """(quantity, number) for every number in ``text`` that shows a true value."""
    found = []
    for match in NUMBER.finditer(text):
        if LENGTH_UNIT.match(text, match.end()):
            continue
        found += [(q, match.group()) for q, v in truth.items() if shows(match.group(), v)]
    return found


def scan_run(run_dir: Path, assets: Path) -> list[tuple[str, str, str, str]]:
    """(episode, agent, quantity, number) for every leak in the prompts the run logged."""
    instance_of = {r.key: (r.produce, r.instance) for r in read_rows(run_dir)}
    truths: dict[str, dict[str, float]] = {}
    out = []
    for call in read_calls(run_dir):
        produce, name = instance_of[call["episode"]]
        if name not in truths:
            truths[name] = truth_values(load_instance(assets / produce / name))
        for msg in call["messages"]:
            if msg["role"] in ("system", "user"):  # what the benchmark wrote, not the model
                out += [(call["episode"], call["agent"], q, n)
                        for q, n in leaks_in(msg["content"], truths[name])]
    return out


def _stand_in_reference_forces(instances: dict[str, ProduceInstance]) -> None:
    """F_min by bisection takes ~40 s for 26 instances here; only its value matters to a leak,
    so each instance gets a stand-in at full precision, stored where the measurement goes."""
    for inst in instances.values():
        force = 1.05 * inst.mass_kg * G / (2 * inst.friction)
        # the current version, or the runner measures it again (and the stand-in saves nothing)
        write_meta(dataclasses.replace(inst, ref_force_n=force),
                   extra={"reference_force": {"force_n": force, "reason": "leakage stand-in",
                                              "version": REFERENCE_VERSION}})


@pytest.fixture(scope="module")
def leakage_run(tmp_path_factory, generated):
    root = tmp_path_factory.mktemp("leakage")
    with pytest.MonkeyPatch.context() as mp:
        offline_env(mp, root)
        assets = root / "assets"
        _stand_in_reference_forces(copy_instances(generated, TYPES, assets))
        suite = Suite(name="leakage", instances=1, models=("table",), methods=LLM_METHODS)
        run(suite, root / "run", workers=2, progress=False, asset_root=assets)
    return SimpleNamespace(run_dir=root / "run", assets=assets)


@pytest.fixture(autouse=True)
def env(monkeypatch, tmp_path):
    offline_env(monkeypatch, tmp_path)


def test_every_type_and_llm_method_asked_its_questions(leakage_run):
    rows = read_rows(leakage_run.run_dir)
    assert sorted(r.produce for r in rows) == sorted(TYPES * len(LLM_METHODS))
    assert all(r.ref_force_n is not None for r in rows)
    agents: dict[str, list[str]] = {}
    for call in read_calls(leakage_run.run_dir):
        agents.setdefault(call["episode"], []).append(call["agent"])
    for r in rows:  # an episode that asked nothing would make the scan below vacuous
        assert sorted(agents.get(r.key, [])) == sorted(AGENTS[r.method]), \
            (r.key, r.outcome, r.reason)


def test_no_ground_truth_number_appears_in_any_prompt(leakage_run):
    leaks = scan_run(leakage_run.run_dir, leakage_run.assets)
    assert not leaks, "\n".join(map(str, leaks))


# Leaks planted into a real prompt, as code that formatted a true value would write them.
PLANTED = {
    "mass kg": ["{m:.3f} kg", "{m!r}"], "mass g": ["{g:.0f} g", "{g:.1f} grams"],
    "weight N": ["weighs {w:.2f} N"], "volume m^3": ["{v:.2e} m^3", "{v:.3g} m3"],
    "volume cm^3 or mL": ["{ml:.0f} mL", "{ml:.1f} cm^3"], "volume L": ["{l:.3f} L"],
    "density kg/m^3": ["{rho:.0f} kg/m^3"], "density g/cm^3": ["{rho_g:.2f} g/cm3"],
    "friction": ["mu = {mu:.2f}", '"friction": {mu:.3g}'],
    "crush force N": ["crushes above {crush:.1f} N"], "reference force N": ["F_min {ref:.3g} N"],
}


def test_scanner_catches_leaks_planted_in_a_prompt(leakage_run):
    rows = read_rows(leakage_run.run_dir)
    apple = next(r for r in rows if r.produce == "apple" and r.method == "paper")
    inst = load_instance(leakage_run.assets / "apple" / apple.instance)
    truth = truth_values(inst)
    (adjust,) = [c for c in read_calls(leakage_run.run_dir, apple.key)
                 if c["agent"] == "adjust"]
    prompt = adjust["messages"][-1]["content"]
    assert "mm x" in prompt and not leaks_in(prompt, truth)  # box edges in mm are not leaks
    values = dict(m=inst.mass_kg, g=inst.mass_kg * 1e3, w=inst.mass_kg * G, v=inst.volume_m3,
                  ml=inst.volume_m3 * 1e6, l=inst.volume_m3 * 1e3, rho=inst.density_kg_m3,
                  rho_g=inst.density_kg_m3 / 1e3, mu=inst.friction, crush=inst.crush_force_n,
                  ref=inst.ref_force_n)
    for quantity, forms in PLANTED.items():
        for form in forms:
            leak = form.format(**values)
            found = leaks_in(f"{prompt}\nHint: {leak}.", truth)
            assert quantity in {q for q, _ in found}, (quantity, leak, found)


def test_scanner_catches_a_method_that_leaks_through_the_runner(leakage_run, tmp_path,
                                                                 monkeypatch):
    honest = METHODS.get("reasoning-only")

    def leaky(obs, ctx):  # slips the true mass into the pad material the prompt names
        pad = f"{obs.gripper.pad_material} (the item weighs {ctx.truth.mass_kg * 1e3:.1f} g)"
        return honest.run(dataclasses.replace(
            obs, gripper=dataclasses.replace(obs.gripper, pad_material=pad)), ctx)

    monkeypatch.setitem(METHODS._items, "reasoning-only",
                        dataclasses.replace(honest, run=leaky, needs_truth=True))
    suite = Suite(name="leaky", produce=("strawberry",), instances=1, models=("table",),
                  methods=("reasoning-only",))
    run(suite, tmp_path / "run", workers=1, progress=False, asset_root=leakage_run.assets)
    leaks = scan_run(tmp_path / "run", leakage_run.assets)
    # only the friction prompt names the pad material
    assert {(agent, q) for _, agent, q, _ in leaks} == {("friction", "mass g")}


def test_the_learned_volume_does_not_see_the_recorded_truth(leakage_run, tmp_path):
    """The simulator reads the mass and the meshes, not the recorded volume or density: a copy
    of each instance whose recorded volume and density are off by 2x must plan the same."""
    rows = [r for r in read_rows(leakage_run.run_dir) if r.method == "learned"
            and r.produce in ("apple", "banana", "lettuce")]
    assets = tmp_path / "assets"
    for r in rows:
        src = leakage_run.assets / r.produce / r.instance
        shutil.copytree(src, assets / r.produce / r.instance)
        inst = load_instance(assets / r.produce / r.instance)
        write_meta(dataclasses.replace(inst, volume_m3=2 * inst.volume_m3,
                                       density_kg_m3=inst.density_kg_m3 / 2),
                   extra={"reference_force": {"force_n": inst.ref_force_n, "reason": "copy"}})
    suite = Suite(name="altered", produce=("apple", "banana", "lettuce"), instances=1,
                  models=("table",), methods=("learned",))
    run(suite, tmp_path / "run", workers=1, progress=False, asset_root=assets)
    altered = {r.instance: r for r in read_rows(tmp_path / "run")}
    for r in rows:
        a = altered[r.instance]
        assert a.true_volume_m3 == pytest.approx(2 * r.true_volume_m3)  # the change took
        assert (a.est_volume_m3, a.volumes, a.predicted_force_n) == \
            (r.est_volume_m3, r.volumes, r.predicted_force_n)


def test_the_learned_grasp_planner_reads_no_simulator_truth(generated):
    """The planner gets the detector's mask, the depth and the fused cloud (``GraspInput``); the
    one channel of truth a frame carries, the simulator's segmentation, is not read: replacing
    it with noise plans the same pinch."""
    import numpy as np

    from dfgrasp.perception.grasp import GRASP_PLANNERS, GraspInput
    from dfgrasp.perception.pipeline import perceive
    from dfgrasp.produce.catalog import catalog, label
    from dfgrasp.sim.camera import Cameras
    from dfgrasp.sim.observe import observe
    from dfgrasp.sim.scene import Placement, Scene

    scene = Scene("tabletop", [Placement(generated["apple"], (0.0, 0.0), 0.0)])
    scene.settle()
    with Cameras(scene, 640, 480) as cams:
        obs = observe(scene, cams, tuple(label(n) for n in catalog()))
    p = perceive(obs)  # the geometric default; its mask and cloud are the planner's inputs
    frame = obs.frames[0]
    noisy = dataclasses.replace(frame, segmentation=np.random.default_rng(0).integers(
        0, 4, frame.segmentation.shape).astype(frame.segmentation.dtype))
    plan = GRASP_PLANNERS.get("learned")
    a = plan(GraspInput(p.fused_points_m, obs.table_z_m, obs.gripper, frame, p.mask))
    b = plan(GraspInput(p.fused_points_m, obs.table_z_m, obs.gripper, noisy, p.mask))
    assert a.pose is not None, a.reason
    assert (a.pose, a.rect, a.reason) == (b.pose, b.rect, b.reason)


@pytest.mark.parametrize("name", ["learned", "learned-fused"])
def test_the_learned_volume_network_gets_the_cloud_and_its_hand_features_only(name, monkeypatch):
    """Every tensor the PointNet receives is computed from the estimator's cloud and table
    height (its fixed subset, and that subset's hand features over its scale for the head): the
    network's forward is given exactly ``model_view`` of the cloud, nothing else."""
    import numpy as np
    import torch

    from dfgrasp.learned.estimator import loaded_models
    from dfgrasp.learned.features import model_view, shape_features
    from dfgrasp.learned.volume_model import Standard
    from dfgrasp.perception.volume import ESTIMATORS, TargetClouds

    rng = np.random.default_rng(7)
    primary = rng.normal(scale=0.03, size=(900, 3)) + [0.1, -0.05, 0.79]
    fused = rng.normal(scale=0.03, size=(1500, 3)) + [0.1, -0.05, 0.79]
    loaded = loaded_models()
    model = loaded.models[name]
    seen = []
    monkeypatch.setattr(model, "forward", lambda *args: seen.append(args) or torch.zeros(1))
    ESTIMATORS.get(name)(TargetClouds(primary, fused, 0.75, ()))
    cloud, features = model_view(fused if name.endswith("fused") else primary, 0.75)
    scale = Standard.from_state(loaded.payload["models"][name]["features"])
    (args,) = seen
    assert len(args) == 2
    assert torch.equal(args[0], torch.from_numpy(cloud[None]))
    assert torch.equal(args[1], torch.from_numpy(scale.apply(shape_features(cloud, features)[None])))
