"""Static/dynamic evidence of tracks from their registered velocities (step 4, made robust).

The paper calls an ellipse static when its centre moved less than ``d_min`` since the last
frame. The centre of a minimum bounding ellipse jitters by about a centimetre per scan and
drifts while the robot drives round a partly seen obstacle (faces appear and vanish), so
neither a single-frame centre test nor a windowed one separates an obstacle creeping at
0.07 m/s (7 mm per scan) from a static one. The points do not drift: every scan each
track is registered onto an earlier scan (:mod:`zcbf_gym.perception.reference_scans`,
up to ``motion_span`` scans back, so that a slow motion moves the surface several times
the registration error), which measures the velocity ``v_k`` of its surface with an
information matrix ``J_k`` (none along a flat face sliding along itself). Over the last
``motion_window`` scans the information-weighted mean

    v_bar = (sum J_k)^-1 sum J_k v_k,   chi2 = v_s^T (sum J_k) v_s,

with ``v_s`` = ``v_bar`` shrunk towards zero by ``min_dynamic_speed``, tests "the surface
moves faster than the floor" against "it is still": a scan gives "moving" evidence when
``chi2 > motion_chi2`` for the whole window and for every window without one of its
scans (a single bad registration cannot move a static track), "still" evidence otherwise,
and none before ``motion_min_scans`` measured scans. The floor keeps a large number of
scans of a static obstacle from making a millimetre bias significant. The jitter of a
static obstacle averages out in the window while a steady slow motion accumulates.
Consecutive measurements share reference scans whose noise enters them with opposite
signs, so the window's true standard error is smaller than ``(sum J_k)^-1`` says: the
test is conservative.

Hysteresis: ``dynamic_confirm_scans`` consecutive "moving" verdicts turn a track dynamic,
``static_confirm_scans`` "still" verdicts turn it back; a re-segmentation (shape jump)
clears the track's window. Known blind spot: a flat face sliding along itself carries no
information along the face, so it reads as static (measured on ``paper-dynamic``: a
0.3 m box crossing at 0.1 m/s, face-on to the robot, turns dynamic only once it shows
a second face).
"""

from __future__ import annotations

import numpy as np

from zcbf_gym.perception.config import PerceptionConfig
from zcbf_gym.perception.kernels import tracking as kernels

# Prior information [s^2/m^2] on the window's velocity in every direction (a prior std of
# 0.45 m/s): where the window has next to no information (a wall chunk: many rank-one
# measurements whose normals differ by a degree) the mean stays near zero instead of
# taking an arbitrary along-wall value that the tiny information then makes
# "significant" (measured: a wall chunk on paper-static-10 flipped with 1e-2; 25 delayed
# an obstacle entering the range at 0.3 m/s to 1.5 s).
_RIDGE = 5.0
# Flat indices of J's (xx, xy, yy) in a row-major 2x2 matrix.
_UPPER = np.array([0, 1, 3])


class MotionEvidence:
    """Windowed registered-velocity evidence and the votes of every track (parallel rows).

    Row order follows the :class:`~zcbf_gym.perception.tracking.TrackTable`; it calls
    :meth:`keep` and :meth:`append` whenever its rows change.

    Args:
        config: the perception parameters (``motion_*``, ``min_dynamic_speed``, the
            confirmation counts).
    """

    def __init__(self, config: PerceptionConfig) -> None:
        self.config = config
        self._chi2 = config.motion_chi2
        self._speed = config.min_dynamic_speed
        self._compiled = config.backend == "numba"
        self._parameters = np.array([_RIDGE, config.min_dynamic_speed, config.motion_chi2])
        self._counts = np.array(
            [config.motion_min_scans, config.dynamic_confirm_scans, config.static_confirm_scans]
        )
        self.reset()

    def reset(self) -> None:
        """No tracks."""
        window = self.config.motion_window
        self._slot = 0
        # Per track and window slot: J (xx, xy, yy) and J v (x, y) in one array (one
        # index per update instead of two), and whether it is measured.
        self._evidence = np.zeros((0, window, 5))
        self._measured = np.zeros((0, window), dtype=bool)
        self.moving_votes = np.zeros(0, dtype=np.int64)
        self.still_votes = np.zeros(0, dtype=np.int64)

    def advance(self) -> None:
        """Start a new scan: the oldest window slot is cleared for every track."""
        self._slot = (self._slot + 1) % self.config.motion_window
        self._evidence[:, self._slot] = 0.0
        self._measured[:, self._slot] = False

    def scan(
        self,
        rows: np.ndarray,
        jumped: np.ndarray,
        measured: np.ndarray,
        velocity: np.ndarray,
        information: np.ndarray,
        dynamic: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One scan of the matched ``rows``: :meth:`advance`, :meth:`clear` the ``jumped``
        ones, :meth:`record` the ``measured`` velocities ``(r, 2)`` [m/s] with information
        ``(r, 2, 2)``, :meth:`vote`, and apply the confirmation counts to the rows'
        ``dynamic (r,)`` classes.

        Returns ``(turned_dynamic (r,), turned_static (r,), v_bar (r, 2))``. With
        ``backend="numba"`` all of it is one kernel call
        (:func:`~zcbf_gym.perception.kernels.tracking.motion_scan`).
        """
        if self._compiled:
            self._slot = (self._slot + 1) % self.config.motion_window
            return kernels.motion_scan(
                self._evidence,
                self._measured,
                self.moving_votes,
                self.still_votes,
                self._slot,
                rows,
                jumped,
                measured,
                velocity,
                information,
                dynamic,
                self._parameters,
                self._counts,
            )
        c = self.config
        self.advance()
        if jumped.any():
            self.clear(rows[jumped])
        self.record(rows[measured], velocity[measured], information[measured])
        moving_votes, still_votes, mean_velocity = self.vote(rows)
        turned_dynamic = ~dynamic & (moving_votes >= c.dynamic_confirm_scans)
        turned_static = dynamic & (still_votes >= c.static_confirm_scans)
        return turned_dynamic, turned_static, mean_velocity

    def record(self, rows: np.ndarray, velocity: np.ndarray, information: np.ndarray) -> None:
        """This scan's velocities ``(r, 2)`` [m/s] with (symmetric) information
        ``(r, 2, 2)`` [s^2/m^2]."""
        entry = np.empty((rows.shape[0], 5))
        entry[:, 0:3] = information.reshape(-1, 4)[:, _UPPER]
        # J v, both rows at once (J is symmetric: J[1, 0] == J[0, 1]).
        entry[:, 3:5] = (
            information[:, :, 0] * velocity[:, 0:1] + information[:, :, 1] * velocity[:, 1:2]
        )
        self._evidence[rows, self._slot] = entry
        self._measured[rows, self._slot] = True

    def clear(self, rows: np.ndarray) -> None:
        """Forget the window of ``rows`` (re-segmentation: its motion is not the obstacle's)."""
        self._evidence[rows] = 0.0
        self._measured[rows] = False

    def mean_velocity(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(v_bar (r, 2) [m/s], chi2 (r,), measured scans (r,))`` over the window."""
        velocity, chi2 = _weighted_mean(self._evidence[rows].sum(axis=1))
        return velocity, chi2, self._measured[rows].sum(axis=1)

    def vote(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Update the votes of ``rows``; return ``(moving_votes, still_votes, v_bar)``.

        "Moving" must hold for the whole window and for the window without any one of
        its scans: a single bad registration (wrong correspondences after an occlusion
        or a re-segmentation the shape test missed) cannot make a static track move.
        Any other judged window is "still". (Measured: asking "still" for evidence of rest
        -- speed plus two standard errors below twice the floor -- kept wall chunks that
        flipped dynamic for seconds, since along a wall there is no information.)
        """
        evidence = self._evidence[rows]
        # The whole window (index 0) and the leave-one-out windows (1..W) in one array,
        # one closed-form pass.
        windows = np.empty((evidence.shape[0], evidence.shape[1] + 1, 5))
        total = np.sum(evidence, axis=1, out=windows[:, 0])
        np.subtract(total[:, None], evidence, out=windows[:, 1:])
        velocity, chi2 = _weighted_mean(windows)
        decided = self._measured[rows].sum(axis=1) >= self.config.motion_min_scans
        moving = self._is_moving(velocity, chi2).all(axis=1) & decided
        moving_votes, still_votes = self.moving_votes[rows], self.still_votes[rows]
        # Undecided windows hold the votes.
        moving_votes = np.where(moving, moving_votes + 1, np.where(decided, 0, moving_votes))
        still_votes = np.where(
            decided & ~moving, still_votes + 1, np.where(decided, 0, still_votes)
        )
        self.moving_votes[rows] = moving_votes
        self.still_votes[rows] = still_votes
        return moving_votes, still_votes, velocity[:, 0]

    def _is_moving(self, velocity: np.ndarray, chi2: np.ndarray) -> np.ndarray:
        # chi2 of v_bar shrunk towards zero by the speed floor: the motion must be
        # significantly faster than min_dynamic_speed, not merely non-zero.
        speed = np.sqrt(velocity[..., 0] ** 2 + velocity[..., 1] ** 2)
        shrink = np.maximum(1.0 - self._speed / np.maximum(speed, 1e-12), 0.0)
        return chi2 * shrink * shrink > self._chi2

    def keep(self, keep: np.ndarray) -> None:
        """Keep only the rows ``keep`` (bool mask)."""
        for name in self._ARRAYS:
            setattr(self, name, getattr(self, name)[keep])

    def append(self, k: int) -> None:
        """Append ``k`` rows without evidence."""
        window = self.config.motion_window
        new = {
            "_evidence": np.zeros((k, window, 5)),
            "_measured": np.zeros((k, window), dtype=bool),
            "moving_votes": np.zeros(k, dtype=np.int64),
            "still_votes": np.zeros(k, dtype=np.int64),
        }
        for name in self._ARRAYS:
            setattr(self, name, np.concatenate((getattr(self, name), new[name])))

    _ARRAYS = ("_evidence", "_measured", "moving_votes", "still_votes")


def _weighted_mean(evidence: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``v = J^-1 g`` and ``chi2 = g^T J^-1 g`` from ``(..., 5)``: ``J`` as (xx, xy, yy),
    then ``g`` (x, y); in closed form."""
    xx, xy, yy = evidence[..., 0] + _RIDGE, evidence[..., 1], evidence[..., 2] + _RIDGE
    gx, gy = evidence[..., 3], evidence[..., 4]
    determinant = np.maximum(xx * yy - xy * xy, 1e-300)
    vx = (yy * gx - xy * gy) / determinant
    vy = (xx * gy - xy * gx) / determinant
    return np.stack((vx, vy), axis=-1), vx * gx + vy * gy
