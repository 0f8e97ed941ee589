"""The motion registry: built-ins in order, registration rules, lookups and their errors."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest

from zcbf_gym.envs.motion_base import Motion, MotionStepper
from zcbf_gym.envs.motion_registry import (
    get_motion,
    is_registered,
    motion_kinds,
    motion_names,
    register_motion,
    unregister_motion,
)
from zcbf_gym.envs.motions import ObstacleMotions
from zcbf_gym.envs.scenario import Bounce, Circle, Obstacle, Orbit, RandomWalk, Waypoints
from zcbf_gym.envs.shapes import bounding_radius
from zcbf_gym.envs.swept_area import Capsule


class StillStepper(MotionStepper):
    def __init__(self, obstacles, dt, rng) -> None:
        self.origin = np.array([o.position for o in obstacles], dtype=float)

    def fill(self, times, rng, out) -> None:
        out[:] = self.origin

    def velocities(self, time, positions):
        return np.zeros_like(positions)


@dataclass(frozen=True)
class Still(Motion):
    """A test kind: never moves (its swept area is the body's bounding disc)."""

    name: ClassVar[str] = "still"
    stepper_class: ClassVar[type[MotionStepper]] = StillStepper

    def centre_speed(self, obstacle) -> float:
        return 0.0

    def swept_area(self, obstacle):
        centre = obstacle.position
        return (Capsule(centre, centre, bounding_radius(obstacle.shape)),)


STILL_PARTS = {
    "centre_speed": Still.centre_speed,
    "swept_area": Still.swept_area,
    "stepper_class": StillStepper,
}


@pytest.fixture
def still():
    register_motion(Still)
    yield Still
    unregister_motion("still")


def test_builtins_are_registered_in_stepping_order():
    assert motion_names()[:4] == ("bounce", "waypoints", "orbit", "random_walk")
    assert motion_kinds()[:4] == (Bounce, Waypoints, Orbit, RandomWalk)
    assert get_motion("orbit") is Orbit


def test_unknown_name_lists_the_registered_ones(still):
    with pytest.raises(ValueError) as error:
        get_motion("teleport")
    names = motion_names()
    assert names[:4] == ("bounce", "waypoints", "orbit", "random_walk") and "still" in names
    assert str(error.value) == f"unknown motion 'teleport' (allowed: {', '.join(names)})"
    with pytest.raises(TypeError, match="motion type must be a string"):
        get_motion(3)  # type: ignore[arg-type]


def test_a_duplicate_name_is_refused_unless_replaced(still):
    @dataclass(frozen=True)
    class OtherStill(Still):
        name: ClassVar[str] = "still"

    assert register_motion(Still) is Still  # the same class again is a no-op
    with pytest.raises(ValueError, match=r"motion 'still' is already registered \(.*\.Still\)"):
        register_motion(OtherStill)
    with pytest.raises(ValueError, match="motion 'bounce' is already registered"):
        register_motion(type("Bounce2", (Bounce,), {}))
    assert register_motion(OtherStill, replace=True) is OtherStill
    assert get_motion("still") is OtherStill
    assert motion_names().count("still") == 1


@pytest.mark.parametrize(
    ("kind", "error", "message"),
    [
        (int, TypeError, "must be a subclass of Motion"),
        (Motion, TypeError, "must be a subclass of Motion"),
        (type("Loose", (Motion,), {**STILL_PARTS, "name": "loose"}), TypeError, "frozen dataclass"),
        (
            dataclass(type("Thawed", (Motion,), {**STILL_PARTS, "name": "thawed"})),
            TypeError,
            "must be a frozen dataclass",
        ),
        (
            dataclass(frozen=True)(type("Shout", (Still,), {"name": "Shout"})),
            ValueError,
            "Shout.name must be lower-case letters",
        ),
        (
            dataclass(frozen=True)(type("Nameless", (Still,), {"name": ""})),
            ValueError,
            "Nameless.name must be",
        ),
        (
            dataclass(frozen=True)(type("Hollow", (Motion,), {"name": "hollow"})),
            TypeError,
            "Hollow must define centre_speed, swept_area, stepper_class",
        ),
    ],
)
def test_malformed_kinds_are_refused(kind, error, message):
    with pytest.raises(error, match=message):
        register_motion(kind)
    assert len(motion_names()) == len(set(motion_names()))


def test_obstacles_take_only_registered_kinds(still):
    assert is_registered(Still()) and Obstacle(Circle(0.1), (0.0, 0.0), motion=Still()).is_moving
    unregister_motion("still")
    try:
        assert not is_registered(Still())
        with pytest.raises(TypeError, match=r"Obstacle\.motion must be None or a registered"):
            Obstacle(Circle(0.1), (0.0, 0.0), motion=Still())
        with pytest.raises(TypeError, match="registered motion"):
            Obstacle(Circle(0.1), (0.0, 0.0), motion="bounce")  # type: ignore[arg-type]
    finally:
        register_motion(Still)


def test_unregister_of_an_unknown_name_is_a_value_error():
    with pytest.raises(ValueError, match="unknown motion 'nothing'"):
        unregister_motion("nothing")


def test_a_registered_kind_is_stepped_with_the_builtins(still):
    obstacles = [
        Obstacle(Circle(0.1), (5.0, 5.0), motion=Still()),
        Obstacle(Circle(0.1), (1.0, 1.0), motion=Bounce((0.3, 0.2), (0.0, 0.0, 2.0, 2.0))),
    ]
    motions = ObstacleMotions(obstacles, 0.025, np.random.default_rng(0))
    assert motions.order.tolist() == [1, 0]  # grouped in registration order
    path = motions.advance_path(10, np.random.default_rng(1))
    np.testing.assert_array_equal(path[:, 1], np.full((11, 2), 5.0))
    assert np.ptp(path[:, 0, 0]) > 0.0
    np.testing.assert_array_equal(motions.velocities()[1], [0.0, 0.0])
