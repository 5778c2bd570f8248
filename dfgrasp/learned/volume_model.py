"""The learned-volume models as inference uses them: built from a checkpoint's config, their
target scalers, and volumes predicted from clouds and features (torch imported on first use,
so that registering the estimators costs no torch import)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from dfgrasp.errors import ConfigError
from dfgrasp.learned.features import HAND_FEATURES

CM3 = 1e6  # targets are log volumes in cm^3


def deterministic(threads: int) -> None:
    import torch  # optional heavy dependency: loaded when a model is first used

    torch.set_num_threads(threads)
    torch.use_deterministic_algorithms(True)


def build_model(kind: str, config: dict[str, Any]):
    from dfgrasp.learned.models import FeatureMLP, PointNet  # deferred: imports torch

    if kind == "pointnet":
        return PointNet(config["widths"], config["head"], config["normalise"],
                        len(HAND_FEATURES) if config["head_features"] else 0)
    if kind == "mlp":
        return FeatureMLP(len(HAND_FEATURES), config["feature_hidden"])
    raise ConfigError(f"unknown learned model kind {kind!r}; known: pointnet, mlp")


@dataclass(frozen=True)
class Standard:
    mean: np.ndarray | float
    std: np.ndarray | float

    @staticmethod
    def of(x: np.ndarray) -> Standard:
        return Standard(x.mean(axis=0), x.std(axis=0) + 1e-6)

    def apply(self, x: np.ndarray) -> np.ndarray:
        return ((x - self.mean) / self.std).astype(np.float32)

    def invert(self, z: np.ndarray) -> np.ndarray:
        return z * self.std + self.mean

    def state(self) -> dict[str, Any]:
        return {"mean": np.asarray(self.mean).tolist(), "std": np.asarray(self.std).tolist()}

    @staticmethod
    def from_state(state: dict[str, Any]) -> Standard:
        return Standard(np.asarray(state["mean"]), np.asarray(state["std"]))


def log_volume(volume_m3: np.ndarray) -> np.ndarray:
    return np.log(np.asarray(volume_m3) * CM3)


def predict(model: Any, target: Standard, clouds: np.ndarray | None = None,
            features: np.ndarray | None = None, scale: Standard | None = None) -> np.ndarray:
    """Volumes (m^3) from a model and its scalers: a PointNet takes ``clouds`` (and, when its
    head has them, their hand ``features``), the MLP the ``features`` alone; ``scale``
    standardises the features."""
    import torch  # optional heavy dependency: loaded when a model is first used

    inputs = [] if clouds is None else [clouds]
    if features is not None:
        inputs.append(features if scale is None else scale.apply(features))
    with torch.no_grad():
        z = model(*(torch.from_numpy(np.ascontiguousarray(x, dtype=np.float32))
                    for x in inputs)).numpy()
    return np.exp(target.invert(z)) / CM3
