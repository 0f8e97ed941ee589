"""Compiled kernel of the filter's per-step work: the radial CBF rows of every track at once.

:func:`radial_cbf_rows` is :func:`zcbf_gym.control.barriers.cbf_rows` with
``model="radial"`` fused into one loop over the tracks: numpy's version makes ~60 array
operations on ``(n,)`` vectors per step, each a few microseconds of call overhead for the
handful of tracks a robot sees (profiled at 20 obstacles: ``cbf_rows`` was the largest item
of the filter's own work). ``barriers.py`` stays the reference, selected by
``FilterConfig.backend == "numpy"``; tests/control/test_kernels.py compares the two.
"""

from __future__ import annotations

import math

import numpy as np

from zcbf_gym.common.jit import kernel

# As barriers._DEGENERATE_DISTANCE: below this the direction centre -> point is undefined.
_DEGENERATE_DISTANCE = 1e-12


@kernel
def radial_cbf_rows(
    pose: np.ndarray,
    ellipses: np.ndarray,
    rates: np.ndarray,
    clearance: float,
    lookahead: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(h (n,), Lg h (n, 2), eps (n,))`` on the look-ahead point, radial distance model.

    Args:
        pose: robot pose ``(x [m], y [m], theta [rad])``.
        ellipses: ``(n, 5)`` obstacles ``[x_c, y_c, a, b, theta]``.
        rates: ``(n, 5)`` time derivatives of the ellipse rows.
        clearance: ``R_safe + r + L`` [m].
        lookahead: ``L`` [m].
    """
    n = ellipses.shape[0]
    value, lg, eps = np.empty(n), np.empty((n, 2)), np.empty(n)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    zx, zy = pose[0] + lookahead * c, pose[1] + lookahead * s
    for i in range(n):
        xc, yc, a, b, th = (
            ellipses[i, 0],
            ellipses[i, 1],
            ellipses[i, 2],
            ellipses[i, 3],
            ellipses[i, 4],
        )
        dx, dy = zx - xc, zy - yc
        dist = math.hypot(dx, dy)
        cth, sth = math.cos(th), math.sin(th)
        degenerate = dist < _DEGENERATE_DISTANCE
        if degenerate:  # the minor axis: the shortest way out (barriers.py docstring)
            ux, uy = -sth, cth
        else:
            ux, uy = dx / dist, dy / dist
        cos_t, sin_t = ux * cth + uy * sth, -ux * sth + uy * cth
        denom = (b * cos_t) ** 2 + (a * sin_t) ** 2
        root = math.sqrt(denom)
        denom_15 = denom * root
        dl_dangle = -a * b * (a * a - b * b) * sin_t * cos_t / denom_15
        dl_da = b * b * b * cos_t * cos_t / denom_15
        dl_db = a * a * a * sin_t * sin_t / denom_15
        tangential = 0.0 if degenerate else dl_dangle / dist
        gx, gy = ux + tangential * uy, uy - tangential * ux
        value[i] = (0.0 if degenerate else dist) - a * b / root - clearance
        lg[i, 0] = gx * c + gy * s
        lg[i, 1] = lookahead * (gy * c - gx * s)
        eps[i] = (-gx * rates[i, 0] - gy * rates[i, 1] - dl_da * rates[i, 2]
                  - dl_db * rates[i, 3] + dl_dangle * rates[i, 4])  # fmt: skip
    return value, lg, eps
