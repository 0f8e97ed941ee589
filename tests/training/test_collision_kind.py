"""Collision labels for the training metrics: nearest wall / static / moving obstacle."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import zcbf_gym  # noqa: F401  (registers the ids)
from zcbf_gym.envs.scenario import Arena, Bounce, Box, Circle, Obstacle, Scenario
from zcbf_gym.training.envs import CollisionKindWrapper, make_training_env, nearest_obstacle_kind

BOUNDS = (-5.0, -5.0, 5.0, 5.0)
SQUARE = np.array([[-0.5, 1.5], [0.5, 1.5], [0.5, 2.5], [-0.5, 2.5]])  # centred on (0, 2)


def truth(x: float, y: float, outlines: list, moving: list) -> dict:
    return {
        "robot_pose": np.array([x, y, 0.0]),
        "obstacle_outlines": outlines,
        "obstacle_is_moving": np.array(moving, dtype=bool),
    }


@pytest.mark.parametrize(
    ("x", "y", "expected"),
    [
        (0.0, 0.0, "static"),  # circle edge 0.5 m away, square 1.5 m, walls 5 m
        (0.0, 1.2, "moving"),  # square's bottom edge 0.3 m, circle sqrt(1 + 1.44) - 0.5
        (0.0, 2.0, "moving"),  # inside the square (negative distance)
        (1.0, 0.1, "static"),  # inside the circle
        (-4.9, 0.0, "wall"),  # 0.1 m from the left wall
        (4.8, 4.8, "wall"),
    ],
)
def test_nearest_kind_by_distance(x: float, y: float, expected: str) -> None:
    outlines = [np.array([1.0, 0.0, 0.5]), SQUARE]
    assert nearest_obstacle_kind(truth(x, y, outlines, [False, True]), BOUNDS) == expected


def test_nearest_kind_swaps_with_the_moving_flags() -> None:
    outlines = [np.array([1.0, 0.0, 0.5]), SQUARE]
    assert nearest_obstacle_kind(truth(0.0, 0.0, outlines, [True, False]), BOUNDS) == "moving"
    assert nearest_obstacle_kind(truth(0.0, 1.2, outlines, [True, False]), BOUNDS) == "static"


def test_no_obstacles_means_a_wall() -> None:
    assert nearest_obstacle_kind(truth(0.0, 0.0, [], []), BOUNDS) == "wall"


def drive_until_done(scenario: Scenario, action: tuple[float, float]) -> list[dict]:
    env = CollisionKindWrapper(gym.make("zcbf_gym/Navigation-v0", scenario=scenario))
    _, info = env.reset(seed=0)
    infos = [info]
    for _ in range(200):
        _, _, terminated, truncated, info = env.step(np.array(action, dtype=np.float32))
        infos.append(info)
        if terminated or truncated:
            break
    env.close()
    return infos


def strip(obstacles: tuple[Obstacle, ...], theta: float = 0.0) -> Scenario:
    return Scenario(Arena(0.0, -2.0, 10.0, 2.0), obstacles, (1.0, 0.0, theta), ((8.0, 1.5),))


STATIC_BOX = Obstacle(Box(0.4, 0.4), (2.2, 0.0))
SIDE_BOX = Obstacle(Box(0.4, 0.4), (1.0, -1.2))
MOVING_DISC = Obstacle(Circle(0.25), (2.3, 0.0), motion=Bounce((0.0, 0.05), (2.0, -0.6, 2.6, 0.6)))


@pytest.mark.parametrize(
    ("scenario", "expected"),
    [
        (strip((STATIC_BOX, SIDE_BOX)), "static"),
        (strip((MOVING_DISC, SIDE_BOX)), "moving"),
        (strip((SIDE_BOX,), theta=math.pi), "wall"),  # faces the wall at x = 0
    ],
)
def test_wrapper_labels_only_the_collision_step(scenario: Scenario, expected: str) -> None:
    infos = drive_until_done(scenario, (1.0, 0.0))  # full speed ahead
    assert infos[-1]["collision"] and infos[-1]["collision_kind"] == expected
    assert all(info["collision_kind"] == "" for info in infos[:-1])
    assert not any(info["collision"] for info in infos[:-1])


def test_training_env_stack() -> None:
    generator = {"n_static": 3, "n_dynamic": 1, "arena_size": (6.0, 6.0)}
    bare = make_training_env("none", 7, generator)
    filtered = make_training_env("cbf-zone", 7, generator)
    try:
        assert isinstance(bare, CollisionKindWrapper) and bare.spec.max_episode_steps == 7
        assert type(filtered).__name__ == "SafetyFilterWrapper"
        assert isinstance(filtered.env, CollisionKindWrapper)
        assert bare.unwrapped.render_mode is None  # no overlays drawn while training
        _, info = bare.reset(seed=1)
        assert info["collision_kind"] == "" and "filter_intervened" not in info
        moving = bare.unwrapped.ground_truth()["obstacle_is_moving"]
        assert len(moving) == 4 and int(np.sum(moving)) == 1
        _, info = filtered.reset(seed=1)
        assert info["collision_kind"] == "" and "filter_intervened" in info
        for step in range(7):
            *_, terminated, truncated, info = filtered.step(np.zeros(2, dtype=np.float32))
            assert not terminated and truncated == (step == 6)  # standing still: time limit
    finally:
        bare.close()
        filtered.close()
