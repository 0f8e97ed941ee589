"""Episode plots: the solve-time legend names the colour of every filter mode."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from matplotlib.colors import to_rgba

import zcbf_gym
from zcbf_gym.evaluation import run_episode
from zcbf_gym.evaluation.plots import MODE_COLORS, save_solve_times, solve_times_figure
from zcbf_gym.policies import make_policy
from zcbf_gym.wrappers import SafetyFilterWrapper

gym.register_envs(zcbf_gym)


@pytest.fixture(scope="module")
def record():
    env = SafetyFilterWrapper(
        gym.make("zcbf_gym/Navigation-v0", scenario="paper-static-1", max_episode_steps=8)
    )
    try:
        return run_episode(env, make_policy("mpc", env), seed=0)
    finally:
        env.close()


def test_every_mode_of_the_episode_has_a_legend_entry_in_its_colour(record, tmp_path) -> None:
    import matplotlib.pyplot as plt

    modes = sorted({str(m) for m in record.modes if m})
    assert modes  # the filter reports a mode on every step
    fig = solve_times_figure(record)
    legend = fig.axes[0].get_legend()
    entries = {text.get_text(): handle for text, handle in zip(
        legend.get_texts(), legend.legend_handles, strict=True)}  # fmt: skip
    for mode in modes:
        handle = entries[f"filter optimisation, {mode}"]
        assert to_rgba(handle.get_color()) == to_rgba(MODE_COLORS[mode])
    assert not any(label.endswith(", ") for label in entries)
    plt.close(fig)
    save_solve_times(record, tmp_path / "solve.png")
    assert (tmp_path / "solve.png").stat().st_size > 1000
    assert np.all(np.isfinite(record.filter_solve_times))
