"""NavigationEnv: spaces, action mapping, observation fields, reward, episode end, info,
seeding, argument validation and the Gymnasium / stable-baselines3 env checkers."""

from __future__ import annotations

import math
import os
import warnings

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # check_env opens the "human" mode too

import gymnasium as gym
import numpy as np
import pytest

import zcbf_gym  # noqa: F401  (registers the ids)
from zcbf_gym.common import ROBOT_PRESETS, LaserScan, RobotSpec
from zcbf_gym.envs.generator import GeneratorConfig
from zcbf_gym.envs.lidar import LidarConfig
from zcbf_gym.envs.navigation import NavigationEnv, RewardConfig
from zcbf_gym.envs.scenario import Arena, Bounce, Circle, Obstacle, Scenario

BURGER = ROBOT_PRESETS["turtlebot3_burger"]
FORWARD = np.array([1.0, 0.0], dtype=np.float32)  # v = v_max, w = 0
STOP = np.array([0.0, 0.0], dtype=np.float32)  # v = 0, w = 0 (symmetric box)
INFO_KEYS = {
    "cost",
    "collision",
    "goal_reached",
    "is_success",
    "goal_index",
    "min_clearance",
    "time",
}


def corridor(theta: float = 0.0, goals: tuple = ((2.0, 0.0), (3.0, 0.0))) -> Scenario:
    """Empty walled strip; the robot starts at (1, 0) and the goals lie ahead on y = 0."""
    return Scenario(
        arena=Arena(0.0, -2.0, 10.0, 2.0),
        obstacles=(),
        start=(1.0, 0.0, theta),
        goals=goals,
        name="corridor",
    )


def blocked() -> Scenario:
    """A disc of radius 0.3 m at (2, 0) right in the robot's path to the goal at (4, 0)."""
    return Scenario(
        arena=Arena(0.0, -2.0, 10.0, 2.0),
        obstacles=(Obstacle(Circle(0.3), (2.0, 0.0), name="wall-of-one"),),
        start=(1.0, 0.0, 0.0),
        goals=((4.0, 0.0),),
        name="blocked",
    )


def busy() -> Scenario:
    """Static and moving obstacles, for seeding and checker tests."""
    return Scenario(
        arena=Arena(0.0, -3.0, 8.0, 3.0),
        obstacles=(
            Obstacle(Circle(0.3), (3.0, 1.5)),
            Obstacle(Circle(0.25), (5.0, -1.5)),
            Obstacle(Circle(0.2), (4.0, 0.0), motion=Bounce((0.0, 0.3), (3.6, -1.0, 4.4, 1.0))),
        ),
        start=(1.0, 0.0, 0.0),
        goals=((7.0, 0.0), (7.0, 2.0)),
        name="busy",
    )


def drive(env: gym.Env, action: np.ndarray, steps: int) -> list[tuple]:
    return [env.step(action) for _ in range(steps)]


# ------------------------------------------------------------------ spaces and fields
def test_spaces_follow_the_observation_layout() -> None:
    env = NavigationEnv(corridor(), lidar={"num_beams": 90})
    layout = env.observation_layout
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    assert env.observation_space.shape == (90 + 4,)
    assert env.observation_space.dtype == np.float32
    np.testing.assert_array_equal(env.observation_space.low, layout.low())
    np.testing.assert_array_equal(env.observation_space.high, layout.high())
    assert np.isfinite(env.observation_space.low).all()
    assert (layout.num_beams, layout.range_max) == (90, env.lidar_config.range_max)
    assert (layout.v_max, layout.w_max) == (BURGER.v_max, BURGER.w_max)


def test_goal_field_is_the_goal_in_the_robot_frame() -> None:
    # Facing +y from (1, 0): the goal at (2, 0) is 1 m to the robot's right (-y).
    env = NavigationEnv(corridor(theta=math.pi / 2), goal_range=4.0)
    obs, _ = env.reset(seed=0)
    np.testing.assert_allclose(env.observation_layout.decode_goal(obs), [0.0, -1.0], atol=1e-6)
    np.testing.assert_allclose(obs[env.observation_layout.goal_slice], [0.0, -0.25], atol=1e-7)


def test_scan_field_encodes_the_raw_scan() -> None:
    env = NavigationEnv(blocked())
    obs, _ = env.reset(seed=0)
    scan = env.scan
    assert isinstance(scan, LaserScan) and scan.num_beams == env.lidar_config.num_beams
    layout = env.observation_layout
    expected = layout.encode(scan.ranges, scan.range_min, np.zeros(2), np.zeros(2))
    np.testing.assert_array_equal(obs[layout.scan_slice], expected[layout.scan_slice])
    # The beam straight ahead sees the disc: 2 - 0.3 - 1 = 0.7 m from the robot centre.
    ahead = int(np.argmin(np.abs(np.angle(np.exp(1j * scan.angles)))))
    assert scan.ranges[ahead] == pytest.approx(0.7, abs=0.01)
    assert obs[ahead] == pytest.approx(0.7 / layout.range_max, abs=0.01)


def test_velocity_field_is_the_last_executed_input() -> None:
    env = NavigationEnv(corridor())
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(obs[env.observation_layout.velocity_slice], [0.0, 0.0])
    obs, *_ = env.step(np.array([1.0, -1.0]))
    np.testing.assert_allclose(obs[env.observation_layout.velocity_slice], [1.0, -1.0])
    obs, *_ = env.step(np.array([0.5, 0.0]))
    v = env.observation_layout.decode_velocity(obs)
    np.testing.assert_allclose(v, BURGER.action_to_input(np.array([0.5, 0.0])), rtol=1e-6)


# ------------------------------------------------------------------ actions
def test_full_forward_drives_v_max_for_one_control_period() -> None:
    env = NavigationEnv(corridor(), control_period=0.2)
    env.reset(seed=0)
    env.step(FORWARD)
    np.testing.assert_allclose(env.odometry_pose, [1.0 + 0.2 * BURGER.v_max, 0.0, 0.0], atol=1e-9)
    assert env.sim_time == pytest.approx(0.2)


def test_turning_follows_the_exact_unicycle_arc() -> None:
    env = NavigationEnv(corridor())
    env.reset(seed=0)
    env.step(np.array([1.0, 0.5]))
    v, w = BURGER.action_to_input(np.array([1.0, 0.5]))
    dt = env.control_period
    expected = [1.0 + v / w * math.sin(w * dt), v / w * (1.0 - math.cos(w * dt)), w * dt]
    np.testing.assert_allclose(env.odometry_pose, expected, atol=1e-9)


def test_actions_outside_the_box_are_clipped() -> None:
    env_a, env_b = NavigationEnv(corridor()), NavigationEnv(corridor())
    env_a.reset(seed=3)
    env_b.reset(seed=3)
    obs_a, *_ = env_a.step(np.array([5.0, -7.0]))
    obs_b, *_ = env_b.step(np.array([1.0, -1.0]))
    np.testing.assert_array_equal(obs_a, obs_b)
    np.testing.assert_array_equal(env_a.odometry_pose, env_b.odometry_pose)


@pytest.mark.parametrize(
    "robot",
    [
        BURGER,
        ROBOT_PRESETS["turtlebot3_waffle"],
        RobotSpec(name="asym", radius=0.1, v_max=0.3, w_max=1.5, v_min=-0.1),
        # A wheel-speed-like limit |v| + 0.1 |w| <= 0.25 cuts the corners of the box.
        RobotSpec(
            name="wheels",
            radius=0.1,
            v_max=0.22,
            w_max=2.0,
            extra_matrix=((1.0, 0.1), (1.0, -0.1), (-1.0, 0.1), (-1.0, -0.1)),
            extra_bound=(0.25, 0.25, 0.25, 0.25),
        ),
    ],
)
def test_action_mapping_equals_robot_spec_action_to_input(robot: RobotSpec) -> None:
    env = NavigationEnv(corridor(), robot=robot)
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1.5, 1.5, size=(200, 2))
    actions[:4] = [[-1, -1], [1, 1], [0, 0], [-1, 1]]
    for action in actions:
        for dtype in (np.float32, np.float64):
            env.step(action.astype(dtype))
            expected = robot.action_to_input(action.astype(dtype))
            np.testing.assert_array_equal(env.ground_truth()["robot_input"], expected)


@pytest.mark.parametrize("bad", [[np.nan, 0.0], [0.0, np.inf], [-np.inf, 1.0]])
def test_non_finite_action_raises(bad: list[float]) -> None:
    env = NavigationEnv(corridor())
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array(bad))


def test_wrong_action_shape_raises() -> None:
    env = NavigationEnv(corridor())
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3))


def test_step_before_reset_raises() -> None:
    with pytest.raises(RuntimeError, match="reset"):
        NavigationEnv(corridor()).step(STOP)


# ------------------------------------------------------------------ reward and episode end
def test_reward_is_progress_minus_time_cost() -> None:
    weights = RewardConfig(
        progress_weight=3.0, goal_bonus=7.0, collision_penalty=5.0, time_cost=0.2
    )
    env = NavigationEnv(corridor(), reward=weights)
    env.reset(seed=0)
    before = np.linalg.norm(env.current_goal - env.odometry_pose[:2])
    _, reward, *_ = env.step(np.array([1.0, 0.3]))
    after = np.linalg.norm(env.current_goal - env.odometry_pose[:2])
    assert reward == pytest.approx(3.0 * (before - after) - 0.2, abs=1e-12)
    _, reward, *_ = env.step(STOP)
    assert reward == pytest.approx(-0.2, abs=1e-12)


def test_goals_are_visited_in_order_and_the_last_one_ends_the_episode() -> None:
    weights = RewardConfig(progress_weight=0.0, goal_bonus=5.0, time_cost=0.0)
    env = NavigationEnv(corridor(), reward=weights, goal_tolerance=0.1)
    env.reset(seed=0)
    events = []
    for _ in range(200):
        _, reward, terminated, truncated, info = env.step(FORWARD)
        if info["goal_reached"]:
            events.append((env.odometry_pose[0], reward, info["goal_index"], terminated))
        assert not truncated
        if terminated:
            break
    assert len(events) == 2
    (x1, r1, i1, t1), (x2, r2, i2, t2) = events
    # The first pose within 0.1 m of each goal: a step of 0.022 m past x = goal - 0.1.
    assert 1.9 <= x1 < 1.9 + 0.0221 and 2.9 <= x2 < 2.9 + 0.0221
    assert (r1, i1, t1) == (5.0, 1, False)
    assert (r2, i2, t2) == (5.0, 2, True)
    assert info["is_success"] and env.goal_index == 2
    np.testing.assert_array_equal(env.current_goal, [3.0, 0.0])


def test_collision_terminates_with_cost_and_penalty() -> None:
    weights = RewardConfig(progress_weight=0.0, collision_penalty=4.0, time_cost=0.0)
    env = NavigationEnv(blocked(), reward=weights)
    _, info = env.reset(seed=0)
    assert info["min_clearance"] == pytest.approx(2.0 - 0.3 - 1.0 - BURGER.radius, abs=1e-6)
    steps = 0
    for steps in range(1, 100):  # noqa: B007 - the count is checked below
        _, reward, terminated, _, info = env.step(FORWARD)
        if terminated:
            break
        assert info["cost"] == 0.0 and reward == 0.0 and info["min_clearance"] > 0.0
    # Contact when the robot centre passes x = 2 - 0.3 - radius, at 0.022 m per step.
    assert steps == math.ceil((1.0 - 0.3 - BURGER.radius) / 0.022 - 1e-9)
    assert info["collision"] and info["cost"] == 1.0 and reward == -4.0
    assert info["min_clearance"] <= 0.0 and not info["is_success"]


def test_direct_construction_never_truncates_but_make_adds_a_time_limit() -> None:
    env = NavigationEnv(corridor())
    env.reset(seed=0)
    assert not any(t or tr for _, _, t, tr, _ in drive(env, STOP, 50))
    made = gym.make("zcbf_gym/Navigation-v0", scenario=corridor(), max_episode_steps=5)
    made.reset(seed=0)
    truncations = [tr for _, _, _, tr, _ in drive(made, STOP, 5)]
    assert truncations == [False] * 4 + [True]


# ------------------------------------------------------------------ info and read-only state
def test_info_has_fixed_keys_and_fresh_scalars() -> None:
    env = NavigationEnv(busy())
    _, info_reset = env.reset(seed=0)
    infos = [info_reset] + [step[4] for step in drive(env, FORWARD, 3)]
    for info in infos:
        assert set(info) == INFO_KEYS
        assert all(isinstance(info[k], float) for k in ("cost", "min_clearance", "time"))
        assert all(isinstance(info[k], bool) for k in ("collision", "goal_reached", "is_success"))
        assert isinstance(info["goal_index"], int)
    assert len({id(info) for info in infos}) == len(infos)
    assert [info["time"] for info in infos] == pytest.approx([0.0, 0.1, 0.2, 0.3])


def test_state_accessors_return_fresh_copies() -> None:
    env = NavigationEnv(busy())
    env.reset(seed=0)
    for name in ("odometry_pose", "goals", "current_goal"):
        value = getattr(env, name)
        value[...] = 123.0
        assert not np.any(getattr(env, name) == 123.0), name
    truth = env.ground_truth()
    assert truth["obstacle_positions"].shape == (3, 2)
    np.testing.assert_array_equal(truth["obstacle_is_moving"], [False, False, True])
    np.testing.assert_array_equal(truth["robot_pose"], env.odometry_pose)
    truth["obstacle_positions"][...] = 99.0
    assert not np.any(env.ground_truth()["obstacle_positions"] == 99.0)
    assert env.robot is BURGER and env.control_period == 0.1
    assert env.goal_index == 0 and env.scenario == busy()


def test_robot_argument_accepts_presets_and_specs() -> None:
    assert NavigationEnv(corridor(), robot="turtlebot3_waffle").robot.name == "turtlebot3_waffle"
    spec = RobotSpec(name="slow", radius=0.1, v_max=0.1, w_max=1.0)
    env = NavigationEnv(corridor(), robot=spec)
    assert env.observation_layout.v_max == 0.1


# ------------------------------------------------------------------ seeding and scenarios
def rollout(env: gym.Env, seed: int, steps: int = 40) -> list:
    obs, info = env.reset(seed=seed)
    actions = np.random.default_rng(seed).uniform(-1, 1, size=(steps, 2)).astype(np.float32)
    out = [(obs.tobytes(), info)]
    for action in actions:
        obs, reward, terminated, truncated, info = env.step(action)
        out.append((obs.tobytes(), reward, terminated, truncated, info))
        if terminated:
            obs, info = env.reset()
    return out


def test_same_seed_same_trajectory_bit_for_bit() -> None:
    noisy = {"noise_std": 0.02, "dropout_prob": 0.05}
    first = rollout(NavigationEnv("random", lidar=noisy), seed=11)
    second = rollout(NavigationEnv("random", lidar=noisy), seed=11)
    assert first == second
    assert rollout(NavigationEnv("random", lidar=noisy), seed=12) != first


def test_reseeding_the_same_env_replays_the_episode() -> None:
    env = NavigationEnv(busy(), lidar={"noise_std": 0.02})
    assert rollout(env, seed=5) == rollout(env, seed=5)


def test_random_scenario_is_redrawn_on_every_reset() -> None:
    env = NavigationEnv("random")
    env.reset(seed=0)
    first = env.scenario
    env.reset()
    assert env.scenario != first
    env.reset(seed=0)
    assert env.scenario == first


def test_reset_option_switches_the_scenario_from_then_on() -> None:
    env = NavigationEnv(busy())
    env.reset(seed=0, options={"scenario": corridor()})
    assert env.scenario == corridor()
    env.reset()
    assert env.scenario == corridor()
    env.reset(options={"scenario": "random"})
    assert env.scenario not in (corridor(), busy())


def test_generator_settings_reach_the_generator() -> None:
    env = gym.make("zcbf_gym/Navigation-v0", scenario="random", n_static=3, n_dynamic=1)
    env.reset(seed=0)
    truth = env.unwrapped.ground_truth()
    assert truth["obstacle_is_moving"].sum() == 1 and len(truth["obstacle_is_moving"]) == 4


def test_random_scenarios_are_cleared_for_the_env_robot() -> None:
    env = NavigationEnv("random", robot="turtlebot3_waffle", n_static=4)
    env.reset(seed=1)
    assert env.scenario.robot_radius == ROBOT_PRESETS["turtlebot3_waffle"].radius
    explicit = NavigationEnv("random", generator={"robot_radius": 0.3, "n_static": 4})
    explicit.reset(seed=1)
    assert explicit.scenario.robot_radius == 0.3


def test_generator_config_spec_draws_with_its_settings() -> None:
    config = GeneratorConfig(n_static=2, n_dynamic=0, arena_size=(6.0, 6.0))
    env = NavigationEnv(config)
    env.reset(seed=0)
    first = env.scenario
    assert len(first.obstacles) == 2 and first.arena.x_max == 3.0
    env.reset()
    assert env.scenario != first and len(env.scenario.obstacles) == 2


# ------------------------------------------------------------------ argument validation
@pytest.mark.parametrize(
    ("kwargs", "named"),
    [
        ({"contol_period": 0.2}, "contol_period"),
        ({"scenario": "paper-static-1", "bogus": 1}, "bogus"),
        ({"control_period": 0.0}, "control_period"),
        ({"control_period": 2.0}, "control_period"),
        ({"substeps": 0}, "substeps"),
        ({"goal_tolerance": -0.1}, "goal_tolerance"),
        ({"goal_range": math.inf}, "goal_range"),
        ({"robot": "roomba"}, "robot"),
        ({"lidar": {"beams": 10}}, "beams"),
        ({"reward": {"bonus": 1.0}}, "bonus"),
        ({"render_mode": "ascii"}, "render_mode"),
        ({"scenario": "no-such-layout"}, "no-such-layout"),
        ({"n_static": -1}, "n_static"),
        ({"generator": {"n_statics": 3}}, "n_statics"),
    ],
)
def test_bad_arguments_raise_value_error_naming_them(kwargs: dict, named: str) -> None:
    kwargs = {"scenario": corridor(), **kwargs}
    with pytest.raises(ValueError, match=named):
        NavigationEnv(**kwargs)


def test_reward_config_validates_its_fields() -> None:
    with pytest.raises(ValueError, match="goal_bonus"):
        RewardConfig(goal_bonus=-1.0)
    with pytest.raises(ValueError, match="time_cost"):
        RewardConfig(time_cost=math.nan)


def test_bad_scenario_option_keeps_the_previous_scenario() -> None:
    env = NavigationEnv(corridor())
    with pytest.raises(ValueError, match="no-such-layout"):
        env.reset(seed=0, options={"scenario": "no-such-layout"})
    env.reset(seed=0)
    assert env.scenario == corridor()


def test_robot_too_big_for_the_scenario_raises_on_reset() -> None:
    # Checked for the Burger (0.105 m + 0.05 m margin): the disc surface is 0.2 m from the
    # start, inside the Waffle's 0.208 m radius.
    tight = Scenario(
        arena=Arena(0.0, -2.0, 10.0, 2.0),
        obstacles=(Obstacle(Circle(0.3), (1.5, 0.0)),),
        start=(1.0, 0.0, 0.0),
        goals=((4.0, 0.0),),
        name="tight",
    )
    NavigationEnv(tight).reset(seed=0)
    with pytest.raises(ValueError, match="starts in collision"):
        NavigationEnv(tight, robot="turtlebot3_waffle").reset(seed=0)


def test_unknown_reset_option_raises() -> None:
    with pytest.raises(ValueError, match="sceanrio"):
        NavigationEnv(corridor()).reset(seed=0, options={"sceanrio": "random"})


def test_lidar_config_object_is_used() -> None:
    config = LidarConfig(num_beams=45, range_max=2.0)
    env = NavigationEnv(corridor(), lidar=config)
    assert env.lidar_config is config
    env.reset(seed=0)
    assert env.scan.num_beams == 45 and env.scan.range_max == 2.0


# ------------------------------------------------------------------ env checkers
@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
def test_gymnasium_env_checker_passes_without_warnings(render_mode: str | None) -> None:
    from gymnasium.utils.env_checker import check_env

    env = gym.make("zcbf_gym/Navigation-v0", scenario=busy(), render_mode=render_mode)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    env.close()


def test_stable_baselines3_env_checker_passes_without_warnings() -> None:
    from stable_baselines3.common.env_checker import check_env

    env = NavigationEnv("random")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, warn=True)


# ------------------------------------------------------------------ continuous contact (env)
def test_long_control_period_reports_the_wall_instead_of_driving_through() -> None:
    # The "Hardening" issue: 1 s steps of 0.22 m used to carry the robot out of the arena.
    scenario = Scenario(Arena(-2.0, -3.0, 8.0, 3.0), (), (-1.23, 0.0, math.pi), ((7.0, 0.0),))
    env = NavigationEnv(scenario, control_period=1.0, substeps=1)
    env.reset(seed=0)
    for _ in range(10):
        _, _, terminated, _, info = env.step(FORWARD)
        assert env.odometry_pose[0] > -2.0
        if terminated:
            break
    assert info["collision"] and info["cost"] == 1.0
    assert -0.25 * BURGER.radius <= info["min_clearance"] <= 0.0
    assert env.ground_truth()["in_collision"]


def test_very_fast_robot_collides_and_never_leaves_the_arena() -> None:
    fast = RobotSpec("f", radius=0.1, v_max=10.0, w_max=1.0)  # the fastest RobotSpec allows
    env = NavigationEnv("paper-static-1", robot=fast)
    env.reset(seed=0)
    arena = env.scenario.arena
    for _ in range(30):  # 1 m per step: the arena is 10 m long
        _, _, terminated, _, info = env.step(FORWARD)
        x, y, _ = env.odometry_pose
        assert arena.x_min < x < arena.x_max and arena.y_min < y < arena.y_max
        if terminated:
            break
    assert terminated and info["collision"]
    assert math.isfinite(info["min_clearance"]) and info["min_clearance"] <= 0.0


def test_observations_are_fresh_arrays_every_step() -> None:
    env = NavigationEnv(busy())
    first, _ = env.reset(seed=0)
    observations = [first] + [step[0] for step in drive(env, FORWARD, 3)]
    assert len({id(o) for o in observations}) == len(observations)
    assert not any(np.shares_memory(a, b) for a in observations for b in observations if a is not b)
    kept = observations[1].copy()
    drive(env, FORWARD, 2)
    np.testing.assert_array_equal(observations[1], kept)


def test_env_imports_neither_perception_nor_control() -> None:
    import subprocess
    import sys

    code = (
        "import sys, zcbf_gym.envs.navigation as n; n.NavigationEnv('paper-static-1').reset();"
        "print(sorted(m for m in sys.modules if m.startswith(('zcbf_gym.perception',"
        " 'zcbf_gym.control'))))"
    )
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env = {**os.environ, "PYTHONPATH": root}
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "[]"


@pytest.mark.parametrize("lidar", [{}, {"noise_std": 0.05, "dropout_prob": 0.2, "range_min": 0.3}])
def test_observation_equals_the_layout_encoding(lidar: dict) -> None:
    # The env builds the scan field in a kernel; the layout is what policies decode with.
    env = NavigationEnv(busy(), lidar=lidar)
    observation, _ = env.reset(seed=3)
    rng = np.random.default_rng(3)
    for _ in range(40):
        layout, scan, pose = env.observation_layout, env.scan, env.odometry_pose
        dx, dy = env.current_goal - pose[:2]
        c, s = math.cos(pose[2]), math.sin(pose[2])
        velocity = env.ground_truth()["robot_input"]
        expected = layout.encode(
            scan.ranges, scan.range_min, (c * dx + s * dy, c * dy - s * dx), velocity
        )
        np.testing.assert_array_equal(observation, expected)
        observation, _, terminated, _, _ = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        if terminated:
            observation, _ = env.reset()
