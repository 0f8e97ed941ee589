"""Local perception (Algorithm 1): scan + pose -> clusters -> ellipses -> tracks."""

from __future__ import annotations

import warnings
from time import perf_counter

import numpy as np

from zcbf_gym.common.laser_scan import LaserScan
from zcbf_gym.common.validation import POSITIVE, as_vector, check_instance, check_int, check_real
from zcbf_gym.perception import clustering, deskew, ellipse, free_space, segmentation
from zcbf_gym.perception.config import PerceptionConfig
from zcbf_gym.perception.free_space_evidence import FreeSpaceEvidence, FreeSpaceMemory
from zcbf_gym.perception.kernels import free_space as free_space_kernels
from zcbf_gym.perception.kernels import scan as scan_kernels
from zcbf_gym.perception.kernels import tracking as tracking_kernels
from zcbf_gym.perception.tracking import TrackTable
from zcbf_gym.perception.types import PerceptionResult


class LocalPerception:
    """Turns each LiDAR scan and robot pose into tracked obstacle ellipses.

    The scan points are put in the world frame with the pose first (each beam from the
    pose at its own instant when the beams are taken one after the other,
    :mod:`zcbf_gym.perception.deskew`), so that static
    obstacles stay put while the robot moves; then DBSCAN clusters, cut into chunks of
    bounded path length (:mod:`zcbf_gym.perception.segmentation`, a deviation from the
    paper for walls), one minimum bounding ellipse per chunk, gated Hungarian association
    with the existing tracks,
    static/dynamic classification, and a Kalman filter per dynamic track
    (see :mod:`zcbf_gym.perception.tracking`).

    Args:
        config: the parameters; ``PerceptionConfig()`` when ``None``.
    """

    def __init__(self, config: PerceptionConfig | None = None) -> None:
        if config is None:
            config = PerceptionConfig()
        check_instance("LocalPerception", "config", config, PerceptionConfig)
        self.config = config
        self._tracks = TrackTable(config)
        self._free_space = (
            None
            if config.free_space is None
            else FreeSpaceMemory(config.free_space, config.backend)
        )
        self._time: float | None = None
        self._pose: np.ndarray | None = None
        self._warned_slow = False

    def reset(self) -> None:
        """Forget all tracks (start of an episode); ids restart at 0."""
        self._tracks.reset()
        if self._free_space is not None:
            self._free_space.reset()
        self._time = None
        self._pose = None

    def update(self, scan: LaserScan, pose: np.ndarray, time: float) -> PerceptionResult:
        """Process one scan.

        Readings that are NaN, +-inf or outside ``[range_min, range_max]`` are dropped (as
        ROS specifies) and counted in the diagnostics. An empty or all-invalid scan is
        valid: every track misses a detection.

        Args:
            scan: the LiDAR sweep, in the sensor frame.
            pose: sensor pose ``(x [m], y [m], theta [rad])`` in the world frame, shape (3,),
                at ``time``: the instant of the newest beam (``config.pose_beam="last"``,
                the env's) or of beam 0 (``"first"``, a ROS stamp); a scan with
                ``time_increment`` > 0 is deskewed with the motion since the last pose
                (:mod:`zcbf_gym.perception.deskew`).
            time: acquisition time [s]; must be finite and not earlier than the last one.

        Raises:
            TypeError: ``scan`` is not a LaserScan, ``pose`` holds non-reals (strings,
                booleans, complex numbers) or ``time`` is not a real number.
            ValueError: ``pose`` of a shape other than (3,), a non-finite ``pose`` or
                ``time``, or ``time`` going backwards.
        """
        start = perf_counter()
        pose = self._validate(scan, pose, time)
        c = self.config
        rates = self._sweep_rates(scan, pose, time)
        if c.backend == "numba" and rates is None:
            points, bearings, n_nan, n_inf = scan_kernels.world_points(
                scan.ranges,
                scan.angle_min,
                scan.angle_increment,
                scan.range_min,
                scan.range_max,
                pose,
            )
        elif c.backend == "numba":
            points, bearings, n_nan, n_inf = scan_kernels.world_points_deskewed(
                scan.ranges,
                scan.angle_min,
                scan.angle_increment,
                scan.range_min,
                scan.range_max,
                pose,
                rates,
                deskew.first_beam_offset(scan, c.pose_beam),
                scan.time_increment,
            )
        else:
            ranges = scan.ranges
            n_nan = int(np.count_nonzero(np.isnan(ranges)))
            n_inf = int(np.count_nonzero(np.isinf(ranges)))
            if rates is None:
                points = scan.to_points(pose)
            else:
                offset = deskew.first_beam_offset(scan, c.pose_beam)
                points, bearings = deskew.deskewed_points(scan, pose, rates, offset)
        n_dropped = scan.num_beams - points.shape[0]
        t_points = perf_counter()

        labels = clustering.cluster_points(
            points, c.neighbour_distance, c.min_points, c.clustering_method, c.backend
        )
        n_dbscan_clusters = int(labels.max()) + 1 if labels.size else 0
        t_cluster = perf_counter()
        n_clusters = n_dbscan_clusters
        dbscan_labels = labels
        if c.max_segment_length and n_clusters:
            if c.backend == "numpy" and rates is None:
                bearings = segmentation.beam_bearings(scan.angles[scan.valid_mask()], pose[2])
            labels, n_clusters = segmentation.split_clusters(
                points, labels, bearings, c.max_segment_length, c.neighbour_distance, c.backend
            )
        t_segment = perf_counter()

        ellipses, ellipse_status = ellipse.fit_ellipses(
            points,
            labels,
            n_clusters,
            tolerance=c.ellipse_tolerance,
            min_semi_axis=c.min_semi_axis,
            warm_start=self._warm_start(points, labels, n_clusters),
            method=c.ellipse_method,
            max_iterations=c.ellipse_max_iterations,
            max_exact=c.max_exact_ellipses,
            backend=c.backend,
        )
        t_ellipse = perf_counter()

        clusters = (points, labels, n_clusters, dbscan_labels)
        counts = self._observe_free_space(scan, pose, rates, time, clusters)
        detection_ids = self._tracks.step(ellipses, float(time), points, labels, pose, counts)
        if self._free_space is not None:
            self._free_space.remember(detection_ids)
        self._time = float(time)
        self._pose = pose
        result = self._result(points, labels, detection_ids)
        end = perf_counter()
        result.diagnostics.update(
            n_beams=scan.num_beams,
            n_dropped=n_dropped,
            n_nan=n_nan,
            n_inf=n_inf,
            n_out_of_range=n_dropped - n_nan - n_inf,
            n_points=points.shape[0],
            n_dbscan_clusters=n_dbscan_clusters,
            n_clusters=n_clusters,
            **ellipse.fallback_counts(ellipse_status),
            n_tracks=result.num_tracks,
            n_dynamic=int(result.is_dynamic.sum()),
            n_to_dynamic=self._tracks.n_to_dynamic,
            n_to_static=self._tracks.n_to_static,
            n_tracks_capped=self._tracks.n_tracks_capped,
            n_detections_capped=self._tracks.n_detections_capped,
            time_points=t_points - start,
            time_clustering=t_cluster - t_points,
            time_segmentation=t_segment - t_cluster,
            time_ellipses=t_ellipse - t_segment,
            time_tracking=end - t_ellipse,
            time_registration=self._tracks.time_registration,
            time_association=self._tracks.time_association,
            time_total=end - start,
        )
        return result

    def _observe_free_space(
        self,
        scan: LaserScan,
        pose: np.ndarray,
        rates: np.ndarray | None,
        time: float,
        clusters: tuple[np.ndarray, np.ndarray, int, np.ndarray],
    ) -> FreeSpaceEvidence | None:
        """This scan's free-space evidence (:mod:`.free_space`), ``None`` when off.

        Every beam is a ray from the sensor's pose at its own instant (with ``rates``,
        the sweep's motion of :mod:`.deskew`: a 2 rad/s turn moves the last beam of a
        0.2 s sweep by 0.4 rad).
        """
        if self._free_space is None:
            return None
        motion = np.zeros(0)
        if rates is not None:
            offset = deskew.first_beam_offset(scan, self.config.pose_beam)
            motion = np.array([*rates, offset, scan.time_increment])
        sweep_rays = (
            free_space_kernels.sweep_rays
            if self.config.backend == "numba"
            else free_space.sweep_rays
        )
        sweep = sweep_rays(
            scan.ranges,
            scan.range_min,
            scan.range_max,
            scan.angle_min,
            scan.angle_increment,
            pose,
            motion,
        )
        return self._free_space.observe(clusters, sweep, scan.angle_increment, float(time))

    def _sweep_rates(self, scan: LaserScan, pose: np.ndarray, time: float) -> np.ndarray | None:
        """The sensor's rates over the sweep for deskewing (:mod:`.deskew`), ``None`` when
        there is nothing to deskew: ``deskew`` off, beams taken at one instant
        (``time_increment`` 0), or no previous pose."""
        if not (self.config.deskew and scan.time_increment > 0.0) or self._time is None:
            return None
        return deskew.sensor_rates(pose, self._pose, float(time) - self._time)

    def predict(self, steps: int, dt: float | None = None) -> np.ndarray:
        """Ellipses ``(n_tracks, steps, 5)`` ``[x, y, a, b, theta]`` for k = 1..steps ahead.

        Rows follow the last result. Dynamic tracks are extrapolated with their Kalman
        model from the last update; static tracks stay constant. The filters are not
        changed.

        Args:
            steps: horizon length (>= 0).
            dt: step length [s] (> 0); ``config.scan_period`` when ``None``.
        """
        steps = check_int("", "steps", steps, low=0)
        dt = self.config.scan_period if dt is None else check_real("", "dt", dt, **POSITIVE)
        return self._tracks.predict(steps, dt)

    def _validate(self, scan: LaserScan, pose: np.ndarray, time: float) -> np.ndarray:
        check_instance("", "scan", scan, LaserScan)
        pose = as_vector(pose, 3, "pose")
        time = check_real("", "time", time)
        if self._time is not None and time < self._time:
            raise ValueError(f"time must not go backwards: {time} < last time {self._time}")
        self._warn_if_slow(time)
        return pose

    def _warn_if_slow(self, time: float) -> None:
        """Warn once per instance when scans come far slower than ``scan_period``: the
        settings counted in scans then span far longer than meant
        (:meth:`PerceptionConfig.for_scan_period` fixes that)."""
        c = self.config
        if self._warned_slow or self._time is None:
            return
        dt = time - self._time
        if dt > c.slow_scan_factor * c.scan_period:
            self._warned_slow = True
            warnings.warn(
                f"scans arrive {dt:.3g} s apart, more than {c.slow_scan_factor:g} x "
                f"scan_period = {c.scan_period:g} s: the motion window and occlusion "
                "survival (counted in scans) last longer than configured; build the config "
                "with PerceptionConfig.for_scan_period",
                RuntimeWarning,
                stacklevel=3,
            )

    def _warm_start(
        self, points: np.ndarray, labels: np.ndarray, n_clusters: int
    ) -> np.ndarray | None:
        """Previous ellipse of the track nearest to each cluster's centroid (NaN if none)."""
        if not self.config.ellipse_warm_start:
            return None
        tracks = self._tracks.ellipses
        if self.config.backend == "numba":
            return tracking_kernels.nearest_tracks(
                points, labels, n_clusters, tracks, self.config.association_gate
            )
        warm = np.full((n_clusters, 5), np.nan)
        if n_clusters == 0 or tracks.shape[0] == 0:
            return warm
        clustered = labels >= 0
        counts = np.bincount(labels[clustered], minlength=n_clusters)
        centroids = (
            np.column_stack(
                [np.bincount(labels[clustered], points[clustered, i], n_clusters) for i in (0, 1)]
            )
            / np.maximum(counts, 1)[:, None]
        )
        distance = np.hypot(
            centroids[:, None, 0] - tracks[None, :, 0], centroids[:, None, 1] - tracks[None, :, 1]
        )
        nearest = np.argmin(distance, axis=1)
        close = distance[np.arange(n_clusters), nearest] <= self.config.association_gate
        warm[close] = tracks[nearest[close]]
        return warm

    def _result(
        self, points: np.ndarray, labels: np.ndarray, detection_ids: np.ndarray
    ) -> PerceptionResult:
        tracks = self._tracks
        if self.config.backend == "numba":
            # One kernel call for the four arrays the reference builds with np.where.
            ellipses, velocities, accelerations, covariances = tracking_kernels.result_arrays(
                tracks.ellipses, tracks.is_dynamic, tracks.filters.x, tracks.filters.P
            )
        else:
            ellipses = tracks.ellipses.copy()
            velocities, accelerations = tracks.velocities(), tracks.accelerations()
            covariances = tracks.covariances()
        return PerceptionResult(
            ids=tracks.ids.copy(),
            centers=ellipses[:, :2],
            semi_axes=ellipses[:, 2:4],
            angles=ellipses[:, 4],
            is_dynamic=tracks.is_dynamic.copy(),
            velocities=velocities,
            accelerations=accelerations,
            covariances=covariances,
            ages=tracks.ages.copy(),
            missed=tracks.missed.copy(),
            points=points,
            labels=labels,
            time=self._time,
            cluster_track_ids=detection_ids,
        )
