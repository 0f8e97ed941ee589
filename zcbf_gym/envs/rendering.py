"""Top-down drawing of the navigation world with pygame, plus an overlay API.

pygame is the optional ``render`` extra, so it is imported only when the first frame is
drawn. ``rgb_array`` mode draws onto an off-screen :class:`pygame.Surface` and needs no
display (it works under ``SDL_VIDEODRIVER=dummy``); ``human`` mode opens a window.

Overlays let code that must not be imported by the env (the safety filter wrapper) draw
its own shapes — ellipses around tracked obstacles, predicted paths, status text — in
world coordinates: ``env.unwrapped.set_render_overlay("filter", [EllipseOverlay(...)])``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from zcbf_gym.common.validation import check_choice, check_int
from zcbf_gym.envs.render_legend import LegendEntry, band_height, draw_band
from zcbf_gym.envs.render_overlays import (
    OVERLAY_TYPES,
    TEXT,
    CircleOverlay,
    EllipseOverlay,
    OverlayItem,
    PolylineOverlay,
    TextOverlay,
    validate_overlay_items,
)
from zcbf_gym.envs.scenario import Arena

__all__ = [
    "OVERLAY_TYPES",
    "SCENE_LEGEND",
    "CircleOverlay",
    "EllipseOverlay",
    "LegendEntry",
    "OverlayItem",
    "PolylineOverlay",
    "RenderFrame",
    "Renderer",
    "TextOverlay",
    "goal_caption",
    "import_pygame",
    "validate_overlay_items",
]

Color = tuple[int, int, int]
Vec2 = tuple[float, float]

BACKGROUND: Color = (250, 250, 250)
WALL: Color = (40, 40, 40)
STATIC_OBSTACLE: Color = (120, 120, 120)
MOVING_OBSTACLE: Color = (230, 120, 30)
ROBOT: Color = (30, 90, 200)
HEADING: Color = (255, 255, 255)
LIDAR_HIT: Color = (220, 30, 30)
GOAL: Color = (40, 160, 60)
GOAL_DONE: Color = (170, 210, 175)
CURRENT_GOAL: Color = (0, 200, 0)

_ELLIPSE_VERTICES = 48

SCENE_LEGEND = (
    LegendEntry("robot", ROBOT),
    LegendEntry("LiDAR hit", LIDAR_HIT, "dot"),
    LegendEntry("static obstacle", STATIC_OBSTACLE),
    LegendEntry("moving obstacle", MOVING_OBSTACLE),
    LegendEntry("current goal", CURRENT_GOAL),
    LegendEntry("later goal", GOAL, "ring"),
    LegendEntry("goal reached", GOAL_DONE),
)
"""What the scene's own colours mean; overlays add theirs with :class:`LegendEntry`."""


def goal_caption(goal_index: int, n_goals: int) -> str:
    """``"goal 2/3"`` while goals remain, ``"all 3 goals reached"`` after the last one
    (not ``"goal 4/3"``)."""
    if goal_index >= n_goals:
        return "goal reached" if n_goals == 1 else f"all {n_goals} goals reached"
    return f"goal {goal_index + 1}/{n_goals}"


@dataclass(frozen=True, eq=False)
class RenderFrame:
    """Everything one picture shows; built by the env, drawn by :class:`Renderer`.

    Args:
        obstacle_outlines: per obstacle, world-frame polygon vertices ``(k, 2)`` [m] or a
            circle ``(cx, cy, r)`` [m] (any sequence of 3 numbers).
        obstacle_moving: per obstacle, whether it moves (drawn in a different colour).
        robot_pose: ``(x, y, theta)`` [m, m, rad].
        robot_radius: footprint radius [m].
        scan_points: LiDAR end points in the world frame, ``(n, 2)`` [m].
        goals: goal positions ``(n_goals, 2)`` [m].
        goal_index: index of the current goal (``n_goals`` once all are reached).
        overlays: extra items to draw on top, keyed by owner.
        caption: one line of text drawn in the top-left corner.
    """

    obstacle_outlines: Sequence[Any]
    obstacle_moving: Sequence[bool]
    robot_pose: np.ndarray
    robot_radius: float
    scan_points: np.ndarray
    goals: np.ndarray
    goal_index: int
    overlays: Mapping[str, Sequence[OverlayItem]] = field(default_factory=dict)
    caption: str = ""


def import_pygame() -> Any:
    """Import pygame quietly, or explain which extra provides it."""
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    try:
        import pygame
    except ImportError as error:
        raise ImportError(
            "Rendering needs pygame, which is not installed; install the 'render' extra: "
            "pip install 'zcbf_gym[render]'"
        ) from error
    return pygame


class Renderer:
    """Draws :class:`RenderFrame` s of one arena, off-screen or in a window.

    The arena part of the picture keeps the arena's aspect ratio, its longer side
    ``size`` pixels; a legend band of ``legend_height`` pixels under it says what the
    colours mean (:mod:`zcbf_gym.envs.render_legend`). Text overlays are kept inside the
    arena part, so a label next to a robot at the right wall is not cut off.

    Args:
        arena: the arena, which fixes the world-to-pixel transform.
        mode: ``"rgb_array"`` (return frames) or ``"human"`` (show them in a window).
        fps: frame rate the ``human`` window is throttled to [1/s].
        size: length of the longer side of the picture [px], >= 64.
    """

    def __init__(self, arena: Arena, *, mode: str, fps: float = 10.0, size: int = 600) -> None:
        check_choice("Renderer", "mode", mode, ("rgb_array", "human"))
        size = check_int("Renderer", "size", size, low=64)
        self.pygame = import_pygame()
        self.mode = mode
        self.fps = float(fps)
        self._window: Any = None
        self._clock: Any = None
        self._fonts: dict[int, Any] = {}
        self.set_arena(arena, size)

    # ------------------------------------------------------------ transform
    def set_arena(self, arena: Arena, size: int | None = None) -> None:
        """Fit the picture to ``arena`` (called on every reset: scenarios may differ)."""
        size = self._size if size is None and hasattr(self, "_size") else (size or 600)
        self._size = size
        span_x = arena.x_max - arena.x_min
        span_y = arena.y_max - arena.y_min
        margin = 0.03 * max(span_x, span_y)
        self._scale = size / (max(span_x, span_y) + 2.0 * margin)  # px per metre
        self.width = round((span_x + 2.0 * margin) * self._scale)
        self.arena_height = round((span_y + 2.0 * margin) * self._scale)
        self.legend_height = band_height(self.width, len(SCENE_LEGEND))
        self.height = self.arena_height + self.legend_height
        self._origin = (arena.x_min - margin, arena.y_max + margin)  # world point at px (0, 0)
        self._arena = arena
        self._surface = self.pygame.Surface((self.width, self.height))
        if self._window is not None:
            self._window = self.pygame.display.set_mode((self.width, self.height))

    def to_pixels(self, points: np.ndarray) -> np.ndarray:
        """World points ``(..., 2)`` [m] to pixel coordinates (x right, y down), float."""
        points = np.asarray(points, dtype=np.float64)
        px = (points[..., 0] - self._origin[0]) * self._scale
        py = (self._origin[1] - points[..., 1]) * self._scale
        return np.stack((px, py), axis=-1)

    def _pixel(self, point: Sequence[float]) -> tuple[int, int]:
        return (
            round((point[0] - self._origin[0]) * self._scale),
            round((self._origin[1] - point[1]) * self._scale),
        )

    def _length(self, metres: float) -> int:
        return max(1, round(metres * self._scale))

    # ------------------------------------------------------------ drawing
    def render(self, frame: RenderFrame) -> np.ndarray | None:
        """Draw ``frame``; an ``(height, width, 3)`` uint8 array in ``rgb_array`` mode."""
        surface = self._surface
        surface.fill(BACKGROUND)
        self._draw_arena(surface)
        self._draw_obstacles(surface, frame)
        self._draw_goals(surface, frame)
        self._draw_scan(surface, frame.scan_points)
        self._draw_robot(surface, frame)
        legend = list(SCENE_LEGEND)
        for items in frame.overlays.values():
            for item in items:
                if isinstance(item, LegendEntry):
                    legend.append(item)
                else:
                    self._draw_overlay(surface, item)
        draw_band(self.pygame, surface, self.arena_height, legend, self._font(14))
        if frame.caption:
            surface.blit(self._font(16).render(frame.caption, True, TEXT), (6, 4))
        if self.mode == "human":
            self._show(surface)
            return None
        return np.transpose(self.pygame.surfarray.array3d(surface), (1, 0, 2)).copy()

    def _draw_arena(self, surface: Any) -> None:
        a = self._arena
        corners = [(a.x_min, a.y_min), (a.x_max, a.y_min), (a.x_max, a.y_max), (a.x_min, a.y_max)]
        self.pygame.draw.lines(surface, WALL, True, [self._pixel(c) for c in corners], 3)

    def _draw_obstacles(self, surface: Any, frame: RenderFrame) -> None:
        draw = self.pygame.draw
        for outline, moving in zip(frame.obstacle_outlines, frame.obstacle_moving, strict=True):
            color = MOVING_OBSTACLE if moving else STATIC_OBSTACLE
            outline = np.asarray(outline, dtype=np.float64)
            if outline.shape == (3,):  # a circle (cx, cy, r)
                cx, cy, r = outline
                draw.circle(surface, color, self._pixel((cx, cy)), self._length(r))
            else:
                pixels = self.to_pixels(outline).round().astype(int).tolist()
                draw.polygon(surface, color, pixels)

    def _draw_goals(self, surface: Any, frame: RenderFrame) -> None:
        radius = self._length(0.08)
        for index, goal in enumerate(np.asarray(frame.goals).reshape(-1, 2)):
            centre = self._pixel(goal)
            if index < frame.goal_index:
                self.pygame.draw.circle(surface, GOAL_DONE, centre, radius)
            elif index == frame.goal_index:
                self.pygame.draw.circle(surface, CURRENT_GOAL, centre, 2 * radius)
                self.pygame.draw.circle(surface, WALL, centre, 2 * radius, 2)
            else:
                self.pygame.draw.circle(surface, GOAL, centre, radius, 2)
            label = self._font(14).render(str(index + 1), True, TEXT)
            surface.blit(label, (centre[0] + 2 * radius, centre[1] - 2 * radius))

    def _draw_scan(self, surface: Any, points: np.ndarray) -> None:
        if len(points) == 0:
            return
        pixels = self.to_pixels(points).round().astype(np.intp)
        # 3x3 dots written straight into the pixel buffer: one vectorized assignment.
        offsets = np.array([(dx, dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1)])
        dots = (pixels[:, None, :] + offsets[None, :, :]).reshape(-1, 2)
        inside = (
            (dots[:, 0] >= 0)
            & (dots[:, 0] < self.width)
            & (dots[:, 1] >= 0)
            & (dots[:, 1] < self.height)
        )
        dots = dots[inside]
        buffer = self.pygame.surfarray.pixels3d(surface)
        buffer[dots[:, 0], dots[:, 1]] = LIDAR_HIT
        del buffer  # releases the surface lock

    def _draw_robot(self, surface: Any, frame: RenderFrame) -> None:
        x, y, theta = (float(v) for v in frame.robot_pose)
        centre = self._pixel((x, y))
        radius = self._length(frame.robot_radius)
        self.pygame.draw.circle(surface, ROBOT, centre, radius)
        tip = self._pixel(
            (x + frame.robot_radius * math.cos(theta), y + frame.robot_radius * math.sin(theta))
        )
        self.pygame.draw.line(surface, HEADING, centre, tip, max(2, radius // 4))

    def _draw_overlay(self, surface: Any, item: OverlayItem) -> None:
        draw = self.pygame.draw
        if isinstance(item, EllipseOverlay):
            t = np.linspace(0.0, 2.0 * np.pi, _ELLIPSE_VERTICES, endpoint=False)
            a, b = item.semi_axes
            c, s = math.cos(item.angle), math.sin(item.angle)
            local = np.column_stack((a * np.cos(t), b * np.sin(t)))
            world = local @ np.array([[c, s], [-s, c]]) + np.asarray(item.center)
            pixels = self.to_pixels(world).round().astype(int).tolist()
            if item.filled:
                draw.polygon(surface, item.color, pixels)
            else:
                draw.lines(surface, item.color, True, pixels, item.width)
        elif isinstance(item, CircleOverlay):
            width = 0 if item.filled else item.width
            draw.circle(
                surface, item.color, self._pixel(item.center), self._length(item.radius), width
            )
        elif isinstance(item, PolylineOverlay):
            pixels = [self._pixel(p) for p in item.points]
            draw.lines(surface, item.color, item.closed, pixels, item.width)
        elif isinstance(item, TextOverlay):
            text = self._font(item.size).render(item.text, True, item.color)
            x, y = self._pixel(item.position)
            # Shifted inside the arena part rather than cut at the picture's edge.
            x = max(0, min(x, self.width - text.get_width() - 2))
            y = max(0, min(y, self.arena_height - text.get_height()))
            surface.blit(text, (x, y))
        else:  # pragma: no cover - set_render_overlay validates the types
            raise TypeError(f"not an overlay item: {item!r}")

    def _font(self, size: int) -> Any:
        font = self._fonts.get(size)
        if font is None:
            if not self.pygame.font.get_init():
                self.pygame.font.init()
            font = self._fonts[size] = self.pygame.font.Font(None, size)
        return font

    def _show(self, surface: Any) -> None:
        pygame = self.pygame
        if self._window is None:
            pygame.display.init()
            pygame.display.set_caption("zcbf_gym")
            self._window = pygame.display.set_mode((self.width, self.height))
            self._clock = pygame.time.Clock()
        pygame.event.pump()
        self._window.blit(surface, (0, 0))
        pygame.display.flip()
        self._clock.tick(self.fps)

    def close(self) -> None:
        """Close the window, if one was opened."""
        if self._window is not None:
            self.pygame.display.quit()
            self._window = None
