"""What the safety filter hands its backup MPC: the most critical tracks' predicted ellipses."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from zcbf_gym.perception.types import PerceptionResult


def backup_obstacles(
    tracks: PerceptionResult,
    h: np.ndarray,
    predict: Callable[[int, float], np.ndarray],
    horizon: int,
    dt: float,
    max_obstacles: int,
) -> tuple[np.ndarray, bool]:
    """``(obstacles (m, horizon + 1, 5), capped)`` for :meth:`SafeMPC.solve`.

    The ``m <= max_obstacles`` tracks with the smallest barrier values ``h`` fill the MPC's
    slots (``capped``: some were left out); row 0 is the ellipse now, rows 1.. the
    prediction ``predict(horizon, dt)`` [s] k steps ahead.

    Raises:
        ValueError: the prediction has the wrong shape (the filter catches it).
    """
    nearest = np.argsort(h, kind="stable")[:max_obstacles]
    obstacles = np.empty((nearest.size, horizon + 1, 5))
    obstacles[:, 0] = tracks.ellipses[nearest]
    if nearest.size:
        predicted = np.asarray(predict(horizon, dt), dtype=np.float64)
        if predicted.shape != (tracks.num_tracks, horizon, 5):
            raise ValueError(f"predictions have shape {predicted.shape}")
        obstacles[:, 1:] = predicted[nearest]
    return obstacles, nearest.size < h.size
