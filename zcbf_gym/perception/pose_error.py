"""The sensor pose's error in the motion test's evidence (for step 4 on a moving robot).

The registered velocity of a track (:mod:`zcbf_gym.perception.reference_scans`) compares
its points in two scans, both put in the world frame with their sensor poses. Whatever
error the *relative* pose of the two scans has moves every point of the track alike: a
translation error ``dt`` moves them by ``dt``, a heading error ``dtheta`` by
``r dtheta`` across the line of sight at range ``r``. The registration's own noise model
(``registration_std`` per point) averages over the points and knows nothing of it, so on
a moving robot a wall chunk 5 m away reads as moving at a few cm/s with high
significance (measured on the CARMEN log freiburg-079: 17 % of the track-frames of a
static building turned dynamic).

Model: the relative pose error of two scans grows with the robot's motion between them
(odometry and scan matching both err in proportion to the motion), so in velocity terms
(displacement over the time between the scans) it is a fixed share of the robot's own
velocity, whatever the number of scans between the two:

    S_v = (k_t |u|)^2 I + ((k_r |w| + k_d |u|) r)^2 q q^T,

with ``u`` [m/s] and ``w`` [rad/s] the robot's translational and yaw rates over the last
scan period, ``q`` the unit direction across the line of sight to the track and ``r`` its
range. On top of that each pose has an independent jitter (``sigma_j`` [m] and
``sigma_h`` [rad], scan matching noise even while the robot stands: on freiburg-079 the
standing robot's SLAM heading jumps by up to 0.025 rad between scans, which moved wall
chunks 1.3 m away at "1-2 m/s"), which over the span ``s`` [s] between the two scans adds
``2 (sigma_j^2 I + sigma_h^2 r^2 q q^T) / s^2``. The evidence's information ``J``
becomes ``(I + J S_v)^-1 J`` (the information of
``v`` with the pose error added to its covariance; well defined for the rank-one ``J`` of
a wall chunk, whose normal it keeps). On a standing robot only the jitter acts.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from zcbf_gym.perception.config import PerceptionConfig


class PoseErrorModel:
    """The pose error settings of a config and the sensor's last pose, for
    :meth:`apply` once per scan (:class:`~zcbf_gym.perception.tracking.TrackTable`).

    Args:
        config: the perception parameters (``pose_*``).
    """

    def __init__(self, config: PerceptionConfig) -> None:
        self.errors = (
            config.pose_translation_error,
            config.pose_heading_error,
            config.pose_heading_error_per_metre,
            config.pose_jitter,
            config.pose_heading_jitter,
        )
        self.reset()

    def reset(self) -> None:
        """No last pose."""
        self._pose: np.ndarray | None = None

    def apply(
        self,
        information: np.ndarray,
        centers: np.ndarray,
        pose: np.ndarray | None,
        dt: float,
        spans: Callable[[], np.ndarray],
    ) -> np.ndarray:
        """:func:`with_pose_error` for the sensor at ``pose (3,)`` (``None`` or a position
        ``(2,)``: no pose error), ``dt`` [s] after the last one; ``spans()`` gives the
        evidence's spans [s] (asked only when a term is set)."""
        if pose is None or pose.shape[0] < 3:
            return information
        speed, yaw_rate = robot_rates(pose, self._pose, dt)
        self._pose = pose.copy()
        if not any(self.errors):
            return information
        return with_pose_error(information, centers, pose, speed, yaw_rate, spans(), self.errors)


def robot_rates(pose: np.ndarray, previous: np.ndarray | None, dt: float) -> tuple[float, float]:
    """``(|u| [m/s], |w| [rad/s])`` of the sensor between two poses ``(x, y, theta)``
    ``dt`` [s] apart; zero without a previous pose or without elapsed time."""
    if previous is None or not dt > 0.0:
        return 0.0, 0.0
    turn = math.remainder(float(pose[2] - previous[2]), math.tau)
    return math.hypot(pose[0] - previous[0], pose[1] - previous[1]) / dt, abs(turn) / dt


def with_pose_error(
    information: np.ndarray,
    centers: np.ndarray,
    sensor: np.ndarray,
    speed: float,
    yaw_rate: float,
    spans: np.ndarray,
    errors: tuple[float, float, float, float, float],
) -> np.ndarray:
    """``information (r, 2, 2)`` [s^2/m^2] of velocities of tracks at ``centers (r, 2)``
    [m], measured over ``spans (r,)`` [s], with the pose error of a sensor at ``sensor
    (2,)`` [m] moving at ``speed`` [m/s] and ``yaw_rate`` [rad/s] added (module
    docstring). ``errors``: ``(translation share [-], heading per radian [-], heading per
    metre [rad/m], translation jitter [m], heading jitter [rad])``. The input itself when
    every term is zero."""
    translation, heading, per_metre, jitter, heading_jitter = errors
    sigma_translation = translation * speed
    sigma_heading = heading * yaw_rate + per_metre * speed
    if information.shape[0] == 0 or not (
        sigma_translation or sigma_heading or jitter or heading_jitter
    ):
        return information
    # Two independent poses' jitter, over the span: 2 sigma^2 / span^2 in velocity terms.
    per_span = 2.0 / (spans * spans)
    s_translation = sigma_translation * sigma_translation + per_span * jitter * jitter
    s_heading = sigma_heading * sigma_heading + per_span * heading_jitter * heading_jitter
    # Across the line of sight, scaled by the range: |lever| = r, so lever lever^T = r^2 q q^T.
    lever_x = -(centers[:, 1] - sensor[1])
    lever_y = centers[:, 0] - sensor[0]
    sxx = s_translation + s_heading * lever_x * lever_x
    sxy = s_heading * lever_x * lever_y
    syy = s_translation + s_heading * lever_y * lever_y
    jxx, jxy, jyy = information[:, 0, 0], information[:, 0, 1], information[:, 1, 1]
    # M = I + J S (2x2, invertible: J S has eigenvalues >= 0); the result M^-1 J.
    mxx = 1.0 + jxx * sxx + jxy * sxy
    mxy = jxx * sxy + jxy * syy
    myx = jxy * sxx + jyy * sxy
    myy = 1.0 + jxy * sxy + jyy * syy
    determinant = mxx * myy - mxy * myx
    out = np.empty_like(information)
    out[:, 0, 0] = (myy * jxx - mxy * jxy) / determinant
    out[:, 0, 1] = (myy * jxy - mxy * jyy) / determinant
    out[:, 1, 0] = (mxx * jxy - myx * jxx) / determinant
    out[:, 1, 1] = (mxx * jyy - myx * jxy) / determinant
    # Symmetric in exact arithmetic; keep it so to the bit for the window sums.
    symmetric = 0.5 * (out[:, 0, 1] + out[:, 1, 0])
    out[:, 0, 1] = out[:, 1, 0] = symmetric
    return out
