"""What the learned models see of a target cloud, from perception's output alone.

A cloud is centred on its footprint (x, y minus their mean) and measured up from the table,
in decimetres; the scale is kept, since the volume depends on it. The hand features are the
simple baseline's inputs: the paper's box edges, the height above the table, the spread of the
points and the volume of their hull down to the table; the PointNet's head sees them divided
by the cloud's scale (``shape_features``).
"""

from __future__ import annotations

import numpy as np

from dfgrasp.errors import PerceptionError
from dfgrasp.learned.dataset import resample
from dfgrasp.perception.volume import hull_volume_to_table, oriented_box

MODEL_POINTS = 256  # points per cloud the networks see
SCALE = 10.0  # metres to decimetres: an apple spans about one unit
INFERENCE_SEED = 0  # the fixed subset of a cloud drawn at inference
MIN_POINTS = 4  # a hull and a box need a solid's worth of points
HAND_FEATURES = ("log box edge 1", "log box edge 2", "log box edge 3", "log height",
                 "log spread x", "log spread y", "log spread z", "log hull volume")
LENGTH_POWER = np.array([1, 1, 1, 1, 1, 1, 1, 3])  # each hand feature's power of a length


def check_cloud(points: np.ndarray, what: str) -> None:
    if len(points) < MIN_POINTS:
        raise PerceptionError(f"the learned volume estimator needs a cloud of at least "
                              f"{MIN_POINTS} points; the {what} cloud has {len(points)}")


def centred(points: np.ndarray, table_z_m: float) -> np.ndarray:
    """(..., N, 3) float32: footprint-centred, height above the table, in decimetres."""
    table = np.broadcast_to(np.asarray(table_z_m, dtype=np.float64)[..., None],
                            points.shape[:-2] + (1,))
    offset = np.concatenate([points[..., :2].mean(axis=-2), table], axis=-1)
    return ((points - offset[..., None, :]) * SCALE).astype(np.float32)


def inference_subset(points: np.ndarray) -> np.ndarray:
    """The fixed ``MODEL_POINTS`` of a cloud that the models see (world frame)."""
    return resample(points, MODEL_POINTS, np.random.default_rng(INFERENCE_SEED))


def model_view(points: np.ndarray, table_z_m: float) -> tuple[np.ndarray, np.ndarray]:
    """What the models see of one cloud: its inference subset, centred, and the hand
    features of that subset."""
    subset = inference_subset(points)
    return centred(subset, table_z_m), hand_features(subset, table_z_m)


def shape_features(cloud: np.ndarray, features: np.ndarray) -> np.ndarray:
    """The hand features of a ``centred`` cloud with its size taken out: each divided by the
    power of the cloud's scale (its largest distance from the footprint centre, the scale the
    normalised PointNet divides by). What the PointNet's head sees: the size comes from the
    scale alone, so the head does not read a size outside its training range as a shape."""
    scale_m = np.linalg.norm(cloud, axis=-1).max(axis=-1) / SCALE
    return (features - LENGTH_POWER * np.log(np.maximum(scale_m, 1e-9))[..., None]).astype(
        np.float32)


def hand_features(points: np.ndarray, table_z_m: float) -> np.ndarray:
    """(len(HAND_FEATURES),) float32 for one cloud (world frame, metres)."""
    edges = sorted(oriented_box(points).extents_m, reverse=True)
    height = float(points[:, 2].max()) - table_z_m
    spread = np.std(points, axis=0)
    hull = hull_volume_to_table(points, table_z_m)
    values = np.array([*edges, height, *spread, hull], dtype=np.float64)
    return np.log(np.maximum(values, 1e-9)).astype(np.float32)
