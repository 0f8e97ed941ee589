"""Named scenarios for the paper's experiments (fixed coordinates, no randomness).

The paper (IROS 2024, Section V) reports static runs with 1, 5, 10 and 20 obstacles
(start ``(0, 0)``, goals ``p1..p4`` visited in sequence: 1 goal for 1 and 5 obstacles,
3 for 10, 4 for 20) and a dynamic run with 10 obstacles, 4 of them moving. It prints no
coordinates, so these layouts are this package's own, built to be comparably hard for
a TurtleBot3 Burger (0.22 m/s, radius 0.105 m): 5-8 m between consecutive goals (the
paper's goals are reached after 25-170 s), obstacles of 0.2-0.6 m, the straight line to
every goal blocked at least once, at least 1.0 m between any two obstacles (moving ones
counted with their whole swept area) and from obstacles to walls, and the route at least
1.5 m from the walls, so a robot that keeps the paper's buffer zones (c_k = 0.1 m,
d_k = 0.2 m: 0.305-0.505 m from each ellipse) can pass.
The moving obstacles of ``paper-dynamic`` cross the route at <= 0.11 m/s (half the
robot's top speed) and never head for the start. Compare methods with each other on
the same layout, not with the paper's printed seconds. Tables: ``docs/layouts.md``.
"""

from __future__ import annotations

from functools import cache

from zcbf_gym.envs.scenario import Arena, Bounce, Box, Circle, Obstacle, Orbit, Scenario, Waypoints

START = (0.0, 0.0, 0.0)  # the paper's start (0, 0), heading east


def _circle(name: str, x: float, y: float, radius: float) -> Obstacle:
    return Obstacle(Circle(radius), (x, y), name=name)


def _box(name: str, x: float, y: float, width: float, height: float, angle: float) -> Obstacle:
    return Obstacle(Box(width, height), (x, y), angle, name=name)


def _static_1() -> Scenario:
    return Scenario(
        arena=Arena(-2.0, -3.0, 8.0, 3.0),
        obstacles=(_circle("pillar", 3.0, 0.0, 0.3),),
        start=START,
        goals=((6.0, 0.0),),
        name="paper-static-1",
        description="One pillar centred on the straight line to a single goal 6 m away.",
    )


def _static_5() -> Scenario:
    return Scenario(
        arena=Arena(-2.0, -3.0, 8.0, 3.5),
        obstacles=(
            _box("crate", 2.0, 0.15, 0.5, 0.5, 0.3),
            _circle("drum", 3.3, -1.1, 0.25),
            _circle("post", 5.1, 1.8, 0.2),
            _box("bench", 4.4, 0.4, 0.6, 0.3, 0.0),
            _circle("barrel", 2.6, 1.7, 0.3),
        ),
        start=START,
        goals=((6.0, 0.5),),
        name="paper-static-5",
        description="Five obstacles, two of them on the line to one goal 6 m away.",
    )


def _static_10() -> Scenario:
    return Scenario(
        arena=Arena(-2.5, -2.5, 8.5, 8.0),
        obstacles=(
            _circle("leg1-a", 2.0, 0.0, 0.3),
            _box("leg1-b", 3.7, -0.1, 0.4, 0.5, 0.4),
            _box("leg2-a", 5.45, 2.5, 0.5, 0.4, 0.5),
            _circle("leg2-b", 5.75, 4.5, 0.25),
            _circle("leg3-a", 3.0, 5.5, 0.3),
            _box("leg3-b", 1.0, 5.2, 0.4, 0.4, 0.2),
            _circle("side-a", 1.0, -1.3, 0.2),
            _box("side-b", 3.3, 1.7, 0.3, 0.6, 0.0),
            _circle("side-c", 2.0, 3.2, 0.3),
            _circle("side-d", 7.0, 2.0, 0.2),
        ),
        start=START,
        goals=((5.0, 0.0), (6.0, 6.0), (-0.5, 5.0)),
        name="paper-static-10",
        description="Ten obstacles, two on each of the three legs p0-p1, p1-p2, p2-p3.",
    )


def _static_20() -> Scenario:
    return Scenario(
        arena=Arena(-2.5, -2.5, 8.5, 9.5),
        obstacles=(
            _circle("leg1-a", 1.6, 0.05, 0.25),
            _box("leg1-b", 3.2, -0.1, 0.5, 0.4, 0.4),
            _circle("leg1-c", 4.75, 0.1, 0.2),
            _box("leg2-a", 6.05, 1.9, 0.6, 0.3, 0.0),
            _circle("leg2-b", 5.95, 3.5, 0.3),
            _box("leg2-c", 6.0, 5.3, 0.4, 0.4, 0.78),
            _circle("leg3-a", 4.3, 7.0, 0.25),
            _box("leg3-b", 2.6, 6.95, 0.3, 0.6, 0.2),
            _circle("leg3-c", 0.9, 7.05, 0.3),
            _box("leg4-a", -0.45, 5.4, 0.5, 0.5, 0.3),
            _circle("leg4-b", -0.5, 3.7, 0.25),
            _circle("inner-a", 1.4, 2.0, 0.2),
            _box("inner-b", 2.9, 2.6, 0.4, 0.4, 0.6),
            _circle("inner-c", 4.4, 2.0, 0.3),
            _box("inner-d", 1.4, 4.0, 0.5, 0.3, 1.0),
            _circle("inner-e", 3.0, 4.4, 0.3),
            _box("inner-f", 4.5, 3.9, 0.3, 0.3, 0.0),
            _circle("inner-g", 4.4, 5.5, 0.2),
            _circle("side-a", 7.25, 4.4, 0.25),
            _box("side-b", 0.4, -1.3, 0.4, 0.3, 0.0),
        ),
        start=START,
        goals=((6.0, 0.0), (6.0, 7.0), (-0.5, 7.0), (-0.5, 2.0)),
        name="paper-static-20",
        description="Twenty obstacles: two or three on each of the four legs, the rest inside.",
    )


def _dynamic() -> Scenario:
    return Scenario(
        arena=Arena(-2.0, -4.5, 10.0, 4.5),
        obstacles=(
            _circle("pillar", 1.4, 0.0, 0.3),
            _box("crate", 6.0, 0.05, 0.5, 0.5, 0.4),
            _circle("drum", 3.7, 3.2, 0.25),
            _box("locker", 1.2, -2.2, 0.4, 0.6, 0.0),
            _circle("barrel", 6.5, -2.8, 0.3),
            _box("cabinet", 7.3, 2.9, 0.4, 0.4, 0.3),
            Obstacle(
                Circle(0.2),
                (3.0, -1.0),
                motion=Bounce(velocity=(0.0, 0.09), region=(2.75, -2.8, 3.2, 1.6)),
                name="crosser-up",
            ),
            Obstacle(
                Box(0.3, 0.3),
                (4.45, 1.0),
                motion=Bounce(velocity=(0.0, -0.1), region=(4.25, -2.4, 4.65, 1.8)),
                name="crosser-down",
            ),
            Obstacle(
                Circle(0.2),
                (1.0, 1.75),
                motion=Orbit(center=(1.0, 2.5), angular_speed=0.12),
                name="orbiter",
            ),
            Obstacle(
                Circle(0.25),
                (7.6, -1.2),
                motion=Waypoints(points=((7.6, 1.2),), speed=0.07),
                name="shuttle",
            ),
        ),
        start=START,
        goals=((8.5, 0.0),),
        name="paper-dynamic",
        description=(
            "Ten obstacles, four moving: two cross the route vertically, one orbits beside "
            "it, one shuttles across it before the goal."
        ),
    )


_BUILDERS = {
    "paper-static-1": _static_1,
    "paper-static-5": _static_5,
    "paper-static-10": _static_10,
    "paper-static-20": _static_20,
    "paper-dynamic": _dynamic,
}
LAYOUT_NAMES: tuple[str, ...] = tuple(_BUILDERS)


@cache
def get_layout(name: str) -> Scenario:
    """The named layout (built once; scenarios are immutable).

    Raises:
        ValueError: for an unknown name, listing :data:`LAYOUT_NAMES`.
    """
    builder = _BUILDERS.get(name) if isinstance(name, str) else None
    if builder is None:
        raise ValueError(f"unknown layout {name!r} (allowed: {', '.join(LAYOUT_NAMES)})")
    return builder()
