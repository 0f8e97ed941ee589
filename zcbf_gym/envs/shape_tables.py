"""The world's walls, polygon edges and circles as flat arrays, for the compiled kernels.

The kernels (:mod:`zcbf_gym.envs.lidar_kernels`, :mod:`zcbf_gym.envs.contact_kernels`)
take plain arrays, so the world describes its geometry once in this form: obstacles only
translate, so every edge is a constant offset from its owner's centre and a step only
updates the centres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zcbf_gym.envs.scenario import Arena


@dataclass(frozen=True, eq=False)
class ShapeTables:
    """Edges and circles of a world, indexed by owner row in a ``(n + 1, 2)`` centre table.

    Rows ``0 .. n - 1`` of the centre table are the obstacles' centres, row ``n`` is the
    origin (the owner of the walls, whose offsets are world points).

    Attributes:
        seg_start, seg_end: ``(m, 2)`` edge end points relative to the owner's centre [m]:
            first the four walls (clockwise, so the arena is on their front side), then
            each polygon's edges counter-clockwise (front side outwards).
        seg_normal: ``(m, 2)`` ``(-E_y, E_x)`` of ``E = seg_end - seg_start`` [m]; a point
            ``A`` relative to the sensor sees the front face iff ``A . normal >= 0``.
        seg_owner: ``(m,)`` owner row of each edge.
        poly_bounds: ``(p + 1,)`` edge rows: polygon ``j`` is ``poly_bounds[j] ..
            poly_bounds[j + 1]``; ``poly_bounds[0] == 4`` (the walls come first).
        circle_owner: ``(k,)`` owner row of each circle.
        circle_radius: ``(k,)`` radii [m].
    """

    seg_start: np.ndarray
    seg_end: np.ndarray
    seg_normal: np.ndarray
    seg_owner: np.ndarray
    poly_bounds: np.ndarray
    circle_owner: np.ndarray
    circle_radius: np.ndarray

    @staticmethod
    def build(
        arena: Arena, outline_offsets: tuple[np.ndarray | None, ...], radii: tuple[float, ...]
    ) -> ShapeTables:
        """Tables for an arena and the obstacles' outlines (``None`` for a circle, whose
        radius is then taken from ``radii``, one entry per obstacle)."""
        walls = np.array(
            [
                (arena.x_min, arena.y_min),
                (arena.x_min, arena.y_max),
                (arena.x_max, arena.y_max),
                (arena.x_max, arena.y_min),
            ]
        )
        n = len(outline_offsets)
        starts, owners, bounds = [walls], [np.full(4, n)], [4]
        circle_owner, circle_radius = [], []
        for index, offsets in enumerate(outline_offsets):
            if offsets is None:
                circle_owner.append(index)
                circle_radius.append(float(radii[index]))
            else:
                starts.append(np.asarray(offsets, dtype=np.float64))
                owners.append(np.full(len(offsets), index))
                bounds.append(bounds[-1] + len(offsets))
        start = np.ascontiguousarray(np.concatenate(starts))
        end = np.ascontiguousarray(np.concatenate([np.roll(s, -1, axis=0) for s in starts]))
        edge = end - start
        return ShapeTables(
            seg_start=start,
            seg_end=end,
            seg_normal=np.ascontiguousarray(np.column_stack((-edge[:, 1], edge[:, 0]))),
            seg_owner=np.concatenate(owners).astype(np.intp),
            poly_bounds=np.asarray(bounds, dtype=np.intp),
            circle_owner=np.asarray(circle_owner, dtype=np.intp),
            circle_radius=np.asarray(circle_radius, dtype=np.float64),
        )
