"""What the navigation env's pictures show: the scene of a world, with others' overlays.

:class:`SceneView` keeps the overlay batches that code outside the env hands it (the
safety filter wrapper's ellipses and paths), opens a
:class:`~zcbf_gym.envs.rendering.Renderer` at the first frame (pygame is imported only
then) and turns the world, the scan and the goals into its
:class:`~zcbf_gym.envs.rendering.RenderFrame`. It is apart from
:class:`~zcbf_gym.envs.navigation.NavigationEnv` so that the env holds no drawing state
and only says when to draw, and apart from :mod:`~zcbf_gym.envs.rendering`, which draws
any frame and knows nothing of the env.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from zcbf_gym.envs.rendering import (
    OverlayItem,
    Renderer,
    RenderFrame,
    goal_caption,
    validate_overlay_items,
)
from zcbf_gym.envs.scenario import Arena
from zcbf_gym.envs.world import World


class SceneView:
    """The env's overlays and its renderer, opened at the first frame.

    Args:
        mode: ``"rgb_array"`` or ``"human"`` (see :class:`Renderer`); ``None`` when the
            env does not render (overlays are still kept, but nothing is drawn).
        fps: frame rate of the ``human`` window [1/s].

    Attributes:
        overlays: the overlay batches by owner key, drawn on every frame.
    """

    def __init__(self, mode: str | None, fps: float) -> None:
        self._mode = mode
        self._fps = fps
        self.overlays: dict[str, tuple[OverlayItem, ...]] = {}
        self._renderer: Renderer | None = None

    def set_overlay(self, key: str, items: Sequence[OverlayItem]) -> None:
        """Check ``items`` and keep them as the batch ``key``, replacing an earlier one."""
        self.overlays[key] = validate_overlay_items(key, items)

    def clear_overlays(self, key: str | None = None) -> None:
        """Remove the overlay batch ``key``, or all batches when ``key`` is ``None``."""
        if key is None:
            self.overlays.clear()
        else:
            self.overlays.pop(key, None)

    def reset(self, arena: Arena) -> None:
        """A new episode in ``arena``: no overlays, and an open renderer redrawn to fit."""
        self.overlays.clear()
        if self._renderer is not None:
            self._renderer.set_arena(arena)

    def draw(
        self,
        world: World,
        robot_radius: float,
        scan_points: np.ndarray,
        goals: np.ndarray,
        goal_index: int,
    ) -> np.ndarray | None:
        """Draw the scene now: an RGB array (``rgb_array``) or a window frame (``None``).

        Args:
            world: the world, for the obstacles, the robot's true pose and the time.
            robot_radius: the robot's footprint radius [m].
            scan_points: the latest scan's end points, world frame ``(n, 2)`` [m].
            goals: the goals ``(n_goals, 2)`` [m].
            goal_index: index of the current goal (``n_goals`` once all are reached).
        """
        assert self._mode is not None
        if self._renderer is None:
            self._renderer = Renderer(world.scenario.arena, mode=self._mode, fps=self._fps)
        frame = RenderFrame(
            obstacle_outlines=world.obstacle_outlines(),
            obstacle_moving=[obstacle.is_moving for obstacle in world.obstacles],
            robot_pose=world.robot_pose,
            robot_radius=robot_radius,
            scan_points=scan_points,
            goals=goals,
            goal_index=goal_index,
            overlays=dict(self.overlays),
            caption=f"t = {world.time:6.1f} s   {goal_caption(goal_index, len(goals))}",
        )
        return self._renderer.render(frame)

    def close(self) -> None:
        """Close the renderer (its window, in ``human`` mode); a later frame reopens it."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
