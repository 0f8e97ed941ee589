"""Planar rigid transforms and a small time-indexed transform tree (a 2-D ``tf`` buffer).

A recorded robot gives the laser's pose as a chain of transforms (``odom -> base_link ->
laser`` on /tf and /tf_static, or an odometry topic plus a fixed mount). The perception
needs the laser pose in the world frame at each scan's stamp, so the buffer interpolates
every time-varying edge of the chain at that stamp (linear in x and y, along the shorter
arc in yaw, as tf2 does) and composes the chain. Poses are ``(x [m], y [m], yaw [rad])``;
a 3-D transform is projected onto the plane (its yaw about z; a planar robot's roll and
pitch are ~0).
"""

from __future__ import annotations

import math
from collections import defaultdict
from itertools import pairwise

import numpy as np

from zcbf_gym.common.validation import check_real


def compose(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """``first * second``: the pose ``second`` (given in ``first``'s frame) in the parent."""
    x, y, yaw = first
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array(
        [x + c * second[0] - s * second[1], y + s * second[0] + c * second[1], yaw + second[2]]
    )


def invert(pose: np.ndarray) -> np.ndarray:
    """The inverse transform of ``pose``."""
    x, y, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([-c * x - s * y, s * x - c * y, -yaw])


def quaternion_yaw(x: float, y: float, z: float, w: float) -> float:
    """Rotation about z [rad] of a unit quaternion (ZYX convention)."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def wrap_angle(angle: float) -> float:
    """``angle`` [rad] wrapped to ``[-pi, pi)``."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


class TransformBuffer:
    """Time series of parent -> child transforms, looked up along the tree at any stamp.

    Args:
        max_gap: longest time [s] between two samples of an edge that may be interpolated
            (> 0); a stamp in a longer gap, or outside an edge's samples, has no transform
            (tf2 would refuse to extrapolate too).
    """

    def __init__(self, max_gap: float = 1.0) -> None:
        self.max_gap = check_real(
            "TransformBuffer", "max_gap", max_gap, low=0.0, low_inclusive=False
        )
        self._samples: dict[tuple[str, str], list[tuple[float, float, float, float]]] = defaultdict(
            list
        )
        self._static: dict[tuple[str, str], np.ndarray] = {}
        self._parent: dict[str, str] = {}
        self._series: dict[tuple[str, str], tuple[np.ndarray, np.ndarray]] = {}

    def add(self, parent: str, child: str, stamp: float, pose: np.ndarray, static: bool) -> None:
        """Record ``child``'s pose in ``parent`` at ``stamp`` [s] (any stamp if ``static``)."""
        parent, child = parent.lstrip("/"), child.lstrip("/")
        known = self._parent.get(child)
        if known is not None and known != parent:
            raise ValueError(f"frame {child!r} has two parents: {known!r} and {parent!r}")
        self._parent[child] = parent
        if static:
            self._static[(parent, child)] = np.asarray(pose, dtype=np.float64)
        else:
            self._samples[(parent, child)].append((stamp, *map(float, pose)))
            self._series.pop((parent, child), None)

    @property
    def frames(self) -> set[str]:
        """Every frame named so far."""
        return set(self._parent) | set(self._parent.values())

    def lookup(self, target: str, source: str, stamp: float) -> np.ndarray | None:
        """Pose of frame ``source`` in frame ``target`` at ``stamp``, ``None`` if unknown."""
        target, source = target.lstrip("/"), source.lstrip("/")
        up_source = self._chain(source)
        up_target = self._chain(target)
        common = next((frame for frame in up_source if frame in up_target), None)
        if common is None:
            return None
        source_in_common = self._along(up_source, common, stamp)
        target_in_common = self._along(up_target, common, stamp)
        if source_in_common is None or target_in_common is None:
            return None
        pose = compose(invert(target_in_common), source_in_common)
        pose[2] = wrap_angle(pose[2])
        return pose

    def _chain(self, frame: str) -> list[str]:
        chain = [frame]
        while chain[-1] in self._parent and len(chain) <= len(self._parent):
            chain.append(self._parent[chain[-1]])
        return chain

    def _along(self, chain: list[str], ancestor: str, stamp: float) -> np.ndarray | None:
        """Pose of ``chain[0]`` in ``ancestor`` (a frame on its chain)."""
        pose = np.zeros(3)
        for child, parent in pairwise(chain):
            if child == ancestor:
                break
            edge = self._edge(parent, child, stamp)
            if edge is None:
                return None
            pose = compose(edge, pose)
        return pose

    def _edge(self, parent: str, child: str, stamp: float) -> np.ndarray | None:
        key = (parent, child)
        if key in self._static:
            return self._static[key]
        times, poses = self._sorted(key)
        i = int(np.searchsorted(times, stamp))
        if i < times.shape[0] and times[i] == stamp:
            return poses[i].copy()
        if i == 0 or i == times.shape[0] or times[i] - times[i - 1] > self.max_gap:
            return None
        weight = (stamp - times[i - 1]) / (times[i] - times[i - 1])
        before, after = poses[i - 1], poses[i]
        yaw = before[2] + weight * wrap_angle(after[2] - before[2])
        return np.array([*(before[:2] + weight * (after[:2] - before[:2])), yaw])

    def _sorted(self, key: tuple[str, str]) -> tuple[np.ndarray, np.ndarray]:
        if key not in self._series:
            samples = np.array(sorted(self._samples[key]), dtype=np.float64).reshape(-1, 4)
            self._series[key] = (samples[:, 0], samples[:, 1:])
        return self._series[key]
