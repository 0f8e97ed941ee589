"""Arguments of :class:`~zcbf_gym.envs.navigation.NavigationEnv`: their checks, the reward
weights, and the scenario argument resolved (:class:`ScenarioSource`).

They are apart from the env so that its constructor reads as a list of arguments, and so
that what each argument accepts (and the error it raises) is stated once.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from zcbf_gym.common import ROBOT_PRESETS, RobotSpec
from zcbf_gym.common.validation import (
    NON_NEGATIVE,
    check_choice,
    check_instance,
    check_known_keys,
    check_real,
    check_typed_fields,
)
from zcbf_gym.envs.generator import GeneratorConfig, resolve_scenario
from zcbf_gym.envs.scenario import Scenario

ScenarioSpec = str | os.PathLike | Scenario | GeneratorConfig
"""What the env's ``scenario`` argument accepts (:func:`resolve_scenario` reads it)."""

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


class ScenarioSource:
    """Where the env's episodes come from: a fixed scenario, resolved once, or a random
    spec, drawn anew on every reset.

    Args:
        spec: the env's ``scenario`` argument.
        generator_settings: checked generator settings (:func:`generator_settings_arg`),
            used when ``spec`` is ``"random"`` (now or after :meth:`set`).
    """

    def __init__(self, spec: ScenarioSpec, generator_settings: Mapping[str, Any]) -> None:
        self._generator_settings = generator_settings
        self.set(spec)

    def set(self, spec: ScenarioSpec) -> None:
        """Use ``spec`` from the next :meth:`draw` on; a bad spec raises and leaves the
        previous one in place."""
        if isinstance(spec, GeneratorConfig):
            random_spec: GeneratorConfig | None = spec
        elif isinstance(spec, str) and spec == "random":
            random_spec = GeneratorConfig(**self._generator_settings)
        else:
            random_spec = None
        fixed = None if random_spec else resolve_scenario(spec)
        self._random_spec, self._fixed_scenario = random_spec, fixed

    def draw(self, rng: np.random.Generator) -> Scenario:
        """The next episode's scenario: the fixed one, or a draw from ``rng``."""
        if self._random_spec is not None:
            return resolve_scenario(self._random_spec, rng)
        assert self._fixed_scenario is not None
        return self._fixed_scenario
