"""Grasp methods, each a registered function ``Observation -> GraspPlan``.

Importing this package registers: ``paper`` (perception-fusion), ``reasoning-only``,
``deligrasp``, ``fixed-force``, ``oracle`` and ``learned``.
"""

from dfgrasp.methods import baselines, learned, llm  # noqa: F401  (registration)
from dfgrasp.methods.base import METHODS, Method, MethodContext, MethodSettings

__all__ = ["METHODS", "Method", "MethodContext", "MethodSettings"]
