"""The learned stages as a dfgrasp plugin (the ``dfgrasp.plugins`` entry point ``learned``):
importing this module registers the ``learned`` and ``learned-fused`` volume estimators, the
``learned`` grasp planner and the ``learned`` method into the registries of the layers below,
which never import this package."""

from dfgrasp.learned import estimator, grasp_planner, method  # noqa: F401  (registration)
