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
    """Sensor pose of every beam of a sweep into ``out`` ``(num_beams, 5)``: ``x, y`` [m],
    heading [rad] (unwrapped) and its cosine and sine.

    Beam ``i`` was taken ``taus[i]`` [s] before now. ``history_pose[k]`` is the robot's
    true pose (x, y, unwrapped theta) at the end of the ``k``-th last control period
    (row 0: now) and ``history_input[k]`` the input (v [m/s], w [rad/s]) held during it,
    so the pose ``tau`` before now lies on the arc of period ``k = tau // period``, run
    backwards from its end for ``tau - k * period``; past the history the robot stood
    still (rows beyond the episode's start hold the start pose and a zero input). The
    mount ``(x [m], y [m], yaw [rad])`` in the robot frame is composed on top. Two sines
    per beam: the arc's and the heading's from half-angle and sum formulas.
    """
    rows = history_pose.shape[0]
    row_cos, row_sin = np.cos(history_pose[:, 2]), np.sin(history_pose[:, 2])
    mount_cos, mount_sin = math.cos(mount_yaw), math.sin(mount_yaw)
    for i in range(taus.shape[0]):
        k = min(int(taus[i] / period), rows - 1)
        back = taus[i] - k * period
        v, w = history_input[k, 0], history_input[k, 1]
        turn = -w * back
        if abs(turn) < 1e-9:  # the Taylor limit, as unicycle_arc
            forward = -v * back * (1.0 - turn * turn / 6.0)
            lateral = -v * back * (turn / 2.0)
            turn_cos, turn_sin = 1.0 - 0.5 * turn * turn, turn
        else:
            half_sin, half_cos = math.sin(0.5 * turn), math.cos(0.5 * turn)
            turn_sin, turn_cos = 2.0 * half_sin * half_cos, 1.0 - 2.0 * half_sin * half_sin
            forward = v / w * turn_sin
            lateral = v / w * 2.0 * half_sin * half_sin  # no cancellation for small turns
        c, s = row_cos[k], row_sin[k]
        x = history_pose[k, 0] + forward * c - lateral * s
        y = history_pose[k, 1] + forward * s + lateral * c
        c, s = c * turn_cos - s * turn_sin, s * turn_cos + c * turn_sin
        out[i, 0] = x + c * mount_x - s * mount_y
        out[i, 1] = y + s * mount_x + c * mount_y
        out[i, 2] = history_pose[k, 2] + turn + mount_yaw
        out[i, 3] = c * mount_cos - s * mount_sin
        out[i, 4] = s * mount_cos + c * mount_sin


CHUNK = 16  # beams of a skewed sweep culled together (see cast_rays_from)


@kernel
def _outside(
    ox: float,
    oy: float,
    lo_x: float,
    lo_y: float,
    hi_x: float,
    hi_y: float,
    px: float,
    py: float,
    qx: float,
    qy: float,
    margin: float,
) -> bool:
    """Whether the segment ``P Q`` lies entirely outside the cone from ``(ox, oy)``
    between the unit directions ``lo`` and ``hi`` (ccw, less than pi apart), both of its
    sides pushed out by ``margin``: both end points right of ``lo`` or both left of
    ``hi``. A point is a segment with ``P = Q``."""
    p_x, p_y, q_x, q_y = px - ox, py - oy, qx - ox, qy - oy
    if lo_x * p_y - lo_y * p_x < -margin and lo_x * q_y - lo_y * q_x < -margin:
        return True
    return p_x * hi_y - p_y * hi_x < -margin and q_x * hi_y - q_y * hi_x < -margin


@kernel
def _chunk_cone(
    origins: np.ndarray, beam_angles: np.ndarray, first: int, stop: int
) -> tuple[float, float, float]:
    """The bearings of beams ``first .. stop - 1`` as ``(low, width)`` [rad] (ccw from
    ``low``) and the largest distance of their origins from beam ``first``'s [m]. The
    headings are unwrapped and the beam angles monotonic: no wrapping needed."""
    start = origins[first, 2] + beam_angles[first]
    low, high, spread2 = 0.0, 0.0, 0.0
    for i in range(first, stop):
        offset = (origins[i, 2] - origins[first, 2]) + (beam_angles[i] - beam_angles[first])
        low, high = min(low, offset), max(high, offset)
        dx, dy = origins[i, 0] - origins[first, 0], origins[i, 1] - origins[first, 1]
        spread2 = max(spread2, dx * dx + dy * dy)
    return start + low, high - low, math.sqrt(spread2)


@kernel
def cast_rays_from(
    origins: np.ndarray,
    beam_angles: np.ndarray,
    beam_cos: np.ndarray,
    beam_sin: np.ndarray,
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
    + beam_angles[i]`` (``origins[i, 3:5]``: the cosine and sine of ``origins[i, 2]``, as
    :func:`sweep_poses` gives them; ``beam_cos``, ``beam_sin``: of ``beam_angles``); it
    sees every obstacle ``tau = taus[i]`` [s] before now, its centre moved back along
    its current velocity (``centres - tau * velocities``, the walls' row has zero
    velocity). Range limits as :func:`cast_rays`.

    Culling, per chunk of :data:`CHUNK` consecutive beams: their rays lie in the cone
    from the chunk's first origin spanned by their bearings, widened on both sides by
    the origins' spread plus the fastest obstacle's motion during the chunk. An edge
    (or circle, widened by its radius) entirely outside that cone, at the first beam's
    instant, is skipped for the whole chunk; every other one is intersected beam by beam
    with the same arithmetic as the unculled numpy reference. A chunk wider than pi / 2
    (a very coarse or fast-turning sweep) tests everything.
    """
    speed = 0.0
    for j in range(velocities.shape[0]):
        speed = max(speed, math.hypot(velocities[j, 0], velocities[j, 1]))
    beams = ranges.shape[0]
    directions = np.empty((beams, 2))
    for i in range(beams):  # the beam turned by the heading: no sines here
        c, s = origins[i, 3], origins[i, 4]
        directions[i, 0] = c * beam_cos[i] - s * beam_sin[i]
        directions[i, 1] = s * beam_cos[i] + c * beam_sin[i]
    for first in range(0, beams, CHUNK):
        stop = min(first + CHUNK, beams)
        low, width, spread = _chunk_cone(origins, beam_angles, first, stop)
        ox, oy, tau0 = origins[first, 0], origins[first, 1], taus[first]
        margin = spread + speed * abs(taus[stop - 1] - tau0) + 1e-9
        cull = width < 0.5 * math.pi
        lo_x, lo_y = math.cos(low), math.sin(low)
        hi_x, hi_y = math.cos(low + width), math.sin(low + width)
        for i in range(first, stop):
            ranges[i] = np.inf
        for e in range(seg_owner.shape[0]):
            owner = seg_owner[e]
            cx = centres[owner, 0] - tau0 * velocities[owner, 0]
            cy = centres[owner, 1] - tau0 * velocities[owner, 1]
            if cull and _outside(
                ox, oy, lo_x, lo_y, hi_x, hi_y, cx + seg_start[e, 0], cy + seg_start[e, 1],
                cx + seg_end[e, 0], cy + seg_end[e, 1], margin,
            ):  # fmt: skip
                continue
            for i in range(first, stop):
                _hit_edge(
                    origins, directions, taus, centres, velocities, seg_start, seg_end,
                    seg_normal, owner, e, i, ranges,
                )  # fmt: skip
        for j in range(circle_owner.shape[0]):
            owner, radius = circle_owner[j], circle_radius[j]
            cx = centres[owner, 0] - tau0 * velocities[owner, 0]
            cy = centres[owner, 1] - tau0 * velocities[owner, 1]
            if cull and _outside(ox, oy, lo_x, lo_y, hi_x, hi_y, cx, cy, cx, cy, margin + radius):
                continue
            for i in range(first, stop):
                _hit_circle(
                    origins, directions, taus, centres, velocities, owner, radius, i, ranges
                )
    for i in range(beams):
        if ranges[i] > range_max:
            ranges[i] = np.inf
        elif ranges[i] < range_min:
            ranges[i] = -np.inf


@kernel
def _hit_edge(
    origins: np.ndarray,
    directions: np.ndarray,
    taus: np.ndarray,
    centres: np.ndarray,
    velocities: np.ndarray,
    seg_start: np.ndarray,
    seg_end: np.ndarray,
    seg_normal: np.ndarray,
    owner: int,
    e: int,
    i: int,
    ranges: np.ndarray,
) -> None:
    """Beam ``i`` against edge ``e``: keep the nearer of the hit and ``ranges[i]``."""
    px, py, tau = origins[i, 0], origins[i, 1], taus[i]
    dx, dy = directions[i, 0], directions[i, 1]
    rx = centres[owner, 0] - tau * velocities[owner, 0] - px
    ry = centres[owner, 1] - tau * velocities[owner, 1] - py
    ax, ay = rx + seg_start[e, 0], ry + seg_start[e, 1]
    facing = ax * seg_normal[e, 0] + ay * seg_normal[e, 1]  # C = E x A
    if facing < 0.0:
        return  # its back face
    bx, by = rx + seg_end[e, 0], ry + seg_end[e, 1]
    numer = dx * ay - dy * ax  # N = d x A
    other = bx * dy - by * dx  # M = B x d
    if numer >= 0.0 and other >= 0.0:
        t = facing / (numer + other)
        if t < ranges[i]:  # False for NaN (0 / 0): never a hit
            ranges[i] = t


@kernel
def _hit_circle(
    origins: np.ndarray,
    directions: np.ndarray,
    taus: np.ndarray,
    centres: np.ndarray,
    velocities: np.ndarray,
    owner: int,
    radius: float,
    i: int,
    ranges: np.ndarray,
) -> None:
    """Beam ``i`` against a circle: keep the nearer of the hit and ``ranges[i]``."""
    px, py, tau = origins[i, 0], origins[i, 1], taus[i]
    dx, dy = directions[i, 0], directions[i, 1]
    qx = centres[owner, 0] - tau * velocities[owner, 0] - px
    qy = centres[owner, 1] - tau * velocities[owner, 1] - py
    along = dx * qx + dy * qy  # b = d . P
    across = dy * qx - dx * qy  # -h = P x d
    square = (radius - across) * (radius + across)
    if square >= 0.0:
        t = along - math.sqrt(square)
        if 0.0 <= t < ranges[i]:
            ranges[i] = t
