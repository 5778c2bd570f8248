"""From a produce name to a settled, observed scene and an environment over it."""

from __future__ import annotations

import contextlib
import fcntl
import logging
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from dfgrasp.env.environment import EpisodeSetup, GraspEnvironment
from dfgrasp.env.instances import ensure, generated_ref
from dfgrasp.env.settings import EnvSettings
from dfgrasp.errors import NoGraspError
from dfgrasp.paths import produce_dir
from dfgrasp.produce.catalog import label
from dfgrasp.sim.camera import Cameras
from dfgrasp.sim.depth_noise import D435
from dfgrasp.sim.observe import observe
from dfgrasp.sim.placement import place
from dfgrasp.sim.scene import SCENES, Scene
from dfgrasp.types import Observation, ProduceInstance

log = logging.getLogger(__name__)


def prepare_scene(inst: ProduceInstance, scene: str, distractors: list[ProduceInstance],
                  rng: np.random.Generator, deformable: bool = False, width: int = 640,
                  height: int = 480, noise: bool = True) -> tuple[Scene, np.ndarray, Observation]:
    """Place (from ``rng``), settle and render the three views; returns the scene restored to
    its settled state, that state, and what the cameras saw (the D435 noise drawn from ``rng``)."""
    built = Scene(scene, place(scene, inst, distractors, rng), deformable=deformable)
    built.settle()
    start = built.state()
    labels = tuple(sorted({label(p.instance.produce) for p in built.placements}))
    with Cameras(built, width, height) as cams:
        obs = observe(built, cams, labels, depth_noise=D435 if noise else None, rng=rng)
    built.restore(start)
    return built, start, obs


@contextlib.contextmanager
def _store_lock(root: Path) -> Iterator[None]:
    """One process at a time makes instances under ``root`` (a vector env's workers all ask
    for the same one at once)."""
    root.mkdir(parents=True, exist_ok=True)
    with open(root / ".make.lock", "w") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def make(produce: str = "apple", **options) -> GraspEnvironment:
    """A `GraspEnvironment` for instance ``instance`` of ``produce`` placed with ``seed``.

    The keyword arguments are `EnvSettings`'s (the instance, its placement, the scene,
    perception and the episode's options), all checked before any work starts.
    """
    return make_from(EnvSettings(produce=produce, **options))


def make_from(s: EnvSettings) -> GraspEnvironment:
    """`make` of checked settings; logs (``dfgrasp.env``, INFO) what it prepares: the instance
    generated and its F_min measured where missing, the scene settled, rendered and perceived."""
    # deferred: perception imports open3d (about 1.3 s), which only making an environment needs,
    # not importing dfgrasp.env (every method imports its policies)
    from dfgrasp.perception import perceive

    t0 = time.perf_counter()
    refs = [generated_ref(s.produce, s.instance, s.root)]
    if SCENES.get(s.scene).distractors:
        refs += [generated_ref(t, 0, s.root) for t in s.distractors]
    with _store_lock(s.root or produce_dir()):
        target, *others = ensure(refs, s.root, progress=False, measure={refs[0].name})
    t1 = time.perf_counter()
    log.info("%s: placing (seed %d), settling and rendering the %s scene", target.name, s.seed,
             s.scene)
    built, start, obs = prepare_scene(target, s.scene, others, np.random.default_rng(s.seed),
                                      s.deformable, s.width, s.height, s.noise)
    t2 = time.perf_counter()
    log.info("%s: perceiving (%s detector)", target.name, s.detector)
    perception = perceive(obs, detector=s.detector)
    if perception.grasp is None:
        raise NoGraspError(f"{target.name} placed with seed {s.seed}: "
                           f"{perception.no_grasp_reason or 'perception found no grasp'}")
    log.info("%s seed %d ready in %.1f s (instance %.1f s, scene %.1f s, perception %.1f s)",
             target.name, s.seed, time.perf_counter() - t0, t1 - t0, t2 - t1,
             time.perf_counter() - t2)
    primary = obs.frames[0]
    setup = EpisodeSetup(built, start, perception.grasp, obs.target_label, target, perception,
                         (primary.rgb, primary.depth_m) if s.frames else None)
    return GraspEnvironment(setup, **s.episode_options())
