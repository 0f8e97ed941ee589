"""The zone safety filter: closed-loop invariants, mode switching, fallbacks, validation."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from zcbf_gym.common import ROBOT_PRESETS, LaserScan, unicycle_step
from zcbf_gym.control.barriers import barrier, cbf_rows
from zcbf_gym.control.config import FilterConfig
from zcbf_gym.control.filter import FILTER_METHODS, SafetyFilter
from zcbf_gym.control.filter_diagnostics import FILTER_CAPS, FILTER_STATUSES
from zcbf_gym.control.mpc import MPCConfig
from zcbf_gym.perception.types import PerceptionResult

ROBOT = ROBOT_PRESETS["turtlebot3_burger"]
A_U, B_U = ROBOT.input_set
DT = 0.1
CONFIG = FilterConfig()
CLEARANCE = ROBOT.radius + CONFIG.safe_distance + CONFIG.lookahead


def make_tracks(ellipses, velocities=None, time: float = 0.0) -> PerceptionResult:
    """A PerceptionResult with the given ellipses; tracks with a velocity are dynamic."""
    ellipses = np.asarray(ellipses, dtype=np.float64).reshape(-1, 5)
    n = ellipses.shape[0]
    velocities = np.zeros((n, 2)) if velocities is None else np.asarray(velocities, float)
    return PerceptionResult(
        ids=np.arange(n, dtype=np.int64),
        centers=ellipses[:, :2].copy(),
        semi_axes=ellipses[:, 2:4].copy(),
        angles=ellipses[:, 4].copy(),
        is_dynamic=np.any(velocities != 0.0, axis=1),
        velocities=velocities,
        accelerations=np.zeros((n, 2)),
        covariances=np.zeros((n, 9, 9)),
        ages=np.zeros(n, dtype=np.int64),
        missed=np.zeros(n, dtype=np.int64),
        points=np.zeros((0, 2)),
        labels=np.zeros(0, dtype=np.int64),
        time=time,
    )


@dataclass
class FakeSolution:
    u: np.ndarray
    success: bool
    status: str = "fake"


class FakeBackup:
    """Records its calls; returns a fixed input (or fails / raises on request)."""

    def __init__(self, u=(0.0, 1.0), success: bool = True, raises: bool = False) -> None:
        self.u, self.success, self.raises = np.asarray(u, float), success, raises
        self.calls: list[dict] = []
        self.resets = 0

    def solve(self, pose, goal, u_reference, obstacles, clearance, u_previous=None):
        self.calls.append(dict(pose=pose.copy(), goal=goal, obstacles=obstacles.copy(),
                               clearance=clearance, u_reference=u_reference.copy()))  # fmt: skip
        if self.raises:
            raise RuntimeError("solver exploded")
        return FakeSolution(self.u.copy(), self.success)

    def reset(self) -> None:
        self.resets += 1


class NoPerception:
    """Perception stand-in for filter_tracks tests (never asked to update)."""

    def update(self, scan, pose, time):
        raise AssertionError("filter_tracks must not run the scan perception")

    def predict(self, steps, dt=None):
        raise AssertionError("filter_tracks uses its own predictor")

    def reset(self) -> None:
        pass


def make_filter(method="cbf-zone", backup=None, config=None, perception=None) -> SafetyFilter:
    return SafetyFilter(ROBOT, config or CONFIG, method, perception=perception or NoPerception(),
                        backup=backup or FakeBackup())  # fmt: skip


def go_to(pose: np.ndarray, target: np.ndarray) -> np.ndarray:
    """A nominal policy that drives at full speed toward ``target`` (ignores obstacles)."""
    heading = np.arctan2(target[1] - pose[1], target[0] - pose[0]) - pose[2]
    heading = np.arctan2(np.sin(heading), np.cos(heading))
    return np.array([ROBOT.v_max * max(np.cos(heading), 0.0),
                     np.clip(3.0 * heading, -ROBOT.w_max, ROBOT.w_max)])  # fmt: skip


def true_clearance(pose: np.ndarray, ellipses: np.ndarray) -> np.ndarray:
    """Signed distance from the robot's disc to each ellipse [m]."""
    return barrier(pose[:2], ellipses, ROBOT.radius, "exact").value


STATIC_SCENE = np.array(
    [[1.0, 0.05, 0.35, 0.12, 0.6], [1.8, -0.3, 0.25, 0.25, 0.0], [2.4, 0.4, 0.6, 0.1, -1.2]]
)


@pytest.mark.parametrize("method", ["cbf-zone", "cbf-all"])
@pytest.mark.parametrize("model", ["radial", "exact"])
def test_rollout_toward_static_ellipses_stays_safe(method: str, model: str) -> None:
    config = FilterConfig(distance_model=model)
    # A braking backup is safe among static obstacles, so the invariant covers backup steps.
    filt = make_filter(method, FakeBackup(u=(0.0, 0.0)), config)
    pose, goal = np.array([0.0, 0.0, 0.0]), np.array([3.5, 0.1])
    tracks = make_tracks(STATIC_SCENE)
    enforced_min, modes = np.inf, set()
    for k in range(400):
        u_nom = go_to(pose, goal)
        u, diag = filt.filter_tracks(u_nom, tracks, pose, k * DT)
        assert diag.status == "ok", diag.status
        assert np.all(A_U @ u <= B_U + 1e-12)
        modes.add(diag.mode)
        pose = unicycle_step(pose, u[0], u[1], DT)
        assert np.all(true_clearance(pose, STATIC_SCENE) > 0.0)  # never touches
        if model == "exact":  # the enforced barrier is exact: h >= 0 (zone: up to c_k slack)
            z = pose[:2] + CONFIG.lookahead * np.array([np.cos(pose[2]), np.sin(pose[2])])
            enforced_min = min(enforced_min, barrier(z, STATIC_SCENE, CLEARANCE, model).value.min())
    assert "exploration" in modes
    if model == "exact":
        assert enforced_min >= (0.0 if method == "cbf-zone" else -2e-3)


@pytest.mark.parametrize("method", ["cbf-zone", "cbf-all"])
def test_rollout_against_an_oncoming_obstacle_keeps_h_nonnegative(method: str) -> None:
    """The nominal policy drives straight at an obstacle that moves toward the robot."""
    filt = make_filter(method, FakeBackup(success=False))
    pose = np.array([0.0, 0.0, 0.0])
    ellipse, velocity = np.array([2.0, 0.1, 0.35, 0.2, 0.3]), np.array([-0.12, 0.0])
    h_min = np.inf
    for k in range(250):
        tracks = make_tracks(ellipse, velocity[None], time=k * DT)
        u, _ = filt.filter_tracks(go_to(pose, ellipse[:2]), tracks, pose, k * DT)
        assert np.all(A_U @ u <= B_U + 1e-12)
        pose = unicycle_step(pose, u[0], u[1], DT)
        ellipse = ellipse + np.array([*velocity * DT, 0, 0, 0])
        z = pose[:2] + CONFIG.lookahead * np.array([np.cos(pose[2]), np.sin(pose[2])])
        h_min = min(h_min, barrier(z, ellipse[None], CLEARANCE, "radial").value[0])
        assert true_clearance(pose, ellipse[None])[0] > 0.0
    assert h_min >= (0.0 if method == "cbf-zone" else -2e-3)
    assert h_min < 0.3  # the obstacle did come close: the filter was exercised


def test_goal_seeking_outside_zones_passes_the_nominal_input_through() -> None:
    filt = make_filter()
    u_nom = np.array([0.2, 0.3])
    u, diag = filt.filter_tracks(u_nom, make_tracks([[5.0, 5.0, 0.3, 0.2, 0.0]]), np.zeros(3), 0.0)
    np.testing.assert_array_equal(u, u_nom)
    assert diag.mode == "goal-seeking" and not diag.intervened and diag.n_active == 0
    assert diag.rho == 1.0 and diag.n_tracks == 1 and np.isfinite(diag.h_min)
    _, empty = filt.filter_tracks(u_nom, make_tracks(np.zeros((0, 5))), np.zeros(3), 0.1)
    assert np.isnan(empty.h_min) and empty.n_tracks == 0


def test_blend_and_qp_inside_a_zone() -> None:
    filt = make_filter()
    # h_hat inside (0, d_k): rho strictly between 0 and 1.
    ellipse = np.array([[0.62, 0.0, 0.2, 0.2, 0.0]])
    u_nom = np.array([0.22, 0.0])
    u, diag = filt.filter_tracks(u_nom, make_tracks(ellipse), np.zeros(3), 0.0)
    assert diag.mode == "exploration" and diag.n_active == 1 and diag.active.tolist() == [True]
    assert 0.0 < diag.rho < 1.0
    rows = cbf_rows(np.zeros(3), ellipse, np.zeros((1, 5)), CLEARANCE, CONFIG.lookahead)
    h_hat = rows.value[0] - CONFIG.buffer_margin
    # u* = (1 - rho) u_s + rho u_nom with u_s on the constraint boundary.
    u_s = (u - diag.rho * u_nom) / (1.0 - diag.rho)
    assert rows.lg[0] @ u_s + CONFIG.gamma * h_hat == pytest.approx(0.0, abs=1e-6)
    assert diag.intervened and u[0] < u_nom[0]


def test_cbf_all_activates_every_track_with_rho_zero() -> None:
    filt = make_filter("cbf-all")
    _, diag = filt.filter_tracks(np.array([0.2, 0.0]), make_tracks(STATIC_SCENE), np.zeros(3), 0.0)
    assert diag.n_active == 3 and diag.rho == 0.0 and diag.mode == "exploration"


def test_none_method_is_a_pass_through_with_diagnostics() -> None:
    filt = make_filter("none")
    u_nom = np.array([0.22, 0.0])
    u, diag = filt.filter_tracks(u_nom, make_tracks([[0.4, 0.0, 0.2, 0.2, 0.0]]), np.zeros(3), 0.0)
    np.testing.assert_array_equal(u, u_nom)
    assert not diag.intervened and diag.h_min < 0.2


def _drive_into_wall(filt: SafetyFilter, steps: int, goal=None):
    wall = make_tracks([[0.8, 0.0, 1.5, 0.2, np.pi / 2]])
    pose, diags = np.zeros(3), []
    for k in range(steps):
        u_nom = np.array([ROBOT.v_max, 0.0])
        u, diag = filt.filter_tracks(u_nom, wall, pose, k * DT, goal=goal)
        diags.append(diag)
        pose = unicycle_step(pose, u[0], u[1], DT)
    return diags, wall


def test_deadlock_switches_to_the_backup_then_holds_and_releases() -> None:
    backup = FakeBackup(u=(0.0, 1.0))
    config = FilterConfig(backup_hold_time=2.0)
    filt = make_filter("cbf-zone", backup, config)
    diags, wall = _drive_into_wall(filt, 60, goal=np.array([2.0, 0.0]))
    modes = [d.mode for d in diags]
    first = modes.index("backup")
    assert modes[:first].count("exploration") > 10  # the QP blocked it first (deadlock)
    call = backup.calls[0]
    assert call["obstacles"].shape == (1, CONFIG.mpc.horizon + 1, 5)
    np.testing.assert_allclose(call["obstacles"][0, 0], wall.ellipses[0])
    np.testing.assert_allclose(call["obstacles"][0, -1], wall.ellipses[0])  # static: constant
    assert call["clearance"] == pytest.approx(
        ROBOT.radius + CONFIG.safe_distance + CONFIG.buffer_margin
    )
    # The backup heads for a free detour waypoint along the wall, not for the blocked goal.
    waypoint, position = np.asarray(call["goal"]), call["pose"][:2]
    assert np.hypot(*(waypoint - position)) == pytest.approx(CONFIG.detour_reach)
    h_waypoint = barrier(waypoint, wall.ellipses, ROBOT.radius + CONFIG.safe_distance).value[0]
    assert h_waypoint >= CONFIG.buffer_margin
    assert abs(waypoint[1] - position[1]) > 0.9  # sideways along the wall
    d = diags[first]
    expected = (1 - d.rho) * np.array([0.0, 1.0]) + d.rho * d.u_nominal
    np.testing.assert_allclose(d.u_safe, expected, atol=1e-12)
    # Held for backup_hold_time (the robot stays in the zone while turning on the spot, the
    # wall keeps blocking the way to the goal) ...
    held = round(config.backup_hold_time / DT)
    assert modes[first : first + held] == ["backup"] * held
    assert modes[first + held] != "backup"
    # ... each engagement starts the backup afresh (no stale warm start) ...
    assert backup.resets == 1
    # ... and reset() forgets the episode.
    filt.reset()
    assert backup.resets == 2


def test_failed_or_raising_backup_falls_back_to_the_qp() -> None:
    for backup in (FakeBackup(success=False), FakeBackup(raises=True)):
        filt = make_filter("cbf-zone", backup)
        diags, _ = _drive_into_wall(filt, 30)
        failed = [d for d in diags if d.status == "backup-failed-fallback"]
        assert failed and backup.calls
        for d in failed:
            assert d.mode == "exploration" and np.all(A_U @ d.u_safe <= B_U + 1e-12)
            assert d.u_safe[0] <= d.u_nominal[0]  # the QP still brakes in front of the wall


def test_mpc_zone_uses_the_backup_exactly_in_zones() -> None:
    backup = FakeBackup(u=(0.05, 0.0))
    filt = make_filter("mpc-zone", backup)
    far = make_tracks([[5.0, 0.0, 0.3, 0.3, 0.0]])
    near = make_tracks([[0.62, 0.0, 0.2, 0.2, 0.0]])
    _, diag = filt.filter_tracks(np.array([0.2, 0.0]), far, np.zeros(3), 0.0)
    assert diag.mode == "goal-seeking" and not backup.calls
    _, diag = filt.filter_tracks(np.array([0.2, 0.0]), near, np.zeros(3), 0.1)
    assert diag.mode == "backup" and len(backup.calls) == 1
    assert backup.calls[0]["goal"] is None  # no goal: the backup tracks u_nom
    np.testing.assert_array_equal(backup.calls[0]["u_reference"], [0.2, 0.0])


def test_mpc_all_runs_every_step_with_the_nearest_tracks() -> None:
    backup = FakeBackup(u=(0.1, 0.2))
    config = FilterConfig(mpc_max_obstacles=2)
    filt = make_filter("mpc-all", backup, config)
    u, diag = filt.filter_tracks(np.array([0.2, 0.0]), make_tracks(STATIC_SCENE), np.zeros(3), 0.0)
    np.testing.assert_allclose(u, [0.1, 0.2])
    assert diag.mode == "backup" and diag.rho == 0.0
    sent = backup.calls[0]["obstacles"][:, 0]
    np.testing.assert_allclose(sent, STATIC_SCENE[:2])  # the two nearest
    assert backup.calls[0]["clearance"] == pytest.approx(ROBOT.radius + CONFIG.safe_distance)
    _, diag = filt.filter_tracks(np.array([0.2, 0.0]), make_tracks(np.zeros((0, 5))),
                                 np.zeros(3), 0.1)  # fmt: skip
    assert len(backup.calls) == 2 and backup.calls[1]["obstacles"].shape[0] == 0


def test_dynamic_tracks_are_extrapolated_for_the_backup() -> None:
    backup = FakeBackup()
    filt = make_filter("mpc-all", backup)
    tracks = make_tracks([[1.0, 0.0, 0.2, 0.2, 0.0]], velocities=[[-0.5, 0.1]])
    filt.filter_tracks(np.array([0.1, 0.0]), tracks, np.zeros(3), 0.0)
    predicted = backup.calls[0]["obstacles"][0]
    horizon, dt = CONFIG.mpc.horizon, CONFIG.mpc.dt
    np.testing.assert_allclose(predicted[-1, :2], [1.0 - 0.5 * horizon * dt, 0.1 * horizon * dt])


def test_inconsistent_data_inside_never_raises() -> None:
    filt = make_filter()
    bad = make_tracks([[np.nan, 0.0, 0.2, 0.2, 0.0]])
    u, diag = filt.filter_tracks(np.array([0.2, 0.0]), bad, np.zeros(3), 0.0)
    np.testing.assert_array_equal(u, [0.0, 0.0])
    assert diag.status == "invalid-track-data-brake"
    # Zero semi-axes: the barrier divides by zero; still no exception.
    degenerate = make_tracks([[0.5, 0.0, 0.0, 0.0, 0.0]])
    u, diag = filt.filter_tracks(np.array([0.2, 0.0]), degenerate, np.zeros(3), 0.1)
    assert np.all(np.isfinite(u)) and np.all(A_U @ u <= B_U + 1e-12)
    # A predictor returning garbage is caught inside the backup.
    mpc_filter = make_filter("mpc-all", FakeBackup())
    tracks = make_tracks([[1.0, 0.0, 0.2, 0.2, 0.0]])
    u, diag = mpc_filter.filter_tracks(np.array([0.2, 0.0]), tracks, np.zeros(3), 0.0,
                                       predict=lambda steps, dt: np.zeros((3, 1)))  # fmt: skip
    assert diag.status == "backup-failed-fallback" and np.all(A_U @ u <= B_U + 1e-12)


def test_nominal_input_outside_u_is_projected() -> None:
    filt = make_filter()
    u, diag = filt.filter_tracks(np.array([1.0, -9.0]), make_tracks(np.zeros((0, 5))),
                                 np.zeros(3), 0.0)  # fmt: skip
    np.testing.assert_allclose(u, [ROBOT.v_max, -ROBOT.w_max])
    assert diag.intervened


def _circle_scan(centre, radius, n_beams=360) -> LaserScan:
    angles = np.arange(n_beams) * 2 * np.pi / n_beams
    d = np.column_stack((np.cos(angles), np.sin(angles)))
    proj = d @ centre
    disc = proj**2 - (centre @ centre - radius**2)
    with np.errstate(invalid="ignore"):
        ranges = np.where(disc >= 0, proj - np.sqrt(np.maximum(disc, 0)), np.inf)
    ranges = np.where(ranges > 0, ranges, np.inf)
    return LaserScan(0.0, 2 * np.pi / n_beams, 0.12, 3.5, ranges)


def test_filter_runs_the_real_perception_on_a_scan() -> None:
    filt = SafetyFilter(ROBOT, CONFIG, "cbf-all", backup=FakeBackup())
    scan = _circle_scan(np.array([0.6, 0.0]), 0.15)
    u, diag = filt.filter(np.array([0.22, 0.0]), scan, np.zeros(3), 0.0)
    assert diag.n_tracks == 1 and diag.perception is not None
    # The fitted ellipse covers the visible arc: its barrier is close to the true one.
    true_h = 0.6 - 0.15 - CONFIG.lookahead - CLEARANCE
    assert diag.h_min == pytest.approx(true_h, abs=0.1)
    assert diag.status == "ok" and np.all(A_U @ u <= B_U + 1e-12)


def _reach(method: str, goal: np.ndarray, steps: int) -> tuple[bool, set, float]:
    filt = SafetyFilter(ROBOT, CONFIG, method, perception=NoPerception())
    wall = make_tracks([[0.8, 0.0, 1.5, 0.2, np.pi / 2]])
    pose, modes, h_min = np.zeros(3), set(), np.inf
    for k in range(steps):
        u, diag = filt.filter_tracks(go_to(pose, goal), wall, pose, k * DT, goal=goal)
        assert diag.status == "ok"
        modes.add(diag.mode)
        h_min = min(h_min, diag.h_min)
        pose = unicycle_step(pose, u[0], u[1], DT)
        if np.hypot(*(pose[:2] - goal)) < 0.1:
            return True, modes, h_min
    return False, modes, h_min


def test_real_backup_mpc_resolves_the_wall_deadlock_that_stops_cbf_all() -> None:
    """Goal behind a 3 m wall: the classic CBF-QP stalls, the stuck switch gets around it."""
    goal = np.array([2.0, 0.5])
    reached, modes, h_min = _reach("cbf-zone", goal, 400)
    assert reached and "backup" in modes and h_min > 0.0
    reached, modes, h_min = _reach("cbf-all", goal, 150)
    assert not reached and h_min > -2e-3


@pytest.mark.parametrize(
    ("kwargs", "error"),
    [
        (dict(u_nom=np.zeros(3)), ValueError),
        (dict(u_nom=np.array([np.nan, 0.0])), ValueError),
        (dict(pose=np.zeros(2)), ValueError),
        (dict(pose=np.array([0.0, np.inf, 0.0])), ValueError),
        (dict(time=float("nan")), ValueError),
        (dict(time=True), TypeError),
        (dict(time="0.0"), TypeError),
        (dict(goal=np.zeros(3)), ValueError),
        (dict(scan="not a scan"), TypeError),
    ],
)
def test_bad_input_at_the_boundary_raises(kwargs, error) -> None:
    filt = SafetyFilter(ROBOT, CONFIG, "none")
    args = dict(u_nom=np.zeros(2), scan=_circle_scan(np.array([1.0, 0.0]), 0.2),
                pose=np.zeros(3), time=0.0, goal=None) | kwargs  # fmt: skip
    with pytest.raises(error):
        filt.filter(**args)


def test_time_going_backwards_requires_reset() -> None:
    filt = make_filter()
    tracks = make_tracks(np.zeros((0, 5)))
    filt.filter_tracks(np.zeros(2), tracks, np.zeros(3), 1.0)
    with pytest.raises(ValueError, match="backwards"):
        filt.filter_tracks(np.zeros(2), tracks, np.zeros(3), 0.5)
    filt.reset()
    filt.filter_tracks(np.zeros(2), tracks, np.zeros(3), 0.5)


def test_constructor_validation() -> None:
    with pytest.raises(ValueError, match="method"):
        SafetyFilter(ROBOT, CONFIG, "magic")
    with pytest.raises(TypeError):
        SafetyFilter(ROBOT, config="default")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="buffer_width"):
        FilterConfig(buffer_width=0.0)
    with pytest.raises(ValueError, match="distance_model"):
        FilterConfig(distance_model="manhattan")
    with pytest.raises(ValueError, match="max_active"):
        FilterConfig(max_active=0)
    assert set(FILTER_METHODS) == {"cbf-zone", "mpc-zone", "cbf-all", "mpc-all", "none"}


def _trap_run(config: FilterConfig, steps: int) -> tuple[bool, list[str], np.ndarray]:
    """Nominal MPC toward a goal straight behind two discs whose zones close the gap."""
    from zcbf_gym.control.mpc import NominalMPC

    pair = make_tracks([[1.5, 0.36, 0.2, 0.2, 0.0], [1.5, -0.36, 0.2, 0.2, 0.0]])
    goal = np.array([3.0, 0.1])
    filt = SafetyFilter(ROBOT, config, "cbf-zone", perception=NoPerception())
    nominal = NominalMPC(ROBOT)
    pose, modes, poses = np.zeros(3), [], []
    for k in range(steps):
        u, diag = filt.filter_tracks(nominal.solve(pose, goal).u, pair, pose, k * DT, goal=goal)
        assert diag.status == "ok" and np.all(A_U @ u <= B_U + 1e-12)
        assert true_clearance(pose, pair.ellipses).min() > 0.0
        modes.append(diag.mode)
        poses.append(pose)
        pose = unicycle_step(pose, u[0], u[1], DT)
        if np.hypot(*(pose[:2] - goal)) < 0.1:
            return True, modes, np.array(poses)
    return False, modes, np.array(poses)


@pytest.mark.slow
def test_backup_escapes_two_adjacent_zones_where_the_one_step_qp_stalls() -> None:
    """The paper's Fig. 4: the QP alone chatters in front of the pair, the backup goes round."""
    reached, modes, poses = _trap_run(FilterConfig(stuck_skip_time=1e9), 300)  # never stuck
    assert not reached and "backup" not in modes
    late = poses[-100:]
    assert late[:, 0].max() < 1.5 - 0.2 - CLEARANCE  # held in front of the pair ...
    assert np.ptp(late[:, :2], axis=0).max() < 0.02  # ... without progress
    heading_rate = np.diff(late[:, 2])
    assert np.count_nonzero(np.diff(np.sign(heading_rate)) != 0) > 20  # chattering turns
    reached, modes, _ = _trap_run(CONFIG, 400)
    assert reached and "backup" in modes


def test_backup_and_qp_failing_together_name_both() -> None:
    # Overlapping obstacles straight ahead and behind: moving away from one means moving
    # into the other, so the CBF-QP is infeasible.
    squeeze = make_tracks([[0.3, 0.0, 0.2, 0.2, 0.0], [-0.3, 0.0, 0.2, 0.2, 0.0]])
    _, classic = make_filter("cbf-all").filter_tracks(np.array([0.1, 0.0]), squeeze,
                                                      np.zeros(3), 0.0)  # fmt: skip
    assert classic.status in ("qp-infeasible-fallback", "qp-failed-fallback")
    filt = make_filter("mpc-all", FakeBackup(success=False))
    u, diag = filt.filter_tracks(np.array([0.1, 0.0]), squeeze, np.zeros(3), 0.0)
    assert diag.status == f"backup-failed+{classic.status}"
    assert diag.status in FILTER_STATUSES and np.all(A_U @ u <= B_U + 1e-12)
    ok_qp = make_filter("mpc-all", FakeBackup(success=False))
    _, diag = ok_qp.filter_tracks(np.array([0.1, 0.0]), make_tracks(STATIC_SCENE), np.zeros(3), 0)
    assert diag.status == "backup-failed-fallback"


def test_caps_that_acted_are_named() -> None:
    tracks = make_tracks(STATIC_SCENE)
    config = FilterConfig(mpc_max_obstacles=2, max_active=1)
    _, diag = make_filter("mpc-all", FakeBackup(), config).filter_tracks(
        np.array([0.2, 0.0]), tracks, np.zeros(3), 0.0
    )
    assert diag.caps == ("mpc-max-obstacles",)
    _, diag = make_filter("cbf-all", config=config).filter_tracks(
        np.array([0.2, 0.0]), tracks, np.zeros(3), 0.0
    )
    assert diag.caps == ("qp-max-active",) and diag.n_dropped == 2
    _, diag = make_filter("cbf-all").filter_tracks(np.array([0.2, 0.0]), tracks, np.zeros(3), 0)
    assert diag.caps == ()
    assert set(FILTER_CAPS) >= {"mpc-max-obstacles", "qp-max-active", "mpc-max-iter"}


def test_a_backup_solver_stopped_at_its_iteration_cap_is_named() -> None:
    config = FilterConfig(mpc=MPCConfig(max_iterations=1, lookahead=CONFIG.lookahead))
    filt = SafetyFilter(ROBOT, config, "mpc-all", perception=NoPerception())
    tracks = make_tracks([[0.8, 0.0, 0.3, 0.3, 0.0]])
    _, diag = filt.filter_tracks(np.array([0.2, 0.0]), tracks, np.zeros(3), 0.0, np.array([3, 0]))
    assert "mpc-max-iter" in diag.caps and diag.status.startswith("backup-failed")


def test_backend_follows_the_perception_unless_given_and_then_replaces_it() -> None:
    from zcbf_gym.perception.config import PerceptionConfig

    assert FilterConfig().backend == "numba" == FilterConfig().perception.backend
    reference = PerceptionConfig(backend="numpy")
    assert FilterConfig(perception=reference).backend == "numpy"
    config = FilterConfig(backend="numpy")
    assert config.perception.backend == "numpy"
    assert SafetyFilter(ROBOT, config, "cbf-all").perception.config.backend == "numpy"
    assert FilterConfig(perception=reference, backend="numba").perception.backend == "numba"
    with pytest.raises(ValueError, match=r"FilterConfig\.backend"):
        FilterConfig(backend="cuda")


@pytest.mark.parametrize("method", ["cbf-zone", "cbf-all"])
def test_numba_and_numpy_backends_filter_alike(method: str) -> None:
    filters = [
        make_filter(method, FakeBackup(u=(0.0, 0.0)), FilterConfig(backend=backend))
        for backend in ("numba", "numpy")
    ]
    pose, goal = np.array([0.0, 0.0, 0.0]), np.array([3.5, 0.1])
    tracks, intervened = make_tracks(STATIC_SCENE), 0
    for k in range(150):
        (u, d), (u_ref, d_ref) = (f.filter_tracks(go_to(pose, goal), tracks, pose, k * DT)
                                  for f in filters)  # fmt: skip
        assert (d.mode, d.status) == (d_ref.mode, d_ref.status)
        np.testing.assert_allclose(u, u_ref, rtol=0, atol=1e-9)
        np.testing.assert_allclose(d.h, d_ref.h, rtol=0, atol=1e-9)
        intervened += d.intervened
        pose = unicycle_step(pose, u_ref[0], u_ref[1], DT)
    assert intervened > 10


def test_a_failing_backup_is_retried_with_back_off_and_the_qp_answers_meanwhile() -> None:
    backup = FakeBackup(success=False)
    filt = make_filter("mpc-all", backup, FilterConfig(backup_retry_time=0.5, backup_retry_max=2.0))
    tracks = make_tracks([[1.0, 0.0, 0.2, 0.2, 0.0]])
    diags = [filt.filter_tracks(np.array([0.2, 0.0]), tracks, np.zeros(3), k * DT)[1]
             for k in range(40)]  # fmt: skip
    tried = [k for k, d in enumerate(diags) if "mpc-backoff" not in d.caps]
    assert tried == [0, 5, 15, 35]  # waits of 0.5, 1, 2, 2 s
    assert len(backup.calls) == 4
    assert all(d.status == "backup-failed-fallback" for d in diags)
    filt.reset()
    filt.filter_tracks(np.array([0.2, 0.0]), tracks, np.zeros(3), 0.0)
    assert len(backup.calls) == 5  # reset() forgets the failures


def test_the_backup_is_not_tried_inside_a_clearance() -> None:
    backup = FakeBackup()
    filt = make_filter("mpc-all", backup)
    inside = make_tracks([[0.3, 0.0, 0.2, 0.2, 0.0], [2.0, 0.0, 0.2, 0.2, 0.0]])
    u, diag = filt.filter_tracks(np.array([0.2, 0.0]), inside, np.zeros(3), 0.0)
    assert diag.h_min < 0 and not backup.calls
    assert "mpc-unsafe-start" in diag.caps and diag.status.startswith("backup-failed")
    assert u[0] <= 0.0  # the QP backs away from the track it is inside
