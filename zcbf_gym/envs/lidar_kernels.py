"""The LiDAR ray cast compiled with numba: the default backend of :class:`.lidar.Lidar`.

The same arithmetic as the numpy reference (``LidarConfig.backend == "numpy"``), done
candidate by candidate instead of in array passes: every wall, polygon edge and circle in
front of the sensor and within reach gets the interval of beam indices its bearings span
(widened by one beam on either side, tested on its periodic images), and only those beams
are intersected with it. The numpy version spends most of its time in per-call overhead
of ~60 small ufunc calls; here one call does the whole scan.

Shapes come as flat tables (see :class:`~zcbf_gym.envs.world.ShapeTables`): edge end
points relative to their owner's centre, the owner row into ``centres`` (the last row is
the origin, owner of the walls), the polygons' edge ranges and the circles.
"""

from __future__ import annotations

import math

import numpy as np

from zcbf_gym.common.jit import kernel

TWO_PI = 2.0 * math.pi


@kernel
def sensor_inside(
    px: float,
    py: float,
    centres: np.ndarray,
    seg_start: np.ndarray,
    seg_normal: np.ndarray,
    seg_owner: np.ndarray,
    poly_bounds: np.ndarray,
    circle_owner: np.ndarray,
    circle_radius: np.ndarray,
) -> bool:
    """Whether ``(px, py)`` is inside (or on) a polygon or a circle (walls excluded).

    ``poly_bounds[j] .. poly_bounds[j + 1]`` are polygon ``j``'s edge rows (edges before
    ``poly_bounds[0]`` are walls). Inside a convex polygon: behind none of its edges.
    """
    for j in range(poly_bounds.shape[0] - 1):
        behind_all = True
        for e in range(poly_bounds[j], poly_bounds[j + 1]):
            owner = seg_owner[e]
            ax = (centres[owner, 0] - px) + seg_start[e, 0]
            ay = (centres[owner, 1] - py) + seg_start[e, 1]
            if ax * seg_normal[e, 0] + ay * seg_normal[e, 1] > 0.0:
                behind_all = False
                break
        if behind_all:
            return True
    for j in range(circle_owner.shape[0]):
        owner = circle_owner[j]
        if math.hypot(centres[owner, 0] - px, centres[owner, 1] - py) <= circle_radius[j]:
            return True
    return False


@kernel
def _beam_interval(
    high: float, low: float, full: bool, clockwise: bool, beams_per_radian: float
) -> tuple[float, float]:
    """Beam-index interval ``[index, index_end]`` of bearings from ``low`` ccw to ``high``."""
    width = TWO_PI if full else (high - low) % TWO_PI
    width *= beams_per_radian
    index = -high * beams_per_radian if clockwise else low * beams_per_radian
    return index, index + width


@kernel
def cast_rays(
    px: float,
    py: float,
    heading: float,
    centres: np.ndarray,
    seg_start: np.ndarray,
    seg_end: np.ndarray,
    seg_normal: np.ndarray,
    seg_owner: np.ndarray,
    circle_owner: np.ndarray,
    circle_radius: np.ndarray,
    beam_cos: np.ndarray,
    beam_sin: np.ndarray,
    increment: float,
    period: float,
    range_min: float,
    range_max: float,
    ranges: np.ndarray,
) -> None:
    """Range [m] of every beam into ``ranges``, with the sensor's limits applied:
    ``+inf`` where nothing is hit within ``range_max``, ``-inf`` below ``range_min`` (as
    :meth:`~zcbf_gym.envs.lidar_model.ScanOutput.finish` does, which then has nothing
    left to do on a noise-free scan).

    Args:
        px, py: sensor position [m]; it must be outside every obstacle
            (:func:`sensor_inside`).
        heading: world bearing of beam 0 [rad].
        centres: ``(n + 1, 2)`` obstacle centres [m], then the origin (the walls' owner).
        seg_start, seg_end: ``(m, 2)`` edge end points relative to their owner [m]; walls
            run clockwise, polygons counter-clockwise, so every front face looks outwards.
        seg_normal: ``(m, 2)`` ``(-E_y, E_x)`` of each edge ``E = end - start``.
        seg_owner: ``(m,)`` owner row of each edge in ``centres``.
        circle_owner, circle_radius: ``(k,)`` circles' rows in ``centres`` and radii [m].
        beam_cos, beam_sin: ``(num_beams,)`` beam directions in the frame of beam 0.
        increment: signed angle between beams [rad] (negative: clockwise scan).
        period: beams per full turn (``num_beams`` for a full circle, else 2 pi / |inc|).
        range_min, range_max: valid range limits [m] (geometry beyond ``range_max`` is
            not even intersected).
        ranges: ``(num_beams,)`` output.
    """
    ranges[:] = np.inf
    c, s = math.cos(heading), math.sin(heading)
    beams = ranges.shape[0]
    beams_per_radian = 1.0 / abs(increment)
    clockwise = increment < 0.0
    for e in range(seg_owner.shape[0]):
        owner = seg_owner[e]
        rx, ry = centres[owner, 0] - px, centres[owner, 1] - py
        ax, ay = rx + seg_start[e, 0], ry + seg_start[e, 1]
        bx, by = rx + seg_end[e, 0], ry + seg_end[e, 1]
        facing = ax * seg_normal[e, 0] + ay * seg_normal[e, 1]  # C = E x A
        edge_length = math.hypot(seg_normal[e, 0], seg_normal[e, 1])
        if facing < 0.0 or math.hypot(ax + bx, ay + by) > 2.0 * range_max + edge_length:
            continue  # back face, or every point of it beyond reach
        a0, a1 = ax * c + ay * s, -ax * s + ay * c  # frame of beam 0
        b0, b1 = bx * c + by * s, -bx * s + by * c
        index, index_end = _beam_interval(
            math.atan2(a1, a0),
            math.atan2(b1, b0),
            facing <= 1e-9 * edge_length,  # its line passes by the sensor: every beam
            clockwise,
            beams_per_radian,
        )
        for shift in (period, 0.0, -period):
            first = int(max(index - 1.0 + shift, 0.0))
            stop = int(min(index_end + 2.0 + shift, beams))
            for i in range(first, stop):
                dx, dy = beam_cos[i], beam_sin[i]
                numer = -dy * a0 + dx * a1  # N = d x A
                other = dy * b0 - dx * b1  # M = B x d
                if numer >= 0.0 and other >= 0.0:
                    t = facing / (numer + other)
                    if t < ranges[i]:  # False for NaN (0 / 0): never a hit
                        ranges[i] = t
    for j in range(circle_owner.shape[0]):
        owner, radius = circle_owner[j], circle_radius[j]
        qx, qy = centres[owner, 0] - px, centres[owner, 1] - py
        distance = math.hypot(qx, qy)
        if distance > range_max + radius:
            continue
        p0, p1 = qx * c + qy * s, -qx * s + qy * c
        bearing = math.atan2(p1, p0)
        half = math.asin(radius / distance)
        index, index_end = _beam_interval(
            bearing + half, bearing - half, False, clockwise, beams_per_radian
        )
        for shift in (period, 0.0, -period):
            first = int(max(index - 1.0 + shift, 0.0))
            stop = int(min(index_end + 2.0 + shift, beams))
            for i in range(first, stop):
                dx, dy = beam_cos[i], beam_sin[i]
                along = dx * p0 + dy * p1  # b = d . P
                across = dy * p0 - dx * p1  # -h = P x d
                square = (radius - across) * (radius + across)
                if square >= 0.0:
                    t = along - math.sqrt(square)
                    if 0.0 <= t < ranges[i]:
                        ranges[i] = t
    for i in range(beams):
        if ranges[i] > range_max:
            ranges[i] = np.inf
        elif ranges[i] < range_min:
            ranges[i] = -np.inf


@kernel
def encode_scan(ranges: np.ndarray, range_min: float, range_max: float, out: np.ndarray) -> None:
    """The scan field of the observation into ``out[:len(ranges)]`` (float32): as
    :meth:`zcbf_gym.common.ObservationLayout.encode`, ``range / range_max``, and 1.0 for
    a beam without a valid return (``inf``, ``NaN``, outside the range limits). One call
    instead of five numpy passes and a boolean-mask assignment."""
    for i in range(ranges.shape[0]):
        r = ranges[i]
        out[i] = r / range_max if range_min <= r <= range_max else 1.0


@kernel
def sweep_poses(
    taus: np.ndarray,
    history_pose: np.ndarray,
    history_input: np.ndarray,
    period: float,
    mount_x: float,
    mount_y: float,
    mount_yaw: float,
    out: np.ndarray,
) -> None:
    """Sensor pose of every beam of a sweep into ``out`` ``(num_beams, 3)``.

    Beam ``i`` was taken ``taus[i]`` [s] before now. ``history_pose[k]`` is the robot's
    true pose (x, y, unwrapped theta) at the end of the ``k``-th last control period
    (row 0: now) and ``history_input[k]`` the input (v [m/s], w [rad/s]) held during it,
    so the pose ``tau`` before now lies on the arc of period ``k = tau // period``, run
    backwards from its end for ``tau - k * period``; past the history the robot stood
    still (rows beyond the episode's start hold the start pose and a zero input). The
    mount ``(x [m], y [m], yaw [rad])`` in the robot frame is composed on top.
    """
    rows = history_pose.shape[0]
    for i in range(taus.shape[0]):
        k = min(int(taus[i] / period), rows - 1)
        back = taus[i] - k * period
        x, y, theta = history_pose[k, 0], history_pose[k, 1], history_pose[k, 2]
        v, w = history_input[k, 0], history_input[k, 1]
        turn = -w * back
        if abs(turn) < 1e-9:  # the Taylor limit, as unicycle_arc
            forward = -v * back * (1.0 - turn * turn / 6.0)
            lateral = -v * back * (turn / 2.0)
        else:
            forward = v / w * math.sin(turn)
            lateral = v / w * 2.0 * math.sin(0.5 * turn) ** 2
        c, s = math.cos(theta), math.sin(theta)
        x += forward * c - lateral * s
        y += forward * s + lateral * c
        theta += turn
        c, s = math.cos(theta), math.sin(theta)
        out[i, 0] = x + c * mount_x - s * mount_y
        out[i, 1] = y + s * mount_x + c * mount_y
        out[i, 2] = theta + mount_yaw


@kernel
def cast_rays_from(
    origins: np.ndarray,
    beam_angles: np.ndarray,
    taus: np.ndarray,
    centres: np.ndarray,
    velocities: np.ndarray,
    seg_start: np.ndarray,
    seg_end: np.ndarray,
    seg_normal: np.ndarray,
    seg_owner: np.ndarray,
    circle_owner: np.ndarray,
    circle_radius: np.ndarray,
    range_min: float,
    range_max: float,
    ranges: np.ndarray,
) -> None:
    """Range [m] of every beam cast from its own pose and instant (a skewed sweep).

    Beam ``i`` starts at ``origins[i, :2]`` and points at world bearing ``origins[i, 2]
    + beam_angles[i]``; it sees every obstacle ``tau = taus[i]`` [s] before now, its
    centre moved back along its current velocity (``centres - tau * velocities``, the
    walls' row has zero velocity). No angular culling (the origins differ from beam to
    beam): every front-facing edge and every circle within reach of the beam's origin is
    intersected, ``O(beams x edges)`` tests. Range limits as :func:`cast_rays`.
    """
    for i in range(ranges.shape[0]):
        px, py, tau = origins[i, 0], origins[i, 1], taus[i]
        bearing = origins[i, 2] + beam_angles[i]
        dx, dy = math.cos(bearing), math.sin(bearing)
        best = np.inf
        for e in range(seg_owner.shape[0]):
            owner = seg_owner[e]
            rx = centres[owner, 0] - tau * velocities[owner, 0] - px
            ry = centres[owner, 1] - tau * velocities[owner, 1] - py
            ax, ay = rx + seg_start[e, 0], ry + seg_start[e, 1]
            facing = ax * seg_normal[e, 0] + ay * seg_normal[e, 1]
            if facing < 0.0:
                continue
            bx, by = rx + seg_end[e, 0], ry + seg_end[e, 1]
            numer = dx * ay - dy * ax  # N = d x A
            other = bx * dy - by * dx  # M = B x d
            if numer >= 0.0 and other >= 0.0:
                t = facing / (numer + other)
                if t < best:
                    best = t
        for j in range(circle_owner.shape[0]):
            owner, radius = circle_owner[j], circle_radius[j]
            qx = centres[owner, 0] - tau * velocities[owner, 0] - px
            qy = centres[owner, 1] - tau * velocities[owner, 1] - py
            along = dx * qx + dy * qy
            across = dy * qx - dx * qy
            square = (radius - across) * (radius + across)
            if square >= 0.0:
                t = along - math.sqrt(square)
                if 0.0 <= t < best:
                    best = t
        if best > range_max:
            best = np.inf
        elif best < range_min:
            best = -np.inf
        ranges[i] = best
