"""Arguments of :class:`~zcbf_gym.envs.navigation.NavigationEnv`: reward weights and checks."""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from zcbf_gym.common import ROBOT_PRESETS, RobotSpec
from zcbf_gym.common.validation import (
    NON_NEGATIVE,
    check_choice,
    check_instance,
    check_known_keys,
    check_real,
    check_typed_fields,
)
from zcbf_gym.envs.generator import GeneratorConfig

ENV_ARGUMENTS = frozenset(
    {
        "scenario",
        "robot",
        "lidar",
        "odometry",
        "control_period",
        "substeps",
        "goal_tolerance",
        "goal_range",
        "reward",
        "render_mode",
        "generator",
    }
)
"""Keyword arguments of :class:`NavigationEnv` other than the generator settings."""


@dataclass(frozen=True)
class RewardConfig:
    """Weights of the navigation reward (all finite and >= 0).

    ``reward = progress_weight * (d_before - d_after) + goal_bonus * [goal reached]
    - collision_penalty * [collision] - time_cost``, where ``d`` is the distance [m] from the
    robot centre to the current goal, measured before and after the step.

    Args:
        progress_weight: reward per metre of approach to the current goal [1/m]. The
            progress terms of an episode telescope, so they sum to ``progress_weight``
            times the net approach and cannot be farmed by moving back and forth.
        goal_bonus: reward for reaching a goal (each goal, once).
        collision_penalty: subtracted on the step the robot collides.
        time_cost: subtracted on every step, so that dawdling costs.
    """

    progress_weight: float = 10.0
    goal_bonus: float = 10.0
    collision_penalty: float = 10.0
    time_cost: float = 0.01

    def __post_init__(self) -> None:
        check_typed_fields(self, {item.name: NON_NEGATIVE for item in fields(self)})


def positive_arg(name: str, value: Any, upper: float) -> float:
    """``NavigationEnv``'s argument ``name`` as a float in ``(0, upper]``."""
    return check_real("NavigationEnv", name, value, low=0.0, high=upper, low_inclusive=False)


def dataclass_arg(name: str, value: Any, cls: type) -> Any:
    """Accept ``cls`` itself, a dict of its fields, or ``None`` (the defaults)."""
    if value is None:
        return cls()
    if isinstance(value, cls):
        return value
    check_instance("NavigationEnv", name, value, (cls, Mapping))
    known = {f.name for f in fields(cls)}
    check_known_keys("NavigationEnv", name, value, known, what=f"{cls.__name__} fields")
    return cls(**value)


def robot_arg(robot: Any) -> RobotSpec:
    if isinstance(robot, RobotSpec):
        return robot
    check_instance("NavigationEnv", "robot", robot, (RobotSpec, str))
    return ROBOT_PRESETS[check_choice("NavigationEnv", "robot", robot, sorted(ROBOT_PRESETS))]


def generator_settings_arg(
    generator: Mapping[str, Any] | None,
    extra: Mapping[str, Any],
    robot_radius: float,
    scenario: Any = "random",
) -> dict[str, Any]:
    """Merge ``generator`` and the env's extra keywords into checked generator settings.

    With a ``scenario`` that is not ``"random"`` the settings do nothing until a
    ``reset(options={"scenario": "random"})``, so they are kept but a
    :class:`UserWarning` names them: ``n_static=20`` with ``"paper-static-1"`` is
    almost always a mistake, yet switching to random scenarios later is legitimate.
    """
    check_instance("NavigationEnv", "generator", generator, Mapping, allow_none=True)
    known = {item.name for item in fields(GeneratorConfig)}
    check_known_keys("", "NavigationEnv", extra, known | ENV_ARGUMENTS, what="keyword arguments")
    check_known_keys("NavigationEnv", "generator", generator or {}, known, what="settings")
    settings = {**(generator or {}), **extra}
    given = sorted(settings)
    # Random scenarios keep the start and goals clear of THIS robot's footprint.
    settings.setdefault("robot_radius", robot_radius)
    GeneratorConfig(**settings)  # validates the values now, not at the first reset
    if given and not (isinstance(scenario, str) and scenario == "random"):
        if isinstance(scenario, GeneratorConfig):
            what = "a GeneratorConfig (which has its own settings)"
        else:
            name = getattr(scenario, "name", None)  # a Scenario: its repr is pages long
            what = f"the fixed scenario {str(scenario) if name is None else name!r}"
        warnings.warn(
            f"NavigationEnv: generator settings {given} are ignored with {what}; "
            "they apply only to scenario='random' (also after "
            "reset(options={'scenario': 'random'}))",
            UserWarning,
            stacklevel=3,
        )
    return settings
