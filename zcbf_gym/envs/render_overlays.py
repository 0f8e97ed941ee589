"""Overlay items: shapes and text that code outside the env draws on its pictures.

``env.unwrapped.set_render_overlay(key, items)`` takes these frozen, validated values
(world coordinates [m], RGB colours, pixel widths); :class:`~zcbf_gym.envs.rendering.Renderer`
draws them. A :class:`~zcbf_gym.envs.render_legend.LegendEntry` among them goes to the
legend band instead. Split from :mod:`zcbf_gym.envs.rendering`, which re-exports them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from zcbf_gym.envs.render_legend import LegendEntry

Color = tuple[int, int, int]
Vec2 = tuple[float, float]

TEXT: Color = (20, 20, 20)


def _vec2(owner: str, name: str, value: Any) -> Vec2:
    try:
        x, y = (float(v) for v in value)
    except (TypeError, ValueError):
        raise TypeError(f"{owner}.{name} must be a pair of numbers, got {value!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ValueError(f"{owner}.{name} must be finite, got {value!r}")
    return (x, y)


def _color(owner: str, value: Any) -> Color:
    try:
        rgb = tuple(int(c) for c in value)
    except (TypeError, ValueError):
        raise TypeError(f"{owner}.color must be an RGB triple, got {value!r}") from None
    if len(rgb) != 3 or any(not 0 <= c <= 255 for c in rgb):
        raise ValueError(f"{owner}.color must be 3 integers in [0, 255], got {value!r}")
    return rgb  # type: ignore[return-value]


def _width(owner: str, value: Any) -> int:
    if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 1:
        raise ValueError(f"{owner}.width must be an int >= 1 [px], got {value!r}")
    return int(value)


def _finite(owner: str, name: str, value: Any, *, positive: bool = False) -> float:
    value = float(value)
    if not math.isfinite(value) or (positive and value <= 0.0):
        kind = "finite and > 0" if positive else "finite"
        raise ValueError(f"{owner}.{name} must be {kind}, got {value}")
    return value


@dataclass(frozen=True)
class EllipseOverlay:
    """An ellipse in world coordinates.

    Args:
        center: centre ``(x, y)`` [m].
        semi_axes: semi-axes ``(a, b)`` [m], both > 0; ``a`` lies along ``angle``.
        angle: orientation of the ``a`` axis [rad], counter-clockwise from world x.
        color: RGB colour, integers in [0, 255].
        width: outline width [px], >= 1 (ignored when ``filled``).
        filled: fill the ellipse instead of drawing its outline.
    """

    center: Vec2
    semi_axes: Vec2
    angle: float = 0.0
    color: Color = (200, 0, 200)
    width: int = 2
    filled: bool = False

    def __post_init__(self) -> None:
        owner = type(self).__name__
        object.__setattr__(self, "center", _vec2(owner, "center", self.center))
        a, b = _vec2(owner, "semi_axes", self.semi_axes)
        if a <= 0.0 or b <= 0.0:
            raise ValueError(f"{owner}.semi_axes must both be > 0 [m], got {(a, b)}")
        object.__setattr__(self, "semi_axes", (a, b))
        object.__setattr__(self, "angle", _finite(owner, "angle", self.angle))
        object.__setattr__(self, "color", _color(owner, self.color))
        object.__setattr__(self, "width", _width(owner, self.width))
        object.__setattr__(self, "filled", bool(self.filled))


@dataclass(frozen=True)
class CircleOverlay:
    """A circle in world coordinates: ``center`` [m], ``radius`` [m] > 0, RGB ``color``,
    outline ``width`` [px] (ignored when ``filled``)."""

    center: Vec2
    radius: float
    color: Color = (200, 0, 200)
    width: int = 2
    filled: bool = False

    def __post_init__(self) -> None:
        owner = type(self).__name__
        object.__setattr__(self, "center", _vec2(owner, "center", self.center))
        object.__setattr__(self, "radius", _finite(owner, "radius", self.radius, positive=True))
        object.__setattr__(self, "color", _color(owner, self.color))
        object.__setattr__(self, "width", _width(owner, self.width))
        object.__setattr__(self, "filled", bool(self.filled))


@dataclass(frozen=True)
class PolylineOverlay:
    """A polyline through ``points`` (``(x, y)`` [m], at least 2), RGB ``color``, line
    ``width`` [px]; ``closed`` joins the last point to the first."""

    points: tuple[Vec2, ...]
    color: Color = (200, 0, 200)
    width: int = 2
    closed: bool = False

    def __post_init__(self) -> None:
        owner = type(self).__name__
        points = tuple(_vec2(owner, "points[]", p) for p in self.points)
        if len(points) < 2:
            raise ValueError(f"{owner}.points needs at least 2 points, got {len(points)}")
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "color", _color(owner, self.color))
        object.__setattr__(self, "width", _width(owner, self.width))
        object.__setattr__(self, "closed", bool(self.closed))


@dataclass(frozen=True)
class TextOverlay:
    """``text`` whose top-left corner is at ``position`` ``(x, y)`` [m] in world
    coordinates, RGB ``color``, font ``size`` [px] >= 6."""

    position: Vec2
    text: str
    color: Color = TEXT
    size: int = 16

    def __post_init__(self) -> None:
        owner = type(self).__name__
        object.__setattr__(self, "position", _vec2(owner, "position", self.position))
        if not isinstance(self.text, str):
            raise TypeError(f"{owner}.text must be a str, got {type(self.text).__name__}")
        object.__setattr__(self, "color", _color(owner, self.color))
        if not isinstance(self.size, (int, np.integer)) or self.size < 6:
            raise ValueError(f"{owner}.size must be an int >= 6 [px], got {self.size!r}")


OverlayItem = EllipseOverlay | CircleOverlay | PolylineOverlay | TextOverlay | LegendEntry
OVERLAY_TYPES = (EllipseOverlay, CircleOverlay, PolylineOverlay, TextOverlay, LegendEntry)


def validate_overlay_items(key: str, items: Sequence[OverlayItem]) -> tuple[OverlayItem, ...]:
    """Check an overlay batch for :meth:`NavigationEnv.set_render_overlay`."""
    if not isinstance(key, str) or not key:
        raise ValueError(f"overlay key must be a non-empty str, got {key!r}")
    if isinstance(items, OVERLAY_TYPES):
        items = (items,)
    items = tuple(items)
    for item in items:
        if not isinstance(item, OVERLAY_TYPES):
            names = ", ".join(t.__name__ for t in OVERLAY_TYPES)
            raise TypeError(f"overlay items must be {names}; got {type(item).__name__}")
    return items
