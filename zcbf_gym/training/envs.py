"""Training envs: the (optionally filtered) navigation env and its collision labels.

:func:`make_training_env` is a module-level factory, so ``SubprocVecEnv`` workers started
with ``forkserver`` or ``spawn`` (fresh interpreters) unpickle it by importing this
module, which imports :mod:`zcbf_gym` and registers the env ids there too.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
import pymunk

import zcbf_gym  # noqa: F401  (registers zcbf_gym/Navigation-v0 in worker processes)
from zcbf_gym.envs.geometry import point_clearance
from zcbf_gym.plugins import load_plugins

ENV_ID = "zcbf_gym/Navigation-v0"

#: Values of ``info["collision_kind"]``: no collision, the arena wall, a static obstacle,
#: a moving obstacle.
COLLISION_KINDS = ("", "wall", "static", "moving")


def make_training_env(
    filter_method: str = "none",
    max_episode_steps: int = 600,
    generator: dict[str, Any] | None = None,
    plugins: Sequence[str] = (),
) -> gym.Env:
    """``zcbf_gym/Navigation-v0`` on random scenarios, labelled and optionally filtered.

    The stack is ``TimeLimit(NavigationEnv)`` -> :class:`CollisionKindWrapper` ->
    :class:`~zcbf_gym.wrappers.SafetyFilterWrapper` (left out for ``"none"``, so the
    unfiltered baseline runs the bare env). No render mode: the filter then draws no
    overlays, which would cost time on every step.

    Args:
        filter_method: ``"none"`` or another registered filter method's name
            (:func:`~zcbf_gym.control.methods.filter_method_names`).
        max_episode_steps: time limit in control steps.
        generator: random-scenario settings (``n_static``, ``n_dynamic``, ...).
        plugins: modules imported first (:func:`zcbf_gym.plugins.load_plugins`): a
            subprocess worker needs the plugin that registered ``filter_method``.
    """
    load_plugins(plugins)
    env = gym.make(
        ENV_ID, scenario="random", max_episode_steps=max_episode_steps, **(generator or {})
    )
    env = CollisionKindWrapper(env)
    if filter_method != "none":
        from zcbf_gym.wrappers import SafetyFilterWrapper

        env = SafetyFilterWrapper(env, method=filter_method)
    return env


class CollisionKindWrapper(gym.Wrapper):
    """Add ``info["collision_kind"]``: what the robot hit on a collision step.

    One of :data:`COLLISION_KINDS`: ``""`` without a collision, else ``"wall"``,
    ``"static"`` or ``"moving"`` for whatever is nearest to the robot at the end of the
    collision step, from the simulator's ground truth. This label is for the training
    metrics only (collisions split by obstacle kind); nothing that acts reads it. The
    query runs on collision steps only, which end the episode, so its per-obstacle loop
    costs at most once per episode.
    """

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        observation, info = self.env.reset(seed=seed, options=options)
        info["collision_kind"] = ""
        return observation, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        observation, reward, terminated, truncated, info = self.env.step(action)
        info["collision_kind"] = self.nearest_kind() if info["collision"] else ""
        return observation, reward, terminated, truncated, info

    def nearest_kind(self) -> str:
        """``"wall"``, ``"static"`` or ``"moving"``: what is nearest to the robot now."""
        base = self.env.unwrapped
        return nearest_obstacle_kind(base.ground_truth(), base.scenario.arena.bounds)


def nearest_obstacle_kind(truth: dict[str, Any], arena_bounds: tuple[float, ...]) -> str:
    """Classify the nearest thing to the robot centre as a wall, static or moving obstacle.

    Args:
        truth: :meth:`NavigationEnv.ground_truth` (``robot_pose``, ``obstacle_outlines``,
            ``obstacle_is_moving``).
        arena_bounds: ``(x_min, y_min, x_max, y_max)`` [m] of the walls.

    Returns:
        ``"wall"`` when a wall is at least as near as every obstacle, else the nearest
        obstacle's ``"static"`` or ``"moving"`` (distances signed, from pymunk's point
        queries on the obstacles' current outlines).
    """
    x, y = (float(v) for v in truth["robot_pose"][:2])
    x_min, y_min, x_max, y_max = arena_bounds
    wall_distance = min(x - x_min, x_max - x, y - y_min, y_max - y)
    outlines = truth["obstacle_outlines"]
    if not outlines:
        return "wall"
    body = pymunk.Body(body_type=pymunk.Body.STATIC)  # kept alive for the queries
    distances = np.array([point_clearance([_outline_shape(o, body)], (x, y)) for o in outlines])
    nearest = int(np.argmin(distances))
    if wall_distance <= distances[nearest]:
        return "wall"
    return "moving" if bool(truth["obstacle_is_moving"][nearest]) else "static"


def _outline_shape(outline: np.ndarray, body: pymunk.Body) -> pymunk.Shape:
    outline = np.asarray(outline, dtype=np.float64)
    if outline.shape == (3,):  # (cx, cy, r) circle
        return pymunk.Circle(body, float(outline[2]), (float(outline[0]), float(outline[1])))
    return pymunk.Poly(body, [tuple(v) for v in outline.tolist()])
