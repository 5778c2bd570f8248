"""Every registered grasp method on one observation of each of the 26 produce types, with both
offline models: a plan with a positive force from its force law, a pose, and a complete record
(the vision methods, which the offline models cannot serve, against a loopback vision model
that decodes the crop it is sent). Only the oracle is handed ground truth. The force laws on
hand-computed cases."""

from __future__ import annotations

import math
import re
from dataclasses import replace

import cv2
import numpy as np
import pytest

from dfgrasp.bench.episodes import InstanceTask, iter_instance
from dfgrasp.bench.runner import episode_specs
from dfgrasp.bench.suite import ALL_METHODS, Suite
from dfgrasp.errors import ConfigError
from dfgrasp.env.policies import plan_policy
from dfgrasp.methods import METHODS, MethodContext, MethodSettings
from dfgrasp.methods.base import law_force
from dfgrasp.perception import perceive
from dfgrasp.perception.detection import mask_box
from dfgrasp.produce.catalog import label
from dfgrasp.reasoning.images import target_image
from dfgrasp.reasoning.models import get_client
from dfgrasp.sim.scene import Placement
from dfgrasp.types import AdaptiveForce, GraspPlan, GraspPose
from tests.bench.hermetic import offline_env
from tests.conftest import TYPES
from tests.primitives import observed
from tests.reasoning.conftest import SeeingServer

G = 9.81
MODELS = ("table", "naive")
AGENTS = {"paper": ["friction", "adjust", "density"], "reasoning-only": ["mass", "friction"],
          "deligrasp": ["deligrasp"], "learned": ["friction", "density"],
          "paper-vlm": ["friction", "adjust", "density"], "vlm": ["vlm"]}
SEEING = ("paper-vlm", "vlm")
LAWS = {"paper": lambda m, mu: mu * m * G, "deligrasp": lambda m, mu: m * G / mu,
        "coulomb": lambda m, mu: m * G / (2 * mu)}
SETTINGS = MethodSettings()


@pytest.fixture(scope="module")
def scenes(generated):
    """(observation, perception) per type, made on first use: rendering is the slow part."""
    cache: dict[str, tuple] = {}
    labels = tuple(label(t) for t in TYPES)

    def get(produce: str):
        if produce not in cache:
            _, obs = observed([Placement(generated[produce], (0.0, 0.0), 0.5)], labels)
            cache[produce] = (obs, perceive(obs))
        return cache[produce]

    return get


@pytest.fixture(scope="module")
def clients(tmp_path_factory):
    root = tmp_path_factory.mktemp("llm-cache")
    return {m: get_client(m, cache_dir=root) for m in MODELS}


def test_the_registered_methods_and_who_sees_truth():
    # the methods package's own, then the learned plugins' (they register from the layer above)
    assert METHODS.names() == ["fixed-force", "oracle", "paper", "reasoning-only", "deligrasp",
                               "paper-vlm", "vlm", "learned", "rl-grip"]
    assert [n for n, m in METHODS.items() if m.sees] == list(SEEING)
    # what the offline models run by default; rl-grip needs the rl extra: opt-in
    assert set(ALL_METHODS) == set(METHODS.names()) - set(SEEING) - {"rl-grip"}
    assert [n for n, m in METHODS.items() if m.needs_truth] == ["oracle"]
    assert sorted(n for n, m in METHODS.items() if m.uses_model) == sorted(AGENTS)


def _check_llm_record(plan: GraspPlan, model: str, target: str) -> None:
    est = plan.estimate
    assert [c.agent for c in est.calls] == AGENTS[plan.method]
    for call in est.calls:
        assert call.model == model and call.raw_reply.strip() and call.value is not None
        user = [m.content for m in call.messages if m.role == "user"]
        assert call.messages[0].role == "system" and user  # DeliGrasp's prompt says "Object:"
        assert re.search(rf"^(Produce|Object): {re.escape(target)}$", user[0], re.MULTILINE)
    assert est.label == target and est.mass_samples_kg == pytest.approx((est.mass_kg,))


@pytest.mark.parametrize("produce", TYPES)
def test_every_method_plans_every_type(produce, generated, scenes, clients):
    inst = generated[produce]
    obs, perception = scenes(produce)
    assert perception.grasp is not None, perception.no_grasp_reason
    for name, method in METHODS.items():
        if method.sees:  # the offline models read text only
            ctx = MethodContext("table", clients["table"], lambda _obs, p=perception: p,
                                method.default_force_law, SETTINGS, seed=7)
            with pytest.raises(ConfigError, match="table takes no images"):
                method.run(obs, ctx)
            continue
        for model in MODELS if method.uses_model else ("-",):
            ctx = MethodContext(
                model=model, client=clients[model] if method.uses_model else None,
                perceive=lambda _obs, p=perception: p, force_law=method.default_force_law,
                settings=SETTINGS, seed=7, truth=inst if method.needs_truth else None)
            plan = method.run(obs, ctx)
            where = (produce, name, model)
            assert isinstance(plan, GraspPlan) and plan.method == name, where
            assert isinstance(plan.pose, GraspPose) and plan.pose == perception.grasp, where
            assert plan.force_law == method.default_force_law, where
            if method.policy is not plan_policy:  # a controller decides the force as it goes
                assert math.isnan(plan.force_n) and plan.estimate is None, where  # (rl-grip)
                continue
            assert math.isfinite(plan.force_n) and plan.force_n > 0, where
            est = plan.estimate
            if name == "fixed-force":
                assert plan.force_n == SETTINGS.fixed_force_n and est is None
                continue
            law = LAWS[plan.force_law]
            safety = SETTINGS.coulomb_safety if plan.force_law == "coulomb" else 1.0
            assert plan.force_n == pytest.approx(law(est.mass_kg, est.friction) * safety), where
            if name == "oracle":
                assert (est.mass_kg, est.friction) == (inst.mass_kg, inst.friction)
                continue
            _check_llm_record(plan, model, obs.target_label)
            if name == "paper":
                k, rho, v = est.correction_factor, est.density_kg_m3, est.volume_m3
                assert 0 < k <= 1 and rho > 0 and est.friction > 0, where
                assert v == perception.volume(SETTINGS.estimator).volume_m3  # eq. 2's V
                assert est.mass_kg == pytest.approx(rho * k * v), where
            if name == "learned":  # the learned volume replaces box x factor
                rho, v = est.density_kg_m3, est.volume_m3
                assert v == perception.volume(SETTINGS.learned_estimator).volume_m3, where
                assert est.correction_factor == 1.0 and rho > 0, where
                assert est.mass_kg == pytest.approx(rho * v), where
            if name == "deligrasp":
                a = plan.adaptive
                assert isinstance(a, AdaptiveForce) and est.spring_constant_n_m > 0, where
                assert a.step_n == pytest.approx(SETTINGS.deligrasp_step_fraction * plan.force_n)
                assert a.max_force_n == pytest.approx(min(
                    SETTINGS.deligrasp_max_factor * plan.force_n, obs.gripper.max_force_n))
                assert a.stiffness_n_m == est.spring_constant_n_m
            else:
                assert plan.adaptive is None, where


@pytest.fixture
def seeing(monkeypatch, tmp_path):
    """A gpt4o client whose server decodes each image it is sent and answers from it."""
    offline_env(monkeypatch, tmp_path)
    server = SeeingServer()
    monkeypatch.setenv("DFGRASP_GPT4O_BASE_URL", server.url)
    monkeypatch.setenv("DFGRASP_GPT4O_API_KEY", "test-key")
    with get_client("gpt4o", cache_dir=tmp_path / "cache") as client:
        yield server, client
    server.close()


@pytest.mark.parametrize("produce", ["apple", "banana"])
def test_the_vision_methods_show_the_model_the_camera_crop_of_the_target(produce, scenes,
                                                                        seeing):
    server, client = seeing
    obs, perception = scenes(produce)
    assert perception.box_px == mask_box(perception.mask)  # the segmentation detector's box
    crop = target_image(obs.frames[0].rgb, perception.box_px, SETTINGS.image_px)
    expected = cv2.cvtColor(cv2.imdecode(np.frombuffer(crop.png, np.uint8), cv2.IMREAD_COLOR),
                            cv2.COLOR_BGR2RGB)
    for name, law in (("vlm", "deligrasp"), ("vlm", "coulomb"), ("paper-vlm", "paper")):
        sent = len(server.images)
        ctx = MethodContext("gpt4o", client, lambda _obs, p=perception: p, law, SETTINGS, seed=7)
        plan = METHODS.get(name).run(obs, ctx)
        est = plan.estimate
        _check_llm_record(plan, "gpt4o", obs.target_label)
        assert plan.pose == perception.grasp and plan.force_law == law
        safety = SETTINGS.coulomb_safety if law == "coulomb" else 1.0
        assert plan.force_n == pytest.approx(LAWS[law](est.mass_kg, est.friction) * safety)
        received = server.images[sent:]
        assert len(received) == len(AGENTS[name])  # every agent was shown it
        for rgb in received:  # exactly the camera's pixels around the target, at 512 px
            np.testing.assert_array_equal(rgb, expected)
        assert max(expected.shape[:2]) == 512
        for call in est.calls:
            user = next(m for m in call.messages if m.role == "user")
            assert user.images == (crop,) and call.prompt_version.endswith("+image.v1")
            assert user.content.startswith("The attached image is the robot's overhead RGB")
        if name == "vlm":  # one question; the mass is what the server read off the crop
            assert est.mass_kg == pytest.approx(SeeingServer.mass_of(expected), rel=1e-3)
            asked = law == "deligrasp"
            assert (est.spring_constant_n_m is not None) == asked
            assert (plan.adaptive is not None) == asked
            if asked:
                assert plan.adaptive.step_n == pytest.approx(
                    SETTINGS.deligrasp_step_fraction * plan.force_n)
                assert plan.adaptive.stiffness_n_m == est.spring_constant_n_m
        else:  # the paper's m = rho k V on the same box volume as paper's
            assert est.volume_m3 == perception.volume(SETTINGS.estimator).volume_m3
            assert est.mass_kg == pytest.approx(
                est.density_kg_m3 * est.correction_factor * est.volume_m3)


def test_naive_model_is_label_blind(scenes, clients):
    forces = []
    for produce in ("strawberry", "lettuce"):
        obs, perception = scenes(produce)
        ctx = MethodContext("naive", clients["naive"], lambda _o, p=perception: p, "paper",
                            SETTINGS, seed=0)
        plan = METHODS.get("reasoning-only").run(obs, ctx)
        assert (plan.estimate.mass_kg, plan.estimate.friction) == (0.1, 0.5)
        forces.append(plan.force_n)
    assert forces == pytest.approx([0.5 * 0.1 * G] * 2)


def test_the_runner_hands_ground_truth_to_the_oracle_only(generated, monkeypatch, tmp_path):
    offline_env(monkeypatch, tmp_path)
    seen: dict[str, object] = {}

    class Seen(Exception):
        pass

    for name, method in METHODS.items():
        def spy(obs, ctx, name=name):
            seen[name] = ctx.truth
            raise Seen  # planning is all this test needs; the row records the error

        monkeypatch.setitem(METHODS._items, name, replace(method, run=spy))
    monkeypatch.setenv("DFGRASP_GPT4O_API_KEY", "test-key")  # a client is made, never asked
    inst = generated["apple"]
    suite = Suite(produce=("apple",), instances=1, models=("gpt4o",),
                  methods=tuple(METHODS.names()), force_laws=("coulomb",))
    specs = episode_specs(suite, [inst])
    rows = list(iter_instance(InstanceTask(inst.directory, "test", tuple(specs), suite)))
    assert [r.key for r in rows] == [s.key for s in specs]
    assert all(r.outcome == "error" and "Seen" in r.reason for r in rows)
    assert set(seen) == set(METHODS.names())
    assert seen.pop("oracle") == inst
    assert all(truth is None for truth in seen.values()), seen


@pytest.mark.parametrize(("mass_kg", "friction", "law", "safety", "force_n"), [
    (0.2, 0.5, "paper", 1.5, 0.981),  # mu m g
    (0.2, 0.5, "deligrasp", 1.5, 3.924),  # m g / mu
    (0.2, 0.5, "coulomb", 1.5, 2.943),  # m g / (2 mu) x safety
    (0.2, 0.5, "coulomb", 2.0, 3.924),
    (0.2, 0.5, "paper", 2.0, 0.981),  # the safety factor is the coulomb law's alone
    (0.02, 0.8, "paper", 1.5, 0.15696),
    (0.02, 0.8, "deligrasp", 1.5, 0.24525),
    (0.02, 0.8, "coulomb", 1.5, 0.1839375),
])
def test_law_force_hand_computed(mass_kg, friction, law, safety, force_n):
    ctx = MethodContext("-", None, perceive, law, MethodSettings(coulomb_safety=safety), 0)
    assert law_force(ctx, mass_kg, friction) == pytest.approx(force_n, rel=1e-12)


def test_law_force_refuses_impossible_estimates():
    ctx = MethodContext("-", None, perceive, "coulomb", SETTINGS, 0)
    for mass_kg, friction in ((0.0, 0.5), (-0.1, 0.5), (0.1, 0.0), (float("nan"), 0.5)):
        with pytest.raises(ConfigError):
            law_force(ctx, mass_kg, friction)
