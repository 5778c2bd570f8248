"""Deformable produce: flex scenes, deformation measurement, squeezes and the reference force."""

from __future__ import annotations

import shutil
import warnings
from dataclasses import replace

import mujoco
import numpy as np
import pytest
import trimesh

from dfgrasp.env import hold
from dfgrasp.env.flex_probes import probe_instance, squeeze
from dfgrasp.env.reference import find_reference_force, holds
from dfgrasp.errors import SimulationError
from dfgrasp.produce import elastic
from dfgrasp.produce.catalog import produce_type
from dfgrasp.produce.generate import generate_set
from dfgrasp.records import Outcome
from dfgrasp.scoring.damage import limits_for
from dfgrasp.scoring.outcome import score_episode
from dfgrasp.sim import deformable
from dfgrasp.sim.flex_measure import kabsch
from dfgrasp.sim.scene import Placement, Scene
from dfgrasp.types import ExecutionConfig

SHAPE = {"part-of-produce": "box", "mushroom-family": "mushroom"}


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    return tmp_path_factory.mktemp("probes")


@pytest.fixture(scope="module")
def strawberry(root):
    return probe_instance("strawberry", root)


def _move_nodes(scene: Scene, target: np.ndarray) -> None:
    """Put the flex nodes at ``target`` (N, 3) through their slide joints, then forward."""
    m, d, flex = scene.model, scene.data, scene.flex
    delta = (target - flex.nodes(d))[flex.node_moving]
    d.qpos[flex.node_qpos] += np.einsum("nik,ni->nk", flex.node_axes, delta)  # axes orthonormal
    mujoco.mj_forward(m, d)


def test_cell_counts_are_odd_and_follow_the_extents():
    assert deformable.cell_counts((0.07, 0.07, 0.058), 5) == [5, 5, 5]
    assert deformable.cell_counts((0.12, 0.04, 0.04), 5) == [5, 1, 1]
    assert deformable.cell_counts((0.04, 0.03, 0.03), 7) == [7, 5, 5]
    with pytest.raises(SimulationError, match="odd"):
        deformable.cell_counts((0.04, 0.03, 0.03), 4)


def test_a_star_shaped_body_is_fanned_one_tetrahedron_a_face():
    cube = trimesh.creation.box(extents=(0.02, 0.02, 0.02))
    assert np.allclose(deformable.fan_origin(cube, np.zeros(3)), 0)
    nodes, tets = deformable.tetrahedra(cube, np.zeros(3))
    assert len(tets) == len(cube.faces) and (tets[:, 0] == len(cube.vertices)).all()


def test_a_body_that_is_not_star_shaped_is_filled_by_tetgen():
    """A ring has no point that sees all its faces (a fanned flex could not hold it)."""
    ring = trimesh.creation.torus(major_radius=0.02, minor_radius=0.008)
    assert deformable.fan_origin(ring, np.zeros(3)) is None
    nodes, tets = deformable.tetrahedra(ring, np.zeros(3))
    corner = nodes[tets]
    six_vol = np.einsum("ti,ti->t", corner[:, 1] - corner[:, 0],
                        np.cross(corner[:, 2] - corner[:, 0], corner[:, 3] - corner[:, 0]))
    assert (six_vol > 0).all()
    assert six_vol.sum() / 6 == pytest.approx(ring.volume, rel=1e-6)
    # points are added inside only: the surface is the body's own
    assert np.allclose(nodes[: len(ring.vertices)], ring.vertices)
    inner = nodes[len(ring.vertices) :]
    assert (np.hypot(np.hypot(*inner[:, :2].T) - 0.02, inner[:, 2]) < 0.008).all()


def test_tetgen_fills_a_body_inside_a_benchmark_worker():
    """Regression: pool workers are daemonic, and TetGen's child was a multiprocessing one
    ("daemonic processes are not allowed to have children"), so no mushroom's flex could be
    built in a worker: `--workers 2` deformable runs lost their flex F_min and episodes."""
    from dfgrasp.jobs.executor import ProcessPool, run_jobs

    ring = trimesh.creation.torus(major_radius=0.02, minor_radius=0.008)
    [(nodes, tets)] = run_jobs(deformable.tetrahedralise, [ring], ProcessPool(2))
    corner = nodes[tets]
    six_vol = np.einsum("ti,ti->t", corner[:, 1] - corner[:, 0],
                        np.cross(corner[:, 2] - corner[:, 0], corner[:, 3] - corner[:, 0]))
    assert six_vol.sum() / 6 == pytest.approx(ring.volume, rel=1e-6)
    with pytest.raises(SimulationError, match="TetGen aborted"):
        run_jobs(deformable.tetrahedralise, [_rings_through_each_other()],
                 ProcessPool(2))


def test_a_tetgen_child_that_fails_is_told_apart_from_an_abort(monkeypatch):
    """Only a child killed by a signal is TetGen's abort; a child that exits with an error
    (here: no interpreter at all) says that, not "does its surface intersect itself?"."""
    monkeypatch.setattr(deformable.sys, "executable", "/bin/false")
    ring = trimesh.creation.torus(major_radius=0.02, minor_radius=0.008)
    with pytest.raises(SimulationError, match="the TetGen child process failed"):
        deformable.tetrahedralise(ring)


def _rings_through_each_other() -> trimesh.Trimesh:
    """Two closed rings through each other: not star-shaped, and TetGen aborts on it."""
    a = trimesh.creation.torus(major_radius=0.02, minor_radius=0.008)
    b = a.copy()
    b.apply_translation([0.01, 0.0, 0.0])
    return trimesh.util.concatenate([a, b])


def test_a_self_intersecting_body_is_refused_with_tetgens_reason():
    rings = _rings_through_each_other()
    assert deformable.fan_origin(rings, np.zeros(3)) is None
    with pytest.raises(SimulationError, match="TetGen"):
        deformable.tetrahedra(rings, np.zeros(3))


def test_unsupported_type_lists_the_supported_ones(root):
    assert deformable.supports("strawberry") and not deformable.supports("banana")
    banana = probe_instance("banana", root)
    with pytest.raises(SimulationError, match="strawberry"):
        Scene("tabletop", [Placement(banana, (0.0, 0.0), 0.0)], deformable=True)


def test_kabsch_recovers_a_rigid_motion():
    rng = np.random.default_rng(3)
    rest = rng.normal(size=(50, 3))
    rot, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    rot *= np.sign(np.linalg.det(rot))
    fit_rot, fit_shift = kabsch(rest, rest @ rot.T + [0.1, -0.2, 0.3])
    assert np.allclose(fit_rot, rot) and np.allclose(fit_shift, [0.1, -0.2, 0.3])


def test_the_rigid_fit_from_the_nodes_is_kabsch_over_the_vertices(strawberry):
    """`FlexItem.rigid_fit` uses the vertices' moments, which are linear in the nodes."""
    scene = Scene("tabletop", [Placement(strawberry, (0.0, 0.0), 0.4)], deformable=True,
                  resolution=3)
    nodes = scene.flex.nodes(scene.data) + np.random.default_rng(5).normal(
        scale=1e-3, size=(len(scene.flex.node_bodies), 3))  # deformed, not rigidly moved
    fit_rot, fit_shift = scene.flex.rigid_fit(nodes)
    rot, shift = kabsch(scene.flex.rest_m, scene.flex.surface(nodes)[0])
    assert np.allclose(fit_rot, rot, atol=1e-12) and np.allclose(fit_shift, shift, atol=1e-12)


def test_the_nodes_from_qpos_are_where_mujoco_puts_them(strawberry):
    """`FlexItem.nodes_of` (what the tracker reads from a rollout's states) equals MuJoCo's
    kinematics on a settled, then squeezed, flex."""
    scene = Scene("tabletop", [Placement(strawberry, (0.0, 0.0), 0.4)], deformable=True)
    scene.settle(max_s=0.2)
    flex = scene.flex
    assert len(flex.node_moving) < len(flex.node_bodies)  # the grid's empty corners are pinned
    np.testing.assert_allclose(flex.nodes(scene.data), scene.data.xpos[flex.node_bodies],
                               rtol=0, atol=1e-12)
    assert np.all(np.abs(scene.data.qvel[flex.dofs]) < 1.0)  # the slides of the moving nodes


def _deformation_one_state(flex, nodes, near):
    """The tracker's rule for one state, written out: Kabsch over the surface vertices, depth
    under the moved rest tangent planes among the ``near`` vertices, strain at those at least
    half as deep as the deepest."""
    verts, fibres = flex.surface(nodes)
    rot, shift = kabsch(flex.rest_m, verts)
    idx = np.flatnonzero(near)
    if not idx.size:
        return 0.0, 0.0
    moved_normals = flex.rest_normals[idx] @ rot.T
    depth = np.array([n @ (rot @ r + shift) - n @ v for n, r, v in
                      zip(moved_normals, flex.rest_m[idx], verts[idx])])
    if depth.max() <= 0:
        return 0.0, 0.0
    contact = idx[depth >= 0.5 * depth.max()]
    return depth.max(), max(1 - np.linalg.norm(fibres[k]) for k in contact)


def test_the_tracker_judges_a_batch_of_states_as_one_state_at_a_time(strawberry):
    from dfgrasp.sim.flex_measure import DeformationTracker

    scene = Scene("tabletop", [Placement(strawberry, (0.0, 0.0), 0.4)], deformable=True,
                  resolution=3)
    flex, d = scene.flex, scene.data
    rng = np.random.default_rng(3)
    base = flex.nodes(d)
    states = np.repeat(d.qpos[None], 12, axis=0)
    states[:, flex.node_qpos] += rng.normal(scale=4e-4, size=(12, *flex.node_qpos.shape))
    # pads from far away (no vertex in reach) to across the item (some in reach)
    centre = base.mean(axis=0)
    pad_pos = np.stack([centre + [dx, 0.0, 0.0] for dx in np.linspace(0.2, 0.0, 12)])
    pad_pos = np.stack([pad_pos, pad_pos - [0.03, 0.0, 0.0]], axis=1)  # (12, 2, 3)
    turn = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    pad_axes = np.broadcast_to(np.stack([np.eye(3), turn]), (12, 2, 3, 3)).copy()

    batch = DeformationTracker(flex, scene.model, scene.ids.pad_sites)
    batch.update_many(states, pad_pos, pad_axes)
    expected = []
    for q, pos, axes in zip(states, pad_pos, pad_axes):
        nodes = flex.nodes_of(q[None])[0]
        verts = flex.surface(nodes)[0]
        local = np.einsum("pij,spj->spi", axes, verts[:, None] - pos)
        near = (np.abs(local) <= batch.reach).all(axis=2).any(axis=1)
        expected.append(_deformation_one_state(flex, nodes, near))
    expected = np.array(expected)
    assert (expected[:, 0] == 0).any() and (expected[:, 0] > 0).sum() >= 3  # both kinds
    assert batch.peak_indentation_m == pytest.approx(expected[:, 0].max(), rel=1e-9)
    assert batch.peak_strain == pytest.approx(expected[:, 1].max(), rel=1e-9)


def test_rigid_motion_is_no_deformation_and_a_uniform_squeeze_is_measured(strawberry):
    scene = Scene("tabletop", [Placement(strawberry, (0.01, -0.02), 0.7)], deformable=True,
                  resolution=3)
    rest = scene.flex.nodes(scene.data).copy()
    centre = rest.mean(axis=0)
    turn = np.array([[np.cos(0.4), -np.sin(0.4), 0], [np.sin(0.4), np.cos(0.4), 0], [0, 0, 1]])
    _move_nodes(scene, (rest - centre) @ turn.T + centre + [0.01, 0.0, 0.05])
    indentation, strain = scene.flex.deformation(scene.data)
    assert abs(indentation) < 1e-9 and abs(strain) < 1e-9
    pos, _ = scene.item_pose()
    assert np.allclose(pos, [0.02, -0.02, 0.0505], atol=1e-3)  # rest frame moved by the fit

    # 2% shorter along the world x axis: the extreme vertices along x move in by 2% of the
    # half extent there, and the fibre normal to the surface there shortens by 2%
    squeezed = rest.copy()
    squeezed[:, 0] = centre[0] + 0.98 * (rest[:, 0] - centre[0])
    _move_nodes(scene, squeezed)
    indentation, strain = scene.flex.deformation(scene.data)
    half_x = np.ptp(scene.flex.rest_m[:, 0]) / 2
    assert indentation == pytest.approx(0.02 * half_x, rel=0.05)
    assert strain == pytest.approx(0.02, rel=0.05)


@pytest.mark.parametrize("produce", elastic.deformable_types())
def test_every_deformable_type_compiles_and_settles_without_warnings(produce, root):
    inst = probe_instance(produce, root, SHAPE.get(produce_type(produce).category, "ellipsoid"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # MuJoCo's compiler warnings arrive as UserWarning
        scene = Scene("tabletop", [Placement(inst, (0.0, 0.0), 0.3)], deformable=True)
    flex = scene.flex
    assert flex.node_mass_kg.sum() == pytest.approx(inst.mass_kg, rel=1e-6)
    com = np.asarray(inst.mass.com_m) + [0, 0, 5e-4]  # the drop clearance
    assert np.allclose(flex.com(scene.data)[:2], 0, atol=2e-4)
    assert flex.com(scene.data)[2] == pytest.approx(com[2], abs=1.5e-3)  # nodes lump the mass
    scene.settle(max_s=0.3)  # settle raises on any MuJoCo warning
    indentation, _ = flex.deformation(scene.data)
    assert 0 <= indentation < 0.25 * limits_for(inst).indentation_m  # its weight only
    assert (scene.geom_item[scene.model.geom_bodyid == scene.target_body] == 1).all()


@pytest.fixture(scope="module")
def squeezes(strawberry):
    """The strawberry pinched at half and twice its crush force, and three times as stiff."""
    young = elastic.young_modulus_pa(strawberry)
    stiff = replace(strawberry, elastic_modulus_pa=3 * young)
    force = strawberry.crush_force_n
    return {"half": squeeze(strawberry, 0.5 * force, deformable.RESOLUTION),
            "twice": squeeze(strawberry, 2.0 * force, deformable.RESOLUTION),
            "twice_stiff": squeeze(stiff, 2.0 * force, deformable.RESOLUTION)}


def test_indentation_grows_with_force_and_falls_with_stiffness(squeezes):
    half, twice, stiff = (squeezes[k].deformation for k in ("half", "twice", "twice_stiff"))
    assert twice.resolution == deformable.RESOLUTION
    assert twice.peak_indentation_m > 2 * half.peak_indentation_m  # 4x the force
    assert twice.peak_strain > half.peak_strain
    assert stiff.peak_indentation_m < 0.7 * twice.peak_indentation_m  # Hertz: 3^(-2/3) = 0.48
    assert stiff.peak_strain < twice.peak_strain


def test_twice_the_limit_is_crushed_and_half_is_not(squeezes, strawberry):
    limits = limits_for(strawberry)
    tol = ExecutionConfig().slip_tolerance_m
    twice = score_episode(squeezes["twice"], strawberry, 2 * strawberry.crush_force_n, tol, limits)
    half = score_episode(squeezes["half"], strawberry, 0.5 * strawberry.crush_force_n, tol, limits)
    # by indentation (the strain limit is the type's median over generated seeds and turns
    # against the grid, which this ellipsoid pinched square to the grid reads half of: its k_e
    # 0.36 against the type's 0.73, docs/damage_model.md)
    assert twice.outcome is Outcome.CRUSH and twice.crushed_by_deformation
    assert "indentation" in twice.reason
    assert half.outcome is not Outcome.CRUSH and not half.crushed_by_deformation


def test_rigid_trace_has_no_deformation(strawberry):
    trace = squeeze(strawberry, 1.0)
    assert trace.contact and trace.deformation is None


def test_a_squeeze_runs_with_the_physics_options_a_study_switches_off(strawberry):
    """`squeeze`'s ``disableflags`` reach the scene it builds: without actuation the gripper
    never closes on the item (the benchmark's refsafe study switches refsafe off this way)."""
    assert squeeze(strawberry, 1.0).contact
    trace = squeeze(strawberry, 1.0, disableflags=int(mujoco.mjtDisableBit.mjDSBL_ACTUATION))
    assert not trace.contact


def test_a_probe_surface_has_the_faces_of_its_icosphere(tmp_path):
    coarse = probe_instance("tomato", tmp_path, subdivisions=3)
    assert len(trimesh.load(coarse.body_mesh, force="mesh").faces) == 1280


def test_flex_episodes_are_deterministic(strawberry):
    first, second = (squeeze(strawberry, 2.0, resolution=1) for _ in range(2))
    assert first.deformation == second.deformation and first.peak_force_n == second.peak_force_n


@pytest.mark.slow
def test_flex_reference_force_is_within_its_tolerance_of_a_direct_check(strawberry):
    """The flex F_min holds when run again on a fresh scene, and the force one tolerance below
    it does not; rigid and flex F_min are close for a strawberry."""
    cfg = ExecutionConfig(release=False, lift_s=0.8, hold_s=0.5, shake_cycles=1)
    rigid = find_reference_force(strawberry, cfg, rel_tol=0.02)
    flex = find_reference_force(strawberry, cfg, rel_tol=0.02, deformable=True)
    assert rigid.force_n is not None and flex.force_n is not None
    assert flex.force_n == pytest.approx(rigid.force_n, rel=0.10)

    def direct(force: float) -> bool:
        scene = Scene("tabletop", [Placement(strawberry, (0.0, 0.0), 0.0)], deformable=True)
        scene.settle()
        return holds(hold(scene, flex.pose, force, cfg, record=False), cfg)

    assert direct(flex.force_n)
    assert not direct(flex.force_n * (1 - flex.rel_tol))


def test_flex_reference_is_read_from_its_own_versioned_meta_key(strawberry, root):
    from dfgrasp.env.instances import flex_reference
    from dfgrasp.env.reference import FLEX_REFERENCE_VERSION
    from dfgrasp.produce import store

    inst = replace(strawberry, ref_force_n=0.16)
    store.write_meta(inst, extra={store.FLEX_REFERENCE_KEY: {"force_n": 0.15,
                                                             "version": FLEX_REFERENCE_VERSION}})
    assert flex_reference(store.load_instance(inst.directory)).ref_force_n == 0.15
    assert store.load_instance(inst.directory).ref_force_n == 0.16  # the rigid one stays
    store.write_meta(inst, extra={store.FLEX_REFERENCE_KEY: {"force_n": 0.15, "version": "old"}})
    with pytest.raises(SimulationError, match=FLEX_REFERENCE_VERSION):
        flex_reference(store.load_instance(inst.directory))


@pytest.mark.parametrize("produce", deformable.supported_types())
def test_every_generated_instance_builds_and_settles_as_a_flex(generated, produce):
    """The generated instance itself (not only its probe), mushrooms with their caps over the
    gills included, compiles without a warning and settles."""
    inst = generated[produce]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        scene = Scene("tabletop", [Placement(inst, (0.0, 0.0), 0.3)], deformable=True)
    assert scene.flex.node_mass_kg.sum() == pytest.approx(inst.mass_kg, rel=1e-6)
    scene.settle(max_s=0.3)  # raises on any MuJoCo warning
    indentation, _ = scene.flex.deformation(scene.data)  # its own weight on the table
    # The king oyster, 128 mm long on its side, rests at 0.38 of its 0.43 mm limit since the
    # limits come from generated instances; episodes judge only the vertices under the pads.
    assert 0 <= indentation < 0.5 * limits_for(inst).indentation_m


def test_a_body_tetgen_cannot_fill_ends_as_an_error_row(generated, tmp_path):
    """Bad input: the episode rows of an instance whose body cannot be tetrahedralised say so."""
    from dfgrasp.bench.episodes import InstanceTask, iter_instance
    from dfgrasp.bench.runner import episode_specs
    from dfgrasp.bench.suite import load_suite
    from dfgrasp.env.instances import measure_reference
    from dfgrasp.produce import store

    inst = generated["strawberry"]
    directory = tmp_path / "strawberry" / inst.name
    shutil.copytree(inst.directory, directory)
    _rings_through_each_other().export(directory / inst.body_mesh.name)
    suite = replace(load_suite("deformable"), methods=("oracle",))
    bad = measure_reference(directory, deformable=True)  # fails at once, and says why
    assert "TetGen" in store.read_meta(directory)[store.FLEX_REFERENCE_KEY]["reason"]
    specs = tuple(episode_specs(suite, [bad]))
    rows = list(iter_instance(InstanceTask(directory, "test", specs, suite)))
    assert rows and all(r.outcome == Outcome.ERROR.value for r in rows)
    assert "TetGen" in rows[0].reason and bad.name in rows[0].reason


# Peak indentation (mm) at resolution 5 of the convergence probes pinched at their crush force,
# the pinch turned 0, 22.5 and 45 degrees (docs/damage_model.md, `benchmarks/deformable_accuracy.py
# --parts convergence`). The ellipsoids' were measured with MuJoCo's own fanned mesh flex before
# the flex was built from explicit tetrahedra, and read the same on those; the mushroom probe's
# did not (2.00, 2.13, 1.99 before) and are its reading since on the explicit fan and MuJoCo
# 4.1.0, with the light nodes weightless or not (docs/damage_model.md).
CONVERGENCE_AT_5_MM = {("strawberry", "ellipsoid"): (1.11, 1.10, 1.29),
                       ("tomato", "ellipsoid"): (1.96, 2.29, 2.09),
                       ("button-mushroom", "mushroom"): (2.04, 1.93, 2.01)}


@pytest.mark.slow
@pytest.mark.parametrize(("produce", "shape"), CONVERGENCE_AT_5_MM)
def test_convergence_probes_read_what_they_did_within_5_percent(produce, shape, root):
    inst = probe_instance(produce, root, shape)
    for yaw, before in zip((0.0, np.pi / 8, np.pi / 4), CONVERGENCE_AT_5_MM[(produce, shape)]):
        trace = squeeze(inst, inst.crush_force_n, deformable.RESOLUTION, yaw)
        assert trace.deformation.peak_indentation_m * 1e3 == pytest.approx(before, rel=0.05)


def test_the_light_nodes_weight_is_spread_and_strawberry_001_comes_to_rest(tmp_path):
    """Regression: with every node weighing its lumped mass, generated strawberry-001's light
    corner nodes sagged away and the flex ran away on the table (29 m/s within a second)."""
    inst = generate_set(["strawberry"], [1], root=tmp_path, progress=False)[0]
    scene = Scene("tabletop", [Placement(inst, (0.0, 0.0), 0.0)], deformable=True)
    m, d, flex = scene.model, scene.data, scene.flex
    mujoco.mj_forward(m, d)
    mass = m.body_mass[flex.node_bodies]
    light = mass < deformable.WEIGHTLESS_NODE_SHARE * mass.max()
    assert 0 < light.sum() < len(light)
    # the compensating forces, in the world frame: each light node's weight lifted, the sum
    # of all of them zero (the flex weighs the instance's mass)
    lift = np.einsum("nik,nk->ni", flex.node_axes, d.qfrc_gravcomp[flex.dofs].reshape(-1, 3))
    moving_light = light[flex.node_moving]
    np.testing.assert_allclose(lift[moving_light, 2], mass[flex.node_moving][moving_light] * 9.81,
                               rtol=1e-9)
    np.testing.assert_allclose(lift.sum(axis=0), 0.0, atol=1e-12)
    assert scene.settle() < 0.01


def test_a_flex_that_does_not_come_to_rest_ends_as_an_error_row(tmp_path, monkeypatch):
    """A flex that runs away on the table (generated strawberry-001 with every node weighing
    its lumped mass, as before `deformable.balance_weight`); settling says so, and its episode
    rows and flex F_min carry the reason instead of a pinch that never finds the item."""
    monkeypatch.setattr(deformable, "WEIGHTLESS_NODE_SHARE", 0.0)
    from dfgrasp.bench.episodes import InstanceTask, iter_instance
    from dfgrasp.bench.runner import episode_specs
    from dfgrasp.bench.suite import load_suite
    from dfgrasp.env.instances import measure_reference
    from dfgrasp.produce import store

    inst = generate_set(["strawberry"], [1], root=tmp_path, progress=False)[0]
    Scene("tabletop", [Placement(inst, (0.0, 0.0), 0.0)]).settle()  # rigid: unaffected
    bad = measure_reference(inst.directory, deformable=True)  # settling raised, and said why
    reason = store.read_meta(inst.directory)[store.FLEX_REFERENCE_KEY]["reason"]
    assert "the flex of strawberry-001 did not come to rest" in reason
    suite = replace(load_suite("deformable"), methods=("oracle",))
    specs = tuple(episode_specs(suite, [bad]))
    rows = list(iter_instance(InstanceTask(inst.directory, "test", specs, suite)))
    assert rows and all(r.outcome == Outcome.ERROR.value for r in rows)
    assert "did not come to rest" in rows[0].reason
