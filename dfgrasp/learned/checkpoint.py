"""The learned-volume checkpoint: models, their config, the data's seeds and the metrics.

One file holds the three models (``learned``: PointNet over the primary view, ``learned-fused``:
over the fused cloud, ``features``: the hand-feature MLP). A checkpoint of another format
version or input size is refused with the commands that rebuild it, never half-loaded.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dfgrasp.errors import ConfigError
from dfgrasp.learned.checkpoint_file import read_checked
from dfgrasp.learned.features import HAND_FEATURES, MODEL_POINTS, SCALE
from dfgrasp.learned.volume_model import build_model

CHECKPOINT_FORMAT = 2  # 2: the PointNets' heads see the hand features over the scale
PACKAGED = Path(__file__).parent / "data" / "volume.pt"
ENV = "DFGRASP_VOLUME_CHECKPOINT"
REBUILD = ("bench dataset volume --out data/volume2 --seeds 10 --placements 8 && "
           "bench train volume --data data/volume2 --loco")
MODEL_NAMES = ("learned", "learned-fused", "features")


def checkpoint_path() -> Path:
    """``$DFGRASP_VOLUME_CHECKPOINT`` or the checkpoint shipped in the package."""
    env = os.environ.get(ENV)
    return Path(env) if env else PACKAGED


def input_spec() -> dict[str, Any]:
    """What the code feeds a model; a checkpoint made for other inputs is refused."""
    return {"points": MODEL_POINTS, "point_dims": 3, "scale": SCALE,
            "hand_features": list(HAND_FEATURES)}


def refuse(path: Path, why: str) -> ConfigError:
    return ConfigError(f"learned volume checkpoint {path} {why}; rebuild it with `{REBUILD}` "
                       f"(or point ${ENV} at one that fits)")


def save_checkpoint(path: Path, payload: dict[str, Any]) -> Path:
    import torch

    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"format": CHECKPOINT_FORMAT, "torch": str(torch.__version__), "input": input_spec(),
                **payload}, path)
    return path


@dataclass(frozen=True)
class LoadedModels:
    path: Path
    payload: dict[str, Any]
    models: dict[str, Any]  # name -> torch module in eval mode


def load_checkpoint(path: Path | None = None) -> LoadedModels:
    """Load and check the checkpoint; the models come back in eval mode."""
    path = checkpoint_path() if path is None else Path(path)
    payload = read_checked(path, CHECKPOINT_FORMAT, input_spec(), refuse)
    models = {}
    for name in MODEL_NAMES:
        entry = payload.get("models", {}).get(name)
        if entry is None:
            raise refuse(path, f"has no model {name!r}")
        model = build_model(entry["kind"], payload["config"])
        try:
            model.load_state_dict(entry["state"])
        except RuntimeError as exc:
            raise refuse(path, f"does not fit model {name!r}: {exc}") from None
        models[name] = model.eval()
    return LoadedModels(path, payload, models)
