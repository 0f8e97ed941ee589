"""Matplotlib figures of a recorded episode (the ``plot`` extra).

``trajectory``: obstacles at the start (moving ones red, their true paths dashed), the
robot's path coloured by the filter mode, start and goals. ``inputs``: executed and
nominal ``v`` and ``w`` over time with the input limits. ``solve_times``: the filter's
optimisation time (one colour per filter mode, named in the legend) and whole step
time, and the policy's time, per step.
"""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

import numpy as np

from zcbf_gym.common.robot_spec import RobotSpec
from zcbf_gym.evaluation.episode import EpisodeRecord

MODE_COLORS = {
    "goal-seeking": "tab:green",
    "exploration": "tab:orange",
    "backup": "tab:red",
    "": "tab:blue",
}


def _pyplot() -> ModuleType:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as error:  # pragma: no cover - depends on the extra
        raise ImportError("plots need matplotlib: pip install 'zcbf_gym[plot]'") from error
    return plt


def save_trajectory(record: EpisodeRecord, target: Path) -> None:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 6))
    for outline, moving in zip(record.start_outlines, record.obstacle_moving, strict=True):
        color = "tab:red" if moving else "0.35"
        if outline.ndim == 1:
            ax.add_patch(plt.Circle(outline[:2], outline[2], color=color, alpha=0.6))
        else:
            ax.fill(outline[:, 0], outline[:, 1], color=color, alpha=0.6)
    for index in np.flatnonzero(record.obstacle_moving):
        path = record.obstacle_positions[:, index]
        ax.plot(path[:, 0], path[:, 1], "--", color="tab:red", lw=0.8)
    modes = np.concatenate((record.modes[:1], record.modes)) if len(record.modes) else []
    colors = [MODE_COLORS.get(str(mode), "tab:blue") for mode in modes]
    ax.scatter(record.poses[:, 0], record.poses[:, 1], c=colors, s=2, zorder=3)
    ax.plot(*record.poses[0, :2], "ko", ms=6, label="start")
    ax.plot(record.goals[:, 0], record.goals[:, 1], "b*", ms=14, label="goals")
    _mode_legend(ax, record.modes, "path: ")
    ax.set(xlabel="x [m]", ylabel="y [m]", title=f"{record.scenario}: robot path")
    ax.set_aspect("equal")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(target, dpi=110)
    plt.close(fig)


def save_inputs(record: EpisodeRecord, robot: RobotSpec, target: Path) -> None:
    plt = _pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    limits = ((robot.v_min, robot.v_max), (-robot.w_max, robot.w_max))
    labels = ("v [m/s]", "w [rad/s]")
    for k, ax in enumerate(axes):
        ax.plot(record.times, record.u_nominal[:, k], color="0.6", lw=1, label="nominal")
        ax.plot(record.times, record.u_executed[:, k], color="tab:blue", lw=1.2, label="applied")
        for bound in limits[k]:
            ax.axhline(bound, color="k", ls=":", lw=0.8)
        ax.set_ylabel(labels[k])
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"{record.scenario}: control inputs")
    fig.tight_layout()
    fig.savefig(target, dpi=110)
    plt.close(fig)


def _mode_legend(ax: object, modes: np.ndarray, prefix: str) -> None:
    """Legend-only markers, one per filter mode that occurs, in its :data:`MODE_COLORS`."""
    for mode, color in MODE_COLORS.items():
        if mode and mode in modes:
            ax.plot([], [], "o", color=color, ms=4, label=f"{prefix}{mode}")


def save_solve_times(record: EpisodeRecord, target: Path) -> None:
    plt = _pyplot()
    fig = solve_times_figure(record)
    fig.savefig(target, dpi=110)
    plt.close(fig)


def solve_times_figure(record: EpisodeRecord) -> object:
    """The figure of :func:`save_solve_times`: step, optimisation (one colour per filter
    mode, each named in the legend) and policy times [ms] on a log scale."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    ms = 1e3
    if np.any(np.isfinite(record.filter_step_times)):
        ax.plot(
            record.times,
            record.filter_step_times * ms,
            color="0.6",
            lw=0.8,
            label="filter step (perception + control)",
        )
        colors = [MODE_COLORS.get(str(mode), "tab:blue") for mode in record.modes]
        ax.scatter(
            record.times,
            record.filter_solve_times * ms,
            c=colors,
            s=3,
        )
        _mode_legend(ax, record.modes, "filter optimisation, ")
    ax.plot(
        record.times, record.policy_times * ms, color="tab:purple", lw=0.8, label="nominal policy"
    )
    ax.set(
        xlabel="time [s]",
        ylabel="time per step [ms]",
        yscale="log",
        title=f"{record.scenario}: computation per step",
    )
    # Below the axes: the curves fill the whole plot area.
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2, fontsize=8)
    fig.tight_layout()
    return fig
