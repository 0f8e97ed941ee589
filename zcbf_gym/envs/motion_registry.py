"""The registry of obstacle motion kinds, by file name (the ``type`` of a motion mapping).

The four built-in kinds are registered when this module is imported, in this order:
``bounce`` (:class:`~zcbf_gym.envs.region_motions.Bounce`), ``waypoints``
(:class:`~zcbf_gym.envs.path_motions.Waypoints`), ``orbit``
(:class:`~zcbf_gym.envs.path_motions.Orbit`), ``random_walk``
(:class:`~zcbf_gym.envs.region_motions.RandomWalk`). A new kind is a frozen dataclass
deriving from :class:`~zcbf_gym.envs.motion_base.Motion` (see there for what it owns)::

    @register_motion
    @dataclass(frozen=True)
    class Shuttle(Motion):
        name: ClassVar[str] = "shuttle"
        ...

Once registered, a kind can be used in :class:`~zcbf_gym.envs.scenario.Obstacle`, read and
written in scenario files (:mod:`zcbf_gym.envs.scenario_io`), checked, rasterized and
stepped like a built-in one. The moving obstacles of a world are stepped grouped by kind,
in registration order. The random generator draws only the built-in kinds.
"""

from __future__ import annotations

import dataclasses
import re

from zcbf_gym.envs.motion_base import Motion
from zcbf_gym.envs.path_motions import Orbit, Waypoints
from zcbf_gym.envs.region_motions import Bounce, RandomWalk

__all__ = [
    "Motion",
    "get_motion",
    "is_registered",
    "motion_kinds",
    "motion_names",
    "register_motion",
    "unregister_motion",
]

_NAME = re.compile(r"[a-z][a-z0-9_\-]*")
_KINDS: dict[str, type[Motion]] = {}


def register_motion(kind: type[Motion], *, replace: bool = False) -> type[Motion]:
    """Register the motion class ``kind`` under ``kind.name``; returns ``kind`` (so it also
    works as a class decorator).

    Args:
        kind: a frozen dataclass deriving from :class:`~zcbf_gym.envs.motion_base.Motion`,
            with a class attribute ``name``: lower-case letters, digits, ``_`` and ``-``,
            starting with a letter.
        replace: allow replacing the kind registered under the same name.

    Raises:
        TypeError: ``kind`` is not a Motion subclass, not a frozen dataclass, or does not
            define ``centre_speed``, ``swept_area`` and ``stepper_class`` (or ``stepper``).
        ValueError: a malformed name, or a name already registered (without ``replace``).
    """
    if not (isinstance(kind, type) and issubclass(kind, Motion)) or kind is Motion:
        raise TypeError(f"register_motion kind must be a subclass of Motion, got {kind!r}")
    params = getattr(kind, "__dataclass_params__", None)
    if not dataclasses.is_dataclass(kind) or params is None or not params.frozen:
        raise TypeError(f"register_motion kind {kind.__name__} must be a frozen dataclass")
    missing = [
        method
        for method in ("centre_speed", "swept_area")
        if getattr(kind, method) is getattr(Motion, method)
    ]
    if (
        getattr(kind, "stepper_class", None) is None
        and kind.stepper.__func__ is Motion.stepper.__func__
    ):
        missing.append("stepper_class (or stepper)")
    if missing:
        raise TypeError(f"register_motion kind {kind.__name__} must define {', '.join(missing)}")
    name = kind.name
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise ValueError(
            f"{kind.__name__}.name must be lower-case letters, digits, '_' or '-' starting "
            f"with a letter, got {name!r}"
        )
    existing = _KINDS.get(name)
    if existing is not None and existing is not kind and not replace:
        raise ValueError(
            f"motion {name!r} is already registered ({existing.__module__}."
            f"{existing.__qualname__}); pass replace=True to replace it"
        )
    _KINDS[name] = kind
    return kind


def unregister_motion(name: str) -> type[Motion]:
    """Remove the kind registered as ``name`` and return it (for a plugin's tests; existing
    obstacles of that kind can no longer be stepped). ValueError if there is none."""
    kind = get_motion(name)
    del _KINDS[name]
    return kind


def get_motion(name: str) -> type[Motion]:
    """The motion class registered as ``name``.

    Raises:
        TypeError: ``name`` is not a string.
        ValueError: no such motion (the message lists the registered names).
    """
    if not isinstance(name, str):
        raise TypeError(f"motion type must be a string, got {name!r}")
    try:
        return _KINDS[name]
    except KeyError:
        raise ValueError(
            f"unknown motion {name!r} (allowed: {', '.join(motion_names())})"
        ) from None


def motion_names() -> tuple[str, ...]:
    """The registered names, in registration order."""
    return tuple(_KINDS)


def motion_kinds() -> tuple[type[Motion], ...]:
    """The registered classes, in registration order."""
    return tuple(_KINDS.values())


def is_registered(motion: object) -> bool:
    """Whether ``motion`` is an instance of a registered kind (exactly that class)."""
    kind = type(motion)
    return isinstance(motion, Motion) and _KINDS.get(kind.name) is kind


for _builtin in (Bounce, Waypoints, Orbit, RandomWalk):
    register_motion(_builtin)
