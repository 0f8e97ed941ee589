"""Acceptance test of the barrier registry: a barrier defined outside the package (in
``plugins.barrier_plugin``) runs through every part of the filter that reads
``FilterConfig.distance_model``: the QP rows, the backup MPC's D-CBF rows, the detour planner,
the overlays and a closed-loop episode."""

from __future__ import annotations

import casadi as ca
import gymnasium as gym
import numpy as np
import plugins.barrier_plugin as plugin
import pytest
from support.dcbf_rows import nlp_dcbf_rows, numpy_dcbf_rows
from support.filter_cases import DISC_AHEAD

import zcbf_gym
from zcbf_gym.common import ROBOT_PRESETS
from zcbf_gym.control.barriers import barrier_names, get_barrier, lookahead_point, polar_radius
from zcbf_gym.control.config import FilterConfig
from zcbf_gym.control.detour import DetourPlanner
from zcbf_gym.control.filter import SafetyFilter
from zcbf_gym.control.mpc import SafeMPC
from zcbf_gym.perception.types import PerceptionResult
from zcbf_gym.wrappers import SafetyFilterWrapper
from zcbf_gym.wrappers.overlays import ZONE_INNER_COLOR, ZONE_OUTER_COLOR, filter_overlays

gym.register_envs(zcbf_gym)
ROBOT = ROBOT_PRESETS["turtlebot3_burger"]
CONFIG = FilterConfig(distance_model=plugin.NAME)
BARRIER = get_barrier(plugin.NAME)
ELLIPSE = np.array([1.0, 0.1, 0.3, 0.12, 0.5])


def random_pairs(seed: int, count: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    a = rng.uniform(0.05, 1.5, count)
    ellipses = np.column_stack((rng.uniform(-1, 1, (count, 2)), a, a * rng.uniform(0.1, 1, count),
                                rng.uniform(-np.pi, np.pi, count)))  # fmt: skip
    return rng.uniform(-4, 4, (count, 2)), ellipses


def tracks_of(ellipses: np.ndarray) -> PerceptionResult:
    n = len(ellipses)
    return PerceptionResult(
        ids=np.arange(n), centers=ellipses[:, :2].copy(), semi_axes=ellipses[:, 2:4].copy(),
        angles=ellipses[:, 4].copy(), is_dynamic=np.zeros(n, dtype=bool),
        velocities=np.zeros((n, 2)), accelerations=np.zeros((n, 2)),
        covariances=np.zeros((n, 9, 9)), ages=np.zeros(n, dtype=np.int64),
        missed=np.zeros(n, dtype=np.int64), points=np.zeros((0, 2)),
        labels=np.zeros(0, dtype=np.int64), time=0.0,
    )  # fmt: skip


def test_the_plugin_is_registered_and_configurable() -> None:
    assert plugin.NAME in barrier_names() and BARRIER is plugin.SCALED_RADIAL
    assert CONFIG.distance_model == plugin.NAME


def test_it_is_the_radial_barrier_of_the_scaled_ellipse() -> None:
    points, ellipses = random_pairs(0, 200)
    radial = get_barrier("radial").numpy(points, ellipses, 0.2).value
    offset = points - ellipses[:, :2]
    theta = np.arctan2(offset[:, 1], offset[:, 0]) - ellipses[:, 4]
    extra = (plugin.SCALE - 1.0) * polar_radius(ellipses[:, 2], ellipses[:, 3], theta)
    np.testing.assert_allclose(BARRIER.numpy(points, ellipses, 0.2).value, radial - extra,
                               atol=1e-12)  # fmt: skip


def test_numpy_gradients_match_finite_differences_and_the_casadi_form() -> None:
    p, e = ca.SX.sym("p", 2), ca.SX.sym("e", 5)
    h = BARRIER.casadi(p, e, 0.2)
    symbolic = ca.Function("h", [p, e], [h, ca.gradient(h, p), ca.gradient(h, e)])
    points, ellipses = random_pairs(1, 100)
    values = BARRIER.numpy(points, ellipses, 0.2)
    step = 1e-6
    for i, (point, ellipse) in enumerate(zip(points, ellipses, strict=True)):
        value, grad_point, grad_ellipse = (v.full().ravel() for v in symbolic(point, ellipse))
        assert value[0] == pytest.approx(values.value[i], abs=1e-8)
        np.testing.assert_allclose(grad_point, values.grad_point[i], atol=1e-6)
        np.testing.assert_allclose(grad_ellipse, values.grad_obstacle[i], atol=1e-6)
        for k in range(5):
            bump = np.zeros(5)
            bump[k] = step
            up = BARRIER.numpy(point, (ellipse + bump)[None], 0.2).value[0]
            down = BARRIER.numpy(point, (ellipse - bump)[None], 0.2).value[0]
            assert (up - down) / (2 * step) == pytest.approx(values.grad_obstacle[i, k], abs=1e-5)


def test_the_safety_filters_qp_rows_use_it() -> None:
    pose = np.array([0.35, 0.0, 0.0])
    safety = SafetyFilter(ROBOT, CONFIG, method="cbf-all")
    u, diagnostics = safety.filter_tracks(np.array([0.2, 0.0]), tracks_of(ELLIPSE[None]), pose, 0.0)
    z, _ = lookahead_point(pose, CONFIG.lookahead)
    expected = BARRIER.numpy(z, ELLIPSE[None], CONFIG.lookahead_clearance(ROBOT.radius)).value
    np.testing.assert_array_equal(diagnostics.h, expected)
    radial = get_barrier("radial").numpy(z, ELLIPSE[None], CONFIG.lookahead_clearance(ROBOT.radius))
    assert expected[0] < radial.value[0] - 0.02  # a different barrier, more cautious
    assert diagnostics.n_active == 1 and u[0] < 0.2  # and it acts


def test_the_backup_mpc_compiles_it_into_its_dcbf_rows() -> None:
    safety = SafetyFilter(ROBOT, CONFIG, method="mpc-all")
    pose = np.array([0.0, 0.0, 0.0])
    u, diagnostics = safety.filter_tracks(np.array([0.2, 0.0]), tracks_of(ELLIPSE[None]), pose,
                                          0.0, goal=np.array([2.0, 0.0]))  # fmt: skip
    assert diagnostics.mode == "backup" and diagnostics.status == "ok"
    assert safety._backup.solver.barrier is BARRIER  # the filter built its SafeMPC with it
    mpc = SafeMPC(ROBOT, CONFIG.mpc, CONFIG.mpc_max_obstacles, plugin.NAME)
    obstacles = np.tile(ELLIPSE, (1, CONFIG.mpc.horizon + 1, 1))
    clearance = CONFIG.backup_clearance(ROBOT.radius, zones=False)
    solution = mpc.solve(pose, np.array([2.0, 0.0]), np.zeros(2), obstacles, clearance)
    assert solution.success
    np.testing.assert_array_equal(solution.u, u)  # the filter's backup is this MPC
    rows = nlp_dcbf_rows(mpc, solution, obstacles, clearance)
    np.testing.assert_allclose(rows, numpy_dcbf_rows(mpc, solution, obstacles, clearance),
                               rtol=0.0, atol=1e-8)  # fmt: skip
    assert rows.min() >= -1e-6


def test_the_detour_planner_keeps_its_rays_in_its_safe_set() -> None:
    pillar = np.array([[1.0, 0.0, 0.3, 0.3, 0.0]])
    clearance, margin = CONFIG.body_clearance(ROBOT.radius), CONFIG.buffer_margin
    # On the plugin's zone margin of the pillar, the goal straight behind it.
    pose = np.array([1.0 - 0.3 * plugin.SCALE - clearance - margin, 0.0, 0.2])
    goal = np.array([3.0, 0.0])

    def path_h(waypoint: np.ndarray) -> np.ndarray:
        path = pose[:2] + np.linspace(0.0, 1.0, 50)[:, None] * (waypoint - pose[:2])
        return BARRIER.values_at(path, pillar, clearance)

    planner = DetourPlanner(reach=1.0, barrier=plugin.NAME)
    assert planner.barrier is BARRIER
    choice = planner.plan(pose, goal, pillar, clearance, margin)
    assert choice.waypoint is not None and not choice.direct
    assert path_h(choice.waypoint).min() >= margin - 1e-3
    radial = DetourPlanner(reach=1.0).plan(pose, goal, pillar, clearance, margin)
    assert path_h(radial.waypoint).min() < margin - 1e-3  # the radial planner's cuts this zone


def test_overlays_outline_its_zones() -> None:
    env = SafetyFilterWrapper(gym.make("zcbf_gym/Navigation-v0", scenario=DISC_AHEAD), CONFIG)
    env.reset(seed=0)
    env.step(np.zeros(2, dtype=np.float32))
    diagnostics = env.last_diagnostics
    ellipses = diagnostics.perception.ellipses
    clearance = CONFIG.lookahead_clearance(ROBOT.radius)
    levels = {ZONE_INNER_COLOR: CONFIG.zone_edges()[0], ZONE_OUTER_COLOR: CONFIG.zone_edges()[1]}
    lines = [item for item in filter_overlays(env, diagnostics) if hasattr(item, "points")]
    assert len(lines) == 2 * len(ellipses) >= 2
    for index, line in enumerate(lines):
        ellipse = ellipses[index % len(ellipses)]
        h = BARRIER.values_at(np.array(line.points), ellipse, clearance)
        np.testing.assert_allclose(h, levels[line.color], atol=1e-9)
    env.close()


@pytest.mark.parametrize("method", ["cbf-zone", "mpc-zone"])
def test_a_seeded_episode_keeps_its_barrier_nonnegative(method: str) -> None:
    """Full speed straight at a disc: the QP and the backup MPC (both on the plugin's
    barrier) keep its ``h >= 0`` on the tracked ellipses, and the robot never touches."""
    env = SafetyFilterWrapper(gym.make("zcbf_gym/Navigation-v0", scenario=DISC_AHEAD), CONFIG,
                              method=method)  # fmt: skip
    env.reset(seed=0)
    h_min, modes = np.inf, set()
    for _ in range(120):
        _, _, terminated, truncated, info = env.step(np.array([1.0, 0.0], dtype=np.float32))
        assert not info["collision"] and info["min_clearance"] > 0.0
        h_min = min(h_min, info["filter_h_min"])
        modes.add(info["filter_mode"])
        if terminated or truncated:
            break
    assert "backup" in modes and h_min >= 0.0
    env.close()


@pytest.mark.parametrize("workers", ["1", pytest.param("2", marks=pytest.mark.slow)])
def test_evaluate_runs_the_filters_on_the_plugin_barrier(tmp_path, workers: str) -> None:
    """``zcbf-gym evaluate --plugin ... --barrier scaled-radial``: the filter methods and the
    mpc-all baseline run on it (worker processes import the plugin too); the jobs' keys and
    payloads name the barrier, so their results never mix with the radial ones."""
    import json

    from zcbf_gym import cli

    argv = ["evaluate", "--plugin", "plugins.barrier_plugin", "--barrier", plugin.NAME,
            "--methods", "cbf-zone,mpc-all", "--scenarios", "paper-static-1", "--seeds", "0",
            "--max-steps", "120", "--workers", workers, "--no-figures", "-q",
            "--out", str(tmp_path)]  # fmt: skip
    assert cli.main(argv) == 0
    payloads = [json.loads(p.read_text()) for p in sorted(tmp_path.glob("episodes/*.json"))]
    assert [p["job"]["method"] for p in payloads] == ["cbf-zone", "mpc-all"]
    for payload in payloads:
        assert payload["job"]["barrier"] == plugin.NAME
        assert payload["summary"]["collisions"] == 0 and payload["summary"]["steps"] >= 1


def test_run_takes_the_plugin_barrier_and_refuses_an_unknown_one(tmp_path, capsys) -> None:
    import json

    from zcbf_gym import cli

    argv = [
        "run",
        "--plugin",
        "plugins.barrier_plugin",
        "--barrier",
        plugin.NAME,
        "--scenario",
        "paper-static-1",
        "--max-steps",
        "40",
        "-q",
        "--out",
        str(tmp_path),
    ]
    assert cli.main(argv) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["barrier"] == plugin.NAME and summary["collisions"] == 0
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["run", "--barrier", "no-such-barrier", "--out", str(tmp_path / "x")])
    assert exit_info.value.code == 2
    assert "--barrier: unknown barrier 'no-such-barrier'" in capsys.readouterr().err
