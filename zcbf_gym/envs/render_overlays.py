"""Overlay items: shapes and text that code outside the env draws on its pictures.

``env.unwrapped.set_render_overlay(key, items)`` takes these frozen, validated values
(world coordinates [m], RGB colours, pixel widths); :class:`~zcbf_gym.envs.rendering.Renderer`
draws them. A :class:`~zcbf_gym.envs.render_legend.LegendEntry` among them goes to the
legend band instead. Split from :mod:`zcbf_gym.envs.rendering`, which re-exports them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from zcbf_gym.common.validation import (
    POSITIVE,
    check_fields,
    check_instance,
    check_ints,
    check_reals,
    check_sequence,
    check_str,
    check_typed_fields,
)
from zcbf_gym.envs.render_legend import LegendEntry

Color = tuple[int, int, int]
Vec2 = tuple[float, float]

TEXT: Color = (20, 20, 20)


SCALAR_BOUNDS = {"radius": POSITIVE, "width": {"low": 1}, "size": {"low": 6}}
"""Bounds of the items' scalar fields: radius [m], line width [px], font size [px]."""


def _set_common(item: object) -> None:
    """Check and store the colour and the scalar fields (numbers, flags) of an item."""
    check_fields(item, check_ints, {"color": {"size": 3, "low": 0, "high": 255}})
    check_typed_fields(item, SCALAR_BOUNDS)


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
        check_fields(
            self, check_reals, {"center": {"size": 2}, "semi_axes": {"size": 2, **POSITIVE}}
        )
        _set_common(self)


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
        check_fields(self, check_reals, {"center": {"size": 2}})
        _set_common(self)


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
        points = check_sequence(owner, "points", self.points, min_len=2)
        points = tuple(check_reals(owner, f"points[{i}]", p, 2) for i, p in enumerate(points))
        object.__setattr__(self, "points", points)
        _set_common(self)


@dataclass(frozen=True)
class TextOverlay:
    """``text`` whose top-left corner is at ``position`` ``(x, y)`` [m] in world
    coordinates, RGB ``color``, font ``size`` [px] >= 6."""

    position: Vec2
    text: str
    color: Color = TEXT
    size: int = 16

    def __post_init__(self) -> None:
        check_fields(self, check_reals, {"position": {"size": 2}})
        check_str(type(self).__name__, "text", self.text)
        _set_common(self)


OverlayItem = EllipseOverlay | CircleOverlay | PolylineOverlay | TextOverlay | LegendEntry
OVERLAY_TYPES = (EllipseOverlay, CircleOverlay, PolylineOverlay, TextOverlay, LegendEntry)


def validate_overlay_items(key: str, items: Sequence[OverlayItem]) -> tuple[OverlayItem, ...]:
    """Check an overlay batch for :meth:`NavigationEnv.set_render_overlay`."""
    check_str("", "overlay key", key, empty=False)
    if isinstance(items, OVERLAY_TYPES):
        items = (items,)
    items = check_sequence("", "overlay items", items)
    for i, item in enumerate(items):
        check_instance("", f"overlay items[{i}]", item, OVERLAY_TYPES)
    return items
