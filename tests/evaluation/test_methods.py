"""evaluation.methods: the live method table over the filter registry, and its order."""

from __future__ import annotations

import pytest

from zcbf_gym.control import methods as filter_methods
from zcbf_gym.control.methods import FilterMethod, register_filter_method
from zcbf_gym.evaluation.methods import METHODS, PAPER_METHODS, get_method

TABLE_ORDER = ["mpc-base", "mpc-all", "nmpc-cbf", "mpc-zone", "cbf-zone", "cbf-all", "none"]


def test_the_paper_methods_lead_and_the_built_in_order_is_kept() -> None:
    assert list(METHODS)[:7] == TABLE_ORDER and list(METHODS)[:5] == list(PAPER_METHODS)
    specs = {name: (METHODS[name].label, METHODS[name].policy, METHODS[name].nominal_counts)
             for name in TABLE_ORDER}  # fmt: skip
    assert specs == {
        "mpc-base": ("MPC-Base", "go-to-goal", False),
        "mpc-all": ("MPC-All", "go-to-goal", False),
        "nmpc-cbf": ("NMPC-CBF", "go-to-goal", False),
        "mpc-zone": ("MPC-Zone", "mpc", True),
        "cbf-zone": ("MPC-CBF-Zone", "mpc", True),
        "cbf-all": ("CBF-All", "mpc", True),
        "none": ("Nominal (unfiltered)", "mpc", True),
    }


def test_a_filter_method_registered_later_is_an_evaluation_method(monkeypatch) -> None:
    monkeypatch.setattr(filter_methods, "_REGISTRY", dict(filter_methods._REGISTRY))
    assert "qp-late" not in METHODS
    register_filter_method(FilterMethod("qp-late", "QP (late)"))
    assert list(METHODS)[-1] == "qp-late" and len(METHODS) == len(list(METHODS))
    spec = get_method("qp-late")
    assert (spec.name, spec.label, spec.policy, spec.nominal_counts) == (
        "qp-late",
        "QP (late)",
        "mpc",
        True,
    )


def test_unknown_methods_list_the_known_ones() -> None:
    with pytest.raises(ValueError, match="unknown method 'magic'; known: mpc-base, mpc-all"):
        get_method("magic")
    with pytest.raises(KeyError):
        METHODS["magic"]
    assert 3 not in METHODS


@pytest.mark.parametrize("name", ["nmpc-cbf", "mpc-base", "cbf-zone", "cbf-all"])
def test_every_kind_of_method_renders_its_overlays(name: str) -> None:
    """The baselines behind the wrapper (a learned barrier, the ground truth) draw their
    tracks and labels but only a SafetyFilter draws ellipse-barrier outlines and zones."""
    import gymnasium as gym
    import numpy as np

    env = gym.make("zcbf_gym/Navigation-v0", scenario="paper-static-5", render_mode="rgb_array")
    env = get_method(name).wrap(env, 5)
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.array([0.5, 0.0], dtype=np.float32))
    frame = env.render()
    assert frame.shape == (480, 600, 3) and frame.std() > 0
    env.close()
