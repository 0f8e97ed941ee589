"""Value types produced by the local perception (Algorithm 1 of the paper)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Ellipse:
    """An ellipse ``[x_c, y_c, a, b, theta]`` in the world frame.

    ``a >= b > 0`` are the semi-axes [m]; ``theta`` [rad] is the direction of the major
    axis, wrapped to ``(-pi/2, pi/2]`` (an ellipse is pi-periodic in its orientation).
    """

    center: tuple[float, float]
    semi_axes: tuple[float, float]
    angle: float

    def as_array(self) -> np.ndarray:
        """``[x_c, y_c, a, b, theta]`` as float64."""
        return np.array([*self.center, *self.semi_axes, self.angle], dtype=np.float64)


@dataclass(frozen=True)
class Track:
    """One tracked obstacle, a row of :class:`PerceptionResult` as an object."""

    track_id: int
    ellipse: Ellipse
    is_dynamic: bool
    velocity: tuple[float, float]
    acceleration: tuple[float, float]
    covariance: np.ndarray = field(repr=False)
    age: int = 0
    missed: int = 0


@dataclass(frozen=True, eq=False)
class PerceptionResult:
    """Tracks after one scan, as parallel arrays (row ``i`` is one track).

    Arrays (``n`` tracks): ``ids (n,) int64``; ``centers (n, 2)`` [m];
    ``semi_axes (n, 2)`` [m] with ``a >= b``; ``angles (n,)`` [rad];
    ``is_dynamic (n,) bool``; ``velocities (n, 2)`` [m/s] and ``accelerations (n, 2)``
    [m/s^2] (zero for static tracks); ``covariances (n, 9, 9)`` of the Kalman state
    ``[x, y, vx, vy, ax, ay, a, b, theta]`` (zero for static tracks); ``ages (n,)``
    scans since first seen; ``missed (n,)`` consecutive scans without a detection
    (:attr:`seen` and :attr:`coasting` say which tracks were detected in this scan).
    ``points (m, 2)`` are this scan's valid points in the world frame and ``labels (m,)``
    their cluster labels (-1 for noise). ``diagnostics`` holds counts (``n_beams``,
    ``n_dropped``, ``n_clusters``, ``n_tracks_capped`` and ``n_detections_capped`` when
    ``max_tracks`` acted, ...) and per-stage timings [s].
    ``cluster_track_ids (k,) int64``: the id of the track that cluster ``j`` (label ``j``)
    was assigned to (every cluster continues or starts a track, except that -1 marks a
    cluster the track cap left without one).
    """

    ids: np.ndarray
    centers: np.ndarray
    semi_axes: np.ndarray
    angles: np.ndarray
    is_dynamic: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    covariances: np.ndarray
    ages: np.ndarray
    missed: np.ndarray
    points: np.ndarray
    labels: np.ndarray
    time: float
    diagnostics: dict[str, float] = field(default_factory=dict)
    cluster_track_ids: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    @property
    def num_tracks(self) -> int:
        return int(self.ids.shape[0])

    @property
    def seen(self) -> np.ndarray:
        """``(n,) bool``: the tracks detected in this scan (``missed == 0``); the others
        are coasting (kept through an occlusion; dynamic ones moved by their Kalman
        prediction, static ones where they were last seen)."""
        return self.missed == 0

    @property
    def coasting(self) -> np.ndarray:
        """``(n,) bool``: the tracks not detected in this scan (see :attr:`seen`)."""
        return self.missed > 0

    @property
    def ellipses(self) -> np.ndarray:
        """``(n, 5)`` array of ``[x_c, y_c, a, b, theta]``."""
        return np.column_stack((self.centers, self.semi_axes, self.angles))

    @property
    def tracks(self) -> list[Track]:
        """The tracks as objects (convenient, not for the hot path)."""
        return [
            Track(
                track_id=int(self.ids[i]),
                ellipse=Ellipse(
                    center=(float(self.centers[i, 0]), float(self.centers[i, 1])),
                    semi_axes=(float(self.semi_axes[i, 0]), float(self.semi_axes[i, 1])),
                    angle=float(self.angles[i]),
                ),
                is_dynamic=bool(self.is_dynamic[i]),
                velocity=(float(self.velocities[i, 0]), float(self.velocities[i, 1])),
                acceleration=(float(self.accelerations[i, 0]), float(self.accelerations[i, 1])),
                covariance=self.covariances[i].copy(),
                age=int(self.ages[i]),
                missed=int(self.missed[i]),
            )
            for i in range(self.num_tracks)
        ]
