"""Grasp methods, each a registered function ``Observation -> GraspPlan``.

Importing this package registers: ``paper`` (perception-fusion), ``reasoning-only``,
``deligrasp``, ``paper-vlm``, ``vlm``, ``fixed-force`` and ``oracle``; layers above add theirs
through the registry's plugins (``learned`` and ``rl-grip``, from ``dfgrasp.learned``).
"""

from dfgrasp.methods import baselines, llm  # noqa: F401  (registration)
from dfgrasp.methods.base import METHODS, Method, MethodContext, MethodSettings

__all__ = ["METHODS", "Method", "MethodContext", "MethodSettings"]
