"""Swept-area pieces: their numpy distances and bounds agree with their pymunk shapes."""

from __future__ import annotations

import numpy as np
import pymunk
import pytest

from zcbf_gym.envs.geometry import piece_shape, point_clearance
from zcbf_gym.envs.swept_area import (
    Capsule,
    ConvexPolygon,
    Rectangle,
    union_bounds,
    union_distance,
)

PIECES = [
    Capsule((0.0, 0.0), (1.5, 0.5), 0.3),
    Capsule((1.0, 1.0), (1.0, 1.0), 0.2),  # a disc
    Rectangle(-1.0, -0.5, 0.5, 1.0),
    ConvexPolygon(((0.0, -1.0), (1.0, -0.8), (0.6, 0.2))),
]


@pytest.mark.parametrize("piece", PIECES, ids=lambda p: type(p).__name__)
def test_distance_matches_pymunk_outside_and_is_zero_inside(piece):
    shape = piece_shape(piece, pymunk.Body(body_type=pymunk.Body.STATIC))
    points = np.random.default_rng(0).uniform(-2.0, 3.0, (400, 2))
    ours = piece.distance(points[:, :1], points[:, 1:]).ravel()  # (400, 1) columns
    theirs = np.array([point_clearance([shape], p) for p in points])
    np.testing.assert_allclose(ours, np.maximum(theirs, 0.0), atol=1e-9)
    assert np.any(ours == 0.0) and np.any(ours > 0.0)


def test_union_bounds_and_distance_cover_every_piece():
    (x0, y0), (x1, y1) = union_bounds(PIECES)
    body = pymunk.Body(body_type=pymunk.Body.STATIC)
    for piece in PIECES:
        bb = piece_shape(piece, body).cache_bb()
        assert x0 <= bb.left + 1e-12 and y0 <= bb.bottom + 1e-12
        assert x1 >= bb.right - 1e-12 and y1 >= bb.top - 1e-12
    x = np.linspace(-2.0, 3.0, 7)[None, :]
    y = np.linspace(-2.0, 3.0, 5)[:, None]
    expected = np.min([piece.distance(x, y) for piece in PIECES], axis=0)
    np.testing.assert_array_equal(union_distance(PIECES, x, y), expected)
