"""Buffer zones (Type-II zeroing CBFs), the blending weight, and stuck detection.

Each obstacle's barrier ``h`` is shifted by the buffer margin ``c_k``: ``h_hat = h - c_k``.
The safe set is ``h_hat >= 0``; the buffer is ``h_hat in [-c_k, d_k]`` (``h in [0, c_k + d_k]``).
Only obstacles whose buffer holds the robot get a CBF constraint (Algorithm 2 of the paper).

Beyond the paper: when ``h_hat < -c_k`` (``h < 0``, the robot is already closer than the
clearance, e.g. after a sudden detection or a fast obstacle) the paper is silent. We keep
that obstacle ACTIVE with ``rho = 0``: its constraint ``dh_hat/dt >= -gamma h_hat > 0`` then
drives the robot back out, and the nominal input gets no say while it is unsafe.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

BLEND_PROFILES = ("linear", "smoothstep")
TIME_SLACK = 1e-6
"""Round-off allowance [s] of a time span compared with a threshold (skip, hold, minimum).

Spans of exactly a threshold are common (stamps every 0.1 s, a 1 s skip time), and float
stamps make them a few ulp longer or shorter: sums of 0.1 s periods by ~1e-16 s, stamps
near 1.7e9 s (ROS time) by up to ~2.4e-7 s. Without the allowance such a span counted as
shorter in one case and as longer in the other, and the backup engaged a step earlier on
a robot than in simulation. 1e-6 s is far below any control period."""


def blend_weight(h_hat: np.ndarray, width: float, profile: str = "smoothstep") -> np.ndarray:
    """The paper's ``rho(h_hat)``: 0 below 0, ``p(h_hat / d_k)`` on ``[0, d_k]``, 1 above ``d_k``.

    ``p`` is continuous and increasing with ``p(0) = 0`` and ``p(1) = 1``:

    - ``"linear"``: ``p(s) = s``.
    - ``"smoothstep"``: ``p(s) = 3 s^2 - 2 s^3``, continuously differentiable at both ends,
      so ``u*`` has no kink when the robot enters or leaves a zone, and ``p'(0) = 0`` gives the
      safety controller full authority close to ``h_hat = 0``. This is the default.

    Both are Lipschitz with ``p(0) = 0``, so along ``u*`` the blend keeps
    ``dh_hat/dt >= -(gamma + p'(.) v_rel / d_k) h_hat``: still a class-K bound, ``h_hat = 0``
    is not crossed in continuous time.

    Args:
        h_hat: shifted barrier values [m].
        width: buffer width ``d_k`` [m], > 0.
        profile: ``"linear"`` or ``"smoothstep"``.
    """
    s = np.clip(np.asarray(h_hat, dtype=np.float64) / width, 0.0, 1.0)
    if profile == "linear":
        return s
    if profile == "smoothstep":
        return s * s * (3.0 - 2.0 * s)
    raise ValueError(f"blend profile must be one of {BLEND_PROFILES}, got {profile!r}")


class ZoneActivation(NamedTuple):
    """Per-obstacle zone state.

    Attributes:
        h_hat: ``h - c_k`` [m], ``(n,)``.
        active: obstacles whose constraint goes into the QP, ``(n,)`` bool.
        rho: blending weight per obstacle, ``(n,)`` (1 for inactive obstacles).
        rho_bar: the smallest ``rho`` over active obstacles (1 if none is active).
    """

    h_hat: np.ndarray
    active: np.ndarray
    rho: np.ndarray
    rho_bar: float


def activate_zones(
    h: np.ndarray, margin: float, width: float, profile: str = "smoothstep"
) -> ZoneActivation:
    """Shift, activate and weight every obstacle (active iff ``h_hat <= d_k``, see module doc).

    Args:
        h: barrier values [m], ``(n,)``.
        margin: buffer margin ``c_k`` [m], >= 0.
        width: buffer width ``d_k`` [m], > 0.
        profile: blend profile, see :func:`blend_weight`.
    """
    h_hat = np.asarray(h, dtype=np.float64) - margin
    active = h_hat <= width
    rho = blend_weight(h_hat, width, profile)
    rho_bar = float(rho[active].min()) if active.any() else 1.0
    return ZoneActivation(h_hat, active, rho, rho_bar)


class StuckDetector:
    """Algorithm 2's switch to the backup controller, with an explicit rule.

    Logging: at a step where some active zone has ``|h_hat| < tolerance`` (the robot is on a
    zone's boundary) AND the safety controller is overriding the nominal input, the robot
    position is logged with its time. Steps where the nominal input is accepted (for example
    the robot stands still because the policy says so) are not logged, so they never trigger.

    Trigger: the robot is stuck when the current logged position is within ``stuck_distance``
    (``d_bf``) of an entry logged more than ``skip_time`` seconds ago. Entries from the last
    ``skip_time`` seconds are excluded because consecutive positions are always close; what
    counts is a RETURN to a blocked place (the oscillation of the paper's Fig. 4a) or staying
    blocked at one place for longer than ``skip_time`` (a CBF-QP deadlock).

    Hold: once triggered, the backup stays engaged for ``hold_time`` seconds, or until the
    robot has left every zone, or until the caller calls :meth:`release` (the filter does
    when the straight way to the goal is free again), whichever comes first. On release the
    log is cleared, so the old entries cannot re-trigger at once.

    A time that goes backwards (a new episode without :meth:`reset`) clears the state. Spans
    are compared with :data:`TIME_SLACK` of allowance for stamp round-off.

    Args:
        stuck_distance: ``d_bf`` [m], > 0.
        tolerance: ``|h_hat|`` below this counts as on the boundary [m], > 0.
        skip_time: recent entries younger than this are not compared [s], >= 0.
        hold_time: longest backup period per trigger [s], > 0.
        capacity: ring-buffer size of the log (oldest entries are overwritten).
    """

    def __init__(
        self,
        stuck_distance: float,
        tolerance: float,
        skip_time: float,
        hold_time: float,
        capacity: int = 512,
    ) -> None:
        self.stuck_distance = float(stuck_distance)
        self.tolerance = float(tolerance)
        self.skip_time = float(skip_time)
        self.hold_time = float(hold_time)
        self._positions = np.full((capacity, 2), np.nan)
        self._times = np.full(capacity, np.nan)
        self._next = 0
        self._engaged_since: float | None = None
        self._last_time = -np.inf

    @property
    def engaged(self) -> bool:
        """Whether the backup is currently engaged."""
        return self._engaged_since is not None

    @property
    def engaged_since(self) -> float | None:
        """Time [s] of the trigger that engaged the backup (None when released)."""
        return self._engaged_since

    def release(self) -> None:
        """Release the backup now and clear the log (no effect when not engaged)."""
        if self._engaged_since is not None:
            self._engaged_since = None
            self._positions.fill(np.nan)
            self._times.fill(np.nan)

    @property
    def num_logged(self) -> int:
        """Number of valid log entries."""
        return int(np.count_nonzero(np.isfinite(self._times)))

    def reset(self) -> None:
        """Forget the log and release the backup."""
        self._positions.fill(np.nan)
        self._times.fill(np.nan)
        self._next = 0
        self._engaged_since = None
        self._last_time = -np.inf

    def update(
        self,
        position: np.ndarray,
        time: float,
        h_hat_active: np.ndarray,
        overriding: bool,
    ) -> bool:
        """Log, test and hold; returns whether the backup is engaged for this step.

        Args:
            position: robot position [m], ``(2,)``.
            time: current time [s].
            h_hat_active: ``h_hat`` of the active obstacles [m] (empty if none).
            overriding: the safety controller changes the nominal input at this step.
        """
        if time < self._last_time:
            self.reset()
        self._last_time = time
        in_zone = h_hat_active.size > 0
        if self._engaged_since is not None:
            if in_zone and time - self._engaged_since < self.hold_time - TIME_SLACK:
                return True
            self.release()
        on_boundary = in_zone and bool(np.any(np.abs(h_hat_active) < self.tolerance))
        if not (on_boundary and overriding):
            return False
        # NaN entries compare False.
        old = time - self._times >= self.skip_time - TIME_SLACK
        if np.any(old):
            gaps = np.hypot(*(self._positions[old] - position).T)
            if np.any(gaps < self.stuck_distance):
                self._engaged_since = time
                return True
        self._positions[self._next] = position
        self._times[self._next] = time
        self._next = (self._next + 1) % self._times.shape[0]
        return False
