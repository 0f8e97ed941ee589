"""SceneView: overlay batches by owner, and frames of the world drawn with them."""

from __future__ import annotations

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import numpy as np
import pytest

from zcbf_gym.common import ROBOT_PRESETS
from zcbf_gym.envs.rendering import CircleOverlay, TextOverlay
from zcbf_gym.envs.scenario import Arena, Circle, Obstacle, Scenario
from zcbf_gym.envs.scene_view import SceneView
from zcbf_gym.envs.world import World

pytest.importorskip("pygame")

ARENA = Arena(0.0, -2.0, 10.0, 2.0)
RING = CircleOverlay((5.0, 1.0), 0.5, color=(255, 0, 255), width=3)


def world() -> World:
    scenario = Scenario(
        arena=ARENA,
        obstacles=(Obstacle(Circle(0.3), (3.0, 0.5)),),
        start=(1.0, 0.0, 0.0),
        goals=((8.0, 0.0),),
    )
    return World(scenario, ROBOT_PRESETS["turtlebot3_burger"], np.random.default_rng(0))


def draw(view: SceneView) -> np.ndarray:
    frame = view.draw(world(), 0.105, np.zeros((0, 2)), np.array([[8.0, 0.0]]), 0)
    assert frame is not None
    return frame


def test_overlays_are_kept_by_key_and_cleared() -> None:
    view = SceneView(None, 10.0)
    view.set_overlay("a", [RING])
    view.set_overlay("b", [TextOverlay((1.0, 1.0), "hi")])
    view.set_overlay("a", [])
    assert view.overlays == {"a": (), "b": (TextOverlay((1.0, 1.0), "hi"),)}
    view.clear_overlays("b")
    view.clear_overlays("missing")
    assert view.overlays == {"a": ()}
    view.set_overlay("c", [RING])
    view.reset(ARENA)
    assert view.overlays == {}


def test_bad_overlay_items_raise_and_keep_the_previous_batch() -> None:
    view = SceneView(None, 10.0)
    view.set_overlay("mine", [RING])
    with pytest.raises(TypeError, match=r"overlay items\[0\]"):
        view.set_overlay("mine", [object()])
    assert view.overlays == {"mine": (RING,)}


def test_frames_show_the_overlays_and_reopen_after_close() -> None:
    view = SceneView("rgb_array", 10.0)
    plain = draw(view)
    view.set_overlay("ring", [RING])
    ringed = draw(view)
    assert ringed.shape == plain.shape and ringed.dtype == np.uint8
    assert np.any(np.all(ringed == (255, 0, 255), axis=-1))
    assert not np.any(np.all(plain == (255, 0, 255), axis=-1))
    view.close()
    np.testing.assert_array_equal(draw(view), ringed)
