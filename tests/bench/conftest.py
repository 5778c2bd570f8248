"""Synthetic run folders for the report, compare and check tests: rows made from a few numbers.

Every category gets one produce type with a few instances; each (model, method, force law)
plans a force from a noisy mass estimate, and the outcome follows from where that force lands
against the instance's safe window, as the simulator would decide it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dfgrasp.bench import identity
from dfgrasp.bench.results import EpisodeWriter
from dfgrasp.bench.run_folder import set_expected, write_run_json
from dfgrasp.bench.suite import Suite
from dfgrasp.reasoning.models.registry import resolve, spec_for
from dfgrasp.records import EpisodeResult

G = 9.81
# category -> (produce, mass kg, friction, crush force N)
PRODUCE = {
    "berries": ("strawberry", 0.02, 0.6, 4.0),
    "round-fruits": ("apple", 0.2, 0.5, 25.0),
    "elongated-fruits": ("banana", 0.15, 0.45, 15.0),
    "elliptical-fruits": ("orange", 0.18, 0.5, 30.0),
    "hollow-produce": ("bell-pepper", 0.16, 0.55, 12.0),
    "leafy-vegetables": ("lettuce", 0.5, 0.6, 20.0),
    "part-of-produce": ("watermelon-flesh", 0.1, 0.4, 3.0),
    "mushroom-family": ("button-mushroom", 0.02, 0.5, 3.0),
}
# method -> (force laws, relative spread of its mass estimate)
METHODS = {"paper": (("paper", "coulomb"), 0.25), "reasoning-only": (("paper", "coulomb"), 0.6),
           "deligrasp": (("deligrasp",), 0.4), "fixed-force": ((None,), None),
           "oracle": ((None,), None)}
LAWS = {"paper": lambda m, mu: mu * m * G, "coulomb": lambda m, mu: 1.5 * m * G / (2 * mu),
        "deligrasp": lambda m, mu: m * G / mu}


def _outcome(force: float, ref: float, crush: float) -> str:
    return "slip" if force < ref else "crush" if force > crush else "success"


def synthetic_rows(seed: int = 0, instances: int = 3, models: tuple[str, ...] = ("table", "gpt4o"),
                   categories: tuple[str, ...] = tuple(PRODUCE)) -> list[EpisodeResult]:
    rng = np.random.default_rng(seed)
    rows = []
    for cat in categories:
        produce, mass, mu, crush = PRODUCE[cat]
        for k in range(instances):
            name = f"{produce}-s{k:04d}"
            m = mass * rng.uniform(0.8, 1.2)
            volume = m / 900.0
            ref = m * G / (2 * mu) * 1.05
            volumes = {"obb": volume * rng.uniform(1.9, 2.9), "gravity-box": volume *
                       rng.uniform(0.95, 1.15)}
            base = dict(instance=name, produce=produce, category=cat, seed=k, repeat=0,
                        split="calibration" if k == 0 else "test", deformable=False,
                        true_volume_m3=volume, true_mass_kg=m, true_density_kg_m3=900.0,
                        true_friction=mu, ref_force_n=ref, crush_force_n=crush)
            for method, (laws, spread) in METHODS.items():
                for model in (models if spread is not None else ("-",)):
                    est_m = m * float(np.exp(rng.normal(0, spread))) if spread else None
                    est_mu = mu * rng.uniform(0.9, 1.1)
                    for law in laws:
                        force = (LAWS[law](est_m, est_mu) if law else
                                 5.0 if method == "fixed-force" else ref * 1.2)
                        outcome = _outcome(force, ref, crush)
                        rows.append(EpisodeResult(
                            key=f"{name}|{model}|{method}|{law or '-'}|tabletop|s{k}|r0|rigid",
                            model=model, method=method, force_law=law, outcome=outcome,
                            reason=f"synthetic {outcome}", est_mass_kg=est_m,
                            est_friction=est_mu if spread else None, predicted_force_n=force,
                            executed_force_n=force, in_safe_window=ref <= force <= crush,
                            peak_force_n=force * 1.05, volumes=volumes, **base))
    return rows


def suite_for(rows: list[EpisodeResult], name: str = "synthetic") -> Suite:
    return Suite(name=name, models=tuple(sorted({r.model for r in rows} - {"-"})) or ("table",),
                 methods=tuple(METHODS), force_laws=("paper", "coulomb"))


def write_run(run_dir: Path, rows: list[EpisodeResult], suite: Suite | None = None) -> Path:
    run_dir.mkdir(parents=True, exist_ok=True)
    suite = suite or suite_for(rows)
    # what the runner records: a resume of this folder is checked as a real run's would be
    write_run_json(run_dir, suite, decisions=identity.decisions(suite),
                   endpoints={name: resolve(name).record() for name in suite.llm_models()
                              if spec_for(name)[0].offline})  # the others need keys
    set_expected(run_dir, [r.key for r in rows])
    writer = EpisodeWriter(run_dir)
    for row in rows:
        writer.write(row)
    writer.close()
    return run_dir


@pytest.fixture
def synthetic_run(tmp_path: Path) -> Path:
    return write_run(tmp_path / "run", synthetic_rows())


# The real-scans suite's CI subset: the scans its baseline (benchmarks/baselines/real-scans.json)
# was written from (`bench run --suite real-scans --instance-names ycb-strawberry,ycb-pear`).
REAL_SCANS_SUBSET = ("ycb-strawberry", "ycb-pear")


@pytest.fixture(scope="session")
def real_scans_run(tmp_path_factory) -> tuple[Path, Path, list[str]]:
    """The real-scans suite over its CI subset, run once on an empty store: the store, the run
    folder and the names the run imported (in order)."""
    from dfgrasp.bench import assets
    from dfgrasp.bench.runner import run
    from dfgrasp.bench.suite import load_suite
    from tests.bench.hermetic import offline_env

    root = tmp_path_factory.mktemp("real-scans")
    imported: list[str] = []
    importer = assets.import_mesh

    def counted(*args, **kwargs):
        inst = importer(*args, **kwargs)
        imported.append(inst.name)
        return inst

    with pytest.MonkeyPatch.context() as mp:
        offline_env(mp, root)
        mp.setattr(assets, "import_mesh", counted)
        suite = load_suite("real-scans").replace(instance_names=REAL_SCANS_SUBSET)
        # one process: two workers would spend longer starting than the 20 episodes take
        run(suite, root / "run", workers=1, progress=False, asset_root=root / "store")
    return root / "store", root / "run", imported
