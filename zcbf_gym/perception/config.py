"""Parameters of the local perception (Algorithm 1 of the paper), in one frozen config.

The paper names the thresholds (``N_min``, ``d_p``, ``d_max``, ``d_min``) but prints no
values; the defaults below are this package's choices for a TurtleBot3-class robot with a
360-beam, 10 Hz LiDAR and obstacles moving at pedestrian speeds (0.1-2 m/s). Each default
says why it was chosen; ``scripts/perception_report.py`` measures the consequences.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

from zcbf_gym.common.validation import (
    NON_NEGATIVE,
    POSITIVE,
    check_choice,
    check_fields,
    check_instance,
    check_optional_real,
    check_real,
    check_typed_fields,
)
from zcbf_gym.perception.clustering import CLUSTERING_METHODS
from zcbf_gym.perception.ellipse import ELLIPSE_METHODS
from zcbf_gym.perception.free_space import FreeSpaceConfig

BACKENDS = ("numba", "numpy")
POSE_BEAMS = ("last", "first")
"""Which beam of a scan its pose belongs to (``PerceptionConfig.pose_beam``)."""
"""Implementations of the per-scan hot path: compiled kernels or the numpy reference."""
MAX_COUNT = 2**31 - 1
"""Largest value of an int field: the kernels take them as machine integers."""
MAX_SCANS = 1000
"""Largest ``motion_window`` / ``motion_span`` (100 s at 10 Hz): every track keeps arrays
that long."""

_POSITIVE = (
    "neighbour_distance",
    "ellipse_tolerance",
    "min_semi_axis",
    "association_gate",
    "motion_chi2",
    "motion_shape_tolerance",
    "motion_center_std",
    "shape_jump",
    "scan_period",
    "jerk_noise",
    "center_measurement_std",
    "shape_measurement_std",
    "angle_measurement_std",
    "initial_velocity_std",
    "initial_acceleration_std",
    "registration_std",
    "registration_gate",
)
_NON_NEGATIVE = (
    "association_speed",
    "shape_noise",
    "angle_noise",
    "min_dynamic_speed",
    "thin_axis_ratio",
    "pose_translation_error",
    "pose_heading_error",
    "pose_heading_error_per_metre",
    "pose_jitter",
    "pose_heading_jitter",
)
REAL_BOUNDS: dict[str, Mapping[str, Any]] = {
    **{name: POSITIVE for name in _POSITIVE},
    **{name: NON_NEGATIVE for name in _NON_NEGATIVE},
    "slow_scan_factor": {"low": 1.0, "low_inclusive": False},
}
"""Bounds of the float fields (all finite; a float field not listed: finite)."""
INT_LOWS = {
    "min_points": 1,
    "ellipse_max_iterations": 1,
    "motion_window": 2,
    "motion_span": 1,
    "motion_min_scans": 1,
    "dynamic_confirm_scans": 1,
    "static_confirm_scans": 1,
    "max_tracks": 1,
}
"""Smallest value of the int fields (0 for one not listed); the largest is :data:`MAX_COUNT`,
:data:`MAX_SCANS` for ``motion_window`` and ``motion_span``."""


def _int_bounds(name: str) -> dict[str, int]:
    high = MAX_SCANS if name in ("motion_window", "motion_span") else MAX_COUNT
    return {"low": INT_LOWS.get(name, 0), "high": high}


SCAN_COUNT_SECONDS = {
    "motion_window": (1.0, 2),
    "motion_span": (0.5, 1),
    "motion_min_scans": (0.3, 1),
    "static_confirm_scans": (1.0, 1),
    "max_missed": (0.5, 1),
}
"""Settings counted in scans: ``name: (duration [s] of the default at 10 Hz, fewest
scans)``; :meth:`PerceptionConfig.for_scan_period` turns the durations into counts."""

RECORDED_POSE_ERROR = {
    "pose_translation_error": 0.05,
    "pose_heading_error": 0.05,
    "pose_heading_error_per_metre": 0.01,
    "pose_jitter": 0.01,
    "pose_heading_jitter": 0.005,
}
"""Pose error settings for recorded (SLAM-corrected or /tf) poses. Measured
(``PYTHONPATH=. python scripts/perception_report.py --seeds 0 --recordings``, section "real
recordings", all with :meth:`PerceptionConfig.for_scan_period`): dynamic track-frames of
the static buildings of the CARMEN logs freiburg-079 (first 2000 scans) 16.1 % without
them, 0.85 % with them (22.3 % before either, at the 10 Hz defaults); aces 0.08 % and
0.05 % (2.7 % before). On the stationary bag (the robot stands, only the jitter acts) the
people stay dynamic: 60 tracks dynamic for >= 2 s, 95.0 % of them at 0.3-2 m/s (57 and
96.5 % without), walls 99.6 % static (98.8 %). Twice the motion terms left 0.48 % on
freiburg but missed a 0.3 m/s mover next to a robot at 1 m/s in the simulator scenes
(``tests/perception/test_pose_error.py`` keeps movers at 0.5-1 m/s within 1 s there)."""


@dataclass(frozen=True)
class PerceptionConfig:
    """All parameters of :class:`~zcbf_gym.perception.pipeline.LocalPerception`.

    Every int field is at most :data:`MAX_COUNT`, ``motion_window`` and ``motion_span`` at
    most :data:`MAX_SCANS`: larger values are typos that would crash or exhaust memory
    inside the control loop rather than here.

    Args:
        backend: ``"numba"`` (compiled kernels of :mod:`zcbf_gym.perception.kernels`, the
            default) or ``"numpy"`` (the reference implementation the tests compare the
            kernels with). Both give the same labels, tracks and classes, and ellipses to
            1e-9 m.
        neighbour_distance: DBSCAN neighbour distance ``d_p`` [m]. 0.15 m joins beams that
            are 1 deg apart up to ~8 m away while keeping obstacles > 0.15 m apart separate.
        min_points: DBSCAN ``N_min``, the fewest points that form a cluster (>= 1). 3 rejects
            isolated returns (dust, edge pixels) but keeps a 10 cm object at 3 m.
        clustering_method: ``"fast"`` (beam-order clustering) or ``"sklearn"``
            (``sklearn.cluster.DBSCAN``, the reference).
        max_segment_length: largest path length [m] along consecutive scan points of one
            cluster (> 0); longer clusters are cut into balanced chunks before the ellipses
            are fitted (:mod:`zcbf_gym.perception.segmentation`). ``None`` or ``0`` keeps
            whole clusters, as the paper does. Deviation from the paper, whose scenes have
            no walls in range: DBSCAN joins arena walls through the corners into L- or
            U-shaped clusters whose ellipse covers the open interior (often the robot). 1.0 m
            keeps any obstacle up to ~1 m across whole (its visible outline is shorter
            than that for a TurtleBot-scale scene) and bounds the bulge of a corner chunk
            into the room to ~0.33 m.
        ellipse_method: ``"fast"`` (warm-started minimum bounding ellipse) or
            ``"khachiyan"`` (the textbook Khachiyan iteration, the reference).
        ellipse_warm_start: start each cluster's ellipse iteration from the previous ellipse
            of the nearest track. Off by default: measured slower than a cold start (ellipse
            stage 1.01 vs 0.67 ms per scan with 20 obstacles in view, same run, shared
            machine; ``scripts/benchmark_perception.py``): the old support points do not
            predict the new ones under 1 cm range noise, and finding each cluster's
            nearest track costs time of its own.
        ellipse_tolerance: convergence tolerance of the minimum bounding ellipse (> 0).
        ellipse_max_iterations: rounds cap of the ``"fast"`` ellipse solver per cluster
            (iterations of the reference methods), >= 1. A cluster that runs out keeps its
            last certificate ellipse rescaled to enclose every point (counted in the
            diagnostics' ``n_ellipse_unconverged``). 50: the 13861 clusters of the recorded
            bag need at most 7 rounds at tolerance 1e-3; the cap bounds the worst case.
        max_exact_ellipses: at most this many clusters per scan (>= 0) get the exact
            minimum ellipse: those with the most points (ties: lower label), since few
            points mean a small or far obstacle. The others get the covariance ellipse of
            their points rescaled to enclose them (``n_ellipse_capped`` in the
            diagnostics), which bounds the time of a scan with very many clusters. 64:
            three times the clusters of a cluttered 360-beam scene (20 obstacles in view).
        min_semi_axis: smallest semi-axis [m] of an ellipse (> 0); a cluster of collinear
            points gets this thickness instead of a degenerate ellipse.
        association_gate: ``d_max`` [m], the largest centre distance at which a detection
            may continue a track (> 0). 0.5 m covers 2 m/s at 10 Hz plus the centre jitter of
            a partially seen obstacle; tracks are compared at their predicted centres.
        motion_window: scans (>= 2) over which the registered surface velocity of a track
            is averaged for the static/dynamic test (:mod:`zcbf_gym.perception.motion`).
            10 scans = 1 s at 10 Hz: long enough for 7 mm per scan (0.07 m/s) to stand out
            of the registration noise of a partly seen static obstacle, short enough to
            decide within the 1 s the safety filter allows.
        motion_span: scans (>= 1) between a static track's scan and the reference scan its
            points are registered onto: a motion of 0.07 m/s moves the surface 3.5 cm in
            5 scans, several times the registration error, while one period moves it 7 mm,
            about that error. Dynamic tracks are registered onto the previous scan (the
            Kalman filter's velocity measurement).
        motion_shape_tolerance: largest change [m] (> 0) of either semi-axis between a
            track's reference scan and this one for its registration to count as motion
            evidence: a changed shape means faces appeared or vanished, when point
            correspondences are least reliable (a slowly moving obstacle keeps its shape).
        motion_center_std: standard deviation [m] (> 0) of one ellipse centre in the motion
            test's fallback measurement (a track with too few points to register): the
            centre shift. Measured on ``paper-dynamic``: the centre shifts of a 0.1 m/s box
            over 0.5 s scatter by about 2.5 cm, i.e. ~1.8 cm per centre; the Kalman filter's
            ``center_measurement_std`` is the conservative 4 cm.
        thin_axis_ratio: an ellipse with ``b < thin_axis_ratio * a`` (>= 0) is a nearly
            straight outline (a wall chunk, a box face): the motion test uses only its
            motion along the minor axis (:mod:`zcbf_gym.perception.tracking`). 0.2: below
            the ratio of any arc of a round obstacle seen over +-60 deg.
        motion_min_scans: fewest scans with a velocity in the window before a track is
            judged at all (>= 1, <= ``motion_window``).
        motion_chi2: significance threshold (> 0) of ``v_bar^T J v_bar`` with ``v_bar``
            shrunk by ``min_dynamic_speed`` (chi-square with 2 degrees of freedom under
            "still"; 12 is a tail probability of 2.5e-3, and every leave-one-scan-out window
            must pass too). Measured on the env scenes (seed 0): 16 detects the env-dynamic
            movers in <= 1.1 s with <= 3 wall flips per scene, 12 in <= 1.0 s with <= 4,
            9 in <= 1.0 s with up to 6.
        min_dynamic_speed: ``d_min / T`` of the paper [m/s] (>= 0): the window mean must be
            significantly faster than this, not merely non-zero, so that many scans of a
            static obstacle cannot make a millimetre registration bias significant. 0.03
            m/s: below the slowest obstacle the safety filter must see move (0.05 m/s).
        dynamic_confirm_scans: consecutive scans of "moving" evidence before a static track
            becomes dynamic (>= 1). 1: the evidence is a 1 s window that every
            leave-one-scan-out window must confirm, already robust to single bad scans;
            a second scan only added 0.1 s of latency (measured, env scenes seeds 0-1).
        static_confirm_scans: consecutive scans of "still" evidence before a dynamic
            track becomes static again (>= 1). 10 (1 s): a mover seen by few points (a
            small obstacle at 3 m) gives weak evidence, and dropping its velocity is the
            costlier error (measured: 5 turned 0.3 m/s obstacles static for 0.5 s at a
            time, tripling the velocity RMS error on the synthetic dynamic scenes).
        shape_jump: a change of a semi-axis larger than this [m] between consecutive
            detections of a track is a re-segmentation (the obstacle got occluded, or split
            or merged with a neighbour), not motion: the motion window restarts.
        max_missed: consecutive scans a track may go undetected (occlusion) and still be
            kept and reported (>= 0); it is dropped at the next miss. Dynamic tracks coast on
            the Kalman prediction meanwhile.
        max_tracks: most tracks kept at once (>= 1), so that the work per scan that grows
            with the track count is bounded (association rows, registration, motion
            windows, Kalman filters, the safety filter's constraints); a scan of random
            ranges makes up to a third of its beams clusters (3,500 of 4,000). A scan with
            more detections than this offers only the ``max_tracks`` nearest to the sensor
            to the association (:meth:`TrackTable._candidates
            <zcbf_gym.perception.tracking.TrackTable._candidates>`: no more could hold a
            track, and the far ones matter least to the safety filter), so the assignment
            stays at most ``max_tracks`` square. When new detections would exceed the cap,
            the tracks missed longest go first, then the new detections farthest from the
            sensor start no track (:meth:`TrackTable._admit
            <zcbf_gym.perception.tracking.TrackTable._admit>`). Both are counted in the
            diagnostics ``n_tracks_capped`` and ``n_detections_capped``. 128: almost four times the
            34 clusters of the densest benchmark scene (50 obstacles in view,
            ``scripts/benchmark_perception.py``) and over six times the 19 tracks the
            recorded bag ever holds at once. The association still grows with the
            detections: on scans of random ranges (1-4000 beams) it took a median of
            1.0-1.2 ms and a 95th percentile of 12-16 ms per scan at 128 tracks
            (0.4-0.5 / 10-14 ms at 64; two runs), almost all in ``linear_sum_assignment``
            (``python scripts/benchmark_tracking.py --bag``, shared machine).
        scan_period: nominal time between scans [s] (> 0); the default step of
            :meth:`LocalPerception.predict`. The settings counted in scans
            (``motion_window``, ``motion_span``, ``motion_min_scans``,
            ``static_confirm_scans``, ``max_missed``) are 10 Hz values; for a sensor of
            another rate build the config with :meth:`for_scan_period`, which keeps their
            durations in seconds (:data:`SCAN_COUNT_SECONDS`). ``LocalPerception`` warns
            once when scans arrive more than ``slow_scan_factor`` periods apart.
        slow_scan_factor: time between scans, in ``scan_period``, above which the
            perception warns (once) that the sensor is slower than configured (> 1).
        association_speed: speed [m/s] (>= 0) by which the association gate grows per
            second that a scan comes later than ``scan_period``: ``d_max + speed *
            max(dt - scan_period, 0)``, so that a track that an obstacle at up to this
            speed continues after a late or dropped scan. 2 m/s: the fastest pedestrian
            the 0.5 m gate covers at 10 Hz.
        pose_translation_error: standard deviation of the relative translation error
            between two scans' poses, as a share of the robot's translation between them
            [-] (>= 0). The motion test adds the pose error to each track's evidence
            (:mod:`zcbf_gym.perception.pose_error`). 0 by default: exact poses (the
            simulator), where any pose error term delays slow movers (measured with
            ``tests/perception/test_accuracy_env.py``: 0.05 delayed the 0.09 m/s movers
            of ``paper-dynamic`` from <= 1 s to 2.1 s). For recorded poses use
            :data:`RECORDED_POSE_ERROR`.
        pose_heading_error: standard deviation of the relative heading error per radian
            the robot turned between the scans [-] (>= 0); 0 by default, as above.
        pose_heading_error_per_metre: standard deviation of the relative heading error per
            metre the robot drove between the scans [rad/m] (>= 0); 0 by default.
        pose_jitter: standard deviation [m] (>= 0) of each pose's own translation error,
            independent from scan to scan (scan matching noise, also while standing); 0 by
            default (exact poses).
        pose_heading_jitter: the same for the heading [rad] (>= 0); 0 by default.
        jerk_noise: spectral density of the white jerk driving the constant-acceleration
            model of an obstacle centre [m^2/s^5] (> 0).
        shape_noise: spectral density of the random walk of each semi-axis [m^2/s] (>= 0).
        angle_noise: spectral density of the random walk of the orientation [rad^2/s] (>= 0).
        center_measurement_std: standard deviation of a measured ellipse centre [m] (> 0).
        shape_measurement_std: standard deviation of a measured semi-axis [m] (> 0).
        angle_measurement_std: standard deviation of a measured orientation [rad] (> 0) for
            a clearly elongated ellipse; near-circular ellipses get a larger one (see
            :mod:`zcbf_gym.perception.kalman`).
        velocity_registration: add the mean velocity over the last scan period, measured by
            registering each track's points onto its points in the previous scan
            (:mod:`zcbf_gym.perception.registration`), to the Kalman measurement of dynamic
            tracks. The paper measures the ellipse only; its centre shifts as faces of a
            partly seen obstacle appear and vanish, which the points do not. (The
            static/dynamic test registers every track either way.)
        registration_std: standard deviation [m] (> 0) of one point's residual from the
            previous outline (range noise plus the outline's chord error).
        registration_gate: residuals larger than this [m] (> 0) are outliers in the
            registration (a face that came into view, a neighbour's points).
        initial_velocity_std: velocity standard deviation [m/s] (> 0) when a track turns
            dynamic (its velocity is initialised from its displacement history).
        initial_acceleration_std: acceleration standard deviation [m/s^2] (> 0) at the same
            moment (the acceleration starts at zero).
        deskew: put each beam of a scan with ``time_increment`` > 0 in the world frame
            from the sensor pose at its own instant, with the motion since the last pose
            (:mod:`zcbf_gym.perception.deskew`); no effect on scans whose beams share one
            instant (``time_increment`` 0, e.g. the CARMEN logs). On by default: on a
            robot at 1 m/s a 5 Hz sweep moves 20 cm between its first and last beam.
        pose_beam: which beam the pose and time given to ``update`` belong to:
            ``"last"`` (the newest beam; the env's ``odometry_pose`` and ``sim_time``, the
            default) or ``"first"`` (beam 0: a ROS stamp, with the pose interpolated at
            it, as :func:`~zcbf_gym.perception.readers.read_recording` gives them).
        free_space: the free-space evidence of motion
            (:class:`~zcbf_gym.perception.free_space.FreeSpaceConfig`: returns where an
            earlier scan saw through, and the reverse), ``None`` for the registration
            alone. Its sensor noise terms should be the sensor's.
    """

    backend: str = "numba"
    neighbour_distance: float = 0.15
    min_points: int = 3
    clustering_method: str = "fast"
    max_segment_length: float | None = 1.0
    ellipse_method: str = "fast"
    ellipse_warm_start: bool = False
    ellipse_tolerance: float = 1e-3
    ellipse_max_iterations: int = 50
    max_exact_ellipses: int = 64
    min_semi_axis: float = 0.03
    association_gate: float = 0.5
    motion_window: int = 10
    motion_span: int = 5
    motion_shape_tolerance: float = 0.05
    motion_center_std: float = 0.02
    thin_axis_ratio: float = 0.2
    motion_min_scans: int = 3
    motion_chi2: float = 12.0
    min_dynamic_speed: float = 0.03
    dynamic_confirm_scans: int = 1
    static_confirm_scans: int = 10
    shape_jump: float = 0.15
    max_missed: int = 5
    max_tracks: int = 128
    scan_period: float = 0.1
    slow_scan_factor: float = 3.0
    association_speed: float = 2.0
    jerk_noise: float = 0.05
    shape_noise: float = 0.01
    angle_noise: float = 0.5
    center_measurement_std: float = 0.04
    shape_measurement_std: float = 0.03
    angle_measurement_std: float = 0.1
    velocity_registration: bool = True
    registration_std: float = 0.015
    registration_gate: float = 0.1
    pose_translation_error: float = 0.0
    pose_heading_error: float = 0.0
    pose_heading_error_per_metre: float = 0.0
    pose_jitter: float = 0.0
    pose_heading_jitter: float = 0.0
    initial_velocity_std: float = 0.3
    initial_acceleration_std: float = 0.5
    deskew: bool = True
    pose_beam: str = "last"
    free_space: FreeSpaceConfig | None = field(default_factory=FreeSpaceConfig)

    def __post_init__(self) -> None:
        owner = "PerceptionConfig"
        ints = {item.name: _int_bounds(item.name) for item in fields(self) if item.type == "int"}
        check_typed_fields(self, {**REAL_BOUNDS, **ints})
        if self.motion_min_scans > self.motion_window:
            raise ValueError(
                "PerceptionConfig.motion_min_scans must be <= motion_window "
                f"= {self.motion_window}, got {self.motion_min_scans}"
            )
        check_fields(self, check_optional_real, {"max_segment_length": NON_NEGATIVE})
        check_choice(owner, "backend", self.backend, BACKENDS)
        check_choice(owner, "clustering_method", self.clustering_method, CLUSTERING_METHODS)
        check_choice(owner, "ellipse_method", self.ellipse_method, ELLIPSE_METHODS)
        check_choice(owner, "pose_beam", self.pose_beam, POSE_BEAMS)
        check_instance(owner, "free_space", self.free_space, FreeSpaceConfig, allow_none=True)

    @classmethod
    def for_scan_period(cls, scan_period: float, **overrides: object) -> PerceptionConfig:
        """A config for a sensor scanning every ``scan_period`` [s], with the settings
        counted in scans set to the durations of the 10 Hz defaults
        (:data:`SCAN_COUNT_SECONDS`, rounded, at least the fewest scans given there), so
        that a 4 Hz or 0.5 Hz sensor averages its motion evidence and keeps occluded
        tracks over about the same time as a 10 Hz one. ``overrides`` set any field
        (also the counts).

        Raises:
            TypeError: ``scan_period`` is not a real number.
            ValueError: ``scan_period`` is not finite and > 0.
        """
        scan_period = check_real("", "scan_period", scan_period, low=0.0, low_inclusive=False)
        counts = {
            name: max(lowest, round(seconds / scan_period))
            for name, (seconds, lowest) in SCAN_COUNT_SECONDS.items()
        }
        counts["motion_min_scans"] = min(counts["motion_min_scans"], counts["motion_window"])
        return cls(**{"scan_period": scan_period, **counts, **overrides})
