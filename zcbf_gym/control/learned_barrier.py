"""The online-learned barrier of the NMPC-CBF baseline: samples, replay memory, RFF model.

Keyumarsi et al. (RA-L 2023) synthesize a CBF online from LiDAR data; :class:`LearnedBarrier`
keeps the idea (a barrier LEARNED incrementally from the scans, no geometric obstacle model)
with a simpler, documented learner. :class:`LearnedCBFConfig` holds the parameters of both the
learner and its controller (:mod:`learned_cbf`).

- Samples per scan (world frame): along a subset of beams, points in the free part of the
  beam labelled with their distance to the nearest point hit by this scan (capped at
  ``label_cap``), the hit point labelled 0, and a point ``unsafe_depth`` behind it labelled
  ``-unsafe_depth`` (the occupied side). Beams without a return give free samples only.
- Model: ``f(p) = w . phi(p) + w_0`` with random Fourier features ``phi`` of an RBF kernel
  (:class:`sklearn.kernel_approximation.RBFSampler`) and :class:`sklearn.linear_model.
  SGDRegressor` trained by ``partial_fit`` on mini-batches drawn from a replay memory (a
  ring buffer of past samples), so old scans keep shaping the barrier ("incremental learning
  with a replay memory"). The barrier is ``h(z) = f(z) - clearance`` on the look-ahead point
  ``z``, with the analytic gradient ``df/dp = -sqrt(2/D) (w * sin(p W + c)) W^T``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial import cKDTree
from sklearn.kernel_approximation import RBFSampler
from sklearn.linear_model import SGDRegressor

from zcbf_gym.common.laser_scan import LaserScan
from zcbf_gym.common.validation import (
    NON_NEGATIVE,
    POSITIVE,
    check_choice,
    check_typed_fields,
)
from zcbf_gym.control.config import FilterConfig

CONTROLLERS = ("nmpc", "qp")
INT_LOWS = {
    "n_features": 8,
    "beams_per_scan": 1,
    "free_samples_per_beam": 1,
    "memory_size": 1,
    "batch_size": 1,
    "updates_per_step": 1,
    "seed": 0,
    "horizon": 1,
    "max_iterations": 1,
}
"""Smallest values of LearnedCBFConfig's int fields."""
REAL_BOUNDS: dict[str, Mapping[str, Any]] = {
    "length_scale": POSITIVE,
    "unsafe_depth": POSITIVE,
    "label_cap": POSITIVE,
    "learning_rate": POSITIVE,
    "lookahead": POSITIVE,
    "gamma": POSITIVE,
    "dt": POSITIVE,
    "position_weight": POSITIVE,
    "terminal_weight": NON_NEGATIVE,
    "input_rate_weight": NON_NEGATIVE,
    "safe_distance": NON_NEGATIVE,
    "dcbf_decay": {"low": 0.0, "high": 1.0, "low_inclusive": False},
}
"""Bounds of LearnedCBFConfig's real fields (all finite)."""


@dataclass(frozen=True)
class LearnedCBFConfig:
    """Parameters of :class:`LearnedBarrier` and :class:`LearnedCBFFilter`.

    Args:
        n_features: random Fourier features D (>= 8).
        length_scale: RBF kernel length scale [m] (> 0).
        beams_per_scan: beams sampled from each scan (>= 1).
        free_samples_per_beam: free-space points per sampled beam (>= 1).
        unsafe_depth: depth [m] behind a hit of the occupied sample (> 0).
        label_cap: labels (distances) are capped here [m] (> 0): far from obstacles the
            barrier only needs to say "safe".
        memory_size: replay memory capacity in samples (>= batch_size).
        batch_size: samples per ``partial_fit`` call (>= 1).
        updates_per_step: ``partial_fit`` calls per scan (>= 1).
        learning_rate: SGD constant step ``eta0`` (> 0).
        safe_distance: ``R_safe`` [m] (>= 0), added to the robot radius and look-ahead.
        lookahead: look-ahead distance ``L`` [m] (> 0).
        gamma: class-K gain [1/s] (> 0).
        seed: seed of the features, the sampling and SGD (>= 0).
        controller: ``"nmpc"`` (D-CBF NMPC, QP fallback) or ``"qp"`` (CBF-QP only).
        horizon: NMPC steps N (>= 1).
        dt: NMPC step [s] (> 0); should equal the control period.
        dcbf_decay: discrete D-CBF decay in (0, 1].
        position_weight: NMPC stage cost on ||p_k - goal||^2 [1/m^2] (> 0).
        terminal_weight: NMPC cost on ||p_N - goal||^2 [1/m^2] (>= 0).
        input_rate_weight: NMPC cost on ||(u_k - u_{k-1}) / u_max||^2 (>= 0).
        max_iterations: IPOPT iteration limit (>= 1).
    """

    n_features: int = 400
    length_scale: float = 0.3
    beams_per_scan: int = 90
    free_samples_per_beam: int = 3
    unsafe_depth: float = 0.15
    label_cap: float = 0.8
    memory_size: int = 6000
    batch_size: int = 512
    updates_per_step: int = 2
    learning_rate: float = 0.05
    safe_distance: float = 0.05
    lookahead: float = 0.05
    gamma: float = 2.0
    seed: int = 0
    controller: str = "nmpc"
    horizon: int = 12
    dt: float = 0.1
    dcbf_decay: float = 0.2
    position_weight: float = 1.0
    terminal_weight: float = 5.0
    input_rate_weight: float = 0.05
    max_iterations: int = 60

    def __post_init__(self) -> None:
        ints = {name: {"low": low} for name, low in INT_LOWS.items()}
        check_typed_fields(self, {**ints, **REAL_BOUNDS})
        if self.memory_size < self.batch_size:
            raise ValueError(
                f"LearnedCBFConfig.memory_size ({self.memory_size}) must be >= batch_size "
                f"({self.batch_size})"
            )
        check_choice("LearnedCBFConfig", "controller", self.controller, CONTROLLERS)

    def lookahead_clearance(self, robot_radius: float) -> float:
        """``r + R_safe + L`` [m]: the learned ``f`` at the look-ahead point minus this is
        ``h`` (``h = 0`` on this contour); the zone geometry's one home computes it
        (:meth:`FilterConfig.lookahead_clearance`) from this config's distances."""
        zones = FilterConfig(safe_distance=self.safe_distance, lookahead=self.lookahead)
        return zones.lookahead_clearance(robot_radius)


class LearnedBarrier:
    """``f(p)``: a signed-clearance estimate [m] learned online from scans (module docstring).

    Args:
        config: the learner's parameters.
    """

    def __init__(self, config: LearnedCBFConfig) -> None:
        self.config = config
        self._features = RBFSampler(
            gamma=0.5 / config.length_scale**2,
            n_components=config.n_features,
            random_state=config.seed,
        ).fit(np.zeros((1, 2)))
        self._weights = self._features.random_weights_  # (2, D)
        self._offsets = self._features.random_offset_  # (D,)
        self._scale = math.sqrt(2.0 / config.n_features)
        self._rng = np.random.default_rng(config.seed)
        self.reset()

    def reset(self) -> None:
        """Forget everything learned (start of an episode): ``f = label_cap`` everywhere."""
        cfg = self.config
        self._model = SGDRegressor(
            loss="squared_error",
            penalty="l2",
            alpha=1e-6,
            learning_rate="constant",
            eta0=cfg.learning_rate,
            random_state=cfg.seed,
        )
        self._memory_points = np.zeros((cfg.memory_size, 2))
        self._memory_labels = np.zeros(cfg.memory_size)
        self._memory_count, self._memory_next = 0, 0
        self._coef = np.zeros(cfg.n_features)
        self._intercept = cfg.label_cap  # prior: "free" until the scans say otherwise
        self.samples_seen = 0

    def samples(self, scan: LaserScan, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Labelled world-frame samples ``(points (k, 2), labels (k,))`` from one scan."""
        cfg = self.config
        n_beams = len(scan.ranges)
        beams = self._rng.choice(n_beams, size=min(cfg.beams_per_scan, n_beams), replace=False)
        ranges = scan.ranges[beams]
        hit = np.isfinite(ranges) & (ranges >= scan.range_min) & (ranges <= scan.range_max)
        reach = np.where(hit, ranges, scan.range_max)
        angles = scan.angles[beams] + float(pose[2])
        direction = np.column_stack((np.cos(angles), np.sin(angles)))
        origin = np.asarray(pose[:2], dtype=np.float64)
        fractions = self._rng.uniform(0.0, 1.0, (len(beams), cfg.free_samples_per_beam))
        free = origin + (fractions * reach[:, None])[..., None] * direction[:, None, :]
        free = free.reshape(-1, 2)
        hits_all = scan.to_points(pose)
        if len(hits_all):
            distance, _ = cKDTree(hits_all).query(free)
            free_labels = np.minimum(distance, cfg.label_cap)
        else:
            free_labels = np.full(len(free), cfg.label_cap)
        hit_points = origin + reach[hit, None] * direction[hit]
        behind = hit_points + cfg.unsafe_depth * direction[hit]
        points = np.vstack((free, hit_points, behind))
        labels = np.concatenate(
            (free_labels, np.zeros(len(hit_points)), np.full(len(behind), -cfg.unsafe_depth))
        )
        return points, labels

    def update(self, scan: LaserScan, pose: np.ndarray) -> None:
        """Add this scan's samples to the memory and take ``updates_per_step`` SGD steps."""
        points, labels = self.samples(scan, pose)
        self._remember(points, labels)
        cfg = self.config
        for _ in range(cfg.updates_per_step):
            size = min(cfg.batch_size, self._memory_count)
            index = self._rng.choice(self._memory_count, size=size, replace=False)
            # The prior intercept is subtracted so an untrained model means "free".
            targets = self._memory_labels[index] - cfg.label_cap
            self._model.partial_fit(self._features.transform(self._memory_points[index]), targets)
        self._coef = np.asarray(self._model.coef_, dtype=np.float64)
        self._intercept = cfg.label_cap + float(self._model.intercept_[0])
        self.samples_seen += len(labels)

    def _remember(self, points: np.ndarray, labels: np.ndarray) -> None:
        size = self.config.memory_size
        slots = (self._memory_next + np.arange(len(labels))) % size
        self._memory_points[slots], self._memory_labels[slots] = points[-size:], labels[-size:]
        self._memory_next = int((self._memory_next + len(labels)) % size)
        self._memory_count = min(size, self._memory_count + len(labels))

    def value_and_gradient(self, point: np.ndarray) -> tuple[float, np.ndarray]:
        """``f(p)`` [m] and ``df/dp`` ``(2,)`` at one world point (analytic, no sklearn call)."""
        phase = np.asarray(point, dtype=np.float64) @ self._weights + self._offsets
        value = self._scale * float(self._coef @ np.cos(phase)) + self._intercept
        gradient = -self._scale * (self._weights @ (self._coef * np.sin(phase)))
        return value, gradient

    @property
    def features(self) -> tuple[np.ndarray, np.ndarray, float]:
        """``(W (2, D), offsets (D,), scale)``: ``phi(p) = scale * cos(p W + offsets)``."""
        return self._weights, self._offsets, self._scale

    @property
    def parameters(self) -> tuple[np.ndarray, float]:
        """Current ``(coef (D,), intercept)``: ``f(p) = coef . phi(p) + intercept``."""
        return self._coef, self._intercept

    def predict(self, points: np.ndarray) -> np.ndarray:
        """``f`` at ``(k, 2)`` points through sklearn (for plots and checks)."""
        features = self._features.transform(np.asarray(points, dtype=np.float64).reshape(-1, 2))
        return features @ self._coef + self._intercept
