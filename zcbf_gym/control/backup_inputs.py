"""What the safety filter hands its backup MPC (the most critical tracks' predicted ellipses)
and when it tries it (:class:`BackupBackoff`)."""

from __future__ import annotations

import logging
import time as _time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from zcbf_gym.common.robot_spec import RobotSpec
from zcbf_gym.control.filter_diagnostics import CAP_BACKUP_ITERATIONS, CAP_BACKUP_OBSTACLES
from zcbf_gym.control.safety_qp import project_to_input_set
from zcbf_gym.control.zones import TIME_SLACK
from zcbf_gym.perception.types import PerceptionResult

if TYPE_CHECKING:
    from zcbf_gym.control.config import FilterConfig

logger = logging.getLogger(__name__)


class BackupProblem(NamedTuple):
    """One backup solve's robot-side data: pose, target (None: track ``u_reference``), the
    reference and the previous input ``(v, w)``, and the clearance [m]."""

    pose: np.ndarray
    goal: np.ndarray | None
    u_reference: np.ndarray
    u_previous: np.ndarray
    clearance: float


def backup_obstacles(
    tracks: PerceptionResult,
    h: np.ndarray,
    predict: Callable[[int, float], np.ndarray],
    horizon: int,
    dt: float,
    max_obstacles: int,
) -> tuple[np.ndarray, bool]:
    """``(obstacles (m, horizon + 1, 5), capped)`` for :meth:`SafeMPC.solve`.

    The ``m <= max_obstacles`` tracks with the smallest barrier values ``h`` fill the MPC's
    slots (``capped``: some were left out); row 0 is the ellipse now, rows 1.. the
    prediction ``predict(horizon, dt)`` [s] k steps ahead.

    Raises:
        ValueError: the prediction has the wrong shape (the filter catches it).
    """
    nearest = np.argsort(h, kind="stable")[:max_obstacles]
    obstacles = np.empty((nearest.size, horizon + 1, 5))
    obstacles[:, 0] = tracks.ellipses[nearest]
    if nearest.size:
        predicted = np.asarray(predict(horizon, dt), dtype=np.float64)
        if predicted.shape != (tracks.num_tracks, horizon, 5):
            raise ValueError(f"predictions have shape {predicted.shape}")
        obstacles[:, 1:] = predicted[nearest]
    return obstacles, nearest.size < h.size


class BackupBackoff:
    """Skip the backup MPC for a while after it failed, waiting longer after each failure.

    A failing backup solve runs to its iteration limit (100 FATROP iterations: 0.12-0.29 s
    wall, median 127 ms, on ghost tracks left by random-point scans, against a median of
    7.9 ms for a successful one; soak scene of ``scripts/soak_filter.py``, 2000 steps,
    ``np.add`` on 8 floats 0.52 us), and a failure drops its warm start, so retrying every
    step repeats the full cost while the cause (e.g. tracks overlapping the robot's margin)
    persists. After a failure
    the backup is not tried for ``first_wait`` [s], doubling per consecutive failure up to
    ``max_wait`` [s]; a success ends the back-off. In between, the CBF-QP answers.
    """

    def __init__(self, first_wait: float, max_wait: float) -> None:
        self.first_wait, self.max_wait = float(first_wait), float(max_wait)
        self.reset()

    def reset(self) -> None:
        """Forget past failures (episode start)."""
        self._wait = 0.0
        self._resume_at = -np.inf

    def allows(self, time: float) -> bool:
        """Whether the backup may be tried at ``time`` [s]."""
        return time >= self._resume_at - TIME_SLACK

    def record(self, time: float, success: bool) -> None:
        """Note the outcome of a backup solve tried at ``time`` [s]."""
        if success:
            self.reset()
            return
        self._wait = self.first_wait if self._wait == 0.0 else min(2 * self._wait, self.max_wait)
        self._resume_at = time + self._wait


def solve_backup(
    backup: Any,
    problem: BackupProblem,
    tracks: PerceptionResult,
    h: np.ndarray,
    predict: Callable[[int, float], np.ndarray],
    config: FilterConfig,
    robot: RobotSpec,
    caps: set[str],
) -> tuple[np.ndarray, bool, float]:
    """Backup MPC on the nearest tracks' predicted ellipses: ``(u, success, time [s])``.

    The tracks with the smallest barrier values ``h`` fill the ``mpc_max_obstacles`` slots
    (``caps`` gains the names of the limits that acted). Never raises: an exception is a
    failed solve; a successful ``u`` is clipped and projected into the input set.
    """
    start = _time.perf_counter()
    try:
        obstacles, capped = backup_obstacles(tracks, h, predict, config.mpc.horizon,
                                             config.mpc.dt, config.mpc_max_obstacles)  # fmt: skip
        if capped:
            caps.add(CAP_BACKUP_OBSTACLES)
        pose, goal, u_reference, u_previous, clearance = problem
        solution = backup.solve(pose, goal, u_reference, obstacles, clearance, u_previous)
        if getattr(solution, "capped", False):
            caps.add(CAP_BACKUP_ITERATIONS)
        u = np.asarray(solution.u, dtype=np.float64)
        ok = bool(solution.success) and u.shape == (2,) and bool(np.all(np.isfinite(u)))
    except Exception:
        logger.exception("backup MPC raised inside the control loop")
        u, ok = np.zeros(2), False
    if ok:
        u = project_to_input_set(np.clip(u, robot.u_low, robot.u_high), *robot.input_set)
    return u, ok, _time.perf_counter() - start
