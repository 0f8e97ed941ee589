"""Properties 3-5 of the local perception on fuzzed scan sequences.

(3) every point of a cluster lies inside its track's ellipse (a detection the track cap
refused has id -1); (4) never more tracks than ``max_tracks``; (5) a fresh perception fed
the same sequence gives bit-identical results, and the numba and numpy backends agree
(labels, ids, classes exactly; ellipses within 1e-9).
"""

from __future__ import annotations

import numpy as np
from fuzz.profiles import fuzz_settings
from fuzz.strategies import scan_sequences
from hypothesis import given
from hypothesis import strategies as st

from zcbf_gym.perception.config import PerceptionConfig
from zcbf_gym.perception.ellipse import ellipse_values
from zcbf_gym.perception.pipeline import LocalPerception

CONFIGS = st.builds(
    PerceptionConfig,
    max_tracks=st.sampled_from((1, 3, 128)),
    min_points=st.sampled_from((1, 3)),
    max_segment_length=st.sampled_from((None, 1.0, 0.05)),
    max_exact_ellipses=st.sampled_from((0, 2, 64)),
    ellipse_max_iterations=st.sampled_from((1, 50)),
    velocity_registration=st.booleans(),
)


def run(config: PerceptionConfig, steps) -> list:
    perception = LocalPerception(config)
    return [perception.update(step.scan, step.pose, step.time) for step in steps]


def enclosure_slack(result) -> float:
    """Largest ``ellipse value - 1`` over the clustered points (<= 0: all enclosed)."""
    labels, ids = result.labels, result.cluster_track_ids
    clustered = labels >= 0
    assert ids.shape == (int(labels.max(initial=-1)) + 1,)
    kept = clustered.copy()
    kept[clustered] = ids[labels[clustered]] >= 0
    if not kept.any():
        return -1.0
    row_of = {int(track_id): row for row, track_id in enumerate(result.ids)}
    rows = np.array([row_of[int(track_id)] for track_id in ids[labels[kept]]])
    values = ellipse_values(result.ellipses[rows], result.points[kept][:, None, :])
    return float(values.max() - 1.0)


@fuzz_settings(3.0)
@given(config=CONFIGS, steps=scan_sequences())
def test_clusters_inside_their_tracks_and_track_cap(config, steps) -> None:
    for result in run(config, steps):
        assert result.num_tracks <= config.max_tracks
        assert np.all(np.isfinite(result.ellipses))
        assert np.all(result.semi_axes[:, 0] >= result.semi_axes[:, 1])
        assert len(set(result.ids.tolist())) == result.num_tracks
        # Every id a cluster names is a track of this result (or -1: refused by the cap).
        named = result.cluster_track_ids[result.cluster_track_ids >= 0]
        assert set(named.tolist()) <= set(result.ids.tolist())
        assert enclosure_slack(result) <= 1e-9


def same(a, b, exact: bool) -> None:
    np.testing.assert_array_equal(a.labels, b.labels)
    np.testing.assert_array_equal(a.ids, b.ids)
    np.testing.assert_array_equal(a.cluster_track_ids, b.cluster_track_ids)
    np.testing.assert_array_equal(a.is_dynamic, b.is_dynamic)
    if exact:
        for name in ("ellipses", "velocities", "covariances", "points"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
        return
    np.testing.assert_allclose(a.points, b.points, rtol=1e-12, atol=1e-9)
    ea, eb = a.ellipses, b.ellipses
    np.testing.assert_allclose(ea[:, :4], eb[:, :4], rtol=1e-12, atol=1e-9)
    # The orientation is defined (and compared) only for a clearly non-circular ellipse.
    defined = eb[:, 3] < (1.0 - 1e-6) * eb[:, 2]
    turn = np.angle(np.exp(2j * (ea[defined, 4] - eb[defined, 4]))) / 2
    np.testing.assert_allclose(turn, 0.0, atol=1e-9)


@fuzz_settings(1.0)
@given(config=CONFIGS, steps=scan_sequences())
def test_identical_replays_and_backends_agree(config, steps) -> None:
    first, again = run(config, steps), run(config, steps)
    for a, b in zip(first, again, strict=True):
        same(a, b, exact=True)
    reference = run(PerceptionConfig(**{**config.__dict__, "backend": "numpy"}), steps)
    for a, b in zip(first, reference, strict=True):
        same(a, b, exact=False)
