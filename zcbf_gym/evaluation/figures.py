"""The paper's figures from recorded episode payloads (:func:`runner.run_job` output).

- ``fig5_<layout>.png``: every method's path on a static layout (first seed), obstacles with
  the buffer zones of the full method drawn around their enclosing ellipses: the dashed
  ``h_hat = 0`` (``c_k``) and ``h_hat = d_k`` level sets of the default barrier
  (``FilterConfig().distance_model``, the radial one).
- ``fig6_<layout>.png``: perception snapshots of the full method on the dynamic run: static
  tracks black, moving tracks red, their predictions green, the true outlines grey.
- ``fig7_<layout>.png``: (a) the full method's path with the true obstacle paths,
  (b) ``v`` and ``w`` over time with the input limits.
- ``fig8_<layout>.png``: controller time per step of the full method, steps where the
  backup MPC acted in red and the others in blue (each group's mean in the legend).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from zcbf_gym.evaluation.methods import METHODS

FULL_METHOD = "cbf-zone"
METHOD_COLORS = {
    "mpc-base": "black", "mpc-all": "navy", "nmpc-cbf": "purple", "mpc-zone": "darkred",
    "cbf-zone": "darkgreen", "cbf-all": "tab:orange", "none": "0.6",
}  # fmt: skip
#: Colours of the other methods (plugins), in the order they appear in a figure.
EXTRA_COLORS = ("tab:blue", "tab:green", "tab:brown", "tab:pink", "tab:olive", "tab:cyan")
_ANGLES = np.linspace(0.0, 2.0 * np.pi, 73)


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _draw_obstacles(ax: Any, payload: dict[str, Any], zones: bool) -> None:
    from zcbf_gym.control.barriers import get_barrier
    from zcbf_gym.control.config import FilterConfig

    obstacles = payload["obstacles"]
    config = FilterConfig()
    barrier = get_barrier(config.distance_model)
    clearance = config.lookahead_clearance(payload["robot"]["radius"])
    for outline, moving in zip(obstacles["outlines"], obstacles["moving"], strict=True):
        outline = np.asarray(outline)
        color = "tab:red" if moving else "0.45"
        if outline.ndim == 1:
            ax.add_patch(_pyplot().Circle(outline[:2], outline[2], color=color, alpha=0.55))
            ellipse = np.array([outline[0], outline[1], outline[2], outline[2], 0.0])
        else:
            ax.fill(outline[:, 0], outline[:, 1], color=color, alpha=0.55)
            ellipse = _enclosing(outline)
        if not zones:
            continue
        for edge, style in zip(config.zone_edges(), ("orange", "mediumpurple"), strict=True):
            x, y = barrier.contour_points(ellipse[None], clearance + edge, _ANGLES)[0].T
            ax.plot(x, y, "--", color=style, lw=0.7)
    x_min, y_min, x_max, y_max = payload["arena"]
    ax.plot([x_min, x_max, x_max, x_min, x_min], [y_min, y_min, y_max, y_max, y_min], "k-", lw=1)


def _enclosing(outline: np.ndarray) -> np.ndarray:
    from zcbf_gym.evaluation.baselines.ground_truth import polygon_ellipse

    return polygon_ellipse(outline)


def _start_and_goals(ax: Any, payload: dict[str, Any]) -> None:
    goals = np.asarray(payload["goals"])
    ax.plot(*payload["start"][:2], "ko", ms=5)
    for k, goal in enumerate(goals):
        ax.plot(*goal, "b*", ms=11)
        ax.annotate(f"p{k + 1}", goal, textcoords="offset points", xytext=(5, 5), fontsize=8)


def _finish(fig: Any, ax: Any, target: Path) -> None:
    ax.set(xlabel="x position [m]", ylabel="y position [m]")
    ax.set_aspect("equal")
    fig.tight_layout()
    target.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(target, dpi=120)
    _pyplot().close(fig)


def method_colors(methods: Sequence[str]) -> dict[str, str]:
    """A line colour per method: :data:`METHOD_COLORS`, then :data:`EXTRA_COLORS` in turn."""
    others = [m for m in dict.fromkeys(methods) if m not in METHOD_COLORS]
    extra = {m: EXTRA_COLORS[i % len(EXTRA_COLORS)] for i, m in enumerate(others)}
    return {m: METHOD_COLORS.get(m) or extra[m] for m in methods}


def trajectories(payloads: Sequence[dict[str, Any]], target: Path) -> None:
    """Fig. 5: every method's path on one layout (one payload per method)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 6))
    _draw_obstacles(ax, payloads[0], zones=True)
    colors = method_colors([payload["job"]["method"] for payload in payloads])
    for payload in payloads:
        method, steps = payload["job"]["method"], payload["steps"]
        label = METHODS[method].label if method in METHODS else method
        if payload["summary"]["collisions"]:
            label += " (collision)"
        ax.plot(steps["x"], steps["y"], color=colors[method], lw=1.4, label=label)
    _start_and_goals(ax, payloads[0])
    ax.set_title(f"{payloads[0]['job']['scenario']}: paths of the compared methods")
    ax.legend(fontsize=7, loc="best")
    _finish(fig, ax, target)


def perception_snapshots(payload: dict[str, Any], target: Path) -> None:
    """Fig. 6: tracked static/moving ellipses and their predictions at a few instants."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 6))
    _draw_obstacles(ax, payload, zones=False)
    snapshots = payload["snapshots"][:: max(1, len(payload["snapshots"]) // 4)]
    for snapshot in snapshots:
        for ellipse, moving in zip(snapshot["ellipses"], snapshot["is_dynamic"], strict=True):
            _ellipse(ax, ellipse, "red" if moving else "black")
        for ellipse, moving in zip(snapshot["predicted"], snapshot["is_dynamic"], strict=True):
            if moving:
                _ellipse(ax, ellipse, "green", style="--")
        ax.plot(*snapshot["pose"][:2], "bo", ms=3)
    ax.plot(payload["steps"]["x"], payload["steps"]["y"], color="tab:blue", lw=0.8)
    for color, name in (("black", "static MBEs"), ("red", "moving MBEs"),
                        ("green", "predicted MBEs")):  # fmt: skip
        ax.plot([], [], color=color, label=name)
    ax.set_title(f"{payload['job']['scenario']}: perception ({len(snapshots)} snapshots)")
    ax.legend(fontsize=7, loc="best")
    _finish(fig, ax, target)


def _ellipse(ax: Any, ellipse: Sequence[float], color: str, style: str = "-") -> None:
    x, y, a, b, theta = ellipse
    c, s = np.cos(theta), np.sin(theta)
    px, py = a * np.cos(_ANGLES), b * np.sin(_ANGLES)
    ax.plot(x + c * px - s * py, y + s * px + c * py, style, color=color, lw=0.9)


def path_and_inputs(payload: dict[str, Any], target: Path) -> None:
    """Fig. 7: (a) the path with the true obstacle paths, (b) the applied inputs."""
    plt = _pyplot()
    fig, (ax, ax_in) = plt.subplots(1, 2, figsize=(12, 5))
    _draw_obstacles(ax, payload, zones=False)
    for path in payload["obstacles"]["moving_paths"].values():
        path = np.asarray(path)
        ax.plot(path[:, 0], path[:, 1], ":", color="tab:red", lw=0.8)
    steps = payload["steps"]
    ax.plot(steps["x"], steps["y"], color="tab:blue", lw=1.2, label=payload["summary"]["label"])
    _start_and_goals(ax, payload)
    ax.set(xlabel="x position [m]", ylabel="y position [m]", title="(a) trajectory")
    ax.set_aspect("equal")
    ax.legend(fontsize=7)
    robot = payload["robot"]
    ax_in.plot(steps["time"], steps["v"], color="purple", lw=1, label="v [m/s]")
    ax_in.plot(steps["time"], steps["w"], color="darkorange", lw=1, label="w [rad/s]")
    for bound in (robot["v_min"], robot["v_max"], robot["w_max"], -robot["w_max"]):
        ax_in.axhline(bound, color="k", ls=":", lw=0.7)
    ax_in.set(xlabel="time [s]", ylabel="control inputs", title="(b) control inputs")
    ax_in.legend(fontsize=7)
    fig.tight_layout()
    target.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(target, dpi=120)
    plt.close(fig)


def solve_times(payload: dict[str, Any], target: Path) -> None:
    """Fig. 8 (b): controller time per step, backup steps vs the others."""
    plt = _pyplot()
    steps = payload["steps"]
    time, cost = np.asarray(steps["time"]), np.asarray(steps["controller_time"])
    backup = np.asarray([m == "backup" for m in steps["mode"]], dtype=bool)
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for mask, color, name in ((~backup, "tab:blue", "without the backup u_bs"),
                              (backup, "tab:red", "with the backup u_bs")):  # fmt: skip
        if mask.any():
            label = f"{name} (mean {1e3 * cost[mask].mean():.2f} ms, {int(mask.sum())} steps)"
            ax.scatter(time[mask], 1e3 * cost[mask], s=3, color=color, label=label)
    ax.set(xlabel="time [s]", ylabel="solving time [ms]", yscale="log",
           title=f"{payload['job']['scenario']}: {payload['summary']['label']}")  # fmt: skip
    ax.legend(fontsize=7)
    fig.tight_layout()
    target.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(target, dpi=120)
    plt.close(fig)


def write_figures(payloads: Sequence[dict[str, Any]], folder: Path | str) -> list[Path]:
    """All figures the payloads support (first seed of each method and scenario)."""
    folder = Path(folder)
    first: dict[tuple[str, str], dict[str, Any]] = {}
    for payload in sorted(payloads, key=lambda p: p["job"]["seed"]):
        first.setdefault((payload["job"]["scenario"], payload["job"]["method"]), payload)
    written = []
    scenarios = dict.fromkeys(scenario for scenario, _ in first)
    for scenario in scenarios:
        if scenario.startswith("random"):
            continue
        name = Path(scenario).stem
        # Known methods in their table order, then any other (a plugin not loaded now).
        order = dict.fromkeys([*METHODS, *sorted(m for s, m in first if s == scenario)])
        group = [first[(scenario, m)] for m in order if (scenario, m) in first]
        written.append(folder / f"fig5_{name}.png")
        trajectories(group, written[-1])
        full = first.get((scenario, FULL_METHOD))
        if full is None:
            continue
        if any(full["obstacles"]["moving"]):
            written.append(folder / f"fig6_{name}.png")
            perception_snapshots(full, written[-1])
            written.append(folder / f"fig7_{name}.png")
            path_and_inputs(full, written[-1])
        written.append(folder / f"fig8_{name}.png")
        solve_times(full, written[-1])
    return written
