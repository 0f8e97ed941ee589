"""Pictures of a replayed recording: scan points and tracked ellipses (needs matplotlib)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from zcbf_gym.perception.types import PerceptionResult

STATIC_COLOUR = "tab:green"
DYNAMIC_COLOUR = "tab:red"


def write_figures(out: Path, frames: list[tuple[np.ndarray, PerceptionResult | None]]) -> None:
    """``tracks.png`` (the last frame over every frame's points) and ``tracks.gif``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter
    from matplotlib.lines import Line2D

    points = [r.points for _, r in frames if r is not None and r.points.size]
    cloud = np.concatenate(points) if points else np.zeros((0, 2))
    low, high = _limits(cloud, np.array([pose[:2] for pose, _ in frames]))
    figure, axes = plt.subplots(figsize=(6, 6))
    legend = [
        Line2D([], [], color=STATIC_COLOUR, label="static track"),
        Line2D([], [], color=DYNAMIC_COLOUR, label="dynamic track"),
        Line2D([], [], color="0.6", marker=".", linestyle="", label="scan points"),
        Line2D([], [], color="tab:blue", marker="^", linestyle="", label="sensor"),
    ]

    def draw(index: int) -> None:
        pose, result = frames[index]
        axes.clear()
        axes.set_xlim(low[0], high[0])
        axes.set_ylim(low[1], high[1])
        axes.set_aspect("equal")
        axes.set_xlabel("x [m]")
        axes.set_ylabel("y [m]")
        axes.plot(*pose[:2], marker="^", color="tab:blue", markersize=8)
        if result is not None:
            axes.scatter(*result.points.T, s=2, color="0.6")
            _ellipses(axes, result)
            axes.set_title(
                f"t = {result.time:.1f} s: {result.num_tracks} tracks, "
                f"{int(result.is_dynamic.sum())} dynamic"
            )
        axes.legend(handles=legend, loc="upper right", fontsize=8)

    draw(len(frames) - 1)
    axes.scatter(*cloud.T, s=0.5, color="0.85", zorder=0)
    figure.savefig(out / "tracks.png", dpi=110)
    animation = FuncAnimation(figure, draw, frames=len(frames))
    animation.save(out / "tracks.gif", writer=PillowWriter(fps=10), dpi=70)
    plt.close(figure)


def _ellipses(axes: object, result: PerceptionResult) -> None:
    from matplotlib.patches import Ellipse

    for center, (a, b), angle, dynamic in zip(
        result.centers, result.semi_axes, result.angles, result.is_dynamic, strict=True
    ):
        colour = DYNAMIC_COLOUR if dynamic else STATIC_COLOUR
        axes.add_patch(  # type: ignore[attr-defined]
            Ellipse(center, 2 * a, 2 * b, angle=np.degrees(angle), fill=False, color=colour)
        )


def _limits(cloud: np.ndarray, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    every = np.concatenate((cloud, poses)) if cloud.size else poses
    low, high = every.min(axis=0) - 0.5, every.max(axis=0) + 0.5
    centre, half = (low + high) / 2, (high - low).max() / 2
    return centre - half, centre + half
