"""Environments over copies of the session's generated instances (seed 0)."""

from __future__ import annotations

import dataclasses

import pytest

from dfgrasp.produce.store import write_meta
from dfgrasp.env.reference import REFERENCE_VERSION, coulomb_force
from tests.bench.hermetic import copy_instances, offline_env


def stand_in_reference(instances) -> None:
    """F_min by bisection costs seconds an instance; these tests need a value, not the
    measurement: 1.05 x Coulomb, stored as the current version so `make` keeps it."""
    for inst in instances.values():
        force = 1.05 * coulomb_force(inst.mass_kg, inst.friction)
        write_meta(dataclasses.replace(inst, ref_force_n=force),
                   extra={"reference_force": {"force_n": force, "reason": "test stand-in",
                                              "version": REFERENCE_VERSION}})


@pytest.fixture(scope="module")
def assets(tmp_path_factory, generated):
    root = tmp_path_factory.mktemp("env-assets")
    stand_in_reference(copy_instances(generated, ["apple", "strawberry", "lemon"], root))
    return root


@pytest.fixture(autouse=True)
def env(monkeypatch, tmp_path):
    offline_env(monkeypatch, tmp_path)
