"""Render overlays of the safety filter: tracked and predicted ellipses, zones, mode."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from zcbf_gym.control.barriers import get_barrier
from zcbf_gym.control.filter import FilterDiagnostics
from zcbf_gym.control.methods import FilterMethod
from zcbf_gym.envs.render_legend import LegendEntry
from zcbf_gym.envs.rendering import EllipseOverlay, OverlayItem, PolylineOverlay, TextOverlay

if TYPE_CHECKING:
    from zcbf_gym.wrappers.safety_filter import SafetyFilterWrapper

STATIC_COLOR = (30, 160, 60)
DYNAMIC_COLOR = (210, 40, 40)
PREDICTION_COLOR = (150, 150, 150)
ZONE_INNER_COLOR = (235, 140, 20)  # h_hat = 0: the QP's boundary
ZONE_OUTER_COLOR = (150, 90, 200)  # h_hat = d_k: where the zone starts
PREDICTION_STEPS = 10
_ZONE_SAMPLES = 48
_ZONE_ANGLES = np.linspace(0.0, 2.0 * np.pi, _ZONE_SAMPLES, endpoint=False)


def filter_overlays(
    wrapper: SafetyFilterWrapper, diagnostics: FilterDiagnostics
) -> list[OverlayItem]:
    """Everything the filter knows at this step, as overlay items in world coordinates.

    Zone outlines are level sets of the configured barrier (``FilterConfig.distance_model``)
    for the look-ahead point: the inner one is ``h_hat = 0`` (``h = c_k``), the outer one
    ``h_hat = d_k``; for a method whose zones do not shape the filter
    (``FilterMethod.filters_in_zones`` False: the ``-all`` methods, ``none``) only ``h = 0``
    is drawn.
    """
    items: list[OverlayItem] = []
    tracks = diagnostics.perception
    if tracks is not None and tracks.num_tracks:
        items += _track_ellipses(tracks.ellipses, tracks.is_dynamic)
        items += _predictions(wrapper, tracks.is_dynamic)
        if _draws_barriers(wrapper):
            items += _zones(wrapper, tracks.ellipses)
    pose = wrapper.env.unwrapped.odometry_pose
    label = f"{diagnostics.mode} | {diagnostics.method} | active {diagnostics.n_active}"
    # The renderer keeps text inside the picture: near the right wall it shifts left.
    items.append(TextOverlay(position=(float(pose[0]), float(pose[1]) + 0.4), text=label))
    items += _legend(
        _draws_barriers(wrapper) and wrapper.safety_filter.filter_method.filters_in_zones
    )
    return items


def _draws_barriers(wrapper: SafetyFilterWrapper) -> bool:
    """Whether the filter's barriers are the configured ellipse barriers (a
    :class:`SafetyFilter` and its :class:`FilterMethod`): a baseline behind the wrapper with
    a barrier of its own (NMPC-CBF's learned one) gets neither barrier outlines nor zones."""
    return isinstance(getattr(wrapper.safety_filter, "filter_method", None), FilterMethod)


def _legend(zone: bool) -> list[LegendEntry]:
    """What the colours above mean; the same entries every step (a steady legend)."""
    entries = [
        LegendEntry("tracked static", STATIC_COLOR, "ring"),
        LegendEntry("tracked moving", DYNAMIC_COLOR, "ring"),
        LegendEntry("predicted", PREDICTION_COLOR, "ring"),
        LegendEntry("zone h_hat = 0" if zone else "h = 0", ZONE_INNER_COLOR, "line"),
    ]
    if zone:
        entries.append(LegendEntry("zone start", ZONE_OUTER_COLOR, "line"))
    return entries


def _track_ellipses(ellipses: np.ndarray, dynamic: np.ndarray) -> list[OverlayItem]:
    return [
        EllipseOverlay(
            center=(float(e[0]), float(e[1])),
            semi_axes=(float(e[2]), float(e[3])),
            angle=float(e[4]),
            color=DYNAMIC_COLOR if moving else STATIC_COLOR,
            width=2,
        )
        for e, moving in zip(ellipses, dynamic, strict=True)
    ]


def _predictions(wrapper: SafetyFilterWrapper, dynamic: np.ndarray) -> list[OverlayItem]:
    if not np.any(dynamic):
        return []
    predicted = wrapper.safety_filter.perception.predict(PREDICTION_STEPS)[dynamic]
    return [
        EllipseOverlay(
            center=(float(e[0]), float(e[1])),
            semi_axes=(float(e[2]), float(e[3])),
            angle=float(e[4]),
            color=PREDICTION_COLOR,
            width=1,
        )
        for e in predicted[:, PREDICTION_STEPS // 2 - 1 :: PREDICTION_STEPS // 2].reshape(-1, 5)
    ]


def _zones(wrapper: SafetyFilterWrapper, ellipses: np.ndarray) -> list[OverlayItem]:
    config = wrapper.safety_filter.config
    clearance = config.lookahead_clearance(wrapper.safety_filter.robot.radius)
    if wrapper.safety_filter.filter_method.filters_in_zones:
        inner, outer = config.zone_edges()
        levels = {ZONE_INNER_COLOR: clearance + inner, ZONE_OUTER_COLOR: clearance + outer}
    else:
        levels = {ZONE_INNER_COLOR: clearance}
    barrier = get_barrier(config.distance_model)
    items: list[OverlayItem] = []
    for color, level in levels.items():
        # h(p, E, clearance) = edge where the barrier with the clearance grown by it is 0.
        for outline in barrier.contour_points(ellipses, level, _ZONE_ANGLES):
            items.append(PolylineOverlay(points=tuple(map(tuple, outline)), color=color, width=1))
    return items
