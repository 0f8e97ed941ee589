"""The free-space test: returns where an earlier scan saw through, and the reverse.

A LiDAR ray that returns at range ``r`` says two things: something is at ``r``, and the
space before it is empty. A static surface never stands where an earlier ray passed (it
would have stopped that ray), and never vanishes from where an earlier ray hit it. So a
point of this scan that lies, seen from an earlier scan's origin, clearly in front of
every ray of that scan around its bearing ("intruding"), or a point of the earlier scan
that every ray of this scan around its bearing passes clearly beyond ("vacated"), is on
a surface that moved -- or on one that came into sight where the earlier scan saw
through, which :mod:`zcbf_gym.perception.free_space_evidence` tells apart by waiting.
The test needs no registration, no track history and no shape, so it holds where the
registration does not: a wall chunk whose cut ends slide along the wall as the robot
drives gives no free-space evidence.

A scan's rays are its beams as they were taken (:func:`sweep_rays`): beam ``i`` leaves
the sensor's position at its own instant along its own world bearing, both linear in
``i`` over a sweep (the constant motion of :mod:`zcbf_gym.perception.deskew`), so the
rays around a query's bearing are found by one division, with no table to sort. The
test is conservative on purpose: a query is judged against every ray within its window
(the bracketing beams, widened by the heading and position tolerances) and moved only if
every one of them passes it by more than the margin; an invalid reading blocks its ray
unless it says "no return" (``+inf``: free up to ``range_max``, as REP 117 defines it),
and a query without rays on both sides of its bearing (beyond the field of view) is not
judged. The margin grows with the range as the sensor's noise does
(:class:`FreeSpaceConfig`).

Backends: :func:`see_through` and :func:`scan_evidence` are the numpy reference; with
``backend="numba"`` :mod:`zcbf_gym.perception.kernels.free_space` computes the same flags
bit for bit (``tests/perception/test_free_space.py`` compares them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from zcbf_gym.common.validation import NON_NEGATIVE, POSITIVE, check_typed_fields
from zcbf_gym.perception.kernels import free_space as kernels

MAX_HALF_WINDOW = kernels.MAX_HALF_WINDOW
TWO_PI = 2.0 * math.pi
MAX_WINDOW_RAYS = kernels.MAX_WINDOW_RAYS
"""Most rays in one query's window; a wider window judges nothing (a bounded worst case
for scans of tiny increments, whose beams all point one way)."""
MIN_STEP = kernels.MIN_STEP
MAX_TURNS = kernels.MAX_TURNS
"""Largest sweep [turns] the test takes (a turn and a quarter: a full sweep on a turning
robot); the rays of a longer one meet again and judge nothing."""
"""Largest half-width [rad] of a query's window of reference rays (points very near the
origin, whose position tolerance would span the whole scan)."""


@dataclass(frozen=True)
class FreeSpaceConfig:
    """Parameters of the free-space evidence (``PerceptionConfig.free_space``).

    The defaults suit a Hokuyo-class sensor (1 cm + 1 % of the range) on odometry or SLAM
    poses; set the two noise terms to your sensor's datasheet values.

    Args:
        lag: the reference scan is the newest one at least this old [s] (> 0). A mover at
            0.5 m/s goes 15 cm in 0.3 s, about the margin at 2 m; longer lags see slower
            motion but let more of the scene change view.
        veto_lag: the second reference, the newest scan at least this old [s] (>=
            ``lag``), for the veto: an obstacle at 0.3 m/s moves 0.3 m in 1 s, clearly
            more than the margin, though only 9 cm in ``lag``.
        max_lag: no evidence from a reference older than this [s] (>= ``veto_lag``): a
            slow sensor (the CARMEN log aces, 0.5 Hz) gives none, and keeps the
            registration alone.
        margin: range margin [m] (>= 0) beyond the noise term: pose jitter, mixed pixels.
        noise_sigmas: how many range standard deviations the margin adds (>= 0).
        range_noise_std: the sensor's range standard deviation at 0 m [m] (>= 0)
            (a datasheet value; the simulator's ``LidarConfig.noise_std``).
        range_noise_per_metre: its growth per metre of range [m/m] (>= 0)
            (``LidarConfig.noise_per_metre``).
        angle_tolerance: heading error [rad] (>= 0) between the two scans' poses that the
            window of rays around a query covers.
        position_tolerance: position error [m] (>= 0) the window covers (as an angle at
            the query's range): the pose error over the lag plus the sensor's motion
            within one sweep that the mid-sweep origin leaves.
        min_points: fewest moved points of a track for evidence in a scan (>= 1): a
            single mixed pixel or a thin leg missed by the reference beams gives none.
        min_fraction: fewest moved points as a share of the judged ones (in [0, 1]).
        veto: cancel a registration verdict "moving" of a track that shows no free-space
            evidence although its registered speed would have moved it ``veto_factor``
            margins over the ``veto_lag`` reference's age
            (:func:`~zcbf_gym.perception.free_space_evidence.verdicts`).
        veto_factor: that many margins (> 0).
    """

    lag: float = 0.3
    veto_lag: float = 1.0
    max_lag: float = 1.5
    margin: float = 0.03
    noise_sigmas: float = 2.0
    range_noise_std: float = 0.01
    range_noise_per_metre: float = 0.01
    angle_tolerance: float = 0.01
    position_tolerance: float = 0.02
    min_points: int = 3
    min_fraction: float = 0.25
    veto: bool = True
    veto_factor: float = 1.5

    def __post_init__(self) -> None:
        bounds = {name: NON_NEGATIVE for name in self._NON_NEGATIVE}
        check_typed_fields(
            self,
            {
                **bounds,
                "lag": POSITIVE,
                "veto_lag": {"low": self.lag},
                "max_lag": {"low": self.veto_lag},
                "veto_factor": POSITIVE,
                "min_fraction": {"low": 0.0, "high": 1.0},
                "min_points": {"low": 1, "high": 10_000},
            },
        )

    _NON_NEGATIVE = (
        "margin",
        "noise_sigmas",
        "range_noise_std",
        "range_noise_per_metre",
        "angle_tolerance",
        "position_tolerance",
    )

    def parameters(self, increment: float) -> np.ndarray:
        """The kernels' parameter vector for beams ``increment`` [rad] apart."""
        return np.array(
            [
                1.5 * abs(increment) + self.angle_tolerance,
                self.position_tolerance,
                self.margin + self.noise_sigmas * self.range_noise_std,
                self.noise_sigmas * self.range_noise_per_metre,
            ]
        )

    def range_margin(self, ranges: np.ndarray) -> np.ndarray:
        """Margin [m] at ``ranges`` [m]: ``margin + noise_sigmas (std + per_metre r)``."""
        base = self.margin + self.noise_sigmas * self.range_noise_std
        return base + self.noise_sigmas * self.range_noise_per_metre * ranges


def sweep_rays(
    ranges: np.ndarray,
    range_min: float,
    range_max: float,
    angle_min: float,
    increment: float,
    pose: np.ndarray,
    motion: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """A scan's rays: ``(ray ranges (n,) [m], geometry (6,))`` (the kernel of the same
    name takes the same arguments).

    ``ranges`` as measured within ``[range_min, range_max]``; a valid reading is its ray's
    length, "no return" (``+inf`` or beyond ``range_max``) a ray of ``range_max``, any
    other invalid reading (NaN, ``-inf``, below ``range_min``) a ray of 0 that blocks.
    ``angle_min``, ``increment`` [rad] in the sensor frame; ``pose (3,)`` the sensor pose
    of every beam when ``motion`` is empty; with ``motion = (vx, vy, w, first_offset,
    time_increment)`` (the world-frame rates of
    :func:`~zcbf_gym.perception.deskew.sensor_rates`, beam 0's time relative to the
    pose's of :func:`~zcbf_gym.perception.deskew.first_beam_offset` [s], the time between
    beams [s]) beam ``i`` leaves from ``pose + rates tau_i``, ``tau_i = first_offset + i
    time_increment``, as the deskewing puts its point.

    ``geometry = (bearing of beam 0, bearing step per beam, x, y of beam 0's origin, x, y
    step of the origin per beam)``, world frame.
    """
    valid = (ranges >= range_min) & (ranges <= range_max)
    rays = np.where(valid, ranges, np.where(ranges > range_max, range_max, 0.0))
    bearing, step = angle_min + float(pose[2]), increment
    origin, origin_step = np.asarray(pose[:2], dtype=float), np.zeros(2)
    if motion.shape[0]:
        rates, first_offset, time_increment = motion[:3], motion[3], motion[4]
        bearing += rates[2] * first_offset
        step += rates[2] * time_increment
        origin = origin + rates[:2] * first_offset
        origin_step = rates[:2] * time_increment
    return rays, np.array([bearing, step, *origin, *origin_step])


def see_through(
    points: np.ndarray, rays: np.ndarray, geometry: np.ndarray, parameters: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Which ``points (q, 2)`` [m] the rays of :func:`sweep_rays` judge (rays on both sides
    of the bearing within the window) and pass clearly beyond (every ray in the window
    longer than the point's distance from the ray's origin plus the margin).
    ``parameters``: :meth:`FreeSpaceConfig.parameters`.

    Returns ``(judged (q,), moved (q,))`` bool.
    """
    n = rays.shape[0]
    lo, hi, u = _windows(points, n, geometry, parameters)
    moved = np.ones(points.shape[0], dtype=bool)
    below = np.zeros((2, points.shape[0]), dtype=bool)
    above = np.zeros((2, points.shape[0]), dtype=bool)
    width = int(np.max(hi - lo, initial=-1)) + 1
    for offset in range(width):
        index = lo + offset
        inside = (index <= hi) & (index >= 0) & (index < n)
        below |= inside & (index <= u)
        above |= inside & (index >= u)
        safe = np.where(inside, index, 0)
        ox = geometry[2] + safe * geometry[4]
        oy = geometry[3] + safe * geometry[5]
        rx, ry = points[:, 0] - ox, points[:, 1] - oy
        # rays > d (1 + per_metre) + margin, compared squared as the kernel does
        reach = (rays[safe] - parameters[2]) / (1.0 + parameters[3])
        passes = (reach > 0.0) & (reach * reach > rx * rx + ry * ry)
        moved &= np.all(~inside | passes, axis=0)
    judged = below.any(axis=0) & above.any(axis=0)
    return judged, judged & moved


def _windows(
    points: np.ndarray, n: int, geometry: np.ndarray, parameters: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per query, the two candidate index ranges ``lo..hi`` (each ``(2, q)`` int64: the
    bearing as is and one turn back, for sweeps that cross their seam) and the fractional
    beam index ``u (2, q)`` of its bearing, all as in the kernel."""
    bearing, step = geometry[0], geometry[1]
    magnitude = abs(step)
    # A sweep whose turning cancels its increment has all beams one way: nothing judged.
    degenerate = not magnitude > MIN_STEP
    if degenerate:
        step = magnitude = 1.0
    # The bearing from mid-sweep picks the beam the query is nearest to; the bearing from
    # that beam's own origin (a sweep moves it, 10 cm for a 5 Hz sensor at 1 m/s) is the
    # one that tells which rays pass on either side.
    beam = np.full(points.shape[0], 0.5 * (n - 1))
    if geometry[4] != 0.0 or geometry[5] != 0.0:
        beam = np.clip(np.floor(_beam_index(points, beam, geometry)), 0, n - 1)
    ox = geometry[2] + beam * geometry[4]
    oy = geometry[3] + beam * geometry[5]
    dx, dy = points[:, 0] - ox, points[:, 1] - oy
    beta = np.arctan2(dy, dx)
    distance = np.sqrt(dx * dx + dy * dy)
    half = np.minimum(parameters[0] + parameters[1] / np.maximum(distance, 1e-6), MAX_HALF_WINDOW)
    delta = beta - bearing if step > 0.0 else bearing - beta
    delta = delta - TWO_PI * np.floor(delta / TWO_PI)
    u = np.stack((delta / magnitude, (delta - TWO_PI) / magnitude))
    # Clipped before the casts (a 1e-12 rad increment would overflow them) and capped:
    # a window of more than MAX_WINDOW_RAYS rays, or a sweep over more than a turn and a
    # quarter (its rays meet again), judges nothing.
    lo = np.ceil(np.clip(u - half / magnitude, -1.0, n)).astype(np.int64)
    hi = np.floor(np.clip(u + half / magnitude, -1.0, n)).astype(np.int64)
    if degenerate or n * magnitude > MAX_TURNS * TWO_PI:
        hi = lo - 1
    hi = np.where(hi - lo >= MAX_WINDOW_RAYS, lo - 1, hi)
    return lo, hi, u


def _beam_index(points: np.ndarray, beam: np.ndarray, geometry: np.ndarray) -> np.ndarray:
    """The fractional beam index of each point's bearing seen from beam ``beam``'s origin
    (in ``[0, 2 pi / |step|)``)."""
    bearing, step = geometry[0], geometry[1]
    dx = points[:, 0] - (geometry[2] + beam * geometry[4])
    dy = points[:, 1] - (geometry[3] + beam * geometry[5])
    beta = np.arctan2(dy, dx)
    delta = beta - bearing if step > 0.0 else bearing - beta
    return (delta - TWO_PI * np.floor(delta / TWO_PI)) / max(abs(step), MIN_STEP)


def scan_evidence(
    current: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    reference: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    labels: tuple[np.ndarray, int, np.ndarray, int],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Both directions of the test between two scans, each ``(points, rays, geometry,
    parameters)`` (:func:`sweep_rays`, :meth:`FreeSpaceConfig.parameters`), counted per
    cluster: ``labels = (this scan's labels, its cluster count, the reference's labels,
    its cluster count)``.

    Returns ``(judged, intruding)`` point counts of this scan's clusters against the
    reference and ``(judged, vacated)`` point counts of the reference's clusters against
    this scan.
    """
    counts = []
    for (points, *_), rays, (cluster_labels, n_clusters) in (
        (current, reference, labels[:2]),
        (reference, current, labels[2:]),
    ):
        judged, moved = see_through(points, *rays[1:])
        clustered = cluster_labels >= 0
        counts.append(np.bincount(cluster_labels[clustered & judged], minlength=n_clusters))
        counts.append(np.bincount(cluster_labels[clustered & moved], minlength=n_clusters))
    return counts[0], counts[1], counts[2], counts[3]


def cut_chunks(labels: np.ndarray, n_clusters: int, dbscan_labels: np.ndarray) -> np.ndarray:
    """``(n_clusters,)`` bool: which clusters of ``labels`` are one of several chunks of a
    DBSCAN cluster ``dbscan_labels`` (:mod:`.segmentation`: a piece of a longer surface)."""
    if n_clusters == 0:
        return np.zeros(0, dtype=bool)
    parent = np.full(n_clusters, -1, dtype=np.int64)
    clustered = labels >= 0
    parent[labels[clustered]] = dbscan_labels[clustered]
    chunks = np.bincount(parent[parent >= 0], minlength=int(parent.max()) + 1)
    return (parent >= 0) & (chunks[np.maximum(parent, 0)] > 1)
