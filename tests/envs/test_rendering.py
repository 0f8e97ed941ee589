"""Rendering: frame geometry and colours, overlays drawn where they should be, modes."""

from __future__ import annotations

import math
import os
import sys

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import numpy as np
import pytest

from zcbf_gym.envs import rendering
from zcbf_gym.envs.navigation import NavigationEnv
from zcbf_gym.envs.render_legend import LegendEntry
from zcbf_gym.envs.rendering import (
    CircleOverlay,
    EllipseOverlay,
    PolylineOverlay,
    Renderer,
    RenderFrame,
    TextOverlay,
)
from zcbf_gym.envs.scenario import Arena, Bounce, Box, Circle, Obstacle, Scenario

ARENA = Arena(0.0, -2.0, 10.0, 2.0)
MAGENTA = (255, 0, 255)


def scenario() -> Scenario:
    return Scenario(
        arena=ARENA,
        obstacles=(
            Obstacle(Circle(0.3), (2.0, 0.0)),
            Obstacle(Box(0.4, 0.4), (6.0, 1.0), motion=Bounce((0.2, 0.0), (5.0, 0.5, 9.0, 1.5))),
        ),
        start=(1.0, 0.0, 0.0),
        goals=((4.0, -1.0), (8.0, -1.0)),
    )


def pixel(image: np.ndarray, renderer: Renderer, point: tuple[float, float]) -> tuple:
    px, py = renderer.to_pixels(np.array(point)).round().astype(int)
    return tuple(int(c) for c in image[py, px])


@pytest.fixture
def env() -> NavigationEnv:
    env = NavigationEnv(scenario(), render_mode="rgb_array", lidar={"num_beams": 720})
    env.reset(seed=0)
    yield env
    env.close()


@pytest.fixture
def renderer() -> Renderer:
    return Renderer(ARENA, mode="rgb_array")


def test_frame_keeps_the_arena_aspect_ratio(env: NavigationEnv, renderer: Renderer) -> None:
    image = env.render()
    assert image.dtype == np.uint8 and image.ndim == 3 and image.shape[2] == 3
    height, width = image.shape[:2]
    assert width == 600 and height == renderer.arena_height + renderer.legend_height
    # Margins of 3 % of the longer side (0.3 m) on every edge; the legend band below.
    assert width / renderer.arena_height == pytest.approx(10.6 / 4.6, rel=0.01)


def test_scene_elements_have_their_colours(env: NavigationEnv, renderer: Renderer) -> None:
    image = env.render()
    assert pixel(image, renderer, (5.0, -1.8)) == rendering.BACKGROUND
    assert pixel(image, renderer, (2.0, 0.0)) == rendering.STATIC_OBSTACLE
    assert pixel(image, renderer, (6.0, 1.0)) == rendering.MOVING_OBSTACLE
    assert pixel(image, renderer, (1.0, -0.05)) == rendering.ROBOT  # below the heading line
    assert pixel(image, renderer, (1.07, 0.0)) == rendering.HEADING
    assert pixel(image, renderer, (4.0, -1.0)) == rendering.CURRENT_GOAL
    assert pixel(image, renderer, (8.0, -1.0)) == rendering.BACKGROUND  # future goal: a ring
    assert pixel(image, renderer, (10.0, 0.0)) == rendering.WALL


def test_lidar_hits_are_drawn_at_the_scan_end_points(env: NavigationEnv, renderer: Renderer):
    image = env.render()
    points = env.scan.to_points(env.odometry_pose)
    hits = [pixel(image, renderer, tuple(p)) == rendering.LIDAR_HIT for p in points]
    # Dots may be painted over by the robot or labels; nearly all must show.
    assert np.mean(hits) > 0.95


def test_circle_overlay_changes_pixels_only_where_drawn(env: NavigationEnv, renderer: Renderer):
    before = env.render()
    env.set_render_overlay("test", [CircleOverlay((5.0, 1.0), 0.3, color=MAGENTA, filled=True)])
    after = env.render()
    assert pixel(before, renderer, (5.0, 1.0)) == rendering.BACKGROUND
    assert pixel(after, renderer, (5.0, 1.0)) == MAGENTA
    assert pixel(after, renderer, (5.2, 1.0)) == MAGENTA
    assert pixel(after, renderer, (5.4, 1.0)) == rendering.BACKGROUND
    changed = np.any(before != after, axis=2)
    rows, cols = np.nonzero(changed)
    centre = renderer.to_pixels(np.array([5.0, 1.0]))
    radius_px = 0.3 * 600 / 10.6
    assert np.hypot(cols - centre[0], rows - centre[1]).max() <= radius_px + 1.5


def test_rotated_ellipse_outline_lies_along_its_axes(env: NavigationEnv, renderer: Renderer):
    angle = math.radians(30.0)
    major = np.array([math.cos(angle), math.sin(angle)])
    minor = np.array([-math.sin(angle), math.cos(angle)])
    centre = np.array([5.0, 0.0])
    item = EllipseOverlay(tuple(centre), (0.8, 0.3), angle, color=MAGENTA, width=3)
    env.set_render_overlay("ellipse", [item])
    image = env.render()
    assert pixel(image, renderer, tuple(centre + 0.8 * major)) == MAGENTA
    assert pixel(image, renderer, tuple(centre - 0.3 * minor)) == MAGENTA
    assert pixel(image, renderer, tuple(centre)) == rendering.BACKGROUND  # outline only
    # Along the minor axis at the major radius: outside the ellipse.
    assert pixel(image, renderer, tuple(centre + 0.8 * minor)) == rendering.BACKGROUND
    env.set_render_overlay(
        "ellipse", [EllipseOverlay(tuple(centre), (0.8, 0.3), angle, color=MAGENTA, filled=True)]
    )
    assert pixel(env.render(), renderer, tuple(centre)) == MAGENTA


def test_polyline_and_text_overlays(env: NavigationEnv, renderer: Renderer) -> None:
    before = env.render()
    env.set_render_overlay("path", [PolylineOverlay(((3.0, 1.5), (5.0, 1.5)), color=MAGENTA)])
    env.set_render_overlay("label", [TextOverlay((7.0, -1.4), "hello", color=MAGENTA, size=20)])
    after = env.render()
    assert pixel(after, renderer, (4.0, 1.5)) == MAGENTA
    x0, y0 = renderer.to_pixels(np.array([7.0, -1.4])).round().astype(int)
    text_box = after[y0 : y0 + 20, x0 : x0 + 60]
    assert np.all(text_box == MAGENTA, axis=2).sum() > 20
    assert np.array_equal(before[y0 : y0 + 20, x0 : x0 + 60], np.full_like(text_box, 250))


def test_overlays_are_replaced_by_key_and_cleared(env: NavigationEnv) -> None:
    baseline = env.render()
    env.set_render_overlay("a", [CircleOverlay((5.0, 1.0), 0.3, color=MAGENTA)])
    env.set_render_overlay("b", [CircleOverlay((7.0, 1.0), 0.3, color=MAGENTA)])
    with_both = env.render()
    env.clear_render_overlays("a")
    only_b = env.render()
    assert not np.array_equal(with_both, only_b) and not np.array_equal(only_b, baseline)
    env.clear_render_overlays()
    assert np.array_equal(env.render(), baseline)
    env.set_render_overlay("a", [CircleOverlay((5.0, 1.0), 0.3)])
    env.reset(seed=0)
    assert np.array_equal(env.render(), baseline)  # reset clears overlays


def test_overlay_items_are_validated(env: NavigationEnv) -> None:
    with pytest.raises(ValueError, match="semi_axes"):
        EllipseOverlay((0.0, 0.0), (-1.0, 0.5))
    with pytest.raises(ValueError, match="color"):
        CircleOverlay((0.0, 0.0), 0.5, color=(300, 0, 0))
    with pytest.raises(ValueError, match="radius"):
        CircleOverlay((0.0, 0.0), 0.0)
    with pytest.raises(ValueError, match="center"):
        CircleOverlay((math.nan, 0.0), 1.0)
    with pytest.raises(ValueError, match="points"):
        PolylineOverlay(((0.0, 0.0),))
    with pytest.raises(ValueError, match="width"):
        EllipseOverlay((0.0, 0.0), (1.0, 0.5), width=0)
    with pytest.raises(TypeError, match=r"CircleOverlay\.filled must be a bool"):
        CircleOverlay((0.0, 0.0), 0.5, filled=1)
    with pytest.raises(TypeError, match=r"TextOverlay\.size must be an int >= 6"):
        TextOverlay((0.0, 0.0), "x", size=12.0)
    with pytest.raises(TypeError, match="overlay items"):
        env.set_render_overlay("x", [(0.0, 0.0)])
    with pytest.raises(ValueError, match="key"):
        env.set_render_overlay("", [])


def test_renderer_draws_polygon_outlines(renderer: Renderer) -> None:
    square = np.array([[4.0, -1.0], [5.0, -1.0], [5.0, 0.0], [4.0, 0.0]])
    frame = RenderFrame(
        obstacle_outlines=[square, (7.0, 1.0, 0.4)],
        obstacle_moving=[True, False],
        robot_pose=np.array([1.0, 1.0, 0.0]),
        robot_radius=0.1,
        scan_points=np.zeros((0, 2)),
        goals=np.array([[9.0, 1.0]]),
        goal_index=1,
    )
    image = renderer.render(frame)
    assert pixel(image, renderer, (4.5, -0.5)) == rendering.MOVING_OBSTACLE
    assert pixel(image, renderer, (7.0, 1.0)) == rendering.STATIC_OBSTACLE
    assert pixel(image, renderer, (9.0, 1.0)) == rendering.GOAL_DONE


def test_human_mode_opens_a_window_and_returns_none() -> None:
    env = NavigationEnv(scenario(), render_mode="human")
    env.reset(seed=0)  # human mode renders on reset and step
    env.step(np.zeros(2, dtype=np.float32))
    assert env.render() is None
    env.close()
    env.close()  # closing twice is allowed


def test_render_without_mode_warns_and_returns_none() -> None:
    env = NavigationEnv(scenario())
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


def test_missing_pygame_names_the_render_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "pygame", None)
    with pytest.raises(ImportError, match=r"zcbf_gym\[render\]"):
        rendering.import_pygame()


# ---------------------------------------------------------------- caption, legend, edges
def test_goal_caption_never_counts_past_the_last_goal() -> None:
    assert rendering.goal_caption(0, 2) == "goal 1/2"
    assert rendering.goal_caption(1, 2) == "goal 2/2"
    assert rendering.goal_caption(2, 2) == "all 2 goals reached"
    assert rendering.goal_caption(1, 1) == "goal reached"


def test_caption_after_the_last_goal(monkeypatch) -> None:
    seen = []
    monkeypatch.setattr(Renderer, "render", lambda self, frame: seen.append(frame.caption))
    near = Scenario(ARENA, (), (1.0, 0.0, 0.0), ((1.05, 0.0),))
    env = NavigationEnv(near, render_mode="rgb_array")
    env.reset(seed=0)
    assert env.step(np.zeros(2))[2]  # reached: terminated
    env.render()
    assert seen[-1].endswith("goal reached") and "2/1" not in seen[-1]


def legend_colours(image: np.ndarray, renderer: Renderer) -> set:
    band = image[renderer.arena_height :].reshape(-1, 3)
    return {tuple(int(c) for c in rgb) for rgb in np.unique(band, axis=0)}


def test_legend_band_shows_the_scene_colours(env: NavigationEnv, renderer: Renderer) -> None:
    from zcbf_gym.envs.render_legend import BAND_COLOR

    colours = legend_colours(env.render(), renderer)
    assert BAND_COLOR in colours
    for entry in rendering.SCENE_LEGEND:
        assert entry.color in colours, entry.label


def test_overlay_legend_entries_join_the_band_without_resizing(env, renderer) -> None:
    before = env.render()
    assert MAGENTA not in legend_colours(before, renderer)
    env.set_render_overlay("mine", [LegendEntry("my thing", MAGENTA, "line")])
    after = env.render()
    assert after.shape == before.shape
    assert MAGENTA in legend_colours(after, renderer)
    assert np.array_equal(after[: renderer.arena_height], before[: renderer.arena_height])
    with pytest.raises(ValueError, match=r"LegendEntry\.kind"):
        LegendEntry("x", MAGENTA, "star")
    with pytest.raises(ValueError, match=r"LegendEntry\.label must be a non-empty str"):
        LegendEntry("", MAGENTA)
    with pytest.raises(TypeError, match=r"LegendEntry\.label must be a non-empty str"):
        LegendEntry(None, MAGENTA)
    with pytest.raises(TypeError, match=r"LegendEntry\.color\[0\] must be an int"):
        LegendEntry("x", (0.5, 0, 0))


def test_text_near_the_right_edge_is_shifted_inside_not_cut(env, renderer) -> None:
    def magenta_pixels(position) -> int:
        env.set_render_overlay("label", [TextOverlay(position, "a long label", color=MAGENTA)])
        return int(np.all(env.render() == MAGENTA, axis=2).sum())

    whole = magenta_pixels((5.0, 0.5))
    assert whole > 50
    assert magenta_pixels((9.9, 0.5)) == whole  # at the wall: shifted left, all of it
    assert magenta_pixels((9.9, -2.2)) == whole  # below the arena: kept above the legend
