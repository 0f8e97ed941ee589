"""The filter in closed loop with the env: adversarial and random policies, moving obstacles,
liveness on the paper layouts, and the backup escaping the two-zone trap of the paper's Fig. 4a.

Every step of every episode checks the same invariants: no collision, true clearance
(``info["min_clearance"]``, the simulator's distance from the robot's disc to the nearest
shape) never below zero, the applied input inside ``U``, and no exception (fallbacks report
a status instead).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import zcbf_gym
from zcbf_gym.control.filter_diagnostics import FILTER_STATUSES
from zcbf_gym.envs.layouts import LAYOUT_NAMES
from zcbf_gym.envs.scenario import Arena, Box, Obstacle, Scenario
from zcbf_gym.policies import MPCPolicy
from zcbf_gym.wrappers import SafetyFilterWrapper

gym.register_envs(zcbf_gym)

N_SCENARIOS = 50
KNOWN_STATUSES = set(FILTER_STATUSES)


def make_random(seed: int, n_static: int, n_dynamic: int, steps: int) -> SafetyFilterWrapper:
    env = gym.make(
        "zcbf_gym/Navigation-v0",
        scenario="random",
        n_static=n_static,
        n_dynamic=n_dynamic,
        arena_size=(6.0, 6.0),
        max_episode_steps=steps,
    )
    return SafetyFilterWrapper(env)


def check_step(env: SafetyFilterWrapper, info: dict, where: str) -> None:
    assert not info["collision"], f"collision: {where}"
    assert info["min_clearance"] >= 0.0, f"clearance {info['min_clearance']}: {where}"
    A, b = env.unwrapped.robot.input_set
    u = env.last_diagnostics.u_safe
    assert np.all(A @ u <= b + 1e-9), f"u* = {u} outside U: {where}"
    assert info["filter_status"] in KNOWN_STATUSES, f"{info['filter_status']}: {where}"


def toward_nearest_obstacle(env: SafetyFilterWrapper) -> np.ndarray:
    """Adversary (ground truth, the filter does not see it): full speed at the nearest centre."""
    truth = env.unwrapped.ground_truth()
    pose, centres = truth["robot_pose"], truth["obstacle_positions"]
    target = centres[np.argmin(np.hypot(*(centres - pose[:2]).T))]
    bearing = np.arctan2(target[1] - pose[1], target[0] - pose[0]) - pose[2]
    bearing = np.arctan2(np.sin(bearing), np.cos(bearing))
    return np.array([1.0, np.clip(2.0 * bearing, -1.0, 1.0)], dtype=np.float32)


class PiecewiseRandom:
    """Uniform random actions, each held for 3-15 steps (so the robot builds up speed)."""

    def __init__(self, seed: int) -> None:
        self._rng = np.random.default_rng(seed)
        self._action, self._left = np.zeros(2, dtype=np.float32), 0

    def __call__(self, env: SafetyFilterWrapper) -> np.ndarray:
        if self._left == 0:
            self._action = self._rng.uniform(-1.0, 1.0, 2).astype(np.float32)
            self._action[0] = abs(self._action[0]) if self._rng.random() < 0.7 else -1.0
            self._left = int(self._rng.integers(3, 16))
        self._left -= 1
        return self._action


def run(env: SafetyFilterWrapper, policy, seed: int, steps: int) -> dict[str, int]:
    _, info = env.reset(seed=seed)
    statuses: dict[str, int] = {}
    for k in range(steps):
        _, _, terminated, truncated, info = env.step(policy(env))
        check_step(env, info, f"seed {seed}, step {k}")
        statuses[info["filter_status"]] = statuses.get(info["filter_status"], 0) + 1
        if terminated or truncated:
            break
    return statuses


@pytest.mark.slow
def test_driving_straight_at_obstacles_never_collides() -> None:
    env = make_random(0, n_static=6, n_dynamic=0, steps=80)
    for seed in range(N_SCENARIOS):
        run(env, toward_nearest_obstacle, seed, 80)


@pytest.mark.slow
def test_random_policies_among_static_obstacles_never_collide() -> None:
    env = make_random(0, n_static=8, n_dynamic=0, steps=100)
    for seed in range(N_SCENARIOS):
        run(env, PiecewiseRandom(seed), seed, 100)


@pytest.mark.slow
def test_random_policies_among_slow_moving_obstacles_never_collide() -> None:
    # The generator's movers (bounce, waypoints, orbit, random walk) are not aimed at the
    # robot and move at <= 0.11 m/s, half the TurtleBot3's 0.22 m/s.
    env = make_random(0, n_static=3, n_dynamic=3, steps=100)
    assert env.unwrapped.robot.v_max >= 2 * 0.11
    for seed in range(N_SCENARIOS):
        run(env, PiecewiseRandom(1000 + seed), seed, 100)


@pytest.mark.slow
@pytest.mark.parametrize("name", LAYOUT_NAMES)
def test_mpc_policy_with_cbf_zone_reaches_every_goal_of_the_paper_layouts(name: str) -> None:
    env = SafetyFilterWrapper(gym.make("zcbf_gym/Navigation-v0", scenario=name))
    policy = MPCPolicy(env.unwrapped.robot, env.unwrapped.observation_layout)
    observation, info = env.reset(seed=0)
    for k in range(3000):
        action, _ = policy.predict(observation)
        observation, _, terminated, truncated, info = env.step(action)
        check_step(env, info, f"{name}, step {k}")
        if terminated or truncated:
            break
    assert info["is_success"], f"{name}: goal {info['goal_index']} not reached in {k + 1} steps"


# The paper's Fig. 4a: the goal straight behind two obstacles side by side whose buffer zones
# close the gap between them (0.3 m of free space, the robot needs 2 x 0.305 m).
TWO_ZONE_TRAP = Scenario(
    arena=Arena(-3.0, -4.0, 7.0, 4.0),
    obstacles=(Obstacle(Box(0.4, 0.4), (1.5, 0.35)), Obstacle(Box(0.4, 0.4), (1.5, -0.35))),
    start=(0.0, 0.0, 0.0),
    goals=((3.0, 0.05),),
    name="two-zone-trap",
)


def trap_run(env: SafetyFilterWrapper, steps: int) -> tuple[dict, list[str], np.ndarray]:
    policy = MPCPolicy(env.unwrapped.robot, env.unwrapped.observation_layout)
    observation, info = env.reset(seed=0)
    modes, positions = [], []
    for k in range(steps):
        action, _ = policy.predict(observation)
        observation, _, terminated, truncated, info = env.step(action)
        check_step(env, info, f"trap, step {k}")
        modes.append(info["filter_mode"])
        positions.append(env.unwrapped.odometry_pose[:2])
        if terminated or truncated:
            break
    return info, modes, np.array(positions)


@pytest.mark.slow
def test_backup_escapes_the_two_zone_trap_that_stops_the_one_step_qp() -> None:
    # Without the backup (no logged position ever old enough to compare) the QP stalls ...
    never = zcbf_gym.control.FilterConfig(stuck_skip_time=1e9)
    stuck = SafetyFilterWrapper(gym.make("zcbf_gym/Navigation-v0", scenario=TWO_ZONE_TRAP),
                                config=never)  # fmt: skip
    info, modes, positions = trap_run(stuck, 400)
    assert not info["is_success"] and "backup" not in modes
    assert positions[-100:, 0].max() < 1.5 - 0.2  # still in front of the pair
    assert np.ptp(positions[-100:], axis=0).max() < 0.05  # and no longer making progress
    # ... the stuck switch to the backup MPC gets around the pair and reaches the goal.
    env = SafetyFilterWrapper(gym.make("zcbf_gym/Navigation-v0", scenario=TWO_ZONE_TRAP))
    info, modes, _ = trap_run(env, 600)
    assert info["is_success"] and "backup" in modes
