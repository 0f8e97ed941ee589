"""Load and save :class:`~zcbf_gym.envs.scenario.Scenario` values as YAML or JSON.

The file format mirrors the dataclasses (units: metres, radians, m/s, rad/s)::

    name: my-course                      # optional, default ""
    description: free text               # optional
    robot_radius: 0.105                  # optional, default 0.105 [m]
    clearance_margin: 0.05               # optional, default 0.05 [m]
    arena: {x_min: -1.0, y_min: -3.0, x_max: 9.0, y_max: 3.0}
    start: [0.0, 0.0, 0.0]               # x [m], y [m], theta [rad]
    goals: [[6.0, 0.0], [6.0, 2.0]]      # at least one, visited in order
    obstacles:                           # optional, default []
      - name: crate                      # optional
        shape: {type: box, width: 0.4, height: 0.3}
        position: [3.0, 0.0]
        angle: 0.0                       # optional [rad]
        motion: null                     # optional; null/absent = static
      - shape: {type: circle, radius: 0.2}
        position: [5.0, 1.0]
        motion: {type: bounce, velocity: [0.0, 0.1], region: [4.5, -2.0, 5.5, 2.0]}

Shapes: ``{type: circle, radius}``, ``{type: box, width, height}``,
``{type: polygon, vertices: [[x, y], ...]}`` (body frame, convex, counter-clockwise).
Motions: ``{type: bounce, velocity: [vx, vy], region: [x_min, y_min, x_max, y_max]}``,
``{type: waypoints, points: [[x, y], ...], speed}``,
``{type: orbit, center: [x, y], angular_speed}``,
``{type: random_walk, speed, region: [...], heading_noise}`` (``heading_noise`` optional),
or any kind registered with :func:`~zcbf_gym.envs.motion_registry.register_motion` (its
``type`` is the class's ``name``, its keys are its fields; it reads and writes itself with
:meth:`~zcbf_gym.envs.motion_base.Motion.from_dict` / ``to_dict``).

Every problem raises ``ValueError`` naming the path of the offending entry, e.g.
``"obstacles[2].shape.type: unknown shape 'star' (allowed: circle, box, polygon)"``;
unknown keys are errors too (a typo must not silently fall back to a default), and so
are keys repeated in one mapping (YAML and JSON parsers would keep the last one).
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
from collections.abc import Hashable
from pathlib import Path
from typing import Any

import yaml

from zcbf_gym.envs.motion_base import check_keys, plain
from zcbf_gym.envs.motion_registry import get_motion, motion_names
from zcbf_gym.envs.scenario import Arena, Box, Circle, Motion, Obstacle, Polygon, Scenario
from zcbf_gym.envs.scenario_checks import warn_if_unreachable

SHAPE_NAMES: dict[str, type] = {"circle": Circle, "box": Box, "polygon": Polygon}
_SHAPE_TYPE_NAMES = {cls: name for name, cls in SHAPE_NAMES.items()}
YAML_SUFFIXES = (".yaml", ".yml")
JSON_SUFFIXES = (".json",)


class _Loader(yaml.SafeLoader):
    """SafeLoader that also reads ``1e-3`` as a float (YAML 1.1 wants ``1.0e-3``) and
    refuses duplicate keys (PyYAML keeps the last one silently)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if not isinstance(key, Hashable):
                continue  # PyYAML's own construct_mapping names an unhashable key
            if key in seen:
                mark = key_node.start_mark
                raise DuplicateKeyError(
                    f"duplicate key {key!r} at line {mark.line + 1}, column {mark.column + 1}"
                )
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


class DuplicateKeyError(ValueError):
    """A scenario file repeats a key in one mapping (a typo or a merge left-over)."""


def _json_object(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """``object_pairs_hook`` for :func:`json.loads` that refuses duplicate keys."""
    result: dict[str, Any] = {}
    for key, value in pairs:
        if key in result:
            raise DuplicateKeyError(f"duplicate key {key!r}")
        result[key] = value
    return result


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
        |\.[0-9_]+(?:[eE][-+][0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list("-+0123456789."),
)


# ---------------------------------------------------------------- dict -> Scenario
def _mapping(data: Any, path: str) -> dict[str, Any]:
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping, got {type(data).__name__} {data!r}")
    return data


def _check_keys(data: dict[str, Any], path: str, allowed: list[str], required: list[str]) -> None:
    try:
        check_keys(data, allowed, required)
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from None


def _build(cls: type, data: dict[str, Any], path: str, extra: tuple[str, ...] = ()) -> Any:
    """Construct dataclass ``cls`` from ``data`` (keys = field names, plus ``extra``)."""
    fields = [f for f in dataclasses.fields(cls) if f.init]
    allowed = [*extra, *(f.name for f in fields)]
    required = [
        f.name
        for f in fields
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
    ]
    _check_keys(data, path, allowed, required)
    kwargs = {k: v for k, v in data.items() if k not in extra}
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{path}: {error}") from None


def _shape_from_dict(data: Any, path: str) -> Any:
    data = _mapping(data, path)
    kind = data.get("type")
    if kind is None:
        raise ValueError(f"{path}: missing key 'type' (allowed: {', '.join(SHAPE_NAMES)})")
    if kind not in SHAPE_NAMES:
        raise ValueError(f"{path}.type: unknown shape {kind!r} (allowed: {', '.join(SHAPE_NAMES)})")
    return _build(SHAPE_NAMES[kind], data, path, extra=("type",))


def _motion_from_dict(data: Any, path: str) -> Motion:
    """The registered motion kind named by ``data["type"]`` reads the rest
    (:meth:`~zcbf_gym.envs.motion_base.Motion.from_dict`)."""
    data = _mapping(data, path)
    if "type" not in data:
        raise ValueError(f"{path}: missing key 'type' (allowed: {', '.join(motion_names())})")
    try:
        kind = get_motion(data["type"])
    except (TypeError, ValueError) as error:
        raise ValueError(f"{path}.type: {error}") from None
    try:
        return kind.from_dict(data)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{path}: {error}") from None


def _obstacle_from_dict(data: Any, path: str) -> Obstacle:
    data = dict(_mapping(data, path))
    _check_keys(data, path, ["name", "shape", "position", "angle", "motion"], ["shape", "position"])
    data["shape"] = _shape_from_dict(data["shape"], f"{path}.shape")
    if data.get("motion") is not None:
        data["motion"] = _motion_from_dict(data["motion"], f"{path}.motion")
    return _build(Obstacle, data, path)


def scenario_from_dict(data: Any) -> Scenario:
    """Build a validated :class:`Scenario` from the file format's plain data (lists are
    converted to tuples).

    Raises:
        ValueError: naming the path of the first invalid entry.
    """
    data = dict(_mapping(data, "scenario"))
    data.pop("format", None)  # reserved for future format versions
    allowed = [f.name for f in dataclasses.fields(Scenario)]
    _check_keys(data, "scenario", allowed, ["arena", "start", "goals"])
    arena = _build(Arena, _mapping(data["arena"], "arena"), "arena")
    obstacles = data.get("obstacles", [])
    if not isinstance(obstacles, list):
        raise ValueError(f"obstacles: expected a list, got {obstacles!r}")
    data["arena"] = arena
    data["obstacles"] = tuple(
        _obstacle_from_dict(item, f"obstacles[{i}]") for i, item in enumerate(obstacles)
    )
    try:
        return Scenario(**data)
    except TypeError as error:
        raise ValueError(str(error)) from None


# ---------------------------------------------------------------- Scenario -> dict
def _shape_to_dict(shape: Any) -> dict[str, Any]:
    out: dict[str, Any] = {"type": _SHAPE_TYPE_NAMES[type(shape)]}
    for f in dataclasses.fields(shape):
        out[f.name] = plain(getattr(shape, f.name))
    return out


def scenario_to_dict(scenario: Scenario) -> dict[str, Any]:
    """Plain data (dicts, lists, floats, str) in the file format; inverse of
    :func:`scenario_from_dict`."""
    obstacles = []
    for obstacle in scenario.obstacles:
        item: dict[str, Any] = {}
        if obstacle.name:
            item["name"] = obstacle.name
        item["shape"] = _shape_to_dict(obstacle.shape)
        item["position"] = list(obstacle.position)
        item["angle"] = obstacle.angle
        item["motion"] = None if obstacle.motion is None else obstacle.motion.to_dict()
        obstacles.append(item)
    return {
        "name": scenario.name,
        "description": scenario.description,
        "robot_radius": scenario.robot_radius,
        "clearance_margin": scenario.clearance_margin,
        "arena": {
            "x_min": scenario.arena.x_min,
            "y_min": scenario.arena.y_min,
            "x_max": scenario.arena.x_max,
            "y_max": scenario.arena.y_max,
        },
        "start": list(scenario.start),
        "goals": [list(g) for g in scenario.goals],
        "obstacles": obstacles,
    }


# ---------------------------------------------------------------- files
def _suffix(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix not in (*YAML_SUFFIXES, *JSON_SUFFIXES):
        raise ValueError(
            f"{path}: unknown scenario file type {suffix!r} (allowed: .yaml, .yml, .json)"
        )
    return suffix


def load_scenario(path: str | os.PathLike[str]) -> Scenario:
    """Read a scenario from a ``.yaml``/``.yml``/``.json`` file.

    Warns (:class:`UnreachableGoalWarning`) when a goal is not connected to the start on
    the free-space grid (:func:`warn_if_unreachable`): a valid file can still describe a
    task no controller can finish, and an episode would only time out.

    Raises:
        ValueError: for a bad suffix, a binary (non-UTF-8) file, unparsable text, a key
            repeated in one mapping or an invalid scenario; the message starts with the
            file path and names the offending entry.
        FileNotFoundError: if the file does not exist.
    """
    path = Path(path)
    suffix = _suffix(path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as error:
        raise ValueError(f"{path}: not a UTF-8 text scenario file ({error.reason} at byte "
                         f"{error.start})") from None  # fmt: skip
    try:
        if suffix in JSON_SUFFIXES:
            data = json.loads(text, object_pairs_hook=_json_object)
        else:
            data = yaml.load(text, Loader=_Loader)
    except DuplicateKeyError as error:
        raise ValueError(f"{path}: {error}") from None
    except (json.JSONDecodeError, yaml.YAMLError) as error:
        raise ValueError(f"{path}: cannot parse: {error}") from None
    try:
        scenario = scenario_from_dict(data)
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from None
    warn_if_unreachable(scenario, str(path))
    return scenario


def save_scenario(scenario: Scenario, path: str | os.PathLike[str]) -> Path:
    """Write ``scenario`` to ``path`` (format from the suffix); returns the path.

    Floats are written with their shortest exact representation, so
    ``load_scenario(save_scenario(s, p)) == s``.
    """
    path = Path(path)
    suffix = _suffix(path)
    data = scenario_to_dict(scenario)
    if suffix in JSON_SUFFIXES:
        text = json.dumps(data, indent=2) + "\n"
    else:
        text = yaml.safe_dump(data, sort_keys=False, default_flow_style=None)
    path.write_text(text, encoding="utf-8")
    return path
