"""Continuous contact detection of the robot disc, compiled with numba.

Why: checking contact only at the ends of the physics substeps lets a fast robot (or a
fast obstacle) jump through a wall or a thin obstacle between two checks. These kernels
sample the motion densely enough that it cannot: between consecutive samples neither the
robot nor any obstacle moves more than ``spacing`` (a quarter of the robot radius in
:class:`~zcbf_gym.envs.world.World`), so a disc of radius ``r`` whose centre crosses any
edge, however thin the obstacle, has a sample within ``spacing / 2 < r`` of the crossing
and is caught overlapping there. What sampling can miss is only a graze of a corner
shallower than about ``spacing**2 / (8 r)`` (``r / 128`` at a quarter radius: 0.8 mm for
the TurtleBot3 burger); a contact is reported at most ``spacing`` deep.

Samples whose clearance is provably positive are skipped (conservative advancement): the
signed distance is 1-Lipschitz in the relative position, so after a sample with
clearance ``c`` the next ``floor(c / step)`` samples, ``step`` the relative displacement
bound per sample, are contact-free. A step in open space evaluates a handful of samples
whatever the speed.

Geometry: the :class:`~zcbf_gym.envs.shape_tables.ShapeTables` of the world (walls are
zero-thickness segments, polygons convex and counter-clockwise).
"""

from __future__ import annotations

import math

import numpy as np

from zcbf_gym.common.jit import kernel
from zcbf_gym.common.kernels import unicycle_arc_kernel


@kernel
def _segment_distance(ax: float, ay: float, bx: float, by: float) -> float:
    """Distance from the origin to the segment ``A B``."""
    ex, ey = bx - ax, by - ay
    length2 = ex * ex + ey * ey
    u = 0.0 if length2 == 0.0 else min(1.0, max(0.0, -(ax * ex + ay * ey) / length2))
    return math.hypot(ax + u * ex, ay + u * ey)


@kernel
def signed_clearance(
    px: float,
    py: float,
    centres: np.ndarray,
    seg_start: np.ndarray,
    seg_end: np.ndarray,
    seg_normal: np.ndarray,
    seg_owner: np.ndarray,
    poly_bounds: np.ndarray,
    circle_owner: np.ndarray,
    circle_radius: np.ndarray,
) -> float:
    """Signed distance [m] from ``(px, py)`` to the nearest wall, polygon or circle.

    Negative inside a polygon (minus the distance to its boundary) or a circle, as
    pymunk's ``point_query_nearest``; walls are segments, so never negative.
    """
    best = np.inf
    for e in range(poly_bounds[0]):
        owner = seg_owner[e]
        rx, ry = centres[owner, 0] - px, centres[owner, 1] - py
        distance = _segment_distance(
            rx + seg_start[e, 0], ry + seg_start[e, 1], rx + seg_end[e, 0], ry + seg_end[e, 1]
        )
        best = min(best, distance)
    for j in range(poly_bounds.shape[0] - 1):
        outside, nearest = False, np.inf
        for e in range(poly_bounds[j], poly_bounds[j + 1]):
            owner = seg_owner[e]
            rx, ry = centres[owner, 0] - px, centres[owner, 1] - py
            ax, ay = rx + seg_start[e, 0], ry + seg_start[e, 1]
            if ax * seg_normal[e, 0] + ay * seg_normal[e, 1] > 0.0:
                outside = True  # in front of this edge
            nearest = min(
                nearest, _segment_distance(ax, ay, rx + seg_end[e, 0], ry + seg_end[e, 1])
            )
        best = min(best, nearest if outside else -nearest)
    for j in range(circle_owner.shape[0]):
        owner = circle_owner[j]
        distance = math.hypot(centres[owner, 0] - px, centres[owner, 1] - py)
        best = min(best, distance - circle_radius[j])
    return best


@kernel
def first_contact(
    poses: np.ndarray,
    v: float,
    w: float,
    dt: float,
    moving_rows: np.ndarray,
    path: np.ndarray,
    centres: np.ndarray,
    radius: float,
    spacing: float,
    seg_start: np.ndarray,
    seg_end: np.ndarray,
    seg_normal: np.ndarray,
    seg_owner: np.ndarray,
    poly_bounds: np.ndarray,
    circle_owner: np.ndarray,
    circle_radius: np.ndarray,
    out: np.ndarray,
) -> int:
    """The first substep in which the robot disc touches anything, sampled continuously.

    Args:
        poses: ``(S + 1, 3)`` robot poses at the substep instants (row 0: now), exact.
        v, w: the held input [m/s, rad/s]; poses inside a substep follow its arc.
        dt: substep [s].
        moving_rows: ``(q,)`` rows of ``centres`` that move.
        path: ``(S + 1, q, 2)`` their centres at the substep instants [m]; between two
            instants they move in a straight line (as pymunk moves them).
        centres: ``(n + 1, 2)`` centre table (see ``ShapeTables``) with the static rows;
            the moving rows are overwritten (scratch).
        radius: robot radius [m].
        spacing: largest relative displacement between samples [m], > 0.
        seg_start ... circle_radius: the world's shape tables.
        out: ``(4,)`` output ``(x, y, theta, clearance)``: the robot at the first sample in
            contact (or at the last instant) and its clearance there [m] (disc to the
            nearest shape; <= 0 in contact).

    Returns:
        The 0-based substep of the first contact, or -1 if there is none. The start
        (row 0) is never reported, so a robot already touching can drive away.
    """
    substeps = poses.shape[0] - 1
    speed = abs(v) * dt  # arc length per substep, >= the chord
    budget = 0.0  # clearance known to remain ahead of the last evaluated sample
    for k in range(substeps):
        reach = 0.0
        for i in range(moving_rows.shape[0]):
            reach = max(
                reach,
                math.hypot(path[k + 1, i, 0] - path[k, i, 0], path[k + 1, i, 1] - path[k, i, 1]),
            )
        samples = max(1, math.ceil((speed + reach) / spacing))
        step = (speed + reach) / samples
        if k == 0:
            _place(centres, moving_rows, path, 0, 0.0)
            budget = signed_clearance(
                poses[0, 0],
                poses[0, 1],
                centres,
                seg_start,
                seg_end,
                seg_normal,
                seg_owner,
                poly_bounds,
                circle_owner,
                circle_radius,
            )
            budget = max(budget - radius, 0.0)
        for j in range(1, samples + 1):
            last = k == substeps - 1 and j == samples
            budget -= step
            if budget > 0.0 and not last:
                continue  # provably clear: no evaluation needed
            if j == samples:
                x, y, theta = poses[k + 1, 0], poses[k + 1, 1], poses[k + 1, 2]
            else:
                x, y, theta = unicycle_arc_kernel(
                    poses[k, 0], poses[k, 1], poses[k, 2], v, w, j * dt / samples
                )
            _place(centres, moving_rows, path, k, j / samples)
            clearance = (
                signed_clearance(
                    x,
                    y,
                    centres,
                    seg_start,
                    seg_end,
                    seg_normal,
                    seg_owner,
                    poly_bounds,
                    circle_owner,
                    circle_radius,
                )
                - radius
            )
            out[0], out[1], out[2], out[3] = x, y, theta, clearance
            if clearance <= 0.0:
                return k
            budget = clearance
    return -1


@kernel
def _place(
    centres: np.ndarray, moving_rows: np.ndarray, path: np.ndarray, k: int, fraction: float
) -> None:
    """Moving rows of ``centres`` at ``fraction`` of substep ``k`` (straight line)."""
    for i in range(moving_rows.shape[0]):
        row = moving_rows[i]
        for axis in range(2):
            start, end = path[k, i, axis], path[k + 1, i, axis]
            centres[row, axis] = end if fraction == 1.0 else start + fraction * (end - start)
