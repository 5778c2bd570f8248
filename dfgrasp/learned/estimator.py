"""The ``learned`` and ``learned-fused`` volume estimators: a PointNet over perception's cloud,
registered into perception's ``ESTIMATORS``.

The model sees only the cleaned cloud and the table height that perception hands every
estimator (its fixed subset of points and that subset's hand features over its scale,
``features``); the checkpoint is loaded once per process and checked (``checkpoint``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dfgrasp.learned.checkpoint import LoadedModels, checkpoint_path, load_checkpoint
from dfgrasp.learned.features import check_cloud, model_view, shape_features
from dfgrasp.learned.volume_model import Standard, deterministic, predict
from dfgrasp.perception.volume import ESTIMATORS, Estimator, TargetClouds
from dfgrasp.types import VolumeEstimate

_LOADED: dict[Path, LoadedModels] = {}


def loaded_models() -> LoadedModels:
    """The current checkpoint's models (``$DFGRASP_VOLUME_CHECKPOINT`` or the packaged one)."""
    path = checkpoint_path()
    if path not in _LOADED:
        deterministic(1)
        _LOADED[path] = load_checkpoint(path)
    return _LOADED[path]


def learned_volume(model: str, points: np.ndarray, table_z_m: float) -> float:
    """Volume in m^3 that ``model`` (``learned`` or ``learned-fused``) predicts for a cloud."""
    check_cloud(points, "fused" if model.endswith("fused") else "primary-view")
    loaded = loaded_models()
    cloud, features = model_view(points, table_z_m)
    entry = loaded.payload["models"][model]
    scale = Standard.from_state(entry["features"]) if "features" in entry else None
    return float(predict(loaded.models[model], Standard.from_state(entry["target"]), cloud[None],
                         None if scale is None else shape_features(cloud, features)[None],
                         scale)[0])


def _estimator(name: str, fused: bool) -> Estimator:
    """The PointNet ``name`` over the primary view's cloud, or the fused one's."""

    def estimate(clouds: TargetClouds) -> VolumeEstimate:
        points = clouds.fused_m if fused else clouds.primary_m
        return VolumeEstimate(name, learned_volume(name, points, clouds.table_z_m))

    return estimate


ESTIMATORS.add("learned", _estimator("learned", fused=False))
ESTIMATORS.add("learned-fused", _estimator("learned-fused", fused=True))
