"""evaluation.figures: line colours for the known methods and for any other."""

from __future__ import annotations

from zcbf_gym.evaluation.figures import EXTRA_COLORS, METHOD_COLORS, method_colors


def test_known_methods_keep_their_colours_and_others_take_the_cycle_in_turn() -> None:
    colors = method_colors(["cbf-zone", "plugin-a", "none", "plugin-b", "plugin-a"])
    assert colors["cbf-zone"] == METHOD_COLORS["cbf-zone"]
    assert colors["none"] == METHOD_COLORS["none"]
    assert (colors["plugin-a"], colors["plugin-b"]) == EXTRA_COLORS[:2]
    assert not set(EXTRA_COLORS) & set(METHOD_COLORS.values())  # never a known one's


def test_the_cycle_wraps_around() -> None:
    names = [f"m{i}" for i in range(len(EXTRA_COLORS) + 1)]
    colors = method_colors(names)
    assert colors[names[-1]] == EXTRA_COLORS[0]
