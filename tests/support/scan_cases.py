"""Analytic LiDAR scans of circles and (rotated) boxes, for the perception tests.

Closed-form numpy ray casting, so the perception tests need neither the simulator nor
pymunk.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from zcbf_gym.common.laser_scan import LaserScan


@dataclass(frozen=True)
class Circle:
    center: tuple[float, float]
    radius: float


@dataclass(frozen=True)
class Box:
    center: tuple[float, float]
    half_extents: tuple[float, float]
    angle: float


def ray_cast(
    obstacles: Sequence[Circle | Box],
    pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
    n_beams: int = 360,
    range_min: float = 0.12,
    range_max: float = 3.5,
    noise_std: float = 0.0,
    rng: np.random.Generator | None = None,
) -> LaserScan:
    """A 360-degree LaserScan of circles and boxes seen from ``pose`` (beams start at -pi).

    Beams that hit nothing within ``range_max`` read ``+inf`` (as a real LDS-01 driver
    reports); ``noise_std`` adds Gaussian range noise [m] to the hits.
    """
    x, y, theta = pose
    angle_increment = 2.0 * np.pi / n_beams
    angles = -np.pi + angle_increment * np.arange(n_beams) + theta
    direction = np.column_stack((np.cos(angles), np.sin(angles)))
    ranges = np.full(n_beams, np.inf)
    origin = np.array([x, y])
    for obstacle in obstacles:
        if isinstance(obstacle, Circle):
            hit = _ray_circle(origin, direction, obstacle)
        else:
            hit = _ray_box(origin, direction, obstacle)
        ranges = np.minimum(ranges, hit)
    if noise_std > 0.0:
        generator = rng if rng is not None else np.random.default_rng(0)
        finite = np.isfinite(ranges)
        ranges[finite] += generator.normal(0.0, noise_std, int(finite.sum()))
    ranges[ranges > range_max] = np.inf
    return LaserScan(
        angle_min=-np.pi,
        angle_increment=angle_increment,
        range_min=range_min,
        range_max=range_max,
        ranges=ranges,
    )


def _ray_circle(origin: np.ndarray, direction: np.ndarray, circle: Circle) -> np.ndarray:
    offset = origin - np.asarray(circle.center)
    half_b = direction @ offset
    c = offset @ offset - circle.radius**2
    discriminant = half_b**2 - c
    with np.errstate(invalid="ignore"):
        t = -half_b - np.sqrt(discriminant)
    return np.where((discriminant >= 0.0) & (t > 0.0), t, np.inf)


def _ray_box(origin: np.ndarray, direction: np.ndarray, box: Box) -> np.ndarray:
    """Slab method in the box frame."""
    cos_a, sin_a = np.cos(box.angle), np.sin(box.angle)
    rotation_t = np.array([[cos_a, sin_a], [-sin_a, cos_a]])
    local_origin = rotation_t @ (origin - np.asarray(box.center))
    local_direction = direction @ rotation_t.T
    half = np.asarray(box.half_extents)
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (-half - local_origin) / local_direction
        t2 = (half - local_origin) / local_direction
    t_near = np.nanmax(np.minimum(t1, t2), axis=1)
    t_far = np.nanmin(np.maximum(t1, t2), axis=1)
    return np.where((t_near <= t_far) & (t_near > 0.0), t_near, np.inf)


def random_scene(
    rng: np.random.Generator,
    n_obstacles: int,
    pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
    ring: tuple[float, float] = (0.4, 3.2),
) -> list[Circle | Box]:
    """``n_obstacles`` circles and boxes (radius / half-extent 0.05-0.3 m) around ``pose``.

    Obstacles may overlap or touch; that is fine for clustering tests (and makes border
    points shared by two clusters more likely).
    """
    obstacles: list[Circle | Box] = []
    for _ in range(n_obstacles):
        distance = rng.uniform(*ring)
        bearing = rng.uniform(-np.pi, np.pi)
        center = (pose[0] + distance * np.cos(bearing), pose[1] + distance * np.sin(bearing))
        if rng.random() < 0.5:
            obstacles.append(Circle(center=center, radius=float(rng.uniform(0.05, 0.3))))
        else:
            obstacles.append(
                Box(
                    center=center,
                    half_extents=(float(rng.uniform(0.05, 0.3)), float(rng.uniform(0.05, 0.3))),
                    angle=float(rng.uniform(-np.pi, np.pi)),
                )
            )
    return obstacles
