"""A run's LLM models on Ray: one actor per remote model, shared by every worker.

A model with a remote endpoint is served by one Ray actor on the driver's node that owns the
model's only client, so its response cache, its concurrency limit and its retry backoff are
shared by every worker, and the API key goes to that actor only (when the driver is not a
cluster node, the actor runs on another node). Offline models (``table``, ``naive``) have no
cache, limit or key to share and are answered inside the worker.

:meth:`RayModels.attach` is the Ray executor's ``prepare``: it hands each instance task the
actors of its suite's models, and the task serves them to its episodes on the worker.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import replace
from typing import Any

from dfgrasp.jobs.ray import RayCluster
from dfgrasp.methods import METHODS
from dfgrasp.reasoning.models import shared_client
from dfgrasp.reasoning.models.registry import resolve


class ServedClient:
    """A worker's stand-in for an LLM client: every call goes to the model's one actor."""

    def __init__(self, name: str, actor: Any) -> None:
        self.name = name
        self._actor = actor

    def complete(self, messages, **kwargs):
        import ray  # Ray is optional: only a task run on Ray holds served models

        return ray.get(self._actor.complete.remote(messages, **kwargs))

    def close(self) -> None:
        pass


class ModelServer:
    """Owns a model's client (cache, concurrency limit, backoff, circuit breaker); runs as a
    Ray actor. ``setup`` joins the run's shared breakers where their folder is reachable."""

    def __init__(self, model: str, settings: Any, setup: Callable[[], object] | None) -> None:
        if setup is not None:
            setup()
        self._client = shared_client(model, settings)

    def complete(self, messages, **kwargs):
        return self._client.complete(messages, **kwargs)


class RayModels:
    """The model actors of one run on ``cluster``, made on first need, killed by :meth:`close`
    (on a cluster they would outlive the run)."""

    def __init__(self, cluster: RayCluster, setup: Callable[[], object] | None = None) -> None:
        self._cluster = cluster
        self._setup = setup
        self._servers: dict[str, tuple[str, Any]] = {}

    def __enter__(self) -> RayModels:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def attach(self, task):
        """The instance task (``dfgrasp.bench.episodes.InstanceTask``) with its suite's model
        actors, which it serves to its episodes on the worker."""
        return replace(task, served=self.servers(task.suite))

    def servers(self, suite) -> dict[str, tuple[str, Any]]:
        """The actor of every remote model the suite asks, made on first need."""
        if not any(METHODS.get(m).uses_model for m in suite.methods):
            return {}
        for model in suite.models:
            endpoint = resolve(model)
            if endpoint.spec.offline or model in self._servers:
                continue
            self._servers[model] = (endpoint.name, self._actor(model, endpoint, suite.llm))
        return {m: self._servers[m] for m in suite.models if m in self._servers}

    def _actor(self, model: str, endpoint, settings: Any) -> Any:
        from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy  # Ray is optional

        ray = self._cluster.ray
        names = {v for v in os.environ if v.startswith("DFGRASP_")}
        if endpoint.key_source:
            names.add(endpoint.key_source)
        env = {v: os.environ[v] for v in names}
        here = ray.get_runtime_context().get_node_id()
        actor = ray.remote(num_cpus=0, max_concurrency=32)(ModelServer)
        return actor.options(
            runtime_env={"env_vars": env},
            scheduling_strategy=NodeAffinitySchedulingStrategy(here, soft=True),
        ).remote(model, settings, self._setup)

    def close(self) -> None:
        for _, actor in self._servers.values():
            self._cluster.ray.kill(actor)
        self._servers.clear()
